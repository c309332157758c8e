"""The coupled fixed-step co-simulation: X and Y feed axes ⇄ milling process (paper Fig. 2).

At every step ``k`` (``t_k = k dt``):

1. the actual table positions of the X and Y axes (``r theta_table``, the load side of the
   screw, not the motor encoder) plus the tool-tip deflection (``[process.tool_dynamics]``,
   :mod:`cascade_tune.process.tool_kernel`; zero for a rigid tool) are the TCP relative to
   the workpiece;
2. the process computes the chip thickness of every tooth against the workpiece boundary and
   the Kienzle forces (:func:`cascade_tune.process._stock.stock_step`, or
   :func:`cascade_tune.process.process_step` in the shapely engine);
3. the force on the tool, resolved to X and Y, is the load of each axis over the step
   (through eqs. 15-17 inside the plant, :mod:`cascade_tune.plant`), and both axes advance
   by one step with their set-points (:func:`cascade_tune.drive.axis_step`); the tool modes
   advance by their exact zero-order-hold step with the same force held.

Regeneration comes from the geometry (docs/model.md §2.10): the sweep of each step is cut from
the workpiece at the deflected TCP, so the surface the next tooth meets carries the vibration
of the tool when the previous tooth passed; no delay term is written anywhere.

Material is removed in blocks shorter than one tooth pitch (docs/model.md §5.2): a tooth's chip at
step ``k`` is bounded by the surface the *previous* tooth left, which is removed at the
latest one block later, so the result equals the per-step removal (tested). Both engines run
the same compiled loop (``_cosim_loop``), which differs only in the process step. With the
compiled engine (default) the whole run is one call of it (in chunks for progress): the drives,
the tool modes, the tri-dexel stock's chips and forces and, at block ends, its material
removal; the process sees the TCP relative to the workpiece of each step and the set-point Z.
The shapely reference engine (``engine="shapely"``) calls it once per block against the
block's window and returns to Python and shapely for the removal.

With ``ideal=True`` the axes are rigid and ideal (TCP = set-point + tool deflection); with a
rigid tool that reproduces :func:`cascade_tune.process.simulate_process`.
"""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass

import numpy as np

from . import _early
from ._jit import compile_lock, compile_parallel, is_cached, njit, signature
from .disturbances import force_factor
from .drive import CP_r, DriveModel, axis_step, drive_model
from .errors import ArgumentError, check_choice, check_instance, check_integer
from .experiment import Experiment, check_run_size
from .params import GAIN_KEYS
from .process import MillingProcess, ProcessError, ReferenceProcess, _kernel, _stock, process_step
from .process._precut import CHORD_TOL, precut_end, precut_range, sweep_disc
from .process._stock import check_step, end_block, stock_step, tooth_directions
from .process.accuracy import path_meta
from .process.milling import (
    ENGINES,
    _check_block,
    _check_inputs,
    max_block_steps,
    raise_status,
    step_modes,
)
from .process.stock import DEFAULT_RESOLUTION, DexelStock, stock_bands
from .process.tool_kernel import (
    removal_chunk,
    tip_paths_convex,
    tool_advance,
    tool_deflection,
    tool_kernel,
)
from .process.workpiece import StockLayer
from .results import SimResult, SimulationDiverged

__all__ = ["cosimulate", "CosimResult", "compile_ahead"]


@njit(cache=True, inline="always")
def _tcp_at(ideal, x_set, y_set, xX, cpX, NX, xY, cpY, NY, tq, tp, defl, i):
    """Step 1 of the module docstring, shared by both engines' loops: the TCP relative to the
    workpiece, the table positions (the set-points with ``ideal``) plus the tool deflection
    (recorded in row ``i`` of ``defl``; none for a rigid tool)."""
    if ideal:
        tx = x_set
        ty = y_set
    else:
        tx = cpX[CP_r] * xX[2 + NX - 1]
        ty = cpY[CP_r] * xY[2 + NY - 1]
    if tp.shape[0]:  # TCP = table + tool deflection
        dx, dy = tool_deflection(tq, tp)
        tx += dx
        ty += dy
        defl[i, 0] = dx
        defl[i, 1] = dy
    return tx, ty


#: Status of :func:`_cosim_loop`: the TCP left the shapely engine's window (redo the block
#: with a larger margin); 2 / 3: the X / Y axis diverged; else a :mod:`~.process._stock` status.
ST_WINDOW = 1


@njit(cache=True)
def _cosim_loop(k0, k1, nblock, on_stock, xr, vxr, yr, vyr, zr, psi, spin, mode, fscale,
                ideal,
                xX, csX, pkX, JX, kX, dX, PhiX, G0X, G1X, cpX, wX, recX,
                xY, csY, pkY, JY, kY, dY, PhiY, G0Y, G1Y, cpY, wY, recY,
                seg, bin_ptr, bin_seg, core, wpar, a_p, touched,
                iv, cnt, gp, zb, zt, ap_fixed, first, last, carry, depth, split,
                phi0, r_tooth, coef, H, FT, F, tcp, tq, tp, defl):
    """Coupled steps ``k0 .. k1 - 1`` (global arrays) of either engine; returns (step reached,
    status): 0 ok, :data:`ST_WINDOW`, 2 / 3 the X / Y axis diverged, else a
    :mod:`~.process._stock` status.

    Every step: the TCP (:func:`_tcp_at`: the table positions, or the set-points with
    ``ideal``, plus the deflection of the tool modes ``tq, tp``, recorded in ``defl``), the
    process step, the modes' exact ZOH step and both axes with the force held. The engine's
    process step:

    * ``on_stock`` (compiled engine): the chips against the tri-dexel stock
      ``iv .. ap_fixed`` at the set-point Z ``zr``, the checks of the step's ``mode``, and the
      material removal every ``nblock`` samples counted from 0 and at ``k1``
      (:func:`~.process._stock.end_block`; ``split``: removal chunk of a vibrating tool, 0:
      rigid); the window arguments are not used;
    * else (shapely engine, one block): the chips against the block's window ``seg .. wpar``
      (:func:`~.process._kernel.process_step`); the caller removes the material; the stock
      arguments are not used.
    """
    NX = JX.shape[0]
    NY = JY.shape[0]
    r_max = 0.0
    for j in range(r_tooth.size):
        r_max = max(r_max, r_tooth[j])
    kb = k0
    cph, sph = tooth_directions(phi0)
    k_rem = (k0 // nblock + 1) * nblock  # the next removal: (k + 1) % nblock == 0
    for k in range(k0, k1):
        tx, ty = _tcp_at(ideal, xr[k], yr[k], xX, cpX, NX, xY, cpY, NY, tq, tp, defl, k)
        tcp[k, 0] = tx
        tcp[k, 1] = ty
        if on_stock:
            fx, fy, fl = stock_step(k, tx, ty, zr[k], psi[k], spin[k], iv, cnt, gp, zb, zt,
                                    ap_fixed, phi0, r_tooth, coef, H[k], FT[k], first, last,
                                    depth, cph, sph)
            st = check_step(k, tx, ty, zr[k], zr[k - 1] if k > 0 else zr[k], mode[k], iv, cnt,
                            gp, zb, zt, ap_fixed, r_max, fl)
            if st != 0:
                return k, st
        else:
            fx, fy = process_step(tx, ty, psi[k], spin[k], seg, bin_ptr, bin_seg, core, wpar,
                                  phi0, r_tooth, coef, a_p, H[k], FT[k], touched)
            if not (math.isfinite(fx) and math.isfinite(fy)):
                return k, ST_WINDOW
        fx *= fscale[k]  # stochastic force variation (disturbances.ForceNoise); 1 when off
        fy *= fscale[k]
        F[k, 0] = fx
        F[k, 1] = fy
        if tp.shape[0]:  # the modes, by the force on the tool held over the step
            tool_advance(tq, tp, fx, fy)
        if not ideal:
            if axis_step(k, xX, csX, xr[k], vxr[k], fx, pkX, JX, kX, dX, PhiX,
                         G0X, G1X, cpX, wX, recX[k]):
                return k, 2
            if axis_step(k, xY, csY, yr[k], vyr[k], fy, pkY, JY, kY, dY, PhiY,
                         G0Y, G1Y, cpY, wY, recY[k]):
                return k, 3
        if k + 1 == k_rem or k + 1 == k1:
            if k + 1 == k_rem:
                k_rem += nblock
            if on_stock:
                if not end_block(iv, cnt, gp, tcp[:, 0], tcp[:, 1], psi, kb, k + 1, phi0,
                                 r_tooth, first, last, carry, depth, split):
                    return k, _stock.ST_OVERFLOW
                kb = k + 1
    return k1, 0


_LOOP_PARAMS = tuple(inspect.signature(_cosim_loop.py_func).parameters)


def _compile_first(args, sweep_args) -> None:
    """The first compile of the loop (empty cache) on two processes (:func:`._jit.
    compile_parallel`: :func:`_first_calls`), under the cache's compile lock
    (:func:`._jit.compile_lock`: another process compiling it meanwhile is waited for, then
    its cache is loaded); then the loop itself, which links its callees from the cache.

    ``args``: the arguments of a :func:`_cosim_loop` call, ``sweep_args`` of the pre-cut's
    :func:`~.process._precut.sweep_disc`."""
    with compile_lock():
        if is_cached(_cosim_loop):  # compiled by another process while this one waited
            return
        compile_parallel(_first_calls(args, sweep_args))
        _cosim_loop.compile(signature(args))


def compile_ahead(experiment: Experiment):
    """Start compiling the co-simulation's kernels for ``experiment`` in the background when
    the cache is empty: a forked process runs a co-simulation of a few steps (its first
    compile on two processes, :func:`_compile_first`, under the compile lock, which it takes
    first), while this process goes on; its own first co-simulation then waits for the lock
    and loads the cache. Returns the process (``join()`` it, or leave it: it ends with the
    compile), or None: compiled already, or no safe fork here (then the first co-simulation
    compiles, as without this call). A compile a command began before its imports
    (:func:`cascade_tune._early.start`) is taken instead of a new one."""
    import multiprocessing as mp

    from .sweeps import default_start_method

    check_instance("compile_ahead", "experiment", experiment, Experiment, "an Experiment")
    early = _early.take()
    if early is not None:
        return early
    if is_cached(_cosim_loop) or default_start_method() != "fork":
        return None
    locked = mp.get_context("fork").Event()
    proc = mp.get_context("fork").Process(target=_compile_for, args=(experiment, locked))
    proc.start()
    locked.wait(5.0)  # the child takes the lock before this process asks for it
    return proc


def _compile_for(experiment: Experiment, locked) -> None:
    from .sweeps import _quiet_sigint

    _quiet_sigint()  # Ctrl-C: the parent reports it
    with compile_lock():
        locked.set()
        try:
            cosimulate(experiment, t_end=experiment.t_start + 10 * experiment.dt)
        except Exception:  # noqa: BLE001 - the caller's own run reports what is wrong
            pass


def _first_calls(args, sweep_args) -> list:
    """The compiled calls of a co-simulation, as ``(dispatcher, argument values)``, the
    largest compile first (of one core, serial, on an empty cache: the compiled engine's step
    ~8.5 s, the block end ~6.5 s, a drive ~6 s, the pre-cut ~4.5 s, the shapely engine's
    step ~1 s, the checks ~0.5 s; then the loop itself, ~4.5 s). The callees' arguments are
    the expressions of their calls in :func:`_cosim_loop` on step 0 (only their numba types
    matter; a call here that no longer matches the loop's only costs time, and a test
    compares them); the two drives' calls, of the same types, are one."""
    a = dict(zip(_LOOP_PARAMS, args, strict=True))
    k = 0
    tx = ty = 0.0  # the TCP, float64 in the loop
    zk = a["zr"][k]
    fl = 0  # the flags stock_step returns, int64
    return [
        (stock_step, (k, tx, ty, zk, a["psi"][k], a["spin"][k], a["iv"], a["cnt"], a["gp"],
                      a["zb"], a["zt"], a["ap_fixed"], a["phi0"], a["r_tooth"], a["coef"],
                      a["H"][k], a["FT"][k], a["first"], a["last"], a["depth"],
                      np.cos(a["phi0"]), np.sin(a["phi0"]))),
        (end_block, (a["iv"], a["cnt"], a["gp"], a["tcp"][:, 0], a["tcp"][:, 1], a["psi"], k,
                     k + 1, a["phi0"], a["r_tooth"], a["first"], a["last"], a["carry"],
                     a["depth"], a["split"])),
        (axis_step, (k, a["xX"], a["csX"], a["xr"][k], a["vxr"][k], 0.0,
                     *(a[p + "X"] for p in ("pk", "J", "k", "d", "Phi", "G0", "G1", "cp", "w")),
                     a["recX"][k])),
        (sweep_disc, sweep_args),
        (process_step, (tx, ty, a["psi"][k], a["spin"][k], a["seg"], a["bin_ptr"],
                        a["bin_seg"], a["core"], a["wpar"], a["phi0"], a["r_tooth"],
                        a["coef"], a["a_p"], a["H"][k], a["FT"][k], a["touched"])),
        (check_step, (k, tx, ty, zk, zk, a["mode"][k], a["iv"], a["cnt"], a["gp"], a["zb"],
                      a["zt"], a["ap_fixed"], 0.0, fl)),
        (tooth_directions, (a["phi0"],)),
    ]


def _no_window():
    """Window arguments of :func:`_cosim_loop` for the compiled engine (not used there):
    ``seg, bin_ptr, bin_seg, core, wpar, a_p``."""
    i0 = np.zeros(1, dtype=np.int64)
    return np.zeros((0, 4)), i0, i0, i0, np.zeros(_kernel.WPAR_SIZE), 0.0


def _no_stock(z: int):
    """Stock arguments of :func:`_cosim_loop` for the shapely engine (not used there):
    ``iv, cnt, gp, zb, zt, ap_fixed, first, last, carry, depth, split``."""
    i2 = np.zeros((1, z), dtype=np.int64)
    return (np.zeros((1, 2, 1, 2)), np.zeros((1, 2, 1), dtype=np.int64),
            np.zeros(_stock.GP_SIZE), np.zeros(1), np.zeros(1), 0.0, i2, i2, i2,
            np.zeros((1, z)), 0)


@dataclass(repr=False)  # SimResult's concise repr, not every array
class CosimResult(SimResult):
    """Co-simulation result: axis signals prefixed ``x.`` / ``y.`` (e.g. ``x.a_table``),
    process signals ``F_x, F_y`` (N, on the tool), ``h`` (n, Z) chip thickness (m),
    ``F_c`` (n, Z) tangential tooth forces, ``tcp_x, tcp_y`` (m), ``x_ref, y_ref``, ``psi``.

    ``meta`` holds the window (``t_start``, ``t_end``), sections, gains and timing, and
    ``meta["accuracy"]`` the programmed path for the contour error and the wall deviation
    (:mod:`cascade_tune.process.accuracy`); :attr:`workpiece_final` the part after the run,
    every layer, :attr:`polygon_final` its 2-D outline (both saved by :meth:`save`, restored
    by :func:`cascade_tune.load_result`).
    """

    stock: object = None  # the engine's final state: a DexelStock or a tuple of StockLayer

    @property
    def workpiece_final(self) -> tuple:
        """The part after the run: one :class:`~cascade_tune.process.StockLayer` per Z band
        (SI; built from the compiled engine's state on first use)."""
        cache = self.__dict__.get("_workpiece_final")
        if cache is None:
            st = self.stock
            cache = st.layers() if isinstance(st, DexelStock) else tuple(st or ())
            self.__dict__["_workpiece_final"] = cache
        return cache

    @property
    def polygon_final(self):
        """The workpiece after the run (2-D stock: its single layer; 2.5-D: the deepest)."""
        layers = self.workpiece_final
        return layers[-1].polygon if layers else None

    def section(self, label: str) -> slice:
        """Sample slice of a section (e.g. ``"A"``) within the result."""
        t0, t1 = self.meta["sections"][label]
        return slice(int(np.searchsorted(self.t, t0)), int(np.searchsorted(self.t, t1)))

    @property
    def analysed(self) -> slice:
        """Samples of the analysed window (after the warm-up)."""
        return slice(int(np.searchsorted(self.t, self.meta["t_start"])), len(self.t))


def _axis_arrays(dm: DriveModel, n: int):
    """``(x, cs, *kernel_args, work, rec)`` of one axis: the arguments of
    :func:`~cascade_tune.drive.axis_step` after the set-points (``rec``: one row a step)."""
    return (dm.x, dm.cs, *dm.kernel_args(), np.zeros((5, dm.plant.n_states + 3)),
            np.zeros((n, dm.n_rec)))


def cosimulate(
    experiment: Experiment,
    gains=None,
    *,
    kv: float | None = None,
    ideal: bool = False,
    t_start: float | None = None,
    t_end: float | None = None,
    block_steps: int | None = None,
    progress=None,
    method: str = "fast",
    precut: bool = True,
    engine: str | None = None,
    resolution: float = DEFAULT_RESOLUTION,
) -> CosimResult:
    """Co-simulate the experiment: both feed axes and the milling process, fixed step.

    Parameters
    ----------
    experiment : Experiment
        From :func:`cascade_tune.load_experiment`.
    gains : CascadeGains or dict, optional
        Override the gains of both axes, or per axis ``{"x": ..., "y": ...}``.
    kv : float, optional
        Override the position gain K_v (1/s) of both axes.
    ideal : bool
        Rigid ideal axes (TCP = set-point + tool deflection): the process (and the tool)
        alone.
    t_start, t_end : float, optional
        Analysed window, s (default: the experiment's sections, e.g. A to C).
    block_steps : int, optional
        Material-removal batch (default: just below one tooth pitch).
    progress : callable, optional
        ``progress(done_steps, total_steps)`` at the start, after the pre-cut and after every
        block; steps count from the start of the program (the ideal-axes part before the
        warm-up included).
    method : {"fast", "reference"}
        ``"reference"``: from the first co-simulated step on, the literal per-step path in
        Python (shapely chip thickness and ``difference`` every step, the drives stepped one
        call per step) — slow, for tests. The ideal-axes cut before the warm-up uses the fast
        path in both methods.
    precut : bool
        Cut the material before the last two spindle revolutions before the co-simulated
        window in one step, as the disc sweep of the tool along the ideal path, instead of
        step by step; the chips of the window are the same (tested). Shapely engine:
        :meth:`MillingProcess.precut`, not used where the spindle stands or a rapid move
        meets the material (the per-step path then raises the error). Compiled engine:
        :mod:`cascade_tune.process._precut`, from the last rapid, stopped spindle or change
        of Z on (those steps are cut and checked step by step).
    engine : {"compiled", "shapely"}, optional
        The compiled tri-dexel engagement kernel in the same compiled loop as the drives
        (2-D and 2.5-D stock), or the shapely reference engine (2-D stock;
        ``method="reference"`` implies it). Both carry the tool-tip modes
        (``[process.tool_dynamics]``, docs/model.md §11). Default (``None``): the compiled
        engine (``meta["engine"]`` says which ran).
    resolution : float
        Dexel spacing of the compiled engine, m.

    Returns
    -------
    CosimResult

    Raises
    ------
    SimulationDiverged
        With the time, the state of the axis that diverged and ``.partial``.
    """
    fn = "cosimulate"
    check_instance(fn, "experiment", experiment, Experiment,
                   "an Experiment (cascade_tune.load_experiment(...))")
    check_choice(fn, "method", method, ("fast", "reference"))
    if engine is not None:
        check_choice(fn, "engine", engine, ENGINES)
    if block_steps is not None:
        block_steps = check_integer(fn, "block_steps", block_steps, ge=1)
    if progress is not None and not callable(progress):
        raise ArgumentError(fn, "progress", f"must be a function (done, total), got "
                            f"{type(progress).__name__}")
    exp = experiment
    if gains is not None or kv is not None:
        exp = exp.with_gains(gains, **({"kv": kv} if kv is not None else {}))
    exp = exp.with_window(t_start, t_end)
    dist = exp.disturbances
    if dist.start == "rest":  # drives start at rest at the first section (no warm-up)
        exp = exp.with_window(warmup=0.0)
    sp = exp.setpoints
    dt = exp.dt
    proc_setup = exp.process
    if engine is None:
        engine = "compiled"
    compiled = engine == "compiled" and method == "fast"
    if compiled:
        kienzle, a_p = _check_inputs(fn, proc_setup.workpiece, proc_setup.cutter,
                                     proc_setup.force_law, proc_setup.a_p,
                                     proc_setup.force_model)
        proc = DexelStock(proc_setup.workpiece,
                          stock_bands(proc_setup.workpiece, proc_setup.program), resolution,
                          a_p)
        phi0 = np.ascontiguousarray(proc_setup.cutter.phi0, dtype=np.float64)
        r_tooth = np.ascontiguousarray(proc_setup.cutter.tooth_radii, dtype=np.float64)
        coef = kienzle.coefficients(proc_setup.force_model, proc_setup.cutter.kappa)
    else:
        proc = MillingProcess(proc_setup.workpiece, proc_setup.cutter, proc_setup.force_law,
                              proc_setup.a_p, proc_setup.force_model, tcp_margin=1e-9)
        phi0, r_tooth, coef, a_p = proc.kernel_arrays
    z = proc_setup.cutter.teeth
    k_cut = int(round(max(exp.t_start - exp.warmup, 0.0) / dt))  # first step with drives
    k_end = min(int(round(exp.t_end / dt)) + 1, len(sp))
    n_all = k_end
    check_run_size(k_end * dt, dt, exp.source)
    N = block_steps or max_block_steps(proc_setup.cutter, float(sp.spindle_speed[:k_end].max()),
                                       dt)
    # ---- set-point arrays
    xr, yr = np.ascontiguousarray(sp.x[:k_end]), np.ascontiguousarray(sp.y[:k_end])
    vxr, vyr = np.ascontiguousarray(sp.vx[:k_end]), np.ascontiguousarray(sp.vy[:k_end])
    psi = np.ascontiguousarray(sp.psi[:k_end])
    spin = np.ascontiguousarray(sp.spindle_dir[:k_end].astype(np.float64))
    fscale = force_factor(dist.force_noise, k_end, dt, dist.seed)
    # ---- the two drives, starting in steady motion (or at rest) at the set-point of k_cut
    dms = {}
    for i, (name, ref, vref) in enumerate((("x", xr, vxr), ("y", yr, vyr))):
        dm = drive_model(exp.axes[name], dt=dt, disturbances=dist, axis_index=i)
        dm.set_initial(ref[k_cut], vref[k_cut], 0.0,
                       steady=vref[k_cut] != 0.0 and dist.start == "steady")
        dms[name] = dm
    # Before the drives start, the TCP runs on the set-point shifted by the steady following
    # error (and screw twist) the drives start with, so the tool does not jump at k_cut.
    off = {}
    for name, ref in (("x", xr), ("y", yr)):
        dm = dms[name]
        off[name] = 0.0 if ideal else dm.x_table - ref[k_cut]
    xr_pre, yr_pre = xr + off["x"], yr + off["y"]
    AX = _axis_arrays(dms["x"], n_all)
    AY = _axis_arrays(dms["y"], n_all)
    H = np.zeros((n_all, z))
    FT = np.zeros((n_all, z, 4))
    F = np.zeros((n_all, 2))
    tcp = np.zeros((n_all, 2))
    touched = np.zeros(z, dtype=np.uint8)
    tk = tool_kernel(exp.tool_dynamics, dt)  # tool-tip modes, at rest at the first step
    defl = np.zeros((n_all, 2))
    chunk = removal_chunk(exp.tool_dynamics, dt)  # sweep chunks short enough for the modes
    margin = exp.window_margin
    t_wall = time.perf_counter()
    block_secs = []
    retried, pad_max = 0, 0.0  # blocks whose TCP left the window margin, largest pad (m)
    if progress is not None:
        progress(0, n_all)
    zr = np.ascontiguousarray(sp.z[:k_end])
    mode = step_modes(sp, k_end)
    if compiled:
        L = proc.n_layers
        first = np.full((L, z), -1, dtype=np.int64)
        last = np.full((L, z), -1, dtype=np.int64)
        carry = np.zeros((L, z), dtype=np.int64)
        depth = np.zeros((L, z))
        split = chunk or 0  # removal chunk of a vibrating tool (0: rigid)
        no_window = _no_window()
        chunk = N * max(1, COMPILED_CHUNK // N)
        pre = (precut_range(mode, zr, sp.spindle_speed[:k_end], k_cut, dt) if precut
               else (0, 0))

        def loop_args(b, e, is_ideal):
            xb, yb = (xr_pre, yr_pre) if is_ideal else (xr, yr)
            return (b, e, N, True, xb, vxr, yb, vyr, zr, psi, spin, mode, fscale, is_ideal,
                    *AX, *AY, *no_window, touched, *proc.kernel_arrays, first, last, carry,
                    depth, split, phi0, r_tooth, coef, H, FT, F, tcp, tk.tq, tk.tp, defl)

        sweep_args = (*proc.kernel_arrays, xr_pre, yr_pre, zr, pre[0], pre[1],
                      float(r_tooth.max()), CHORD_TOL)
        if not is_cached(_cosim_loop):
            _compile_first(loop_args(0, 0, ideal or k_cut > 0), sweep_args)
        b = 0
        while b < n_all:
            if pre[1] > pre[0] == b:  # the entry as one disc sweep (process/_precut.py)
                ka, kb = pre
                tcp[ka:kb, 0], tcp[ka:kb, 1] = xr_pre[ka:kb], yr_pre[ka:kb]
                if not sweep_disc(*sweep_args):
                    raise_status(sp, ka, _stock.ST_OVERFLOW)
                first[:], last[:], carry[:], depth[:] = -1, -1, 0, 0.0
                b = kb
                if progress is not None:
                    progress(b, n_all)
                continue
            is_ideal = ideal or b < k_cut
            e = min(n_all, b + chunk, k_cut if b < k_cut else n_all)
            if b < pre[0]:
                e = min(e, pre[0])
            t0 = time.perf_counter()
            k, status = _cosim_loop(*loop_args(b, e, is_ideal))
            if status in (2, 3):
                name = "x" if status == 2 else "y"
                partial = _assemble(exp, dms, sp, k_cut, k, AX, AY, H, FT, F, tcp, proc,
                                    ideal, N, block_secs, complete=False,
                                    defl=defl if tk.n_modes else None)
                raise SimulationDiverged(k * dt, dms[name].state_dict(),
                                         f"axis {name} left the physical range", partial)
            raise_status(sp, k, status, tcp[:, 0], tcp[:, 1])
            block_secs.append((b, time.perf_counter() - t0))
            b = e
            if progress is not None:
                progress(b, n_all)
    else:
        no_stock = _no_stock(z)
        b = _precut(proc, sp, xr_pre, yr_pre, psi, spin, k_cut, dt, precut,
                    None if progress is None else (lambda k: progress(k, n_all)))
    while not compiled and b < n_all:
        if method == "reference" and b >= k_cut:
            _reference_steps(b, n_all, ideal, xr, vxr, yr, vyr, psi, spin, dms, AX, AY,
                             H, FT, F, tcp, proc, fscale, tk, defl)
            break
        e = min(n_all, b + N, k_cut if b < k_cut else n_all)
        is_ideal = ideal or b < k_cut
        t0 = time.perf_counter()
        qx, qy = tool_deflection(tk.tq, tk.tp)  # the tool's deflection now (0 if rigid)
        if is_ideal:
            bx, by = xr_pre[b:e] + qx, yr_pre[b:e] + qy
            box = (bx.min(), bx.max(), by.min(), by.max())
            pad = margin if tk.n_modes else 0.0  # the deflection moves within the block
        else:  # actual TCP now, moved on by the set-point increments of the block
            tx, ty = dms["x"].x_table + qx, dms["y"].x_table + qy
            dx, dy = xr[b:e] - xr[b], yr[b:e] - yr[b]
            box = (tx + dx.min(), tx + dx.max(), ty + dy.min(), ty + dy.max())
            pad = margin
        saved = (dms["x"].x.copy(), dms["x"].cs.copy(), dms["y"].x.copy(), dms["y"].cs.copy(),
                 tk.tq.copy())
        for _attempt in range(_WINDOW_ATTEMPTS):
            win = proc.prepare_block(box[0] - pad, box[1] + pad, box[2] - pad, box[3] + pad)
            touched[:] = 0
            xb, yb = (xr_pre, yr_pre) if is_ideal else (xr, yr)
            k, status = _cosim_loop(
                b, e, N, False, xb, vxr, yb, vyr, zr, psi, spin, mode, fscale, is_ideal,
                *AX, *AY, *win, a_p, touched, *no_stock, phi0, r_tooth, coef, H, FT, F, tcp,
                tk.tq, tk.tp, defl)
            done = k - b
            if status != ST_WINDOW:
                break
            # the TCP left the window: restore the drives and retry with a larger margin
            dms["x"].x[:], dms["x"].cs[:], dms["y"].x[:], dms["y"].cs[:], tk.tq[:] = saved
            pad = 4 * pad + 1e-6
        else:
            raise ProcessError(f"the TCP left the process window at t = {(b + done) * dt:.6f} "
                               f"s by more than {pad:.3g} m (the drives do not follow the "
                               "set-points)")
        if not is_ideal and pad > margin:
            retried, pad_max = retried + 1, max(pad_max, pad)
        # a rapid or a stopped spindle with the tool in the material: error naming the line
        _check_block(sp, proc, b, b + done, (H[b:b + done] > 0).any(axis=1))
        if status in (2, 3):
            name = "x" if status == 2 else "y"
            k_bad = b + done
            partial = _assemble(exp, dms, sp, k_cut, k_bad, AX, AY, H, FT, F, tcp, proc,
                                ideal, N, block_secs, complete=False,
                                defl=defl if tk.n_modes else None)
            raise SimulationDiverged(k_bad * dt, dms[name].state_dict(),
                                     f"axis {name} left the physical range", partial)
        if touched.any() or win.seg.shape[0] or win.wpar[2]:
            c0 = max(b - 1, 0)  # split only where the vibrating tip path is not convex
            split = chunk if chunk is not None and not tip_paths_convex(
                tcp[c0:e, 0], tcp[c0:e, 1], psi[c0:e], phi0, r_tooth) else None
            proc.remove_swept(tcp[b:e, 0], tcp[b:e, 1], psi[b:e], touched, split)
        else:
            proc.remove_swept(tcp[e - 1:e, 0], tcp[e - 1:e, 1], psi[e - 1:e], None)
        block_secs.append((b, time.perf_counter() - t0))
        b = e
        if progress is not None:
            progress(b, n_all)
    res = _assemble(exp, dms, sp, k_cut, n_all, AX, AY, H, FT, F, tcp, proc, ideal, N,
                    block_secs, complete=True, defl=defl if tk.n_modes else None)
    res.meta["wall_s"] = time.perf_counter() - t_wall
    res.meta.update(window_margin=margin, window_retries=retried, window_pad_max=pad_max)
    res.meta["accuracy"] = path_meta(proc_setup.program, proc_setup.sections,  # contour, wall
                                     0.5 * proc_setup.cutter.diameter, proc_setup.a_p)
    return res


#: Steps per call of the compiled loop (one progress update and one timing record each).
COMPILED_CHUNK = 10_000


#: Retries of a block whose TCP left the window, the margin growing 4x each time (from
#: ``window_margin``: 50 um grows past 100 m, i.e. the whole machine, within 12 retries).
_WINDOW_ATTEMPTS = 12


#: Steps of the pre-cut swept at once (one progress update each; the union of the chunks'
#: disc sweeps is the sweep of the whole path, as consecutive chunks share a point).
PRECUT_CHUNK = 50_000


def _precut(proc, sp, x, y, psi, spin, k_cut, dt, enabled, progress=None) -> int:
    """Disc-sweep pre-cut up to two revolutions before ``k_cut``, in chunks of
    :data:`PRECUT_CHUNK` steps (``progress(k)`` after each); returns the first step to
    compute per block (0 when not applicable)."""
    k_exact = precut_end(sp.spindle_speed, k_cut, dt) if enabled else 0
    if k_exact == 0:
        return 0
    bad = (spin[:k_exact] == 0) | np.array([sp.spans[i].kind == "rapid"
                                             for i in sp.segment[:k_exact]])
    if bad.any() and proc.engaged_with_disc(x[:k_exact][bad], y[:k_exact][bad]):
        return 0
    for a in range(0, k_exact - 1, PRECUT_CHUNK):
        e = min(a + PRECUT_CHUNK, k_exact - 1)
        proc.precut(x[a:e + 1], y[a:e + 1], psi[e])
        if progress is not None:
            progress(e + 1)
    return k_exact


def _reference_steps(k0, k1, ideal, xr, vxr, yr, vyr, psi, spin, dms, AX, AY, H, FT, F, tcp,
                     proc, fscale, tk, defl):
    """Steps k0..k1-1 by the literal path: one Python iteration per step (the tool modes
    ``tk`` included: TCP = table + deflection, modes advanced by the step's force)."""
    ref = ReferenceProcess(proc, polygon=proc.polygon, previous=proc.last_sample)
    for k in range(k0, k1):
        if ideal:
            tx, ty = xr[k], yr[k]
        else:
            tx, ty = dms["x"].x_table, dms["y"].x_table
        defl[k] = tool_deflection(tk.tq, tk.tp)
        tx, ty = tx + defl[k, 0], ty + defl[k, 1]
        tcp[k] = tx, ty
        H[k], FT[k], F[k] = ref.step(tx, ty, psi[k], spin[k])
        F[k] *= fscale[k]
        tool_advance(tk.tq, tk.tp, F[k, 0], F[k, 1])
        if not ideal:
            for name, A, f, ref_, v_ in (("x", AX, F[k, 0], xr, vxr), ("y", AY, F[k, 1], yr, vyr)):
                dm = dms[name]
                if axis_step(k, dm.x, dm.cs, ref_[k], v_[k], f, *dm.kernel_args(), A[-2], A[-1][k]):
                    raise SimulationDiverged(k * dm.dt, dm.state_dict(),
                                             f"axis {name} left the physical range", None)
    proc.reference_polygon = ref.polygon


def _assemble(exp, dms, sp, k0, k1, AX, AY, H, FT, F, tcp, proc, ideal, N, block_secs,
              complete, defl=None) -> CosimResult:
    sl = slice(k0, k1)
    sig, units = {}, {}
    # views, not copies: the result shares the run's arrays (peak memory of a long run)
    if not ideal:
        for name, A, dm in (("x", AX, dms["x"]), ("y", AY, dms["y"])):
            rec = A[-1]
            for j, nm in enumerate(dm.names):
                sig[f"{name}.{nm}"] = rec[sl, j]
    sig.update({
        "tcp_x": tcp[sl, 0], "tcp_y": tcp[sl, 1],
        "x_ref": sp.x[sl], "y_ref": sp.y[sl], "psi": sp.psi[sl],
        "F_x": F[sl, 0], "F_y": F[sl, 1], "h": H[sl],
        "F_c": FT[sl, :, 2], "F_r": FT[sl, :, 3],
    })
    units.update({"tcp_x": "m", "tcp_y": "m", "x_ref": "m", "y_ref": "m", "psi": "rad",
                  "F_x": "N", "F_y": "N", "h": "m", "F_c": "N", "F_r": "N"})
    if defl is not None:  # tool-tip deflection (part of tcp_x, tcp_y)
        sig.update({"tool_dx": defl[sl, 0], "tool_dy": defl[sl, 1]})
        units.update({"tool_dx": "m", "tool_dy": "m"})
    for k in list(sig):
        if k.endswith(".a_table"):
            units[k] = "m/s^2"
    bs = np.array(block_secs) if block_secs else np.zeros((0, 2))
    meta = {
        "experiment": exp.name, "source": exp.source, "dt": exp.dt, "ideal": ideal,
        "complete": complete, "t_start": exp.t_start, "t_end": exp.t_end,
        "warmup": exp.warmup, "sections": {k: list(v) for k, v in exp.sections.items()},
        "block_steps": N, "force_model": exp.process.force_model,
        "disturbances": exp.disturbances.active,
        "gains": {name: {k: getattr(exp.axes[name].gains, k)
                         for k in GAIN_KEYS} for name in ("x", "y")},
        "block_start": bs[:, 0].astype(int).tolist(), "block_seconds": bs[:, 1].tolist(),
    }
    if isinstance(proc, DexelStock):
        meta["engine"] = "compiled"
        return CosimResult(t=sp.t[sl].copy(), signals=sig, units=units, meta=meta,
                           stock=proc)
    meta["engine"] = "shapely"
    final = getattr(proc, "reference_polygon", None)
    final = proc.polygon if final is None else final
    return CosimResult(t=sp.t[sl].copy(), signals=sig, units=units, meta=meta,
                       stock=(StockLayer(-math.inf, math.inf, final),))
