"""Execute the co-simulation notebooks 04 (milling co-simulation, Figs. 7-8) and 05 (K_v study,
Fig. 9) headless with nbclient.

Short settings: ``CASCADE_TUNE_NB_QUICK=1`` (notebook 04: 1.0 s of section A after a 0.1 s
warm-up; notebook 05: three K_v values on the same window). Each runs in ~10-15 s on two cores.
Kernel ``python3`` (``/work/venv/bin/python -m ipykernel install --sys-prefix`` if missing).
The committed notebooks carry no outputs; they are built by ``notebooks/build/make_0[45].py``.
"""

import math
import re

from nbutil import check_builders, execute

import cascade_tune as cst

NAMES = {"04": "04_milling_cosimulation.ipynb", "05": "05_kv_study.ipynb"}
#: per-cell limit, s (the slowest quick cell takes a few seconds)
CELL_TIMEOUT = 60


def _execute(name, monkeypatch):
    return execute(name, monkeypatch, cell_timeout=CELL_TIMEOUT)


def test_notebook_04_cosimulation(monkeypatch):
    images, text = _execute(NAMES["04"], monkeypatch)
    assert images >= 8
    assert "f_t = 796 rpm * 5 / 60 = 66.33 Hz" in text
    # the tooth-passing line leads the envelope spectrum of X
    assert re.search(r"axis X: largest lines.*\n\s+66\.3\d Hz .* 1 f_t", text)
    # no 19.4 Hz line with either envelope, on either axis
    rows = re.findall(r"axis [XY]\s+(peaks|hilbert)\s+(\S+)", text)
    assert len(rows) == 4 and all(v == "none" for _, v in rows), rows
    # the following error v/Kv ~ 89 um
    m = re.search(r"A\s+X\s+([\d.]+)\s+(-?[\d.]+)", text)
    e_x = 1e6 * 0.398 / 60 / math.sqrt(2) / cst.load_machine("dnm500").axes["x"].gains.kv
    assert m and abs(float(m.group(1)) - e_x) < 0.1 and abs(abs(float(m.group(2))) - e_x) < 1.0
    # linear prediction vs co-simulation at k f_t: within a few per cent
    m = re.search(r"co-sim / linear: ([\d.]+) \.\. ([\d.]+)", text)
    assert m and 0.97 < float(m.group(1)) <= float(m.group(2)) < 1.03, m
    # replaying the co-simulated force into one drive reproduces it exactly
    assert text.count("max |a_single-axis − a_cosim| = 0.0e+00") == 2


def test_notebook_05_kv_study(monkeypatch):
    images, text = _execute(NAMES["05"], monkeypatch)
    assert images >= 3
    for ax in "XY":
        block = text.split(f"axis {ax}: envelope amplitude")[1].split("axis")[0]
        assert "table acceleration at f_t: rises" in block
    assert text.count("linear compliance at  66.33 Hz: rises") == 2
    ratios = [float(x) for x in re.findall(r"\s(0\.9\d{3}|1\.0\d{3})\n", text)]
    assert len(ratios) == 6 and all(0.97 < q < 1.03 for q in ratios), ratios


def test_notebook_builders_match_committed(tmp_path):
    """The committed notebooks are what the build scripts produce (no hand edits)."""
    check_builders(NAMES, tmp_path)
