"""The exception types of cascade-tune: every *expected* failure is one of these.

The command line (:mod:`cascade_tune.cli`) prints ``cascade-tune: error: <message>`` for any
:class:`CascadeTuneError` and exits with its :attr:`~CascadeTuneError.exit_code`; it shows
the traceback only with ``--debug`` or ``CASCADE_TUNE_DEBUG=1``. Any other exception is a bug
and keeps its traceback. New library code and new commands report a user's mistake simply by
raising one of these types, with a message that names the file and key / line / argument.

======================  ====  ===========================================================
class                   exit  meaning
======================  ====  ===========================================================
``InputError``          2     a file, argument or value a user gave is wrong
``ParameterError``      2     ... a parameter file or value (names ``file: key:``)
``GCodeError``          2     ... a G-code program (names ``file:line:column``)
``UsageError``          2     ... a command-line argument (names the ``--option``)
``ArgumentError``       2     ... an argument of a Python function (names it)
``OutputError``         2     ... an output path (``--out``) that cannot be written
``ProgramError``        2     the program is impossible on a machine (e.g. a rapid in the
                              material), found while running it
``RunError``            1     the run itself failed
``SimulationDiverged``  1     ... the simulation left the physical range
``ProcessError``        1     ... the milling process could not be computed
``StrictWarnings``      1     ``--strict`` and the run produced warnings
======================  ====  ===========================================================
"""

from __future__ import annotations

import math
import numbers

__all__ = ["CascadeTuneError", "InputError", "UsageError", "ArgumentError", "OutputError",
           "RunError", "StrictWarnings", "CascadeTuneWarning", "EXIT_INPUT", "EXIT_RUN",
           "check_number", "check_integer", "check_instance", "check_choice"]

#: Exit status of an input / usage error.
EXIT_INPUT = 2
#: Exit status of a run that failed (diverged, impossible, or warnings under ``--strict``).
EXIT_RUN = 1


class CascadeTuneError(Exception):
    """Base of every expected failure (a clear message, no traceback on the CLI)."""

    exit_code = EXIT_INPUT


class InputError(CascadeTuneError, ValueError):
    """Something a user gave (file, argument, value) is invalid; exit status 2."""

    exit_code = EXIT_INPUT


class UsageError(InputError):
    """A command-line argument is invalid or contradicts another one.

    Parameters
    ----------
    argument : str
        The option as typed, e.g. ``"--section"``.
    message : str
    """

    def __init__(self, argument: str, message: str):
        self.argument, self.reason = argument, message
        super().__init__(f"argument {argument}: {message}")


class ArgumentError(InputError, TypeError):
    """An argument of a public Python function is invalid (wrong type, non-finite, out of
    range); the message starts with the function and the argument, ``simulate_axis: dt: ...``.

    It is both a :class:`ValueError` and a :class:`TypeError`, so that code catching
    either of the built-in types for a bad argument keeps working.

    Parameters
    ----------
    function : str
    argument : str
    message : str
    """

    def __init__(self, function: str, argument: str, message: str):
        self.function, self.argument, self.reason = function, argument, message
        super().__init__(f"{function}: {argument}: {message}")


def check_number(function: str, argument: str, value, *, gt=None, ge=None, lt=None, le=None,
                 unit: str = "") -> float:
    """``value`` as a finite float in the given bounds, else :class:`ArgumentError`.

    A bool or a string is refused (``"1e-4"`` for a step is a mistake, not a number)."""
    u = f" ({unit})" if unit else ""
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, numbers.Real):
        raise ArgumentError(function, argument,
                            f"must be a number{u}, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ArgumentError(function, argument, f"must be a finite number{u}, got {v!r}")
    for bound, ok, op in ((gt, lambda b: v > b, ">"), (ge, lambda b: v >= b, ">="),
                          (lt, lambda b: v < b, "<"), (le, lambda b: v <= b, "<=")):
        if bound is not None and not ok(bound):
            raise ArgumentError(function, argument, f"must be {op} {bound:g}"
                                f"{' ' + unit if unit else ''}, got {v!r}")
    return v


def check_integer(function: str, argument: str, value, *, ge=None, le=None) -> int:
    """``value`` as an int (an integral float is accepted) in ``[ge, le]``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ArgumentError(function, argument,
                            f"must be an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if ge is not None and v < ge:
        raise ArgumentError(function, argument, f"must be >= {ge}, got {v}")
    if le is not None and v > le:
        raise ArgumentError(function, argument, f"must be <= {le}, got {v}")
    return v


def check_instance(function: str, argument: str, value, types, what: str | None = None):
    """``value`` if it is an instance of ``types``, else :class:`ArgumentError`."""
    if not isinstance(value, types):
        names = what or " or ".join(t.__name__ for t in (types if isinstance(types, tuple)
                                                          else (types,)))
        raise ArgumentError(function, argument, f"must be {names}, got {type(value).__name__}")
    return value


def check_choice(function: str, argument: str, value, choices):
    """``value`` if it is one of ``choices``, else :class:`ArgumentError`."""
    if not isinstance(value, str) or value not in choices:
        raise ArgumentError(function, argument, f"must be one of {list(choices)}, got {value!r}")
    return value


class OutputError(InputError):
    """An output path cannot be created or written (checked before any work)."""


class RunError(CascadeTuneError, RuntimeError):
    """The run failed (diverged, could not be computed); exit status 1."""

    exit_code = EXIT_RUN


class CascadeTuneWarning(UserWarning):
    """Base class of the warnings cascade-tune issues (input that is suspicious but usable).

    The project's test run turns these into errors (``filterwarnings`` in pyproject.toml):
    a test that triggers one unintentionally fails.
    """


class StrictWarnings(RunError):
    """``--strict``: the run finished but produced warnings (listed in the message)."""

    def __init__(self, warnings: list[str]):
        self.warnings = list(warnings)
        super().__init__(f"{len(self.warnings)} warning(s) and --strict: "
                         + "; ".join(self.warnings))
