"""The judging of the hypothesis study (cascade_tune.study.hypotheses) on synthetic summaries with
known lines, trends and floors, and that a hypothesis never changes the loaded experiment."""

import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune.study import hypotheses as H
from cascade_tune.summary import line_key

F_T = 66.33


def _summary(line_amp, ft_amp, floor=1e-3, f_line=19.5, f_half=None):
    """A summarize()-shaped dict: flat floor, a line of ``line_amp`` at ``f_line`` (None: no
    local maximum), lines at f_t and 2 f_t of ``ft_amp``."""
    f = np.arange(0.0, 200.0, 0.25)
    out = {"lines_hz": [19.4, F_T, 2 * F_T], "spectra": {}}
    for ax in "xy":
        a = np.full_like(f, floor)
        if line_amp is not None:
            a[np.argmin(abs(f - f_line))] = line_amp
        out["spectra"][f"{ax}.peaks"] = {"f": f, "a": a}
        out[f"{ax}.peaks.a@19.4Hz"] = floor if line_amp is None else line_amp
        out[f"{ax}.peaks.f@19.4Hz"] = None if line_amp is None else f_line
        for k in (1, 2):
            out[line_key(ax, "peaks", k * F_T)] = ft_amp * k
            out[line_key(ax, "peaks", k * F_T, "f")] = k * F_T
    return out


def test_a_line_that_falls_rises_and_stays_explains_all():
    sums = [_summary(a, ft) for a, ft in ((8e-3, 0.60), (6e-3, 0.62), (4e-3, 0.65))]
    obs = H.evaluate(sums, _summary(6e-3, 0.62, f_line=19.6))
    assert obs["line_above_floor"]["x"] == pytest.approx(6.0)
    assert obs["falls_with_kv"] == {"x": True, "y": True}
    assert obs["ft_rises_with_kv"] == {"x": True, "y": True}
    assert obs["stays_at_dt_half"] == {"x": True, "y": True}
    assert H.verdict(obs) == "explains all (X)"


def test_each_failed_observation_is_named():
    # rising line, f_t falling, moved at dt/2
    sums = [_summary(a, ft) for a, ft in ((4e-3, 0.65), (6e-3, 0.62), (8e-3, 0.60))]
    obs = H.evaluate(sums, _summary(6e-3, 0.62, f_line=20.2))
    v = H.verdict(obs)
    assert v.startswith("line (X), but not:")
    assert "(b)" in v and "(c)" in v and "(d)" in v
    # a line below the threshold is no line; then (b) and (d) are not applicable
    weak = [_summary(2e-3, ft) for ft in (0.60, 0.62, 0.65)]
    obs = H.evaluate(weak, None)
    assert obs["line_above_floor"]["x"] == pytest.approx(2.0)
    assert obs["falls_with_kv"]["x"] is None and obs["stays_at_dt_half"]["x"] is None
    assert H.verdict(obs) == "no line"
    # no local maximum at all
    obs = H.evaluate([_summary(None, ft) for ft in (0.60, 0.62, 0.65)], None)
    assert obs["line_above_floor"] == {"x": None, "y": None}


def test_trend_threshold():
    flat = [_summary(6e-3, ft) for ft in (0.6, 0.6001, 0.6002)]  # rises 0.03 %: not a trend
    assert H.evaluate(flat, None)["ft_rises_with_kv"]["x"] is False


def test_trend_threshold_is_the_measured_noise_of_the_line():
    # f_t rises 3 %: a trend against the default floor, but not against a measured noise of
    # 5 % on axis x (the rule of the Fig. 9 rows); axis y keeps the default floor
    rising = [_summary(6e-3, ft) for ft in (0.600, 0.609, 0.618)]
    assert H.evaluate(rising, None)["ft_rises_with_kv"]["x"] is True
    obs = H.evaluate(rising, None, noise={("x", 1): 0.05, ("x", 2): 0.05})
    assert obs["ft_rises_with_kv"]["x"] is False


def test_hypotheses_do_not_change_the_default_and_stay_plausible():
    exp = cst.load_experiment("paper_2022")
    hyps = H.default_hypotheses()
    for h in hyps:
        e = h.apply(exp)
        assert e is not exp and h.plausible and h.multiple == 1.0
    assert exp.disturbances.active == [] and exp.process.cutter.runout is None
    enc = next(h for h in hyps if h.name.startswith("encoder")).scale(10.0)
    assert not enc.plausible and enc.parameters["counts_per_rev"] == round(8192 / 10)
    table = H.markdown_table([{"name": "n", "parameters": {"a": 1}, "plausible": False,
                               "multiple_of_plausible": 10.0,
                               "line_above_floor": {"x": 3.2, "y": None},
                               "falls_with_kv": {"x": True, "y": None},
                               "ft_rises_with_kv": {"x": False, "y": True},
                               "stays_at_dt_half": {"x": None, "y": None}, "verdict": "v"}])
    assert "| n | a=1 | no (10 x) | 3.2 / - | yes / - | no / yes | - / - | v |" in table


def test_a_value_beyond_the_models_bounds_is_reported_not_raised():
    exp = cst.load_experiment("paper_2022")
    h = next(h for h in H.default_hypotheses() if h.name.startswith("spindle")).scale(100.0)
    row = H.study_one(exp, h, [exp.axes["x"].gains.kv])
    assert row["verdict"].startswith("not reachable") and "runout" in row["verdict"]
    assert row["line_above_floor"] == {"x": None, "y": None}
    assert "| no (100 x) |" in H.markdown_table([row])


def test_the_pooled_study_gives_the_rows_of_the_serial_one():
    """One pool for the study and the hypotheses followed concurrently change the cost, not the
    rows: the same observations and amplitudes as one run after the other, in the same order."""
    exp = cst.load_experiment("paper_2022")
    hyps = [h for h in H.default_hypotheses()
            if h.name in ("clean model", "cogging + flux torque ripple")]
    serial = H.run_study(exp, quick=True, hypotheses=hyps, max_workers=1)
    pooled = H.run_study(exp, quick=True, hypotheses=hyps, max_workers=2)
    assert [r["name"] for r in pooled] == [r["name"] for r in serial] == [h.name for h in hyps]
    for a, b in zip(serial, pooled, strict=True):
        for k in ("line_above_floor", "falls_with_kv", "ft_rises_with_kv", "verdict",
                  "amplitude_by_kv"):
            assert a[k] == b[k], k


def test_the_clean_models_runs_are_the_reproductions_variants():
    """run_key: the clean model's K_v runs (section A) are the reproduction's K_v variants, run
    once and shared; a hypothesis with a model switched on is another run."""
    exp = cst.load_experiment("paper_2022")
    var_exp = exp.with_window(t_end=exp.sections["A"][1])  # the reproduction's variants
    kv = exp.axes["x"].gains.kv
    clean, encoder = H.default_hypotheses()[:2]
    for h, same in ((clean, True), (encoder, False)):
        e = h.apply(exp)
        e = e.with_window(t_end=min(e.t_end, e.sections["A"][1]))  # as _summaries does
        assert (H.run_key(e, kv) == H.run_key(var_exp, kv)) is same
        assert (H.run_key(e.with_dt(e.dt / 2), kv)
                == H.run_key(var_exp.with_dt(var_exp.dt / 2), kv)) is same
    assert H.run_key(var_exp, kv) != H.run_key(var_exp, 2 * kv)
    assert H.run_key(var_exp, kv) != H.run_key(exp, kv)  # the window decides too
    # a shared summary is used only if it holds the lines the study reads
    s = {"f_t": F_T, "lines_hz": [19.4, F_T, 2 * F_T, 3 * F_T], "spectra": {}}
    assert H._shared_summary({"k": s}, "k") is s
    assert H._shared_summary({"k": {**s, "lines_hz": [F_T, 2 * F_T]}}, "k") is None


def test_the_study_queue_runs_later_steps_first_and_every_task():
    """_LaterStepsFirst: with the pool busy, a task of a hypothesis that has run longer (a
    later step) starts before one submitted before it by a younger one (first come, first
    served would not); every task runs once and returns its own result or error."""
    import concurrent.futures as cf
    import threading
    import time

    started, gate = [], threading.Event()

    def task(name):
        started.append(name)
        if name == "busy":
            gate.wait(10)
        if name == "bad":
            raise ValueError(name)
        return name

    with cf.ThreadPoolExecutor(1) as inner:
        q = H._LaterStepsFirst(inner, 1)
        try:
            futs = {"busy": q.submit(task, "busy")}
            for _ in range(1000):  # the pool is busy before the others come
                if started:
                    break
                time.sleep(0.01)

            def at_step(n, name):  # a hypothesis that started n minutes ago
                H._STEP.t0 = time.perf_counter() - 60.0 * n
                futs[name] = q.submit(task, name)

            for n, name in ((1, "first step"), (3, "third step"), (1.5, "bad"), (2, "second")):
                t = threading.Thread(target=at_step, args=(n, name))
                t.start()
                t.join()
            gate.set()
            assert {k: (f.exception() is None and f.result()) for k, f in futs.items()} == {
                "busy": "busy", "first step": "first step", "third step": "third step",
                "bad": False, "second": "second"}
            assert isinstance(futs["bad"].exception(), ValueError)
        finally:
            q.shutdown()
    assert started == ["busy", "third step", "second", "bad", "first step"]


def test_tunes_made_ahead_are_the_ones_the_study_makes(monkeypatch):
    """prefetch_tuned_gains tunes in a forked low-priority process: the gains it hands to the
    cache are the numbers tuned_gains computes itself; the damping targets are the plausible
    one, then the search's multiples in order. (The test workers run threads, where the
    package forks only when told: the child here only tunes.)"""
    import cascade_tune.sweeps as sweeps

    monkeypatch.setattr(sweeps, "default_start_method", lambda: "fork")
    exp = cst.load_experiment("paper_2022")
    assert H.study_dampings(quick=True) == [H.PLAUSIBLE_MIN_DAMPING]
    d = H.study_dampings()
    assert d[0] == H.PLAUSIBLE_MIN_DAMPING
    assert d[1:] == pytest.approx([H.PLAUSIBLE_MIN_DAMPING / m for m in H.ESCALATION])
    key = H._tuned_key(exp, 0.3)
    H._TUNED.pop(key, None)
    collect = H.prefetch_tuned_gains(exp, [0.3])
    assert collect is not None
    assert collect(wait=True) == 1
    ahead = H._TUNED.pop(key)
    assert H.tuned_gains(exp, 0.3) == ahead  # computed here again: the same gains
    assert H.prefetch_tuned_gains(exp, [0.3]) is None  # cached: nothing to do


def test_the_best_spectra_mark_the_runs_tooth_passing_frequency():
    """The figure marks f_t and 2 f_t of the runs (a job with another spindle speed than the
    paper's), not the paper's 66.33 Hz."""
    import matplotlib

    matplotlib.use("Agg")
    f = np.linspace(0, 200, 401)
    sp = {f"{ax}.peaks": {"f": f, "a": 1e-3 + np.exp(-((f - 19.4) / 0.5) ** 2)} for ax in "xy"}

    def row(name, params, ratio):
        return {"name": name, "parameters": params, "multiple_of_plausible": 1,
                "line_above_floor": {"x": ratio, "y": None}, "kv": [1.0],
                "amplitude_by_kv": {line_key(ax, "peaks", 19.4): [1.0] for ax in "xy"},
                "_spectra": sp, "f_t_hz": 41.5}

    fig = H.plot_best([row("clean model", {}, None), row("h", {"a": 1}, 4.0)], n=1)
    xs = sorted({round(float(ln.get_xdata()[0]), 6) for ax in fig.axes for ln in ax.lines
                 if ln.get_linestyle() in ("--", ":")})
    assert xs == [41.5, 83.0]
