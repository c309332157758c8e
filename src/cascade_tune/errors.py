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

__all__ = ["CascadeTuneError", "InputError", "UsageError", "OutputError", "RunError",
           "StrictWarnings", "CascadeTuneWarning", "EXIT_INPUT", "EXIT_RUN"]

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
