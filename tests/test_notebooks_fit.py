"""Execute notebook 08 (fit your axis) headless with nbclient, and check its build script.

The committed notebook carries no outputs; it is built by ``notebooks/build/make_08.py``.
"""

from nbutil import check_builders, execute


def test_notebook_08_executes(monkeypatch):
    images, text = execute("08_fit_your_axis.ipynb", monkeypatch)
    assert images >= 2
    assert "all within 2 sd of the truth: True" in text
    assert "motor.psi_pm  identifiable: False" in text
    assert "reads back: True" in text


def test_notebook_08_builder_matches_committed(tmp_path):
    check_builders({"08": "08_fit_your_axis.ipynb"}, tmp_path)
