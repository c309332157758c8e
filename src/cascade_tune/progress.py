"""Progress bars: `tqdm <https://tqdm.github.io>`_ and the ``progress(done, total)`` callbacks.

:func:`cascade_tune.cosimulate` and :func:`cascade_tune.sweeps.sweep` report progress through a
callback ``progress(done, total)``; :func:`callback` turns any tqdm bar into one::

    from tqdm.auto import tqdm              # a widget in Jupyter, text on a terminal
    from cascade_tune.progress import callback

    with tqdm(desc="co-simulation", unit="step") as bar:
        res = cosimulate(exp, progress=callback(bar))

:func:`progress_bar` is the command line's bar (``--progress auto|on|off``): tqdm on stderr,
silent off a terminal unless forced.
"""

from __future__ import annotations

from collections.abc import Callable

from tqdm import tqdm

__all__ = ["progress_bar", "callback"]


def progress_bar(total: float | None = None, *, desc: str = "", unit: str = "it",
                 enabled: bool | None = None, **kwargs) -> tqdm:
    """A tqdm bar on ``sys.stderr``.

    Parameters
    ----------
    total : float, optional
        Units of work (``None``: unknown; no percentage and no ETA).
    desc, unit : str
        Label and name of one unit of work (``"step"``, ``"variant"``).
    enabled : bool, optional
        ``None``: only on a terminal (tqdm's ``disable=None``); ``True``: always (also into
        files and pipes); ``False``: never.
    **kwargs
        Passed to :class:`tqdm.tqdm` (e.g. ``file``, ``mininterval``). Counts of steps are
        shown with SI prefixes (``31.2k/74.4k step``).
    """
    kwargs.setdefault("unit_scale", unit == "step")
    return tqdm(total=total, desc=desc, unit=unit,
                disable=None if enabled is None else not enabled, **kwargs)


def callback(bar) -> Callable[[float, float | None], None]:
    """``progress(done, total)`` that moves the tqdm ``bar`` to ``done`` of ``total``."""

    def progress(done: float, total: float | None = None) -> None:
        if total is not None and bar.total != total:
            bar.total = total
            bar.refresh()
        bar.update(done - bar.n)

    return progress
