"""Execute notebook 07 (vibration-aware tuning) in quick mode, and check its builder."""

import re

from nbutil import check_builders, execute

NAMES = {"07": "07_vibration_aware_tuning.ipynb"}


def test_notebook_07_vibration_aware_tuning(monkeypatch):
    images, text = execute(NAMES["07"], monkeypatch, cell_timeout=120)
    assert images >= 3  # Pareto, Bode/compliance, envelope spectra
    assert "status ok" in text or "status infeasible" in text
    # every printed loop of the recommended sets meets the default limits when status is ok
    if "status ok" in text:
        for pm, gm, ms in re.findall(r"recommended \w+\s+PM\s+([-\d.]+) deg\s+GM\s+([-\d.]+) dB"
                                     r"\s+Ms ([\d.]+)", text):
            assert float(pm) >= 40.0 and float(gm) >= 6.0 and float(ms) <= 2.0
    assert text.count("largest |prediction error|") == 2


def test_notebook_builder_matches_committed(tmp_path):
    check_builders(NAMES, tmp_path)
