"""Execute notebook 06 (what excites 19.4 Hz: the hypothesis study) headless in quick mode
(four hypotheses on 1.5 s of section A, ~30 s on two cores) and check its builder."""

import re

from nbutil import check_builders, execute

NAMES = {"06": "06_what_excites_19hz.ipynb"}


def test_notebook_06_hypotheses(monkeypatch):
    images, text = execute(NAMES["06"], monkeypatch, cell_timeout=300)
    assert images >= 1
    rows = re.findall(r"^\| (clean model|encoder|stochastic|all plausible)[^|]*\|", text, re.M)
    assert len(rows) == 4, text
    assert "no plausible hypothesis explains" in text or "plausible hypotheses that explain" in text
    assert re.search(r"cogging order 24\s+\d+\.\d\d Hz", text)


def test_notebook_06_builder_matches_committed(tmp_path):
    check_builders(NAMES, tmp_path)
