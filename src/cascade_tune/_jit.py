"""numba ``njit`` with an on-disk cache that knows the kernels' dependencies.

numba invalidates a cached function only when *its own* source file changes; our kernels
inline each other across files (the co-simulation block inlines the drive step, which inlines
the plant and the motor; the process kernel inlines the force law). So the cache directory is
keyed by a hash of all kernel sources: editing any of them starts a fresh cache, and a stale
compiled block can never run. The directory is ``$XDG_CACHE_HOME/cascade-tune/numba-<hash>``
(default ``~/.cache``), outside site-packages, which may be read-only. An explicit
``NUMBA_CACHE_DIR`` wins. Every kernel module imports ``njit`` from here.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import njit

__all__ = ["njit", "cache_dir", "KERNEL_SOURCES"]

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


#: Options for kernels that allocate no array and return none (the chip walk, the line cut,
#: the drive step): numba's reference counting off (``_nrt=False``). Every call of such a
#: kernel from the compiled loop otherwise increfs and decrefs its array arguments (atomic
#: operations: a quarter of the paper job's loop time in a perf profile). A kernel with these
#: options must not create arrays that outlive it (views of its arguments are fine).
NO_REFCOUNT = {"_nrt": False}
