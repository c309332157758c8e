"""cascade-tune reproduce (issue 10): verdicts only from the vocabulary, computed from measured
values; calibrated rows are inputs; the run's own frequencies; a sabotaged trend cannot pass."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from cascade_tune.experiment import load_experiment
from cascade_tune.study import paper
from cascade_tune.study import verdict as V
from cascade_tune.study.reproduction import Report, _mechanics_rows, reproduce

DATA = Path(__file__).resolve().parents[1] / "data"
INPUT_ROWS = ("eigenfrequency ball screw", "eigenfrequency serially connected elements",
              "eigenfrequency axis X", "eigenfrequency axis Y", "motor resonance")


def test_verdict_functions_use_their_threshold():
    assert V.judge_value(100.5, 100.0, 0.01) == V.REPRODUCED
    assert V.judge_value(101.5, 100.0, 0.01) == V.NOT_REPRODUCED
    assert V.judge_value(None, 100.0, 0.5) == V.NOT_REPRODUCED
    assert V.judge_input(425.9, 425.9, 1e-3) == V.INPUT
    assert V.judge_input(430.0, 425.9, 1e-3) == V.NOT_REPRODUCED
    # eq. 19: the printed 63.3 Hz against 796 * 5 / 60
    assert V.judge_erratum(63.3, 796 * 5 / 60, 66.33, 5e-3) == V.ERRATUM
    assert V.judge_erratum(66.3, 796 * 5 / 60, 66.33, 5e-3) == V.REPRODUCED
    assert V.combine([V.REPRODUCED, V.REPRODUCED]) == V.REPRODUCED
    assert V.combine([V.REPRODUCED, V.NOT_REPRODUCED]) == V.PARTLY
    assert V.combine([V.INPUT, V.NOT_REPRODUCED]) == V.NOT_REPRODUCED
    with pytest.raises(ValueError):
        V.combine(["reproduced (calibrated)"])
    # a change counts only beyond the noise; a missing line is no line
    assert V.trend([1.0, 1.005, 1.011], 0.01) == ("rises", pytest.approx(0.011))
    assert V.trend([1.0, 1.005, 1.011], 0.02)[0] == "flat within noise"
    assert V.trend([1.0, 1.0, 1.0], 0.0)[0] == "flat within noise"
    assert V.trend([1.0, 1.5, 1.2], 0.1)[0] == "not monotonic"
    assert V.trend([1.0, None], 0.0) == ("no line", None)
    assert V.judge_trend([2.0, 1.0], "falls", 0.1) == V.REPRODUCED
    assert V.judge_trend([2.0, 1.0], "rises", 0.1) == V.NOT_REPRODUCED


def test_broken_calibration_flips_the_input_rows():
    exp = load_experiment("paper_2022")
    rep = Report()
    _mechanics_rows(exp, rep)
    assert [r["verdict"] for r in rep.rows[:4]] == [V.INPUT] * 4
    heavy = exp.with_axes(**{"table.mass": 1.1 * exp.axes["x"].table.mass})
    rep = Report()
    _mechanics_rows(heavy, rep)
    by = {r["quantity"]: r["verdict"] for r in rep.rows}
    assert by["eigenfrequency axis X (Hz)"] == V.NOT_REPRODUCED
    assert by["eigenfrequency ball screw (Hz)"] == V.INPUT


@pytest.fixture(scope="module")
def sabotaged(tmp_path_factory):
    """Quick run whose K_v sweep has identical variants (no trend can be real)."""
    out = tmp_path_factory.mktemp("reproduce")
    return out, reproduce(out, quick=True, kv_factors=(1.0, 1.0, 1.0), workers=1,
                          progress=None)


def test_rows_carry_only_the_vocabulary_and_inputs_read_input(sabotaged):
    out, rep = sabotaged
    d = json.loads((out / "report.json").read_text())
    assert d["rows"] == rep.rows and d["counts"] == rep.counts()
    for r in d["rows"]:
        assert set(r) >= {"quantity", "paper", "ours", "deviation", "verdict", "reason"}
        assert r["verdict"] in V.VERDICTS, r
    inputs = [r for r in rep.rows if r["quantity"].startswith(INPUT_ROWS)]
    assert len(inputs) == 5 and all(r["verdict"] == V.INPUT for r in inputs)
    assert [r["quantity"] for r in rep.rows if r["verdict"] == V.INPUT] == \
        [r["quantity"] for r in inputs]
    eq19 = next(r for r in rep.rows if "eq. 19" in r["quantity"])
    assert eq19["verdict"] == V.ERRATUM
    # quick mode: the variants that did not run are listed, not described
    assert any("dt/2" in n for n in rep.not_run) and any("friction" in n for n in rep.not_run)
    line = next(r for r in rep.rows if r["quantity"].startswith("resonance line"))
    assert "Not run:" in line["reason"] and "friction off:" not in line["reason"]
    assert not any("A->B" in r["quantity"] for r in rep.rows)
    for name in ("fig7_time_envelope.png", "fig8_envelope_spectrum_x.png",
                 "fig9_kv_trend.png"):
        assert (out / name).stat().st_size > 10_000
    # report.json names its figures relative to itself: every one is there
    assert d["figures"] and [Path(f).name for f in rep.figures] == d["figures"]
    assert all((out / f).is_file() for f in d["figures"])


def test_identical_kv_variants_give_no_trend(sabotaged):
    _, rep = sabotaged
    fig9 = [r for r in rep.rows if r["quantity"].startswith("Fig. 9")]
    assert len(fig9) == 3
    assert all(r["verdict"] == V.NOT_REPRODUCED for r in fig9), fig9
    assert all("rises" not in r["ours"] and "falls" not in r["ours"] for r in fig9)


def test_report_cites_no_design_document(sabotaged):
    out, _ = sabotaged
    text = (out / "report.md").read_text()
    assert "DESIGN" not in text and "shared/" not in text
    assert "docs/model.md" in text


def test_other_spindle_speed_moves_the_tooth_passing_row(tmp_path):
    """An experiment at 900 rpm: f_t = 75 Hz measured from the run, not the paper's."""
    ngc = (DATA / "gcode" / "paper_2022.ngc").read_text()
    assert "S796" in ngc
    (tmp_path / "fast.ngc").write_text(ngc.replace("S796", "S900"))
    toml = (DATA / "experiments" / "paper_2022.toml").read_text()
    toml, n = re.subn(r'gcode = "paper_2022"', f'gcode = "{tmp_path / "fast.ngc"}"', toml)
    assert n == 1
    toml = toml.replace('name = "paper_2022"', 'name = "fast_spindle"')
    (tmp_path / "fast.toml").write_text(toml)
    rep = reproduce(tmp_path / "out", quick=True, experiment=tmp_path / "fast.toml",
                    kv_factors=(1.0, 2.0), workers=1, figures=False, progress=None)
    f_t = 900 * 5 / 60
    row = next(r for r in rep.rows if r["quantity"].startswith("tooth passing peak"))
    assert float(row["ours"].split()[0]) == pytest.approx(f_t, abs=0.1)
    assert row["verdict"] == V.NOT_REPRODUCED and row["paper"] == str(
        paper.TOOTH_PASSING_MEASURED_HZ)
    h2 = next(r for r in rep.rows if r["quantity"].startswith("harmonic 2"))
    assert float(h2["ours"]) == pytest.approx(2 * f_t, abs=0.2)
    kv = next(t for t in rep.tables if t.title.startswith("K_v sweep"))
    assert len(kv.rows) == 2
    force = next(r for r in rep.rows if r["quantity"].startswith("mean cutting force"))
    assert force["paper"] == "no paper value" and "0.0884 mm" in force["reason"]


def test_console_table_wraps_cells_instead_of_cutting(sabotaged):
    from cascade_tune.commands.reproduce import table_text

    _, rep = sabotaged
    text = " ".join(table_text(rep.rows).split())
    for r in rep.rows:
        for c in ("quantity", "ours", "deviation", "verdict"):
            for word in str(r[c]).split():
                assert word in text, (c, word)


def test_report_carries_the_hypothesis_study(sabotaged):
    out, rep = sabotaged
    d = json.loads((out / "report.json").read_text())
    hyps = d["hypotheses"]
    assert len(hyps) >= 8 and hyps[0]["name"] == "clean model"
    for h in hyps:
        assert set(h) >= {"name", "parameters", "plausible", "line_above_floor",
                          "falls_with_kv", "ft_rises_with_kv", "stays_at_dt_half", "verdict"}
        assert isinstance(h["plausible"], bool)
        for k in ("line_above_floor", "falls_with_kv", "ft_rises_with_kv", "stays_at_dt_half"):
            assert set(h[k]) == {"x", "y"}
        # quick mode: no dt/2 runs
        assert h["stays_at_dt_half"] == {"x": None, "y": None}
    text = (out / "report.md").read_text()
    assert "## What excites the 19.4 Hz line: hypothesis study" in text
    assert (out / "hypotheses_best_spectra.png").stat().st_size > 10_000
    for r in rep.rows:
        if r["quantity"].startswith(("resonance line", "Fig. 9: envelope line resonance")):
            assert "Hypothesis study (its table)" in r["reason"]
    assert any("hypothesis study" in n for n in rep.not_run)


def _pid_or_fail(parent: int, fail_in_child: bool):
    if fail_in_child and os.getpid() != parent:
        raise RuntimeError("fails in the child")
    return [os.getpid()]


def test_figures_drawn_in_a_fork_are_what_the_parent_would_draw(monkeypatch):
    """_Forked (the figures drawn while the study runs): the value comes from the forked
    process; without a safe fork, or when the child fails, from this process."""
    import cascade_tune.sweeps as sweeps
    from cascade_tune.study.reproduction import _Forked

    me = os.getpid()
    monkeypatch.setattr(sweeps, "default_start_method", lambda: "fork")
    assert _Forked(_pid_or_fail, (me, False)).result() != [me]  # drawn by the child
    assert _Forked(_pid_or_fail, (me, True)).result() == [me]  # child failed: here
    monkeypatch.setattr(sweeps, "default_start_method", lambda: "spawn")
    assert _Forked(_pid_or_fail, (me, False)).result() == [me]  # no safe fork: here
