"""Round trips of the FRF fit (issue 15's figures): prints, asserts nothing.

    python benchmarks/fit_round_trip.py [--runs N]

1. A known chain that is not the shipped one -> its mechanical FRF (2 Hz - 4 kHz, 400 points)
   with 2 % log-normal noise (seed 0) -> ``fit_axis`` from the shipped DNM 500 X axis:
   fitted values vs truth in reported standard deviations, fitted FRF vs truth (dB, deg);
   then ``--runs`` noise seeds: scatter of (fit - truth)/sd and the 2-sigma coverage.
2. Stepped-sine mechanical FRF of the shipped X axis on the nonlinear discrete drive
   (``simulate_axis``, torque-controlled) -> fit from a start 10-30 % off -> machine-file values.
3. Margins of the shipped gains on the FRD of the measured-style data set's chain (exact
   data on its grid) vs on the model; and on the noisy data set itself.
"""

from __future__ import annotations

import argparse
import math
import time
import tomllib

import control as ct
import numpy as np
from _machine_info import print_header

import cascade_tune as cst
from cascade_tune import data_path
from cascade_tune.compare import stepped_sine_grid, stepped_sine_mechanics
from cascade_tune.fit import fit_axis, mechanics_response, synthetic_measurement
from cascade_tune.linear import linear_model
from cascade_tune.measurement import Measurement, read_frf
from cascade_tune.params import get_path

NP_DB = 20 / math.log(10)
TRUTH = {"motor.J": 1.25e-3, "coupling.J": 0.25e-3, "coupling.k": 8.5e4, "coupling.zeta": 0.04,
         "screw.length": 1.1, "screw.zeta": 0.025, "table.mass": 430.0}


def table(res, ref):
    print(f"  {'parameter':14s} {'start':>11s} {'true':>11s} {'fitted':>11s} {'sd':>9s} "
          f"{'(fit-true)/sd':>14s} {'fit/true-1':>11s}")
    for p in res.free:
        t = ref(p)
        print(f"  {p:14s} {res.start_values[p]:11.5g} {t:11.5g} {res.values[p]:11.5g} "
              f"{res.std[p]:9.2g} {(res.values[p] - t) / res.std[p]:+14.2f} "
              f"{res.values[p] / t - 1:+11.2%}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=50)
    args = ap.parse_args()
    print_header("FRF fit round trips")
    x = cst.load_machine("dnm500").axes["x"]

    print("1. known chain, mechanical FRF with 2 % noise (seed 0), fit from dnm500 x")
    truth = x.replace(**TRUTH)
    f = np.logspace(np.log10(2.0), np.log10(4000.0), 400)
    m = synthetic_measurement(truth, "mechanics", f, noise=0.02, seed=0)
    t0 = time.perf_counter()
    res = fit_axis(m, x, free=list(TRUTH))
    dt = time.perf_counter() - t0
    table(res, lambda p: TRUTH[p])
    e = np.log(res.H_fit / mechanics_response(truth, 2 * np.pi * f))
    within = all(abs(res.values[p] - v) < 2 * res.std[p] for p, v in TRUTH.items())
    print(f"  all within 2 sd: {within}"
          f"; identifiable: {all(res.identifiable.values())}; sigma = {res.sigma:.4f}; "
          f"{res.nfev} evaluations, {dt:.2f} s")
    print(f"  fitted FRF vs truth, 2 Hz - 4 kHz: max {np.max(np.abs(e.real)) * NP_DB:.3f} dB, "
          f"max {np.degrees(np.max(np.abs(e.imag))):.3f} deg "
          f"(RMS {np.sqrt(np.mean(e.real ** 2)) * NP_DB:.3f} dB, "
          f"{np.degrees(np.sqrt(np.mean(e.imag ** 2))):.3f} deg)")
    z = []
    for seed in range(args.runs):
        r = fit_axis(synthetic_measurement(truth, "mechanics", f, noise=0.02, seed=1000 + seed),
                     x, free=list(TRUTH))
        z.append([(r.values[p] - v) / r.std[p] for p, v in TRUTH.items()])
    z = np.array(z)
    print(f"  {args.runs} seeds: std of (fit-true)/sd per parameter "
          f"{np.array2string(z.std(axis=0), precision=2)} (1 if sd is right), "
          f"2-sigma coverage {np.mean(np.abs(z) < 2):.1%} (95.4 % expected)")

    print("\n2. stepped sine on the nonlinear drive (simulate_axis, torque-controlled, 20 mm/s)")
    fs = stepped_sine_grid(5.0, 2500.0, 60)
    t0 = time.perf_counter()
    fr = stepped_sine_mechanics(x, fs)
    print(f"  {len(fs)} frequencies {fs[0]:.0f} - {fs[-1]:.0f} Hz simulated in "
          f"{time.perf_counter() - t0:.1f} s")
    e = np.log(fr.H / mechanics_response(x, 2 * np.pi * fs))
    print(f"  measured vs linear model of the machine file: max "
          f"{np.max(np.abs(e.real)) * NP_DB:.3f} dB, "
          f"max {np.degrees(np.max(np.abs(e.imag))):.3f} deg")
    start = x.replace(**{"motor.J": 1.2e-3, "coupling.J": 0.25e-3, "coupling.k": 9e4,
                         "coupling.zeta": 0.04, "screw.length": 1.1, "screw.zeta": 0.03,
                         "table.mass": 420.0})
    res = fit_axis(Measurement.from_response(fr.f_hz, fr.H, "mechanics"), start)
    table(res, lambda p: get_path(x, p))
    print(f"  fit residual: RMS {res.rms_db:.3f} dB, max {res.max_db:.3f} dB, RMS "
          f"{res.rms_deg:.3f} deg; max |fit/file - 1| = "
          f"{max(abs(res.values[p] / get_path(x, p) - 1) for p in res.free):.2%}")

    print("\n3. margins of the shipped gains: FRD of the data set's chain vs model")
    data = read_frf(data_path("measurements", "synthetic_x_mechanics.csv"))
    tr = x.replace(**tomllib.loads(data_path("measurements", "synthetic_x_truth.toml")
                                   .read_text())["parameters"])
    G = ct.frd(mechanics_response(tr, data.omega), data.omega, inputs=["M_M"],
               outputs=["omega_m"])
    rows = {"model (true chain)": linear_model(tr).margins(),
            "FRD exact, data grid": linear_model(tr, plant_frd=G).margins(),
            "FRD of the noisy data": linear_model(tr, plant_frd=data.frd).margins()}
    for k, mg in rows.items():
        print(f"  {k:22s} speed PM {mg['speed'].phase_margin_deg:7.3f} deg at "
              f"{mg['speed'].crossover_hz:6.3f} Hz, GM {mg['speed'].gain_margin_db:6.2f} dB; "
              f"position PM {mg['position'].phase_margin_deg:7.3f} deg at "
              f"{mg['position'].crossover_hz:6.3f} Hz")
    a, b = rows["model (true chain)"], rows["FRD exact, data grid"]
    print("  exact FRD - model: " + ", ".join(
        f"{k} PM {b[k].phase_margin_deg - a[k].phase_margin_deg:+.4f} deg"
        for k in ("speed", "position")) + " (criterion: within 0.5 deg)")


if __name__ == "__main__":
    main()
