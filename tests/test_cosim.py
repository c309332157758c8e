"""Co-simulation (issue 6): ideal axes reproduce the process alone, fast == reference,
real axes deviate by micrometres, experiment-file errors."""

import math
from pathlib import Path

import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune.cosim import cosimulate
from cascade_tune.experiment import load_experiment


@pytest.fixture(scope="module")
def exp():
    return load_experiment("paper_2022")


def test_ideal_axes_reproduce_simulate_process_exactly(exp):
    r = cosimulate(exp, ideal=True, t_start=0.0, t_end=1.5)
    p = exp.process.simulate(t_end=1.5)
    n = len(p.t)
    assert len(r.t) == n
    assert (p.h > 0).any()  # the window covers the tool's entry into the part
    np.testing.assert_array_equal(r["h"], p.h)
    np.testing.assert_array_equal(r["F_x"], p.F[:, 0])
    np.testing.assert_array_equal(r["F_y"], p.F[:, 1])


def test_fast_path_equals_reference_path(exp):
    """Compiled blocks + batched removal against one Python iteration and one shapely
    difference per step, with the real (vibrating) axes in the loop."""
    e = exp.with_window(warmup=0.02)
    kw = dict(t_start=e.t_start, t_end=e.t_start + 0.05)
    fast = cosimulate(e, engine="shapely", **kw)
    ref = cosimulate(e, method="reference", **kw)
    assert (fast["h"] > 0).any()
    for k in ("x.x_table", "y.x_table", "h", "F_x", "F_y"):
        scale = np.max(np.abs(ref[k]))
        assert np.max(np.abs(fast[k] - ref[k])) <= 1e-9 * scale, k


def test_real_axes_deviate_by_micrometres(exp):
    e = exp.with_window(warmup=0.1)
    r = cosimulate(e, t_start=e.t_start, t_end=e.t_start + 0.3)
    a = r.analysed
    for name, ref in (("x", "x_ref"), ("y", "y_ref")):
        dev = (r[f"tcp_{name}"] - r[ref])[a]
        ax = e.axes[name]
        v = np.mean(np.abs(e.setpoints.vx if name == "x" else e.setpoints.vy)[
            int(e.t_start / e.dt):int(e.t_start / e.dt) + 100])
        # type-1 position loop: mean lag v/K_v (plus the screw twist of the load, < 1 um)
        assert abs(np.mean(np.abs(dev)) - v / ax.gains.kv) < 2e-6
        # the vibration about that lag: micrometres, not zero, not millimetres
        assert 0.05e-6 < np.std(dev) < 20e-6
    assert np.std(r["x.a_table"][a]) > 0
    assert r.meta["complete"] and r.meta["t_start"] == pytest.approx(e.t_start)


def test_kv_override_and_save_load(exp, tmp_path):
    e = exp.with_window(warmup=0.02)
    r = cosimulate(e, kv=30.0, t_start=e.t_start, t_end=e.t_start + 0.02)
    assert r.meta["gains"]["x"]["kv"] == 30.0 and r.meta["gains"]["y"]["kv"] == 30.0
    p = r.save(tmp_path / "c.npz")
    back = cst.SimResult.load(p)
    np.testing.assert_array_equal(back["h"], r["h"])


def test_experiment_errors(tmp_path):
    text = cst.data_path("experiments", "paper_2022.toml").read_text()
    gcode = cst.data_path("gcode", "paper_2022.ngc")
    assert 'gcode = "paper_2022"' in text
    text = text.replace('gcode = "paper_2022"', f'gcode = "{gcode}"')
    cases = {
        'start = "A"': ('start = "Z"', "cosim.start"),
        'file = "dnm500"': ('file = "dnm500"\nz = "q"', "machine.z"),
        'x = "x"': ('x = "w"', "machine.x"),
        "warmup = 0.3": ("warmup = -1", "cosim.warmup"),
    }
    for old, (new, key) in cases.items():
        p = tmp_path / "e.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(cst.ParameterError) as ei:
            load_experiment(p)
        assert ei.value.key == key and str(p) in str(ei.value)


SLOT_ARC = Path(__file__).resolve().parents[1] / "benchmarks" / "jobs" / "slot_arc" / \
    "slot_arc.toml"


@pytest.mark.parametrize(("job", "engine"), [("paper_2022", "shapely"),
                                             ("paper_2022", "compiled"),
                                             (SLOT_ARC, "compiled")])
def test_disc_sweep_precut_gives_the_same_chips(job, engine):
    """Pre-cutting the entry as one disc sweep (all but the last two revolutions) leaves the
    surface the window's teeth meet unchanged: same chips, forces and axis motion. The disc
    sweep has no feed marks on the walls; a tooth entering along such a wall may see a chip
    that differs, but only below h_min, where it cuts nothing (the forces are the same)."""
    e = load_experiment(job).with_window(warmup=0.05)
    kw = dict(t_start=e.t_start, t_end=e.t_start + 0.1, engine=engine)
    a = cosimulate(e, precut=False, **kw)
    b = cosimulate(e, precut=True, **kw)
    assert (a["h"] > 0).any()
    h_min = e.process.force_law.h_min
    d = np.abs(b["h"] - a["h"])
    assert np.all((d <= 1e-9 * a["h"].max()) | (np.maximum(a["h"], b["h"]) < h_min))
    np.testing.assert_allclose(b["x.x_table"], a["x.x_table"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["F_x"], a["F_x"], rtol=0, atol=1e-9 * np.abs(a["F_x"]).max())


def test_compiled_precut_sweeps_the_capsule_exactly():
    """The compiled pre-cut's disc sweep along a straight path is the capsule: the removed
    area equals the capsule's (2 R L + pi R^2); the chords of a circular path stay within
    CHORD_TOL of the arc (and are as long as it lets); the sweep along a quarter arc removes
    the annulus sector plus the two half discs at its ends."""
    from cascade_tune.process import Workpiece
    from cascade_tune.process._precut import CHORD_TOL, chord_points, sweep_disc
    from cascade_tune.process.stock import DexelStock, stock_bands

    wp = Workpiece.rectangle(0.1, 0.1, center=(0.0, 0.0), a_p=1e-3)
    R, L = 0.01, 0.03
    st = DexelStock(wp, stock_bands(wp), 20e-6)
    a0 = st.area()
    x = np.linspace(-0.015, 0.015, 3001)
    y = 0.2 * x - 0.001
    assert sweep_disc(*st.kernel_arrays, x, y, np.zeros_like(x), 0, x.size, R, CHORD_TOL)
    Lc = L * math.hypot(1.0, 0.2)
    assert a0 - st.area() == pytest.approx(2 * R * Lc + math.pi * R * R, rel=2e-4)
    rho, phi = 0.03, np.linspace(0.0, 0.5 * math.pi, 20001)
    xa, ya = rho * np.cos(phi) - 0.02, rho * np.sin(phi) - 0.02
    k = chord_points(xa, ya, 0, xa.size, CHORD_TOL)
    assert k[0] == 0 and k[-1] == xa.size - 1 and 2 < k.size < xa.size
    sag = rho * (1 - np.cos(0.5 * np.diff(phi[k]))).max()
    assert 0.1 * CHORD_TOL < sag <= 1.01 * CHORD_TOL
    big = Workpiece.rectangle(0.2, 0.2, center=(0.0, 0.0), a_p=1e-3)
    st = DexelStock(big, stock_bands(big), 20e-6)
    a0 = st.area()
    assert sweep_disc(*st.kernel_arrays, xa, ya, np.zeros_like(xa), 0, xa.size, R, CHORD_TOL)
    sector = 0.25 * math.pi * ((rho + R) ** 2 - (rho - R) ** 2)
    assert a0 - st.area() == pytest.approx(sector + math.pi * R * R, rel=2e-4)


def test_compiled_precut_on_a_second_pass_of_a_layered_stock():
    """2.5-D: the window in the second (deeper) pass; the pre-cut starts after the rapid and
    the plunge between the passes (they are cut step by step) and sweeps both layers: the same
    chips and forces as cutting every step; the parts differ only by the feed marks the disc
    sweep does not leave (the marks' depth f_z^2/(8 R) along the swept path)."""
    from cascade_tune.process._precut import precut_range
    from cascade_tune.process.milling import step_modes

    e0 = load_experiment("two_pass")
    t2 = e0.sections["P2"][0]
    e = e0.with_window(t_start=t2 + 1.0, t_end=t2 + 1.2)
    sp, n = e.setpoints, len(e.setpoints)
    k_cut = round((e.t_start - e.warmup) / e.dt)
    k_a, k_b = precut_range(step_modes(sp, n), sp.z[:n], sp.spindle_speed[:n], k_cut, e.dt)
    assert sp.t[k_a] > t2 - 1.0 and k_b - k_a > 1000  # after the plunge of the second pass
    a, b = cosimulate(e, precut=False), cosimulate(e, precut=True)
    assert a["h"].max() > 0
    np.testing.assert_array_equal(b["h"], a["h"])
    np.testing.assert_array_equal(b["F_x"], a["F_x"])
    R = 0.5 * e.process.cutter.diameter
    swept = float(np.sum(np.hypot(np.diff(sp.x[k_a:k_b]), np.diff(sp.y[k_a:k_b]))))
    v = swept / ((k_b - k_a) * e.dt)
    f_z = v / (e.process.cutter.teeth * sp.spindle_speed[k_a] / (2 * math.pi))
    for la, lb in zip(a.workpiece_final, b.workpiece_final, strict=True):
        diff = la.polygon.symmetric_difference(lb.polygon).area
        assert 0 < diff <= 2 * swept * f_z ** 2 / (8 * R)  # two walls
