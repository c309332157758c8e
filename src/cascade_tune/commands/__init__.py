"""Subcommands of the ``cascade-tune`` CLI, one module each (``add_parser``, ``run``)."""

from __future__ import annotations

import argparse
import json
import math
import sys


def number(text: str) -> float:
    """``type=`` of every numeric option: a finite float (``nan``, ``inf`` and ``1e400``
    are usage errors, exit status 2, before any work)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def count(text: str, low: int = 1) -> int:
    """``type=`` of a count option (``--workers``): an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
    if v < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
    return v


def count0(text: str) -> int:
    """``type=`` of a count option where 0 means none (``--verify 0``): an integer >= 0."""
    return count(text, 0)


def emit_json(obj) -> None:
    """Print ``obj`` as JSON to stdout (numpy scalars and arrays converted)."""
    import numpy as np

    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")

    json.dump(obj, sys.stdout, indent=2, default=default)
    sys.stdout.write("\n")


def select_axes(machine, axis: str | None):
    """The axes named by ``--axis`` (all when None); a clear error for an unknown name."""
    from .._toml import ParameterError

    if axis is None:
        return dict(machine.axes)
    if axis not in machine.axes:
        raise ParameterError(machine.source, f"axes.{axis}",
                             f"no such axis; have {sorted(machine.axes)}")
    return {axis: machine.axes[axis]}


def warn(args, messages, echo: bool = True) -> None:
    """Report warnings of a run: ``cascade-tune: warning: ...`` on stderr, and remember them
    for ``--strict`` (exit status 1, :func:`cascade_tune.cli.main`). The warnings are also
    kept where the run's results are (``warnings`` of the JSON and of ``report.md``);
    ``echo=False`` where the text report on stdout already lists them."""
    for m in messages or ():
        if echo:
            print(f"cascade-tune: warning: {m}", file=sys.stderr)
        if hasattr(args, "_warnings"):
            args._warnings.append(str(m))


def progress_enabled(args) -> bool | None:
    """``--progress auto|on|off`` as tqdm's ``disable`` reads it: None (only on a terminal),
    True, False."""
    return {"auto": None, "on": True, "off": False}[getattr(args, "progress", "auto")]


def stage(args, text: str) -> None:
    """One line ``<text> ...`` on stderr before a phase that may take seconds (loading,
    analysis, figures), shown where the progress bar is (``--progress``; a terminal)."""
    enabled = progress_enabled(args)
    if sys.stderr.isatty() if enabled is None else enabled:
        print(f"{text} ...", file=sys.stderr, flush=True)
