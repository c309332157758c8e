"""numba ``njit`` with an on-disk cache that knows the kernels' dependencies.

numba invalidates a cached function only when *its own* source file changes; our kernels
inline each other across files (the co-simulation block inlines the drive step, which inlines
the plant and the motor; the process kernel inlines the force law). So the cache directory is
keyed by a hash of all kernel sources: editing any of them starts a fresh cache, and a stale
compiled block can never run. The directory is ``$XDG_CACHE_HOME/cascade-tune/numba-<hash>``
(default ``~/.cache``), outside site-packages, which may be read-only. An explicit
``NUMBA_CACHE_DIR`` wins. Every kernel module imports ``njit`` from here.

An empty cache costs one compile of the co-simulation's loop and everything it calls (~35 s
of one core, nearly all in numba's own Python and LLVM, which do not run in parallel in one
process). :func:`compile_parallel` splits that first compile over two processes (the loop's
callees in this one and in a helper process at the same time, both saving to the cache), and
:func:`compile_lock` keeps concurrent processes (test workers, sweep workers) from compiling
the same kernels at the same time: the second waits and loads the first one's cache.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import os
import threading
import types
from pathlib import Path

import numba
from numba import njit

__all__ = ["njit", "cache_dir", "KERNEL_SOURCES", "signature", "is_cached",
           "compile_lock", "compile_parallel", "interpreted"]

#: Files whose compiled functions call each other (relative to the package).
KERNEL_SOURCES = ("motor.py", "plant.py", "filters.py", "drive.py", "cosim.py",
                  "process/_kernel.py", "process/_stock.py", "process/forces.py",
                  "disturbances.py", "process/tool_kernel.py", "process/_precut.py")


def cache_dir() -> Path:
    """The numba cache directory for the current kernel sources."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(numba.__version__.encode())
    for name in KERNEL_SOURCES:
        h.update((here / name).read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "cascade-tune" / f"numba-{h.hexdigest()[:16]}"


def _configure() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    d = cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:  # no writable home: numba falls back to __pycache__ or no cache
        return
    numba.config.CACHE_DIR = str(d)


_configure()


def signature(args) -> tuple:
    """The numba argument types of a call with the values ``args`` (as numba's dispatch
    types them: a Python int is int64, a column slice an 'A'-layout array)."""
    return tuple(numba.typeof(v) for v in args)


def is_cached(dispatcher) -> bool:
    """Whether ``dispatcher`` has an overload in this process or an index in the on-disk
    cache (some signature compiled before; numba checks which one when it loads)."""
    if dispatcher.overloads:
        return True
    try:
        return Path(dispatcher._cache._cache_file._index_path).exists()
    except AttributeError:  # no cache (NUMBA_DISABLE_JIT, another numba layout): say yes
        return True


@functools.cache
def interpreted(dispatcher):
    """The Python function of a compiled ``dispatcher``, in which every compiled function it
    calls is itself :func:`interpreted` (recursively): the same equations, run by the
    interpreter. For values that numba would compile a new signature for only to run once
    (a batched complex step on complex 2-D arrays, :func:`cascade_tune.plant.linear_matrices`:
    ~2.7 s of compile saved where an experiment is first checked). Names are looked up in a
    copy of the function's module globals, taken at the first call."""
    f = dispatcher.py_func
    env = dict(f.__globals__)
    for name in f.__code__.co_names:
        if isinstance(env.get(name), numba.core.registry.CPUDispatcher):
            env[name] = interpreted(env[name])
    return types.FunctionType(f.__code__, env, f.__name__, f.__defaults__, f.__closure__)


_LOCK = threading.RLock()
_LOCK_DEPTH = 0


@contextlib.contextmanager
def compile_lock():
    """Hold the cache directory's compile lock (an exclusive ``flock`` of its ``compile.lock``;
    a no-op where there is none, e.g. on Windows or without a writable cache). Reentrant in
    one process (a second ``flock`` of the same file there would wait for itself)."""
    global _LOCK_DEPTH
    with _LOCK:
        if _LOCK_DEPTH:
            _LOCK_DEPTH += 1
            try:
                yield
            finally:
                _LOCK_DEPTH -= 1
            return
        try:
            import fcntl

            d = Path(numba.config.CACHE_DIR or cache_dir())
            d.mkdir(parents=True, exist_ok=True)
            fh = open(d / "compile.lock", "a")  # noqa: SIM115 - held until the block ends
        except (ImportError, OSError):
            fh = None
        try:
            if fh is not None:
                fcntl.flock(fh, fcntl.LOCK_EX)
            _LOCK_DEPTH = 1
            yield
        finally:
            _LOCK_DEPTH = 0
            if fh is not None:
                fh.close()  # releases the flock


def _compile_named(items) -> None:
    """Helper process of :func:`compile_parallel` (a fresh interpreter): compile
    ``(module, name, signature)``."""
    import signal

    signal.signal(signal.SIGINT, lambda *_: os._exit(130))  # Ctrl-C: the parent reports it
    for module, name, sig in items:
        try:
            getattr(importlib.import_module(module), name).compile(sig)
        except Exception:  # noqa: BLE001 - left to the caller's own compile, which reports
            pass


def _helper_main() -> None:  # ``python -c``: the items pickled on stdin
    import pickle
    import sys

    _compile_named(pickle.load(sys.stdin.buffer))


def _compile_taken(calls, taken, quiet: bool) -> None:
    """Compile the next call of ``calls`` that no process has taken (``taken``: the shared
    index of the next one) until none is left; ``quiet``: a helper, whose errors are left
    to the caller's own compile."""
    if quiet:
        from .sweeps import _quiet_sigint

        _quiet_sigint()  # Ctrl-C: the parent reports it
    while True:
        with taken.get_lock():
            i = taken.value
            taken.value += 1
        if i >= len(calls):
            return
        d, a = calls[i]
        try:
            d.compile(signature(a))
        except Exception:  # noqa: BLE001
            if not quiet:
                raise


def compile_parallel(calls) -> None:
    """Compile ``calls``, a list of ``(dispatcher, argument values)`` (only the values' numba
    types matter: :func:`signature`), on this process and a helper process. Every signature
    lands in the on-disk cache, where a caller's compile finds it (numba links a cached
    callee's optimised LLVM module as it links a fresh one: the same code). A helper that
    cannot start or fails leaves its calls to whoever calls them next (numba compiles what
    the cache lacks).

    The helper is a fork of this process where that is safe
    (:func:`cascade_tune.sweeps.default_start_method`): then each process takes the next call
    that neither has taken, so that the two end together whatever each call costs here and
    now (list the largest first). Else it is a fresh interpreter (``python -c``, which
    imports the package, ~3 s, and never the caller's ``__main__``), which compiles every
    second call, this process the others."""
    import pickle
    import subprocess
    import sys

    from .sweeps import default_start_method

    if default_start_method() == "fork":
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        taken = ctx.Value("q", 0)
        proc = None
        try:
            proc = ctx.Process(target=_compile_taken, args=(calls, taken, True), daemon=True)
            proc.start()
        except (OSError, ValueError, RuntimeError):  # no processes here: all of them here
            proc = None
        _compile_taken(calls, taken, False)
        if proc is not None:
            proc.join()
        return
    here, there = calls[0::2], calls[1::2]
    items = [(d.py_func.__module__, d.py_func.__name__, signature(a)) for d, a in there]
    proc = None
    if items:
        try:
            proc = subprocess.Popen(
                [sys.executable, "-c", "from cascade_tune._jit import _helper_main; "
                 "_helper_main()"], stdin=subprocess.PIPE)
            proc.stdin.write(pickle.dumps(items))
            proc.stdin.close()
        except (OSError, ValueError):  # no processes here: compiled below
            proc = None
            here = calls
    for d, a in here:
        d.compile(signature(a))
    if proc is not None:
        proc.wait()


#: Options for kernels that allocate no array and return none (the chip walk, the line cut,
#: the drive step): numba's reference counting off (``_nrt=False``). Every call of such a
#: kernel from the compiled loop otherwise increfs and decrefs its array arguments (atomic
#: operations: a quarter of the paper job's loop time in a perf profile). A kernel with these
#: options must not create arrays that outlive it (views of its arguments are fine).
NO_REFCOUNT = {"_nrt": False}
