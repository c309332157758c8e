"""Write the synthetic, measured-style data sets of ``data/measurements/`` (run from the root).

    python benchmarks/make_measurements.py

Both are **synthetic** (no real machine was measured); their files say so and how:

* ``synthetic_x_mechanics.csv``: the mechanical FRF (motor speed per motor torque) of a
  *known* chain that is not the shipped one (``synthetic_x_truth.toml``: the DNM 500 X axis
  with the changed chain parameters below), 800 log-spaced points 2 Hz - 4 kHz (0.4 %
  apart, so that the sharp gain crossings at the lightly damped modes are resolved), with
  the coherence of a typical drive measurement (low at the band edges: little excitation of
  the rigid body at low frequency, little response above the second mode) and the random
  error of an H1 estimate from 16 averages at that coherence
  (:func:`cascade_tune.fit.synthetic_measurement`), seed 15;
* ``synthetic_x_stepped_sine.csv``: the mechanical FRF of the *shipped* X axis, measured on
  the nonlinear discrete drive by stepped sine, torque-controlled at 20 mm/s
  (:func:`cascade_tune.compare.stepped_sine_mechanics`), 5 Hz - 2.5 kHz; no added noise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import cascade_tune as cst
from cascade_tune.compare import stepped_sine_grid, stepped_sine_mechanics
from cascade_tune.files import atomic_write
from cascade_tune.fit import synthetic_measurement
from cascade_tune.measurement import Measurement, write_frf

OUT = Path(__file__).resolve().parents[1] / "data" / "measurements"
#: the known chain of the synthetic data set (DNM 500 X axis otherwise)
TRUTH = {"motor.J": 1.6e-3, "coupling.J": 0.35e-3, "coupling.k": 6.0e4, "coupling.zeta": 0.03,
         "screw.length": 1.3, "screw.zeta": 0.03, "table.mass": 560.0}
SEED = 15


def coherence(f):
    """A drive measurement's coherence: 0.995 mid-band, falling below ~5 Hz and above 2.5 kHz."""
    f = np.asarray(f, float)
    return 0.995 * f**2 / (f**2 + 5.0**2) / (1.0 + (f / 2500.0) ** 4)


def main() -> None:
    x = cst.load_machine("dnm500").axes["x"]
    truth = x.replace(**TRUTH)
    f = np.logspace(np.log10(2.0), np.log10(4000.0), 800)
    how = ["SYNTHETIC DATA - not measured on a machine.",
           "Written by benchmarks/make_measurements.py: mechanical FRF of the DNM 500 X axis",
           "(data/machines/dnm500.toml) with the chain parameters of synthetic_x_truth.toml,",
           "H = H_0 exp(sigma (n1 + j n2)), sigma = sqrt((1 - coh)/(2 * 16 coh)) (H1 estimate",
           f"of 16 averages, Bendat & Piersol 9.2.3), numpy default_rng({SEED})."]
    m = synthetic_measurement(truth, "mechanics", f, coherence=coherence(f), n_averages=16,
                              seed=SEED)
    print("wrote", write_frf(OUT / "synthetic_x_mechanics.csv", m, how))
    lines = ["# SYNTHETIC: the known chain behind synthetic_x_mechanics.csv",
             "# (benchmarks/make_measurements.py); the DNM 500 X axis with these values.",
             'machine = "dnm500"', 'axis = "x"', "", "[parameters]"]
    lines += [f'"{k}" = {v!r}' for k, v in TRUTH.items()]
    with atomic_write(OUT / "synthetic_x_truth.toml") as fh:
        fh.write("\n".join(lines) + "\n")
    print("wrote", OUT / "synthetic_x_truth.toml")
    fs = stepped_sine_grid(5.0, 2500.0, 60)
    fr = stepped_sine_mechanics(x, fs)
    how = ["SYNTHETIC DATA - not measured on a machine.",
           "Written by benchmarks/make_measurements.py: stepped-sine mechanical FRF of the",
           "shipped DNM 500 X axis, simulated on the nonlinear discrete drive",
           "(cascade_tune.compare.stepped_sine_mechanics: torque-controlled, 20 mm/s, dt 0.1 ms)."]
    print("wrote", write_frf(OUT / "synthetic_x_stepped_sine.csv",
                             Measurement.from_response(fr.f_hz, fr.H, "mechanics"), how))


if __name__ == "__main__":
    main()
