"""Build notebooks/08_fit_your_axis.ipynb (run: python notebooks/build/make_08.py)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _nb import Notebook  # noqa: E402

nb = Notebook()
md, code = nb.md, nb.code

md("""
# 08 — Bring your own machine: fit the axis model to a measured frequency response

A drive's commissioning tool measures the **mechanical frequency response** of an axis: motor
speed per motor torque, rad/(s N m), excited at the torque set-point. This notebook reads such a
measurement, fits the chain parameters of the machine file to it (inertias, stiffnesses, damping
ratios, with standard deviations and correlations), uses the measured response directly as the
plant of the linear analysis, and retunes the cascade on the fitted model.

**The data set is synthetic** (`data/measurements/synthetic_x_mechanics.csv`, written by
`benchmarks/make_measurements.py`): the FRF of a *known* chain — the DNM 500 X axis with other
inertias, stiffnesses and damping (`synthetic_x_truth.toml`) — with the random error of an
H1 estimate from 16 averages and a coherence that drops at both ends of the band, as in a real
measurement. Because the truth is known, the notebook can check the fit against it. With your
own data, replace the file and the machine.
""")
code("""
import os
import tomllib
import numpy as np
import matplotlib.pyplot as plt
import cascade_tune as cst
from cascade_tune import data_path
from cascade_tune.fit import fit_axis, mechanics_response, plot_fit
from cascade_tune.linear import linear_model
from cascade_tune.measurement import read_frf
from cascade_tune.tuning import assess, tune

QUICK = bool(os.environ.get("CASCADE_TUNE_NB_QUICK"))  # set by the test suite
machine = cst.load_machine("dnm500")
x = machine.axes["x"]
m = read_frf("synthetic_x_mechanics")  # a shipped data set (bare name); or a path to yours
print("\\n".join(m.comments))
print(m.frd.input_labels, "->", m.frd.output_labels, f"{len(m.omega)} points, "
      f"{m.f_hz[0]:.0f} Hz - {m.f_hz[-1]:.0f} Hz")
truth_file = tomllib.loads(data_path("measurements", "synthetic_x_truth.toml").read_text())
truth = x.replace(**truth_file["parameters"])
""")
md("""
## 1. The fit

`fit_axis` fits the chain of axis X, starting from the machine file, by weighted least squares on
`ln(H_model/H_measured)` (log magnitude and phase; weights from the coherence, i.e. the inverse
random error of the H1 estimate). Standard deviations come from the Jacobian at the solution and
the residual variance; "identifiable" means: relative standard deviation ≤ 20 % and no
correlation beyond |ρ| = 0.999 with another parameter. The last column compares with the known
truth in units of the reported standard deviation.
""")
code("""
res = fit_axis(m, machine, "x")
print(f"residual: RMS {res.rms_db:.2f} dB, max {res.max_db:.2f} dB, RMS {res.rms_deg:.2f} deg "
      f"(all weighted points, incl. the noisy band ends); sigma = {res.sigma:.4f}")
print(f"{'parameter':15s} {'start':>11s} {'fitted':>11s} {'sd':>9s} {'truth':>11s} "
      f"{'(fit-truth)/sd':>15s}  identifiable")
z = {}
for p in res.free:
    t = cst.params.get_path(truth, p)
    z[p] = (res.values[p] - t) / res.std[p]
    print(f"{p:15s} {res.start_values[p]:11.5g} {res.values[p]:11.5g} {res.std[p]:9.2g} "
          f"{t:11.5g} {z[p]:+15.2f}  {res.identifiable[p]}")
print("all within 2 sd of the truth:", all(abs(v) < 2 for v in z.values()))
print("strongly correlated pairs:", [(a, b, round(r, 3)) for a, b, r in res.correlated_pairs])
""")
code("""
H_true = mechanics_response(truth, m.omega)
fig = plot_fit(res, truth=H_true)
e = np.log(res.H_fit / H_true)
print(f"fitted vs truth over the band: max {np.max(np.abs(e.real)) * 20 / np.log(10):.3f} dB, "
      f"max {np.degrees(np.max(np.abs(e.imag))):.3f} deg")
""")
md("""
The start (dashed) has its modes and anti-resonances at the wrong frequencies; the fit lies on
the truth (dotted). The error panel shows the fit residual against the coherence: large only
where the coherence is low and the weights are small.

## 2. What this transfer cannot tell

The motor speed per motor torque does not depend on the torque constant (the drive reports the
torque from the current): freeing `motor.psi_pm` gives an infinite standard deviation, and the
fit says so.
""")
code("""
bad = fit_axis(m, machine, "x", free=["motor.J", "table.mass", "coupling.k", "motor.psi_pm"])
for p in bad.free:
    print(f"{p:13s} identifiable: {bad.identifiable[p]!s:5s} {bad.reasons[p]}")
""")
md("""
## 3. The measured response as the plant: margins on measured data

`linear_model(axis, plant_frd=m.frd)` replaces the model's chain by the measured FRF in every
frequency response (the motor's electrical part and the exact delays stay from the model; closed
by an LFT on the measured grid). The margins of the shipped gains on the measured data are
compared with those of the fitted model and of the true chain.
""")
code("""
lin_meas = linear_model(x, plant_frd=m.frd)
rows = {"measured FRD": lin_meas.margins(), "fitted model": linear_model(res.axis).margins(),
        "true chain": linear_model(truth).margins(), "machine file": linear_model(x).margins()}
for k, mg in rows.items():
    print(f"{k:13s} speed PM {mg['speed'].phase_margin_deg:6.2f} deg at "
          f"{mg['speed'].crossover_hz:5.2f} Hz, position PM {mg['position'].phase_margin_deg:6.2f}"
          f" deg at {mg['position'].crossover_hz:5.2f} Hz")
""")
code("""
import control as ct
w = m.omega
fig = plt.figure(figsize=(8, 6))
cplt = ct.bode_plot([lin_meas.frd("speed_closed"), linear_model(res.axis).frd("speed_closed", w),
                     linear_model(x).frd("speed_closed", w)], Hz=True, dB=True, wrap_phase=False,
                    label=["on the measured FRD", "fitted model", "machine file (start)"],
                    legend_loc="lower left",
                    title="Closed speed loop omega* -> omega_m, axis X, shipped gains")
""")
md("""
## 4. Retune on the fitted model

The shipped speed PI is the symmetrical optimum for the machine file's total inertia, with its
design time constant set so that the closed cascade's compliance peak is at 19.4 Hz (notebook
02). On the fitted axis the same gains are no longer that design. The same call on the fitted
model, `tune(res.axis, resonance_hz=19.4)`, redesigns them; the new gains are then checked on
the *measured* response.
""")
code("""
old = assess(res.axis)
g_new = tune(res.axis, resonance_hz=19.4)
new = assess(res.axis, g_new)
print(f"J_total: machine file {x.J_total:.4g} kg m^2, fitted {res.axis.J_total:.4g} kg m^2")
for k, a in (("shipped gains", old), ("retuned", new)):
    g = a.gains
    print(f"{k:13s} on the fitted axis: K_p = {g.kp:.4f} N m s/rad, T_i = {g.ti * 1e3:.3f} ms, "
          f"K_v = {g.kv:.2f} 1/s; resonance {a.resonance_hz:.2f} Hz, speed PM "
          f"{a.margins['speed'].phase_margin_deg:.1f} deg at {a.margins['speed'].crossover_hz:.1f} Hz")
mg = linear_model(x, g_new, plant_frd=m.frd).margins()
print(f"retuned gains on the measured FRD: speed PM {mg['speed'].phase_margin_deg:.1f} deg at "
      f"{mg['speed'].crossover_hz:.1f} Hz, position PM {mg['position'].phase_margin_deg:.1f} deg, "
      f"speed GM {mg['speed'].gain_margin_db:.1f} dB")
""")
md("""
## 5. The machine file with the fitted values

`cascade-tune fit MEASUREMENT --machine dnm500 --axis x --out DIR` writes `DIR/machine.toml` — the
input file with each fitted value replaced (values the axis took from `[defaults]` go into its
own table, so axis Y keeps its values), each with a comment giving its standard deviation — and
the comparison figure. The same from Python:
""")
code("""
import tempfile
from pathlib import Path
from cascade_tune.fit import write_fitted_machine
out = write_fitted_machine(res, machine.source, Path(tempfile.mkdtemp()) / "machine.toml")
print("\\n".join(l for l in out.read_text().splitlines() if "fitted" in l))
print("reads back:", cst.load_machine(out).axes["x"].coupling.k == res.values["coupling.k"])
""")

nb.write("08_fit_your_axis.ipynb", __file__)
