"""Contour error and wall deviation of co-simulated runs (slot-and-arc job, paper job)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune.cli import main
from cascade_tune.errors import ArgumentError
from cascade_tune.process import Workpiece
from cascade_tune.process.accuracy import (
    accuracy_summary,
    circular_radial_error,
    contour_error,
    elements_from_meta,
    workpiece_layers,
)

JOB = Path(__file__).resolve().parents[1] / "benchmarks" / "jobs" / "slot_arc" / "slot_arc.toml"
G = 9.81


@pytest.fixture(scope="module")
def job():
    return cst.load_experiment(JOB)


@pytest.fixture(scope="module")
def short_run(job):
    """0.3 s of the straight slot (section A) after 0.3 s of warm-up, cutting."""
    t0 = job.sections["A"][0]
    return cst.cosimulate(job, t_start=t0, t_end=t0 + 0.3)


def _arc_in_air(job, kv, settle, length):
    """The arc co-simulated with no material in reach (the drives alone), from
    ``settle`` s after its start, for ``length`` s."""
    far = Workpiece.rectangle(1e-3, 1e-3, center=(0.5, 0.5), a_p=3e-3)
    air = dataclasses.replace(job, process=dataclasses.replace(job.process, workpiece=far))
    t_arc = job.sections["B"][0]
    e = air.with_gains(kv=kv).with_window(t_start=t_arc + settle, t_end=t_arc + settle + length,
                                          warmup=settle + 0.3)  # drives start on the slot
    return e, cst.cosimulate(e)


@pytest.mark.parametrize("kv", [10.0, 20.0])
def test_arc_contour_error_is_the_type1_radial_error(job, kv):
    """Both axes at the same K_v run the R = 30 mm arc at v = 10 mm/s: the mean contour
    error is the radial error of two equal type-1 loops, R (1 - 1/sqrt(1 + (v/(R K_v))^2))
    (docs/model.md §9), within what that idealisation leaves out, each term from the model:

    * the cascade is not a first-order loop: |e_lin - e_type1|, with e_lin = R (1 - |G(j w)|)
      of python-control's closed position loop of each axis (speed and current loops, delays);
    * the guide friction mu m g (eq. 16, constant along the quarter arc) deflects the screw
      of the semi-closed loop by c0 F (c0 the static compliance of the linear model): a shift
      of the circle of at most c0 |F|;
    * the start transient of the loops, decayed over ``settle = 12/K_v``: <= (v/K_v) e^-12.
    """
    settle = 12.0 / kv
    e, r = _arc_in_air(job, kv, settle, 0.5)
    assert np.max(r["h"]) == 0.0  # nothing cut: the drives alone
    R, v = 0.030, 0.010
    w = v / R
    an = r.analysed
    ce = contour_error(r["tcp_x"][an], r["tcp_y"][an], elements_from_meta(r.meta["accuracy"]))
    measured = float(np.mean(ce))
    e_type1 = circular_radial_error(R, v, kv)
    lin_dev, c0, f_fric = 0.0, 0.0, []
    for name in ("x", "y"):
        ax = e.axes[name]
        la = cst.linear_model(ax)
        g = la.frequency_response("position_closed", omega=np.array([w]))[0, 0, 0]
        lin_dev = max(lin_dev, abs(R * (1 - abs(g)) - e_type1))
        c0 = max(c0, abs(la.frequency_response("compliance", omega=np.array([1e-4]))[0, 0, 0]))
        f_fric.append(ax.table.mu * ax.table.mass * G)
    tol = lin_dev + c0 * math.hypot(*f_fric) + v / kv * math.exp(-12.0)
    assert measured > 0  # inside the CCW arc: left of the path
    assert abs(measured - e_type1) <= tol, (measured, e_type1, tol)
    # the check can fail: the radial error of the other K_v lies far outside
    other = circular_radial_error(R, v, 30.0 - kv)
    assert abs(measured - other) > 10 * tol


def test_contour_error_on_a_line_is_the_normal_deviation(short_run):
    """On the straight slot (+X) the contour error is the TCP's Y deviation from the path
    y = 0 (independent: the signals themselves)."""
    r = short_run
    an = r.analysed
    ce = contour_error(r["tcp_x"][an], r["tcp_y"][an], elements_from_meta(r.meta["accuracy"]))
    np.testing.assert_allclose(ce, r["tcp_y"][an], atol=1e-12)


def test_summary_keys_per_section_and_wall_of_the_slot(short_run):
    from cascade_tune.summary import summarize

    s = summarize(short_run)
    for key in ("contour.A.rms", "contour.A.max", "wall.A.rms", "wall.A.max"):
        assert s[key] is not None and s[key] >= 0
    assert s["contour.A.max"] >= s["contour.A.rms"]
    # section B lies after the run: no TCP, no wall cut
    assert s["contour.B.rms"] is None and s["wall.B.points"] == 0
    # the slot leaves two walls; the part cut in the run is measured (30 mm slot before the
    # window with ideal axes, 3 mm in it, minus a revolution): both walls, a point per 0.1 mm
    assert s["wall.A.points"] > 2 * 20
    # the slot is cut by the disc of radius R: its width is 2 R within the wall deviations
    assert s["wall.A.max"] < 5e-6


def test_summary_leaves_out_what_it_is_not_asked_for(short_run):
    """``accuracy=False`` / ``chatter=False`` (the K_v and hypothesis studies): the other keys
    are the same; the accuracy keys are the run's, computed once and the same when asked
    again."""
    from cascade_tune.summary import summarize

    full = summarize(short_run, spectra=False)
    lean = summarize(short_run, spectra=False, accuracy=False, chatter=False)
    dropped = {k for k in full if k.startswith(("contour.", "wall.", "chatter."))}
    assert dropped and not dropped & set(lean)
    same = {k for k in full if k not in dropped and k != "warnings"}
    assert {k: full[k] for k in same} == {k: lean[k] for k in same}
    assert summarize(short_run, spectra=False) == full
    # methods=("peaks",) (the hypothesis study): the Hilbert envelope's keys only are left out
    peaks = summarize(short_run, spectra=False, methods=("peaks",))
    hil = {k for k in full if ".hilbert." in k}
    assert hil and not hil & set(peaks)
    same = {k for k in full if k not in hil and k != "warnings"}
    assert {k: full[k] for k in same} == {k: peaks[k] for k in same}
    for bad in ("peaks", ("peak",)):
        with pytest.raises(ArgumentError, match="methods"):
            summarize(short_run, methods=bad)


def test_workpiece_is_saved_and_loaded(short_run, tmp_path):
    p = short_run.save(tmp_path / "r.npz")
    back = cst.load_result(p)
    a, b = workpiece_layers(short_run), workpiece_layers(back)
    assert len(a) == len(b) == 1
    assert (a[0].z_bottom, a[0].z_top) == (b[0].z_bottom, b[0].z_top)
    assert a[0].polygon.equals_exact(b[0].polygon, 0.0)  # WKB: exact coordinates
    assert accuracy_summary(back) == accuracy_summary(short_run)


def test_simulate_cli_reports_accuracy_and_draws_the_part(capsys, tmp_path):
    out = tmp_path / "run"
    rc = main(["simulate", str(JOB), "--quick", "--json", "--out", str(out)])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert d["contour.A.rms"] > 0 and d["wall.A.rms"] > 0
    assert (out / "workpiece.png").stat().st_size > 10_000
    rc = main(["simulate", str(JOB), "--quick", "--progress", "off"])
    text = capsys.readouterr().out
    assert rc == 0 and "accuracy per section (um)" in text and "section A" in text


def test_wall_of_ideal_axes_is_within_the_swept_fan_resolution(job, short_run):
    """With ideal axes (TCP on the path) the wall deviates only by the resolution of the
    swept fan: a tooth tip is sampled every Omega dt, the wall between two samples is their
    chord, at most R (1 - cos(Omega dt / 2)) inside the circle (stock left, w >= 0;
    docs/model.md §9). The real axes of the same cut leave the right wall of the slot
    beyond that bound: the cutting force (F_y ~ 960 N) deflects the semi-closed loop."""
    from cascade_tune.summary import summarize

    t0 = job.sections["A"][0]
    ideal = cst.cosimulate(job, ideal=True, t_start=t0, t_end=t0 + 0.3)
    R = 0.5 * job.process.cutter.diameter
    omega = float(np.max(job.setpoints.spindle_speed))
    bound = R * (1 - math.cos(omega * job.dt / 2))  # 1.23 um here
    w = accuracy_summary(ideal)
    assert w["wall.A.points"] > 40
    assert -1e-9 <= w["wall.A.mean"] and w["wall.A.max"] <= bound + 1e-9
    assert w["contour.A.max"] < 1e-12
    real = summarize(short_run)
    assert real["wall.A.max"] > bound


def test_second_pass_along_the_first_has_its_own_walls():
    """two_pass: pass 2 (Z-3) runs along pass 1 (Z-1.5); its walls, in both bands, are
    measured although the same line was cut before (the tool's progress is taken on the
    section's own moves), and both passes leave the same wall."""
    r = cst.cosimulate(cst.load_experiment("two_pass"))
    s = accuracy_summary(r)
    assert len(workpiece_layers(r)) == 2
    assert s["wall.P1.points"] > 0 and s["wall.P2.points"] == 2 * s["wall.P1.points"]
    assert s["wall.P2.mean"] == pytest.approx(s["wall.P1.mean"], abs=0.1e-6)
