"""Printing a result or configuration gives one short line, not every array."""

import cascade_tune as cst
from cascade_tune.drive import drive_model
from cascade_tune.sweeps import SweepResult


def test_reprs_are_one_short_line():
    m = cst.load_machine("dnm500")
    ax = m.axes["x"]
    res = cst.simulate_axis(ax, t_end=0.01)
    exp = cst.load_experiment()
    sw = SweepResult(variants=[{"kv": 30.0}, {"kv": 60.0}], summaries=[{}, None],
                     errors=[None, {"stage": "analyse"}], elapsed=1.5,
                     meta={"experiment": exp.name})
    texts = {
        "machine": repr(m), "axis": repr(ax), "drive": repr(drive_model(ax)),
        "result": repr(res), "experiment": repr(exp), "setpoints": repr(exp.setpoints),
        "sweep": repr(sw),
    }
    for k, t in texts.items():
        assert "\n" not in t and len(t) < 300, (k, t)
        assert "array" not in t, (k, t)
    assert f"{len(res.t)} samples" in texts["result"]
    assert f"{len(exp.setpoints.t)} set-points" in texts["experiment"]
    assert "2 variants of kv, 1 ok, 1 failed" in texts["sweep"]
    assert f"K_v {ax.gains.kv:.4g} 1/s" in texts["axis"]
