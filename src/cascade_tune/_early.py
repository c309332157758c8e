"""The co-simulation's first compile, started by a command before its own imports.

On an empty numba cache a first co-simulation compiles for ~25-45 s (:func:`cascade_tune.
cosim.compile_ahead`). A command that will co-simulate (``cascade-tune reproduce``) calls
:func:`start` as its first statement: a forked child imports the kernels, loads the
experiment and compiles, while the command imports the rest (numba, scipy, python-control,
matplotlib: ~3-4 s of one core) and does its linear work. :func:`cascade_tune.cosim.
compile_ahead` then takes this child (:func:`take`) instead of forking another one.

Only the standard library is imported here, so that the fork happens at once. The child is
a plain ``os.fork``: a command that fails before its first co-simulation (a bad ``--out``)
exits at once and leaves the compile to end on its own (numba writes each cache file
atomically, and the next run loads what it wrote); nothing waits for it at exit.
"""

from __future__ import annotations

import os
import sys
import threading

__all__ = ["start", "take"]

_started: tuple[int, int] | None = None  # (pid, read end of the child's pipe)


def _fork_safe() -> bool:
    """A fork is safe here: POSIX, one thread, no numba (nor its thread pool) yet."""
    return hasattr(os, "fork") and threading.active_count() == 1 and "numba" not in sys.modules


def start(experiment) -> None:
    """Compile the co-simulation for ``experiment`` (a name or path, as
    :func:`~cascade_tune.load_experiment` takes it) in a forked child, unless the numba cache
    holds it already; a no-op where a fork is not safe (then the first co-simulation
    compiles, as without this call) or when a child runs already."""
    global _started
    if _started is not None or not _fork_safe():
        return
    r, w = os.pipe()
    try:
        pid = os.fork()
    except OSError:
        os.close(r)
        os.close(w)
        return
    if pid == 0:  # the child: never returns
        code = 1
        try:
            os.close(r)
            _child(experiment, w)
            code = 0
        except BaseException:  # noqa: BLE001 - the command's own run reports what is wrong
            pass
        finally:
            os._exit(code)
    os.close(w)
    _started = (pid, r)


class _Locked:
    """The child's ``locked.set()`` (:func:`cascade_tune.cosim._compile_for`): one byte on
    the pipe, once it holds the compile lock."""

    def __init__(self, fd: int):
        self.fd = fd

    def set(self) -> None:
        try:
            os.write(self.fd, b"1")
        except OSError:  # the parent stopped waiting (take's timeout): it compiles too
            pass


def _child(experiment, w: int) -> None:
    import signal

    signal.signal(signal.SIGINT, lambda *_: os._exit(130))  # Ctrl-C: the parent reports it
    from ._jit import is_cached
    from .cosim import _compile_for, _cosim_loop
    from .experiment import load_experiment

    if is_cached(_cosim_loop):
        return
    _compile_for(load_experiment(experiment), _Locked(w))


class _Child:
    """:func:`take`'s handle on the child: ``join()`` waits for its end, as a
    :class:`multiprocessing.Process`."""

    def __init__(self, pid: int):
        self.pid = pid

    def join(self) -> None:
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:  # reaped already
            pass


def take(timeout: float = 5.0):
    """The child :func:`start` began (a co-simulation of this process then waits for its
    compile under the compile lock and loads the cache); None when there is none or it
    ended without compiling (cached already, or the experiment did not load). Waits at most
    ``timeout`` s for it to hold the lock (its imports take ~1-2 s; another process'
    compile may hold the lock longer: the child is then returned, still waiting)."""
    global _started
    if _started is None:
        return None
    import select

    pid, r = _started
    _started = None
    try:
        ready, _, _ = select.select([r], [], [], timeout)
        got = os.read(r, 1) if ready else None  # None: on its way to the lock
    finally:
        os.close(r)
    if got == b"":  # ended without the lock: nothing compiles there
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
        return None
    return _Child(pid)
