"""Fixtures shared by the optimizer tests (test_optimize.py, test_robust_optimize.py) and by
the tests that read a minimal process experiment (tests/process_files.py)."""

import pytest

import cascade_tune as cst
from cascade_tune.optimize import harmonic_summary
from cascade_tune.sweeps import sweep


@pytest.fixture(scope="module")
def exp():
    return cst.load_experiment("paper_2022")


@pytest.fixture(scope="module")
def baseline(exp):
    """Harmonics of a co-simulation of section A with the shipped gains (one sweep run)."""
    b = sweep(exp, gains=[{}], analyse=harmonic_summary, max_workers=1,
              t_end=exp.sections["A"][1])
    b.raise_for_errors()
    return b.summaries[0]


@pytest.fixture
def exp_dir(tmp_path):
    """A directory with the one-line G-code ``g.ngc`` of :data:`process_files.MINIMAL_PROCESS`."""
    (tmp_path / "g.ngc").write_text("N1 G1 X10 F100\n")
    return tmp_path
