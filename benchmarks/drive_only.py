"""Wall time of one simulated feed axis (drive only, no milling process).

Run::

    python benchmarks/drive_only.py [--quick] [--repeats N]
                                                    [--motulator-python PATH]

What is timed (DNM 500 X axis, ``data/machines/dnm500.toml``, default gains):

* **cascade-tune** ``simulate_axis``: 1 s at dt = 0.1 ms (10 000 steps) of a 10 um position
  step at t = 2 ms (a multiple of ``T_position``, so the first position sample after the step
  sees it). Warm = median of several calls after a first call; the first call is reported
  separately, in this process (numba's on-disk cache is loaded or, when stale, the kernels are
  compiled) and in a fresh process with an empty ``NUMBA_CACHE_DIR`` (full JIT compile).
* **python-control** ``input_output_response`` of the *continuous* closed loop: the plant
  ``plant.axis_nlsys`` plus continuous position P / speed PI / current PI (with the same
  decoupling feed-forward, limits and conditional integration as the discrete cascade),
  assembled with ``control.interconnect``; same step, outputs at 0.1 ms, solve_ivp's default
  RK45 (rtol 1e-3, atol 1e-6, python-control's defaults). When a 1 s run is projected to take
  more than ~60 s, a shorter time is simulated and scaled per simulated second. The table
  position of both is compared (RMS difference relative to the step; best-fit time shift).
* **motulator** 0.18 (separate Python >= 3.12 venv, see ``benchmarks/README.md``), run in a
  subprocess: PMSM + ``TwoMassMechanicalSystem``, sensored current-vector control with a PI
  speed controller, 100 us control period, 1 s, same motor and a two-mass reduction of the
  same chain. Not the same model as ours (speed-controlled, two masses, no position loop,
  no friction); it is the reference for the project target "ours >= 100x faster than
  motulator per simulated second".

Timings only inform; nothing here is asserted and the tests never run this script.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))
from _machine_info import print_header  # noqa: E402

DT = 1e-4            # s, fixed step of our model and output grid of python-control
FINE = 10            # accuracy check: ours with dt and all controller periods / FINE
STEP = 10e-6         # m, position step
T_STEP = 2e-3        # s, step instant (5 x T_position = 0.4 ms)
PC_BUDGET = 60.0     # s, longest python-control run we accept before shortening it
MACHINE, AXIS = "dnm500", "x"


def _axis():
    import cascade_tune

    return cascade_tune.load_machine(MACHINE).axes[AXIS]


def _setpoint(t_end: float):
    t = np.arange(int(round(t_end / DT))) * DT
    return t, np.where(t >= T_STEP - 0.5 * DT, STEP, 0.0)


def _run_ours(axis, xr, t_end):
    from cascade_tune import simulate_axis

    # velocity=0: the default (np.gradient of the set-point) would put a spike at the step
    return simulate_axis(axis, t_end=t_end, dt=DT, setpoint=xr, velocity=0.0)


def _fmt_t(s: float) -> str:
    if s < 1e-3:
        return f"{s * 1e6:.1f} us"
    if s < 1.0:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


def _kv(label: str, text: str) -> None:
    print(f"  {label:44s}: {text}")


def _median(xs):
    return statistics.median(xs)


# --------------------------------------------------------------------------- ours
def _numba_cache_state() -> str:
    """'hit' / 'miss (compiled)' for the compiled step loop, from numba's dispatcher stats."""
    try:
        from cascade_tune import drive

        st = drive._run.stats
        hits, misses = sum(st.cache_hits.values()), sum(st.cache_misses.values())
    except Exception:  # private numba/cascade_tune detail: only informative
        return "unknown"
    return "hit" if hits and not misses else "miss (compiled)" if misses else "unknown"


def _cold_child() -> None:
    """Subprocess mode: import, first call, print JSON."""
    t0 = time.perf_counter()
    import cascade_tune  # noqa: F401

    t_import = time.perf_counter() - t0
    axis = _axis()
    _, xr = _setpoint(1.0)
    t1 = time.perf_counter()
    _run_ours(axis, xr, 1.0)
    first = time.perf_counter() - t1
    print(json.dumps({"import": t_import, "first": first, "cache": _numba_cache_state()}))


def _cold_subprocess(env_extra: dict) -> dict | None:
    env = dict(os.environ, **env_extra)
    try:
        out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--_cold-child"],
                             capture_output=True, text=True, env=env, timeout=600)
        return json.loads(out.stdout.strip().splitlines()[-1])
    except Exception as exc:  # informative only
        print(f"  (cold subprocess failed: {exc})")
        return None


def bench_ours(repeats: int, cold: bool) -> dict:
    from cascade_tune import simulate_axis
    from cascade_tune.drive import drive_model

    axis = _axis()
    t_end = 1.0
    t, xr = _setpoint(t_end)
    t0 = time.perf_counter()
    res = _run_ours(axis, xr, t_end)
    first = time.perf_counter() - t0
    cache = _numba_cache_state()
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = _run_ours(axis, xr, t_end)
        walls.append(time.perf_counter() - t0)
    # breakdown: model assembly (expm discretisation) and the compiled step loop alone
    builds, kernels = [], []
    z = np.zeros_like(xr)
    for _ in range(repeats):
        t0 = time.perf_counter()
        dm = drive_model(axis, dt=DT)
        builds.append(time.perf_counter() - t0)
        out = np.zeros((len(xr), dm.n_rec))
        t0 = time.perf_counter()
        dm.run(xr, z, z, out=out)
        kernels.append(time.perf_counter() - t0)
    # accuracy reference (not timed): controllers and dt FINE times faster
    c = axis.control
    fast = axis.replace(**{"control.T_current": c.T_current / FINE,
                           "control.T_speed": c.T_speed / FINE,
                           "control.T_position": c.T_position / FINE})
    n_f = len(xr) * FINE
    t_f = np.arange(n_f) * (DT / FINE)
    x_fine = simulate_axis(fast, t_end=t_end, dt=DT / FINE, velocity=0.0,
                           setpoint=np.where(t_f >= T_STEP - 0.5 * DT / FINE, STEP, 0.0)
                           )["x_table"][::FINE].copy()
    r = {"t_end": t_end, "first": first, "cache": cache, "walls": walls, "x_fine": x_fine,
         "wall": _median(walls), "build": _median(builds), "kernel": _median(kernels),
         "n_steps": len(xr), "t": t, "x_table": res["x_table"].copy(),
         "n_states": dm.plant.n_states}
    if cold:
        r["cold_cache"] = _cold_subprocess({})
        tmp = tempfile.mkdtemp(prefix="numba-cold-")
        try:
            r["cold_nocache"] = _cold_subprocess({"NUMBA_CACHE_DIR": tmp})
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return r


# --------------------------------------------------------------------------- python-control
def build_continuous_closed_loop(axis, counter: list | None = None):
    """Continuous-time closed loop: axis_nlsys plant + continuous cascade P / PI / PI.

    The controller mirrors ``drive._controller`` in continuous time: ``omega* = (K_v e_x +
    k_ffv v*) / r`` (v* = 0 here), ``M* = kp (e_w + I_w/ti)`` clamped to ``k_T i_max`` with
    conditional integration, ``i_q* = M*/k_T``, ``i_d* = 0``, current PI with the decoupling
    feed-forward ``u_d += -p w L_q i_q``, ``u_q += p w (L_d i_d + psi_pm)`` and the voltage
    limit ``|u| <= u_dc/sqrt(3)`` (integrators held while limited). An optional first-order
    speed filter becomes a state. Input ``F_L``; outputs ``x_t``, ``x_m``.
    """
    import control

    from cascade_tune.plant import axis_nlsys, axis_plant

    g, m, c, lim = axis.gains, axis.motor, axis.control, axis.limits
    r, p, L_d, L_q, psi, k_T = axis.r, m.pole_pairs, m.L_d, m.L_q, m.psi_pm, m.k_T
    M_max, u_max = k_T * lim.i_max, lim.u_max
    T_f = c.T_speed_filter
    fb = "x_t" if c.position_feedback == "table" else "x_m"
    counter = counter if counter is not None else [0]

    def laws(x, u):
        x_ref, x_fb, w, i_d, i_q = u
        w_f = x[3] if T_f > 0 else w
        e_w = (g.kv * (x_ref - x_fb) + c.kff_v * 0.0) / r - w_f
        M = g.kp * (e_w + x[0] / g.ti)
        sat = 0.0
        if M > M_max:
            M, sat = M_max, 1.0
        elif M < -M_max:
            M, sat = -M_max, -1.0
        we = p * w
        e_d, e_q = -i_d, M / k_T - i_q
        u_d = g.kp_i * (e_d + x[1] / g.ti_i) - we * L_q * i_q
        u_q = g.kp_i * (e_q + x[2] / g.ti_i) + we * (L_d * i_d + psi)
        mag = math.hypot(u_d, u_q)
        vlim = mag > u_max
        if vlim:
            u_d, u_q = u_d * u_max / mag, u_q * u_max / mag
        return e_w, sat, e_d, e_q, vlim, u_d, u_q, w, w_f

    def updfcn(t, x, u, params):
        counter[0] += 1
        e_w, sat, e_d, e_q, vlim, _, _, w, w_f = laws(x, u)
        dx = [e_w if (sat == 0.0 or sat * e_w < 0.0) else 0.0,
              0.0 if vlim else e_d, 0.0 if vlim else e_q]
        if T_f > 0:
            dx.append((w - w_f) / T_f)
        return np.array(dx)

    def outfcn(t, x, u, params):
        return np.array(laws(x, u)[5:7])

    states = ["I_w", "I_d", "I_q"] + (["w_f"] if T_f > 0 else [])
    setpoint = control.nlsys(None, lambda t, x, u, params: np.array(
        [STEP if t >= T_STEP else 0.0]), inputs=0, outputs=["x_ref"], name="setpoint")
    cascade = control.nlsys(updfcn, outfcn, name="cascade", states=states,
                            inputs=["x_ref", fb, "omega_m", "i_d", "i_q"],
                            outputs=["u_d", "u_q"])
    plant = axis_nlsys(axis_plant(axis))
    return control.interconnect([setpoint, cascade, plant], inplist=["F_L"], inputs=["F_L"],
                                outlist=["x_t", "x_m"], outputs=["x_t", "x_m"],
                                name="closed_loop", check_unused=False)


def _pc_run(cl, t_end, solve_kw=None):
    import control

    tp = np.arange(int(round(t_end / DT)) + 1) * DT
    t0 = time.perf_counter()
    res = control.input_output_response(cl, tp, 0.0, 0.0, solve_ivp_kwargs=solve_kw or {})
    return time.perf_counter() - t0, tp, np.asarray(res.outputs[0])


def bench_control(t_target: float, repeats: int, tight: bool) -> dict:
    import control

    axis = _axis()
    counter = [0]
    t0 = time.perf_counter()
    cl = build_continuous_closed_loop(axis, counter)
    build = time.perf_counter() - t0
    _pc_run(cl, 1e-3)  # warm-up: first-call imports and caches of python-control / scipy
    # probe: the first 20 ms, the costliest part per simulated second (the step transient)
    probe_T = min(0.02, t_target)
    probe_wall, _, _ = _pc_run(cl, probe_T)
    projected = probe_wall / probe_T * t_target
    t_end = t_target
    if projected > PC_BUDGET:
        t_end = max(probe_T, math.floor(PC_BUDGET * probe_T / probe_wall * 100) / 100)
    walls, n_rhs = [], []
    for _ in range(repeats):
        counter[0] = 0
        wall, tp, x_t = _pc_run(cl, t_end)
        walls.append(wall)
        n_rhs.append(counter[0])
    r = {"version": control.__version__, "build": build, "t_end": t_end, "t_target": t_target,
         "projected": projected, "walls": walls, "wall": _median(walls),
         "n_rhs": int(_median(n_rhs)), "tp": tp, "x_table": x_t, "n_states": cl.nstates}
    if tight:
        counter[0] = 0
        wall, _, x_tight = _pc_run(cl, t_end, {"rtol": 1e-10, "atol": 1e-14})
        r.update(tight_wall=wall, tight_rhs=counter[0], x_tight=x_tight)
    return r


def compare(ours: dict, pc: dict) -> dict:
    """Table position: ours (discrete control) vs python-control (continuous control)."""
    n = min(len(pc["tp"]), len(ours["t"]))
    x_c = pc["x_table"][:n]

    def rel(a, b):
        e = a[:n] - b[:n]
        return float(np.sqrt(np.mean(e**2)) / STEP), float(np.max(np.abs(e)) / STEP)

    out = {"window": ours["t"][n - 1] + DT}
    out["rms"], out["max"] = rel(ours["x_table"], x_c)
    # the same with all controller periods and dt divided by FINE: a difference that is due
    # to discrete vs continuous control shrinks ~ 1/FINE (first order in the sample period)
    out["rms_fine"], out["max_fine"] = rel(ours["x_fine"], x_c)
    if "x_tight" in pc:
        out["solver_rms"] = rel(x_c, pc["x_tight"])[0]
        out["rms_vs_tight"] = rel(ours["x_table"], pc["x_tight"])[0]
    return out


# --------------------------------------------------------------------------- motulator
MOTULATOR_CHILD = r'''
import json, math, statistics, sys, time
t0 = time.perf_counter()
from importlib import metadata
import motulator.drive.control.sm as control
from motulator.drive import model
t_import = time.perf_counter() - t0
P = json.loads(sys.argv[1])

def build():
    par = model.SynchronousMachinePars(n_p=P["n_p"], R_s=P["R_s"], L_d=P["L_d"],
                                       L_q=P["L_q"], psi_f=P["psi_f"])
    mech = model.TwoMassMechanicalSystem(J_M=P["J_M"], J_L=P["J_L"], K_S=P["K_S"],
                                         C_S=P["C_S"])
    mech.set_external_load_torque(lambda t: P["tau_L"] if t >= 0.5 * P["t_stop"] else 0.0)
    mdl = model.Drive(model.SynchronousMachine(par), mech,
                      model.VoltageSourceConverter(u_dc=P["u_dc"]))
    cfg = control.CurrentVectorControllerCfg(i_s_max=P["i_max"], alpha_c=P["alpha_c"],
                                             alpha_i=P["alpha_ci"], sensorless=False,
                                             T_s=P["T_s"])
    speed = control.SpeedController(J=P["J_M"] + P["J_L"], alpha_s=P["alpha_s"],
                                    alpha_i=P["alpha_si"], tau_M_max=P["tau_max"])
    ctrl = control.VectorControlSystem(control.CurrentVectorController(par, cfg), speed)
    ctrl.set_speed_ref(lambda t: P["w_ref"] if t >= 0.01 else 0.0)
    return model.Simulation(mdl, ctrl, show_progress=False)

walls, builds = [], []
for _ in range(P["repeats"]):
    t0 = time.perf_counter()
    sim = build()
    builds.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    res = sim.simulate(t_stop=P["t_stop"])
    walls.append(time.perf_counter() - t0)
print(json.dumps({
    "version": metadata.version("motulator"), "python": sys.version.split()[0],
    "import": t_import, "build": statistics.median(builds), "walls": walls,
    "n_ctrl": len(res.ctrl.t), "success": bool(res.success),
    "w_M_end": float(res.mdl.mechanics.w_M[-1]), "w_ref": P["w_ref"]}))
'''


def _motulator_python(explicit: str | None) -> Path | None:
    if explicit:  # given on the command line: that one or none
        cands = [explicit]
    else:
        cands = [os.environ.get("MOTULATOR_PYTHON"), REPO / ".venv-motulator" / "bin" / "python",
                 REPO.parent / "venv-motulator" / "bin" / "python"]
    for c in cands:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return Path(c)
    return None


def bench_motulator(py: Path, t_stop: float, repeats: int) -> dict:
    from cascade_tune.plant import axis_plant

    axis = _axis()
    chain = axis_plant(axis).chain
    m, g = axis.motor, axis.gains
    J = list(chain.J)
    # two-mass reduction: motor side | everything behind the coupling (screw + table)
    par = {"n_p": m.pole_pairs, "R_s": m.R_s, "L_d": m.L_d, "L_q": m.L_q, "psi_f": m.psi_pm,
           "J_M": J[0], "J_L": sum(J[1:]), "K_S": chain.k[0], "C_S": chain.d[0],
           "u_dc": axis.limits.u_dc, "i_max": axis.limits.i_max,
           "tau_max": m.k_T * axis.limits.i_max,
           # gains matched to ours: k_p equal, integral bandwidth 1/T_i
           "alpha_ci": 1.0 / g.ti_i, "alpha_c": g.kp_i / m.L_q - 1.0 / g.ti_i,
           "alpha_si": 1.0 / g.ti, "alpha_s": g.kp / sum(J) - 1.0 / g.ti,
           "w_ref": 2 * math.pi, "tau_L": 2.0, "T_s": 100e-6, "t_stop": t_stop,
           "repeats": repeats}
    out = subprocess.run([str(py), "-c", MOTULATOR_CHILD, json.dumps(par)],
                         capture_output=True, text=True, timeout=3600, cwd=tempfile.gettempdir())
    if out.returncode != 0:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(tail)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    r.update(t_end=t_stop, wall=_median(r["walls"]))
    return r


# --------------------------------------------------------------------------- report
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="fewer repeats; python-control and motulator simulate 0.2 s only")
    ap.add_argument("--repeats", type=int, default=None, help="warm repeats of our model")
    ap.add_argument("--motulator-python", default=None,
                    help="python of the motulator venv (default: $MOTULATOR_PYTHON, "
                         "<repo>/.venv-motulator, <repo>/../venv-motulator)")
    ap.add_argument("--no-pin", action="store_true",
                    help="do not pin the process (and its subprocesses) to one CPU")
    ap.add_argument("--_cold-child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a._cold_child:
        _cold_child()
        return 0
    quick = a.quick
    reps = a.repeats or (3 if quick else 10)
    other_T = 0.2 if quick else 1.0
    other_reps = 1 if quick else 3

    print_header("drive_only: one feed axis, wall time per simulated second"
                 + (" (--quick)" if quick else ""))
    if not a.no_pin and hasattr(os, "sched_setaffinity"):
        # one CPU for all timed code: migrations between (virtual) CPUs made single-threaded
        # timings vary by up to 3x here; subprocesses inherit the affinity
        cpu = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        print(f"pinned to CPU {cpu} (subprocesses too; --no-pin to disable)")
    print(f"scenario: {MACHINE} axis {AXIS}, {STEP * 1e6:g} um position step at "
          f"t = {T_STEP * 1e3:g} ms, dt = {DT * 1e3:g} ms\n", flush=True)

    rows = []  # (label, sim_T, runs, wall median, wall min, note)

    # ---- ours
    o = bench_ours(reps, cold=not quick)
    per_o = o["wall"] / o["t_end"]
    n = o["n_steps"]
    print("cascade-tune simulate_axis (discrete cascade + 3-mass chain, compiled with numba)")
    _kv("first call, this process", f"{_fmt_t(o['first'])} (numba disk cache: {o['cache']})")
    c = o.get("cold_cache")
    if c:
        _kv("first call, fresh process", f"{_fmt_t(c['first'])} + import {_fmt_t(c['import'])}"
            f" (numba disk cache: {c['cache']})")
    c = o.get("cold_nocache")
    if c:
        _kv("first call, fresh process, no cache", f"{_fmt_t(c['first'])} + import "
            f"{_fmt_t(c['import'])} (empty NUMBA_CACHE_DIR: full JIT compile)")
    _kv(f"warm, median of {reps}", f"{_fmt_t(o['wall'])} per {o['t_end']:g} s (min "
        f"{_fmt_t(min(o['walls']))}, max {_fmt_t(max(o['walls']))}) = "
        f"{o['wall'] / n * 1e6:.2f} us/step")
    _kv("  drive_model() (assembly, expm)", _fmt_t(o["build"]))
    _kv("  DriveModel.run (compiled loop)", f"{_fmt_t(o['kernel'])} = "
        f"{o['kernel'] / n * 1e6:.2f} us/step ({o['n_states']} plant states)")
    _kv("  rest (input series, result)", _fmt_t(max(o["wall"] - o["build"] - o["kernel"], 0.0)))
    print(flush=True)
    rows.append(("cascade-tune simulate_axis, warm", o["t_end"], reps, o["wall"], min(o["walls"]),
                 ""))
    rows.append(("cascade-tune first call, this process", o["t_end"], 1, o["first"], o["first"],
                 f"numba cache {o['cache']}"))
    if o.get("cold_nocache"):
        c = o["cold_nocache"]
        rows.append(("cascade-tune first call, no numba cache", o["t_end"], 1, c["first"],
                     c["first"], f"+ import {_fmt_t(c['import'])}"))

    # ---- python-control
    pc = None
    try:
        pc = bench_control(other_T, other_reps, tight=not quick)
    except Exception as exc:  # keep the other results
        print(f"python-control: failed: {type(exc).__name__}: {exc}\n")
    if pc:
        scaled = pc["t_end"] < pc["t_target"]
        print(f"python-control {pc['version']} input_output_response (continuous closed loop, "
              f"{pc['n_states']} states, solve_ivp RK45, rtol 1e-3, atol 1e-6)")
        _kv("interconnect build", _fmt_t(pc["build"]))
        _kv(f"projected for {pc['t_target']:g} s (20 ms probe)", _fmt_t(pc["projected"])
            + (f" > {PC_BUDGET:g} s: simulated {pc['t_end']:g} s, scaled per simulated second"
               if scaled else ""))
        _kv(f"median of {other_reps} run(s) of {pc['t_end']:g} s", f"{_fmt_t(pc['wall'])}, "
            f"{pc['n_rhs']} RHS evaluations ({pc['wall'] / max(pc['n_rhs'], 1) * 1e6:.0f} us "
            "each)")
        cmpr = compare(o, pc)
        ctl = _axis().control
        print(f"  table position, ours (discrete control) - python-control (continuous), over "
              f"{cmpr['window']:g} s, relative to the {STEP * 1e6:g} um step:")
        _kv(f"  T_c/T_s/T_p = {ctl.T_current * 1e3:g}/{ctl.T_speed * 1e3:g}/"
            f"{ctl.T_position * 1e3:g} ms, dt {DT * 1e3:g} ms",
            f"RMS {cmpr['rms'] * 100:.4f} %, max {cmpr['max'] * 100:.4f} %")
        _kv(f"  all periods and dt / {FINE}",
            f"RMS {cmpr['rms_fine'] * 100:.4f} %, max {cmpr['max_fine'] * 100:.4f} % "
            f"({cmpr['rms'] / cmpr['rms_fine']:.1f}x smaller)")
        print("      -> first order in the sample period: the difference is discrete vs "
              "continuous control, not a model mismatch")
        if "solver_rms" in cmpr:
            _kv("  python-control, rtol 1e-10/atol 1e-14",
                f"{_fmt_t(pc['tight_wall'])}, {pc['tight_rhs']} RHS; its default-tolerance "
                f"solution differs by RMS {cmpr['solver_rms'] * 100:.4f} %, ours by "
                f"{cmpr['rms_vs_tight'] * 100:.4f} %")
        print(flush=True)
        rows.append((f"python-control {pc['version']} input_output_response", pc["t_end"],
                     other_reps, pc["wall"], min(pc["walls"]), "scaled" if scaled else ""))

    # ---- motulator
    mot = None
    py = _motulator_python(a.motulator_python)
    if py is None:
        print("motulator: not available (see benchmarks/README.md)\n")
    else:
        try:
            mot = bench_motulator(py, other_T, other_reps)
        except Exception as exc:
            print(f"motulator: failed ({py}): {exc}\n")
    if mot:
        print(f"motulator {mot['version']} (Python {mot['python']}, {py})")
        print("  PMSM + TwoMassMechanicalSystem, sensored current-vector + PI speed control, "
              "T_s = 100 us,")
        print("  speed step 0 -> 1 rev/s at 10 ms, 2 N m load step at half time")
        _kv("import, build", f"{_fmt_t(mot['import'])}, {_fmt_t(mot['build'])}")
        _kv(f"median of {other_reps} run(s) of {mot['t_end']:g} s",
            f"{_fmt_t(mot['wall'])} ({mot['n_ctrl']} control periods, success "
            f"{mot['success']}, final speed {mot['w_M_end']:.4f} rad/s, reference "
            f"{mot['w_ref']:.4f})")
        print(flush=True)
        rows.append((f"motulator {mot['version']} Simulation.simulate", mot["t_end"],
                     other_reps, mot["wall"], min(mot["walls"]), ""))

    # ---- table
    w = max(len(r[0]) for r in rows)
    hdr = (f"{'simulator':{w}s}  {'sim. time':>9s}  {'runs':>4s}  {'wall median':>11s}  "
           f"{'wall min':>9s}  {'s per sim. s':>12s}  {'rel. to ours':>12s}  note")
    print(hdr)
    print("-" * len(hdr))
    for label, T, n, wall, best, note in rows:
        per = wall / T
        print(f"{label:{w}s}  {T:>7g} s  {n:>4d}  {_fmt_t(wall):>11s}  {_fmt_t(best):>9s}  "
              f"{per:>12.4g}  {per / per_o:>11.1f}x  {note}")
    print("(s per sim. s and rel. to ours from the medians)")
    print()
    if mot:
        ratio = (mot["wall"] / mot["t_end"]) / per_o
        print(f"project target, ours >= 100x faster than motulator per simulated second: "
              f"{ratio:.0f}x -> {'met' if ratio >= 100 else 'NOT met'}")
    if pc:
        print(f"ours vs python-control per simulated second: "
              f"{(pc['wall'] / pc['t_end']) / per_o:.0f}x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
