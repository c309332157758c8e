"""The vibrating tool in the co-simulation (issue 20, items 1, 3 and 6): TCP = table + tool
deflection, regeneration through the workpiece geometry, chatter at and only above the
stability limit.

The tool (ASSUMED, a typical end mill/holder mode): one mode per machine direction,
f_n = 900 Hz, zeta = 0.02, k = 2e7 N/m; linear force model K_tc = 2e9 N/m^2, K_rc = 0.6e9
N/m^2 (a steel); the paper's cut otherwise (796 rpm, Z = 5, a_e = 8 mm of D = 40 mm, down
milling, dt = 0.1 ms: 11 samples per period of the mode).
"""

import dataclasses
import math

import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune.chatter import chatter_of
from cascade_tune.cosim import cosimulate
from cascade_tune.summary import summarize

MODE = cst.ToolMode(f_hz=900.0, zeta=0.02, k_N_m=2e7)
TOOL = cst.ToolDynamics(x=(MODE,), y=(MODE,))
CC = cst.CuttingCoefficients(K_tc=2e9, K_rc=0.6e9)


def variant(exp, a_p, tool=TOOL):
    wp = dataclasses.replace(exp.process.workpiece, a_p=a_p)
    p = dataclasses.replace(exp.process, workpiece=wp, tool_dynamics=tool,
                            force_model="linear", cutting_coefficients=CC)
    return dataclasses.replace(exp, process=p)


@pytest.fixture(scope="module")
def exp():
    return cst.load_experiment("paper_2022").with_window(warmup=0.1)


#: FDM steps per tooth period: 796 rpm, Z = 5 is 13.6 periods of the 900 Hz mode per tooth
#: period; 160 steps resolve each with ~12 (the default 40 gives 1.6 mm here, unconverged).
FDM_STEPS = 160


@pytest.fixture(scope="module")
def limit(exp):
    """The lobes' own limit depth (m) and chatter frequency (Hz) at the experiment's speed,
    with the feed axes' compliance (the default of :func:`cascade_tune.stability_lobes`)."""
    e = variant(exp, 1e-3)
    L = cst.stability_lobes(e, rpm=[796.0], method="fdm", steps=FDM_STEPS)
    return float(L.a_lim_m[0]), float(L.chatter_hz[0])


def test_fast_path_equals_reference_path_with_the_tool(exp, limit):
    """The shapely engine's window/batch path against its literal per-step path."""
    e = variant(exp.with_window(warmup=0.02), limit[0])
    kw = dict(t_start=e.t_start, t_end=e.t_start + 0.04)
    fast = cosimulate(e, engine="shapely", **kw)
    ref = cosimulate(e, method="reference", **kw)
    assert np.std(fast["tool_dx"]) > 0.1e-6  # the tool vibrates
    for k in ("x.x_table", "tool_dx", "tool_dy", "tcp_x", "h", "F_x", "F_y"):
        scale = np.max(np.abs(ref[k]))
        assert np.max(np.abs(fast[k] - ref[k])) <= 1e-9 * scale, k


def test_tcp_is_table_plus_deflection_and_mean_deflection_is_mean_force_over_k(exp, limit):
    e = variant(exp, 0.6 * limit[0])
    r = cosimulate(e, t_start=e.t_start, t_end=e.t_start + 0.3)
    a = r.analysed
    for ax in ("x", "y"):
        np.testing.assert_array_equal(r[f"tcp_{ax}"], r[f"{ax}.x_table"] + r[f"tool_d{ax}"])
        # DC gain of the exact ZOH mode is 1/k: over n tooth periods of a periodic motion the
        # mean deflection is mean(F)/k up to (peak-to-peak) / n of the part of a period left over
        u, F = r[f"tool_d{ax}"][a], r[f"F_{ax}"][a]
        n_periods = (r.t[a][-1] - r.t[a][0]) * 796 / 60 * 5
        assert abs(u.mean() - F.mean() / MODE.k_N_m) <= np.ptp(u) / n_periods
    assert "tool_dx" not in cosimulate(exp, t_start=exp.t_start, t_end=exp.t_start + 0.01)


def test_dynamic_chip_thickness_emerges_from_the_geometry(exp, limit):
    """With ideal axes the chip of a vibrating tool minus the chip of a rigid one on the same
    path is the radial deflection now minus the deflection of the previous tooth where it
    cut this ray (the regenerative chip, Tobias 1965; Altintas 2012 eq. 3.33), with no delay
    model anywhere: the previous tooth passed the ray at t - T + (d . t_hat) / (R psi'), T the
    tooth period, d the feed advance in between (tangential component: the ray from the new
    TCP meets the old surface at a slightly different angle)."""
    e0 = exp.with_window(warmup=0.02)
    kw = dict(ideal=True, t_start=e0.t_start, t_end=e0.t_start + 0.1)
    vib = cosimulate(variant(e0, limit[0]), **kw)
    rig = cosimulate(variant(e0, limit[0], cst.ToolDynamics()), **kw)
    t, dt = vib.t, vib.dt
    cut = e0.process.cutter
    psid = np.gradient(vib["psi"], dt)
    T = 2 * math.pi / (cut.teeth * abs(psid.mean()))
    th = vib["psi"][:, None] + cut.phi0[None, :]
    dref = [vib[f"{a}_ref"] - np.interp(t - T, t, vib[f"{a}_ref"]) for a in ("x", "y")]
    d_tan = -np.sin(th) * dref[0][:, None] + np.cos(th) * dref[1][:, None]
    t_prev = (t - T)[:, None] + d_tan / cut.tooth_radii[None, :] / psid[:, None]
    u, up = [], []
    for a in ("x", "y"):
        s = vib[f"tool_d{a}"]
        u.append(s[:, None])
        up.append(np.interp(t_prev, t, s))
    h_dyn = np.cos(th) * (u[0] - up[0]) + np.sin(th) * (u[1] - up[1])
    dh = vib["h"] - rig["h"]
    # samples well inside a tooth's pass (away from the part's edges) a period into the record
    inside = rig["h"] > 0.25 * rig["h"].max()
    inside[1:-1] &= inside[:-2] & inside[2:]
    sel = inside & (t_prev >= t[0] + dt)
    assert sel.sum() > 300
    rms = float(np.sqrt(np.mean(h_dyn[sel] ** 2)))
    err = float(np.sqrt(np.mean((dh[sel] - h_dyn[sel]) ** 2)))
    # linear interpolation of a motion at f_n between samples: error <= (w_n dt)^2 / 8 of it
    bound = (MODE.omega_n * dt) ** 2 / 8 * max(np.ptp(vib["tool_dx"]), np.ptp(vib["tool_dy"]))
    assert rms > 0.2e-6 and err <= bound and err < 0.1 * rms
    # the current deflection alone (no regeneration) is far off
    h_now = np.cos(th) * u[0] + np.sin(th) * u[1]
    assert np.sqrt(np.mean((dh[sel] - h_now[sel]) ** 2)) > rms


ENGINES = ("compiled", "shapely")


@pytest.fixture(scope="module")
def chatter_runs(exp, limit):
    """0.6 x and 1.5 x the lobes' limit depth, 0.3 s with the feed axes, on both engines:
    ``{(factor, engine): (ChatterResult, summary, result)}``."""
    out = {}
    for fac in (0.6, 1.5):
        e = variant(exp, fac * limit[0])
        for engine in ENGINES:
            r = cosimulate(e, t_start=e.t_start, t_end=e.t_start + 0.3, engine=engine)
            assert r.meta["engine"] == engine
            out[fac, engine] = (chatter_of(r), summarize(r, section=None), r)
    return out


@pytest.mark.parametrize("engine", ENGINES)
def test_chatter_below_and_above_the_limit(chatter_runs, limit, engine):
    """0.6 x the lobes' limit depth: no chatter; 1.5 x: chatter near the tool's mode and the
    lobes' chatter frequency (the feed axes in the loop, 0.3 s), on both engines."""
    f_c = limit[1]
    c, s, r = chatter_runs[0.6, engine]
    assert not c.detected and not s["chatter.detected"] and s["chatter.frequency_hz"] is None
    assert r.meta["window_retries"] == 0
    c, s, r = chatter_runs[1.5, engine]
    assert c.detected and s["chatter.detected"]
    assert abs(s["chatter.frequency_hz"] - MODE.f_hz) < 0.05 * MODE.f_hz
    assert abs(s["chatter.frequency_hz"] - f_c) < 0.02 * f_c
    if engine == "shapely":  # the vibration left the window margin: blocks redone, reported
        assert r.meta["window_retries"] > 0
    assert chatter_runs[1.5, engine][0].ratio > 10 * chatter_runs[0.6, engine][0].ratio


def _vibration_rms(r):
    """RMS of the TCP vibration relative to the workpiece (tcp - ref, mean removed, X and Y)."""
    a = r.analysed
    u = [r[f"tcp_{d}"][a] - r[f"{d}_ref"][a] for d in ("x", "y")]
    return float(np.sqrt(np.mean(np.concatenate([v - v.mean() for v in u]) ** 2)))


def test_saturated_chatter_is_the_same_on_both_engines(chatter_runs):
    """In saturated chatter the phase of the vibration is not reproducible sample by sample
    (a small difference in the surface grows), but its amplitude is set by the tool leaving
    the cut: the vibration RMS, the mean force and the chip RMS of the compiled engine within
    2 % of the shapely engine's (measured: 0.03 %, 0.01 %, 0.04 %; the surface error the
    spacing rule of docs/model.md §11.2 allows is 1 %; removing the block's hull instead of
    chunks gives -56 %, a spacing of 200 um -4.6 %), the chatter frequency within the
    resolution of its spectrum. A rigid tool on the compiled engine would be far off (its
    vibration is the table's alone: checked against the 0.6 x run, which vibrates 20x less)."""
    c, s = (chatter_runs[1.5, e][2] for e in ENGINES)
    a = c.analysed
    fc, fs = (chatter_runs[1.5, e][0].frequency_hz for e in ENGINES)
    df = 1.0 / (c.t[a][-1] - c.t[a][0])  # the spectrum's bin (of the second half: 2 df)
    assert abs(fc - fs) < 2 * df
    vc, vs = _vibration_rms(c), _vibration_rms(s)
    assert abs(vc / vs - 1) < 0.02
    assert _vibration_rms(chatter_runs[0.6, "compiled"][2]) < 0.1 * vs
    Fc, Fs = (np.mean(np.hypot(r["F_x"][a], r["F_y"][a])) for r in (c, s))
    assert abs(Fc / Fs - 1) < 0.02
    hc, hs = (np.sqrt(np.mean(r["h"][a][r["h"][a] > 0] ** 2)) for r in (c, s))
    assert abs(hc / hs - 1) < 0.02


def test_compiled_engine_carries_the_modes_like_the_shapely_one(exp, limit):
    """Below the limit the two engines run the same vibration sample by sample: the tool
    deflection within 1 % of its RMS, the chip within 10 % of its dynamic part (the chip of
    the vibrating tool minus that of a rigid one). A compiled engine that ignored the modes
    (the rigid run) fails the chip check by construction (its difference is the whole dynamic
    chip) and the deflection check (it has none)."""
    e0 = exp.with_window(warmup=0.02)
    e = variant(e0, 0.6 * limit[0])
    kw = dict(t_start=e.t_start, t_end=e.t_start + 0.1)
    comp = cosimulate(e, engine="compiled", **kw)
    shp = cosimulate(e, engine="shapely", **kw)
    rig = cosimulate(variant(e0, 0.6 * limit[0], cst.ToolDynamics()), engine="compiled", **kw)
    a = comp.analysed

    def rms(v):
        return float(np.sqrt(np.mean(v**2)))

    dyn = rms(shp["h"][a] - rig["h"][a])
    assert dyn > 0.05e-6  # the regenerative chip is there
    for r, agrees in ((comp, True), (rig, False)):
        assert (rms(r["h"][a] - shp["h"][a]) <= 0.1 * dyn) is agrees
        for d in ("x", "y"):
            u = r.signals.get(f"tool_d{d}", np.zeros_like(r.t))[a]
            ok = rms(u - shp[f"tool_d{d}"][a]) <= 0.01 * rms(shp[f"tool_d{d}"][a])
            assert ok is agrees


def test_engine_selection_with_tool_modes(exp, limit):
    """A tool with modes runs on the compiled engine by default and on request; the shapely
    engine on request and with ``method="reference"``."""
    e = variant(exp.with_window(warmup=0.0), limit[0])
    kw = dict(t_start=e.t_start, t_end=e.t_start + 0.005)
    for kwargs, engine in (({}, "compiled"), ({"engine": "compiled"}, "compiled"),
                           ({"engine": "shapely"}, "shapely"),
                           ({"method": "reference"}, "shapely")):
        r = cosimulate(e, **kwargs, **kw)
        assert r.meta["engine"] == engine and "tool_dx" in r.signals


def test_simulate_json_reports_chatter_from_an_experiment_file(tmp_path, capsys, limit):
    """End to end: [process.tool_dynamics] and the linear force model in an experiment file,
    ``cascade-tune simulate --json`` at 1.5 x the limit carries the chatter keys."""
    import json

    from cascade_tune.cli import main

    text = cst.data_path("experiments", "paper_2022.toml").read_text()
    gcode = cst.data_path("gcode", "paper_2022.ngc")
    for old, new in (('gcode = "paper_2022"', f'gcode = "{gcode}"'),
                     ('force_model = "paper"', 'force_model = "linear"'),
                     ("a_p_mm = 2.0", f"a_p_mm = {1.5 * limit[0] * 1e3:.4f}"),
                     ("warmup = 0.3", "warmup = 0.1")):
        assert old in text
        text = text.replace(old, new, 1)
    text += f"""
[process.cutting_coefficients]
K_tc = {CC.K_tc}
K_rc = {CC.K_rc}

[process.tool_dynamics]
x = [{{f_hz = {MODE.f_hz}, zeta = {MODE.zeta}, k_N_m = {MODE.k_N_m}}}]
y = [{{f_hz = {MODE.f_hz}, zeta = {MODE.zeta}, k_N_m = {MODE.k_N_m}}}]
"""
    p = tmp_path / "tool.toml"
    p.write_text(text)
    assert main(["simulate", str(p), "--duration", "0.3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["chatter.detected"] is True
    assert abs(d["chatter.frequency_hz"] - MODE.f_hz) < 0.05 * MODE.f_hz
    assert d["chatter.ratio"] >= 1.0
