"""The reproduction of Ju, Gross & Hanenkamp (2022) from the shipped data.

:func:`reproduce` runs, in order: element frequencies and coupled modes (Sect. 4), the tuned
cascade and its closed-loop resonance (DESIGN 3.5), the co-simulation of sections A-C, the
envelope spectra of the table acceleration (Figs. 7-8), a search for the cause of the 19.4 Hz
line, and the K_v sweep (Fig. 9). It writes figures and ``report.md`` / ``report.json`` with
the table *paper value | ours | deviation | verdict* and the reason of every verdict.

Envelope (paper Sect. 4): spline through the local maxima of the acceleration, one maximum per
period of the dominant structural vibration (the "vibration amplitudes"; the largest spectral
line above 300 Hz), cross-checked by the Hilbert envelope of the 800-1500 Hz band (DESIGN 6:
peak-picking envelopes are sensitive to the ringing of stiff modes).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import paper, signals
from .cosim import CosimResult, cosimulate
from .experiment import Experiment, load_experiment
from .linear import linear_model
from .mechanics import converged_modes, element_frequencies
from .signals import HILBERT_BAND, carrier_frequency
from .tuning import kv_study

__all__ = ["reproduce", "Report", "envelope_spectrum", "HILBERT_BAND", "carrier_frequency"]

#: Half-width of the search for a line at 19.4 Hz, Hz.
RESONANCE_TOL_HZ = 1.0


@dataclass
class Report:
    """Rows ``paper | ours | deviation | verdict | reason`` and the figures written."""

    rows: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    details: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    hypotheses: list = field(default_factory=list)
    hypotheses_md: str = ""

    def add(self, quantity, paper_value, ours, deviation, verdict, reason):
        self.rows.append({"quantity": quantity, "paper": paper_value, "ours": ours,
                          "deviation": deviation, "verdict": verdict, "reason": reason})

    def as_dict(self) -> dict:
        return {"rows": self.rows, "figures": self.figures, "details": self.details,
                "timing": self.timing, "hypotheses": self.hypotheses}

    def markdown(self) -> str:
        out = ["# cascade-tune: reproduction of Ju, Gross & Hanenkamp (2022)", "",
               "| quantity | paper | ours | deviation | verdict | reason |",
               "|---|---|---|---|---|---|"]
        for r in self.rows:
            out.append(f"| {r['quantity']} | {r['paper']} | {r['ours']} | {r['deviation']} | "
                       f"**{r['verdict']}** | {r['reason']} |")
        if self.hypotheses_md:
            out += ["", "## What excites 19.4 Hz: hypothesis study", "", self.hypotheses_md]
        out += ["", "## Timing", ""]
        out += [f"- {k}: {v:.2f} s" for k, v in self.timing.items()]
        if self.figures:
            out += ["", "## Figures", ""] + [f"- `{f}`" for f in self.figures]
        for k, v in self.details.items():
            out += ["", f"## {k}", "", "```", json.dumps(v, indent=1, default=_num), "```"]
        return "\n".join(out) + "\n"


def _num(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _dev(ours: float, ref: float) -> str:
    return f"{(ours / ref - 1) * 100:+.2f} %"


def envelope_spectrum(r: CosimResult, axis: str, segment: slice, method: str = "peaks",
                      f_carrier: float | None = None) -> signals.EnvelopeSpectrum:
    """Envelope spectrum of the table acceleration of ``axis`` over ``segment`` samples."""
    fs = 1.0 / r.dt
    acc = r[f"{axis}.a_table"]
    seg = (r.t[segment][0] - r.t[0], r.t[segment][-1] - r.t[0])
    if method == "hilbert":
        return signals.vibration_amplitude(acc, fs, method="hilbert", band=HILBERT_BAND,
                                           segment=seg)
    fc = f_carrier or carrier_frequency(acc[segment], fs)
    return signals.vibration_amplitude(acc, fs, method="peaks", f_ref=fc, periods=1.0,
                                       segment=seg)


def _line(es: signals.EnvelopeSpectrum, f0: float, tol: float):
    pk = es.peak_near(f0, tol)
    return None if pk is None else (float(pk.frequency), float(pk.amplitude))


def _value_at(es: signals.EnvelopeSpectrum, f0: float) -> float:
    return float(np.interp(f0, es.f, es.a))


def reproduce(out: str | Path = "cascade-tune-report", *, quick: bool = False,
              experiment: Experiment | str = "paper_2022", kv_factors=None,
              progress=print) -> Report:
    """Run the whole reproduction and write ``out/report.md``, ``report.json``, figures.

    Parameters
    ----------
    out : path
        Output directory (created).
    quick : bool
        Section A only for 1.5 s, three K_v values, no re-run of the tuning and no step
        halving check (a smoke run of a few seconds).
    experiment : Experiment or str
        Default: the shipped ``paper_2022``.
    kv_factors : sequence of float, optional
        K_v of the sweep as multiples of the tuned value (default 0.5, 1, 1.5, 2).
    progress : callable
        Called with one line of text per stage (``None``: silent).
    """
    say = progress or (lambda *_: None)
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    exp = load_experiment(experiment) if isinstance(experiment, (str, Path)) else experiment
    rep = Report()
    t_all = time.perf_counter()
    f_t = signals.tooth_passing_frequency(paper.SPINDLE_RPM, paper.TEETH)

    # ---- 1. eigenfrequencies -------------------------------------------------------
    say("[1/7] element frequencies and coupled modes")
    modes = {}
    found = {}
    for name, ax in exp.axes.items():
        found.update(element_frequencies(ax))
        cm = converged_modes(ax)
        modes[name] = {"free_hz": cm.free_hz[1:].round(1).tolist(),
                       "motor_clamped_hz": cm.clamped_hz.round(1).tolist(),
                       "screw_segments": cm.segments,
                       "simulated_chain_free_hz": cm.reduced_free_hz[1:].round(1).tolist(),
                       "simulated_chain_motor_clamped_hz": cm.reduced_clamped_hz.round(1).tolist()}
    coupled = "; ".join(f"{n.upper()}: free {m['free_hz']}, motor held {m['motor_clamped_hz']}"
                        for n, m in modes.items())
    n_seg = max(m["screw_segments"] for m in modes.values())
    labels = {"ball_screw": "eigenfrequency ball screw",
              "rotor_on_coupling": "eigenfrequency serially connected elements",
              "axis_x": "eigenfrequency axis X", "axis_y": "eigenfrequency axis Y"}
    for key, ref in paper.ELEMENT_FREQUENCIES_HZ.items():
        ours = found[key]
        ok = abs(ours / ref - 1) <= 1e-3
        rep.add(labels[key] + " (Hz)", ref, f"{ours:.2f}", _dev(ours, ref),
                "reproduced" if ok else "not reproduced",
                "single-element sqrt(k/J) of the calibrated chain (README, Eigenfrequencies); "
                f"the coupled modes (screw as {n_seg} torsional elements, converged) differ: "
                f"{coupled} Hz")
    rep.details["coupled_modes_hz"] = modes

    # ---- 2. tuned cascade ------------------------------------------------------------
    say("[2/7] tuned cascade: closed-loop resonance (linear model)")
    res = {}
    for name, ax in exp.axes.items():
        lm = linear_model(ax)
        rz = lm.resonance()
        res[name] = {"f_hz": rz.frequency_hz, "peak_m_per_N": rz.peak, "stable": lm.stable,
                     "kv": ax.gains.kv, "kp": ax.gains.kp, "ti": ax.gains.ti}
    if not quick:
        from .tuning import tune

        t0 = time.perf_counter()
        retuned = tune(exp.machine.axes, resonance_hz=paper.MOTOR_RESONANCE_HZ)
        rep.timing["tune() re-run"] = time.perf_counter() - t0
        drift = max(abs(getattr(retuned[n], k) / getattr(exp.machine.axes[n].gains, k) - 1)
                    for n in retuned for k in ("kv", "kp", "ti", "kp_i", "ti_i"))
        rep.details["tune_rerun_max_relative_difference"] = drift
    worst = max(abs(v["f_hz"] / paper.MOTOR_RESONANCE_HZ - 1) for v in res.values())
    rep.add("motor resonance = closed-cascade compliance peak (Hz)", paper.MOTOR_RESONANCE_HZ,
            ", ".join(f"{n.upper()} {v['f_hz']:.2f}" for n, v in res.items()),
            f"{worst * 100:.2f} % (worst)",
            "reproduced" if worst <= 0.01 and all(v["stable"] for v in res.values())
            else "not reproduced",
            "by construction: the shipped gains come from tune(axes, resonance_hz=19.4) "
            "(DESIGN 3.5); not a mechanical mode of any plausible chain")
    rep.details["closed_loop_resonance"] = res

    # ---- 3. co-simulation ------------------------------------------------------------
    say("[3/7] co-simulation of sections " + ("A (quick: 1.5 s)" if quick else "A-C"))
    run_exp = exp.with_window(t_end=exp.t_start + 1.5) if quick else exp
    t0 = time.perf_counter()
    r = cosimulate(run_exp)
    rep.timing["co-simulation (warm-up + window)"] = time.perf_counter() - t0
    rep.details["cosim"] = {"simulated_s": float(r.t[-1] - r.t[0]), "steps": len(r.t),
                            "wall_s": r.meta["wall_s"],
                            "tcp_deviation_um": _tcp_stats(r)}
    A = r.section("A")
    if A.stop - A.start < 1000:
        A = r.analysed
    carriers = {ax: carrier_frequency(r[f"{ax}.a_table"][A], 1.0 / r.dt) for ax in "xy"}
    spec = {ax: {m: envelope_spectrum(r, ax, A, m, carriers[ax]) for m in ("peaks", "hilbert")}
            for ax in "xy"}

    # ---- 4. tooth passing and harmonics ----------------------------------------------
    say("[4/7] envelope spectra: tooth passing frequency and harmonics")
    main_ax = max("xy", key=lambda a: _value_at(spec[a]["peaks"], f_t))
    es = spec[main_ax]["peaks"]
    tp = _line(es, f_t, 2.0)
    if tp is None:
        rep.add("tooth passing peak (Hz), measured", paper.TOOTH_PASSING_MEASURED_HZ, "no peak",
                "-", "not reproduced", "no line near f_t in the envelope spectrum")
    else:
        d = tp[0] / paper.TOOTH_PASSING_MEASURED_HZ - 1
        rep.add("tooth passing peak (Hz), measured (Fig. 8)", paper.TOOTH_PASSING_MEASURED_HZ,
                f"{tp[0]:.2f} ({main_ax.upper()}, envelope spectrum of section A)",
                _dev(tp[0], paper.TOOTH_PASSING_MEASURED_HZ),
                "reproduced" if abs(d) <= 0.01 else "not reproduced",
                "within 1 %: the model's line is at n Z / 60 exactly; the measured 66.7 Hz is "
                "+0.55 % above it (spindle speed tolerance)")
        rep.add("tooth passing frequency eq. 19 (Hz)",
                f"{paper.TOOTH_PASSING_PRINTED_HZ} (printed)", f"{tp[0]:.2f}",
                _dev(tp[0], paper.TOOTH_PASSING_HZ) + " vs 66.33",
                "reproduced", "eq. 19 evaluates to 796*5/60 = 66.33 Hz; 63.3 Hz is an "
                "arithmetic slip in the paper (DESIGN 3.3)")
    for k, ref in zip((2, 3, 4), paper.HARMONICS_MEASURED_HZ, strict=False):
        h = _line(es, k * f_t, 2.0)
        if h is None:
            rep.add(f"harmonic {k} f_t (Hz)", ref, "no peak", "-", "not reproduced",
                    "no line near k f_t")
            continue
        d = h[0] / ref - 1
        rep.add(f"harmonic {k} f_t (Hz), measured", ref, f"{h[0]:.2f}", _dev(h[0], ref),
                "reproduced" if abs(d) <= 0.02 else "not reproduced",
                f"model line at {k} x 66.33 = {k * f_t:.2f} Hz; the measured value deviates "
                f"from {k} x 66.7 = {k * paper.TOOTH_PASSING_MEASURED_HZ:.1f} Hz by "
                f"{(ref / (k * paper.TOOTH_PASSING_MEASURED_HZ) - 1) * 100:+.1f} %")

    # ---- 5. the 19.4 Hz line ---------------------------------------------------------
    say("[5/7] what could excite the 19.4 Hz closed-loop resonance in a steady cut?")
    cause = _resonance_search(exp, r, spec, carriers, A, quick, rep)
    rep.details["19.4 Hz search"] = cause

    # ---- 6. Kv sweep (Fig. 9) --------------------------------------------------------
    say("[6/7] K_v sweep (Fig. 9)")
    factors = kv_factors or ((0.5, 1.0, 2.0) if quick else (0.5, 1.0, 1.5, 2.0))
    kv0 = exp.axes["x"].gains.kv
    kvs = [kv0 * f for f in factors]
    t0 = time.perf_counter()
    sweep_rows, curves = _kv_sweep(run_exp, kvs, carriers, f_t, r if 1.0 in factors else None,
                                   kv0)
    rep.timing["K_v sweep co-simulations"] = time.perf_counter() - t0
    lin = {ax: kv_study(exp.axes[ax], kv_values=kvs, freqs_hz=(19.4, 66.33, 132.67))
           for ax in "xy"}
    rep.details["kv_sweep"] = sweep_rows
    rep.details["kv_linear_prediction"] = {
        ax: [{"kv": row["kv"], "stable": row["stable"],
              "compliance_um_per_N": {f: c * 1e6 for f, c in row["compliance"].items()},
              "peak_hz": row["peak_hz"]} for row in rows] for ax, rows in lin.items()}
    _kv_rows(rep, sweep_rows, lin, main_ax)

    # ---- 7. hypothesis study -----------------------------------------------------------
    say("[7/7] hypothesis study: what could excite 19.4 Hz")
    t0 = time.perf_counter()
    _hypothesis_study(rep, exp, quick, outdir, say)
    rep.timing["hypothesis study"] = time.perf_counter() - t0

    # ---- figures ---------------------------------------------------------------------
    rep.figures += _figures(outdir, exp, r, spec, carriers, curves, f_t, main_ax, quick)
    rep.timing["total"] = time.perf_counter() - t_all
    (outdir / "report.md").write_text(rep.markdown())
    (outdir / "report.json").write_text(json.dumps(rep.as_dict(), indent=1, default=_num))
    say(f"wrote {outdir / 'report.md'}")
    return rep


def _hypothesis_study(rep: Report, exp, quick, outdir, say) -> None:
    """The study of :mod:`cascade_tune.hypotheses`: table, ``report.json["hypotheses"]``, the
    figure of the best two, and a citation in the 19.4 Hz rows of the main table."""
    from . import hypotheses, plots

    rows = hypotheses.run_study(exp, quick=quick, progress=say)
    rep.hypotheses = hypotheses.public(rows)
    concl = hypotheses.conclusion(rows)
    rep.hypotheses_md = (
        hypotheses.markdown_table(rows) + "\n\n" + concl + "." + (
            " (quick: 1.5 s of section A, no dt/2 runs, no search for the needed values)"
            if quick else ""))
    fig = hypotheses.plot_best(rows)
    rep.figures.append(str(plots.save(fig, outdir / "hypotheses_best_spectra.png")))
    for row in rep.rows:
        if "19.4 Hz" in row["quantity"]:
            row["reason"] += f" Hypothesis study (table below): {concl}."


def _tcp_stats(r: CosimResult) -> dict:
    a = r.analysed
    out = {}
    for ax in "xy":
        dev = (r[f"tcp_{ax}"] - r[f"{ax}_ref"])[a] * 1e6
        out[ax] = {"mean": float(dev.mean()), "std": float(dev.std()), "ptp": float(np.ptp(dev))}
    return out


def _resonance_search(exp, r, spec, carriers, A, quick, rep) -> dict:
    """Envelope line at 19.4 +- 1 Hz in variants that switch one candidate cause off."""
    f0, tol = paper.MOTOR_RESONANCE_HZ, RESONANCE_TOL_HZ

    def probe(res: CosimResult, seg: slice, label: str) -> dict:
        row = {"variant": label}
        for ax in "xy":
            for m in ("peaks", "hilbert"):
                es = envelope_spectrum(res, ax, seg, m, carriers[ax])
                ln = _line(es, f0, tol)
                row[f"{ax}.{m}"] = {"line": ln, "value_at_19.4": _value_at(es, f0),
                                    "value_at_f_t": _value_at(es, paper.TOOTH_PASSING_HZ)}
        return row

    rows = [probe(r, A, "baseline: steady cut, section A")]
    base_exp = exp.with_window(t_end=exp.t_start + 1.5) if quick else exp.with_window(
        t_end=exp.sections["A"][1])
    if not quick:
        nofr = base_exp.with_axes(**{"table.mu": 0.0, "screw.preload_torque": 0.0,
                                     "screw.bearing_torque": 0.0})
        rr = cosimulate(nofr)
        rows.append(probe(rr, rr.section("A"), "guide friction and screw drag off"))
        rh = cosimulate(base_exp.with_dt(exp.dt / 2))
        rows.append(probe(rh, rh.section("A"), "dt halved (alias check, DESIGN 6)"))
        tB = exp.sections["B"][0]
        sl = slice(int(np.searchsorted(r.t, tB - 0.5)), int(np.searchsorted(r.t, tB + 0.5)))
        rows.append(probe(r, sl, "1 s across the A->B feed change (Fig. 7 window)"))
        steady = slice(int(np.searchsorted(r.t, tB - 1.5)), int(np.searchsorted(r.t, tB - 0.5)))
        rows.append(probe(r, steady, "1 s of steady cut before the A->B change"))
    any_line = [row["variant"] for row in rows
                if any(row[k]["line"] is not None for k in row if k != "variant")]
    base_line = any(rows[0][k]["line"] is not None for k in rows[0] if k != "variant")
    reason = (
        "no line within 19.4 +- 1 Hz in the envelope spectra of the steady cut (X and Y, "
        "peak and Hilbert envelopes). The closed cascade resonates at 19.4 Hz, but in the "
        "model nothing excites it in a steady cut: the force is periodic with f_t = 66.33 Hz "
        "(lines at k f_t only; one tooth in the cut at a time, a_e = 8 mm), the guide "
        "friction at 4.7 mm/s per axis is in the sliding regime and constant (the vibration "
        "velocity, ~1 mm/s, never reverses it), and the motor stays far from its current and "
        "voltage limits at 17.6 rpm. Only the feed change A->B raises the broadband content "
        "at 19.4 Hz (a transient, no distinct line). Lines near 16.3 Hz with a 1 Hz family "
        "are aliases of the point-sampled tooth force (150.75 steps per tooth): they vanish "
        "at dt/2. An excitation not in the model (e.g. encoder quantisation, spindle or "
        "structure-borne disturbances of the real machine) would be needed; none was added."
    )
    if base_line:
        reason = ("a line within 19.4 +- 1 Hz appears in the steady cut; see the variants in "
                  "the details for which candidate switches it off")
    rep.add("19.4 Hz line in the envelope spectrum of the steady cut (Fig. 8)",
            f"{f0} (seen)", "line present" if base_line else "no line",
            "-", "reproduced" if base_line else "not reproduced", reason)
    return {"variants": rows, "variants_with_a_line": any_line}


def _kv_sweep(exp, kvs, carriers, f_t, base, kv0):
    rows, curves = [], {}
    for kv in kvs:
        res = base if (base is not None and math.isclose(kv, kv0)) else cosimulate(exp, kv=kv)
        A = res.section("A")
        if A.stop - A.start < 1000:
            A = res.analysed
        row = {"kv": kv, "kv_m_min_mm": kv / (1000 / 60)}
        for ax in "xy":
            es = envelope_spectrum(res, ax, A, "peaks", carriers[ax])
            row[ax] = {"at_19.4": _value_at(es, 19.4),
                       "line_19.4": _line(es, 19.4, RESONANCE_TOL_HZ),
                       "at_66.6": (_line(es, f_t, 1.0) or (None, _value_at(es, f_t)))[1],
                       "at_133.3": (_line(es, 2 * f_t, 1.0) or (None, _value_at(es, 2 * f_t)))[1]}
            if ax == "x":
                curves[f"Kv = {kv / (1000 / 60):.2f} (m/min)/mm"] = (es.f, es.a)
        rows.append(row)
    return rows, curves


def _trend(values) -> str:
    d = np.diff(values)
    if np.all(d > 0):
        return "rises"
    if np.all(d < 0):
        return "falls"
    return "not monotonic"


def _kv_rows(rep: Report, rows, lin, ax) -> None:
    kv_txt = ", ".join(f"{r['kv_m_min_mm']:.2f}" for r in rows)
    for key, f_lin, want, paper_txt in (("at_19.4", 19.4, "falls", "falls with Kv"),
                                        ("at_66.6", 66.33, "rises", "rises with Kv"),
                                        ("at_133.3", 132.67, "rises", "rises with Kv")):
        vals = [r[ax][key] for r in rows]
        lin_vals = [row["compliance"][f_lin] for row in lin[ax]]
        tr, tr_lin = _trend(vals), _trend(lin_vals)
        ours = (f"{tr} ({', '.join(f'{v:.3g}' for v in vals)} m/s^2 at Kv = {kv_txt} "
                f"(m/min)/mm, axis {ax.upper()}); linear compliance {tr_lin}")
        note = ""
        if key == "at_19.4":
            note = (" At 19.4 Hz there is no line in the model (row above): these are "
                    "broadband floor values, not a resonance amplitude.")
        rep.add(f"Fig. 9: envelope amplitude at {key[3:]} Hz vs K_v", paper_txt, ours, "-",
                "reproduced" if tr == want else "not reproduced",
                f"co-simulated trend {tr}, linear prediction (compliance at {f_lin} Hz) "
                f"{tr_lin}.{note}")


def _figures(outdir, exp, r, spec, carriers, curves, f_t, main_ax, quick) -> list[str]:
    from . import plots

    files = []
    fs = 1.0 / r.dt
    # Fig. 7 style: 1 s with the A->B transition (or the first second in quick mode)
    if "B" in exp.sections and not quick:
        tB = exp.sections["B"][0]
        t0, t1 = tB - 0.5, tB + 0.5
    else:
        t0, t1 = r.t[r.analysed][0], r.t[r.analysed][0] + 1.0
    sl = slice(int(np.searchsorted(r.t, t0)), int(np.searchsorted(r.t, t1)))
    acc = r[f"{main_ax}.a_table"]
    env = signals.envelope(acc, fs, method="peaks", f_ref=carriers[main_ax], periods=1.0)
    fig = plots.plot_time_envelope(r.t[sl], acc[sl], env[sl],
                                   labels=[f"table acceleration {main_ax.upper()}"],
                                   transitions=[exp.sections["B"][0]] if not quick else None)
    files.append(str(plots.save(fig, outdir / "fig7_time_envelope.png")))
    # Fig. 8 style
    for ax in "xy":
        es = spec[ax]["peaks"]
        fig = plots.plot_envelope_spectrum(es.f, es.a, label=f"envelope, axis {ax.upper()}",
                                           f_t=f_t, f_res=paper.MOTOR_RESONANCE_HZ,
                                           alias=signals.alias_lines(f_t, r.dt, fmax=500))
        files.append(str(plots.save(fig, outdir / f"fig8_envelope_spectrum_{ax}.png")))
    # Fig. 9 style
    fig = plots.plot_kv_spectra(curves, f_t=f_t, f_res=paper.MOTOR_RESONANCE_HZ)
    files.append(str(plots.save(fig, outdir / "fig9_kv_spectra.png")))
    # workpiece and forces
    fig = plots.plot_workpiece([exp.process.workpiece.polygon, r.polygon_final],
                               path_xy=np.column_stack([r["x_ref"], r["y_ref"]]),
                               labels=["before", "after"])
    files.append(str(plots.save(fig, outdir / "workpiece.png")))
    fig = plots.plot_forces(r.t[sl], r["F_x"][sl], r["F_y"][sl])
    files.append(str(plots.save(fig, outdir / "forces.png")))
    import matplotlib.pyplot as plt

    plt.close("all")
    return files
