"""What could make the 19.4 Hz line? A study of disturbance hypotheses against the paper's
observations (Sect. 4, Figs. 8-9).

Each :class:`Hypothesis` is one set of the models of :mod:`cascade_tune.disturbances` (and the
cutter's runout), at the upper end of its plausible range for a machine of this class
(``plausible=True``) or scaled beyond it (``multiple`` times the plausible value) to find what
would be needed. Each is co-simulated by :func:`cascade_tune.sweeps.sweep` at the K_v values
:data:`KV_FACTORS` x the tuned K_v and summarised by :func:`cascade_tune.summary.summarize`
(section A, the paper's envelope: one spline knot per carrier period). Measured per axis:

(a) ``line_above_floor``: a line within 19.4 +- 1 Hz of the envelope spectrum and its ratio
    to the local floor (median of the spectrum within :data:`FLOOR_HALF_WIDTH_HZ` of 19.4 Hz
    outside +-2 Hz of it); a line counts when the ratio is >= :data:`LINE_FLOOR_RATIO`;
(b) ``falls_with_kv``: its amplitude falls over the K_v values (:func:`cascade_tune.study.verdict.
    trend` with the relative noise :data:`TREND_MIN_CHANGE`; null without a line);
(c) ``ft_rises_with_kv``: the lines at f_t and 2 f_t both rise (the same test; the clean
    model's 2 f_t line rises ~1 % over K_v x 4);
(d) ``stays_at_dt_half``: at dt/2 the line is still there (ratio >= LINE_FLOOR_RATIO)
    within :data:`DT_SHIFT_TOL_HZ` of its frequency (an alias of the sampling moves or
    vanishes); null where there is no line to check.

The verdict ``explains all`` needs (a)-(d) on one axis. No model becomes a default because it
matches: the study only reports.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import heapq
import itertools
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._toml import ParameterError
from ..disturbances import (
    PLAUSIBLE,
    CurrentSensor,
    Disturbances,
    Encoder,
    ForceNoise,
    TorqueRipple,
    eccentric_runout,
)
from ..experiment import Experiment
from ..summary import LINE_TOL_HZ, line_key, summarize
from ..sweeps import sweep
from . import paper
from .verdict import trend

__all__ = ["Hypothesis", "default_hypotheses", "run_study", "evaluate", "LINE_FLOOR_RATIO",
           "KV_FACTORS"]

#: A line is a local maximum within 19.4 +- TOL of at least this ratio to the local floor.
LINE_FLOOR_RATIO = 3.0
#: Half-width of the search for the line, Hz (the report's).
TOL_HZ = LINE_TOL_HZ
#: Local floor: median of the envelope spectrum within this distance of 19.4 Hz (Hz) ...
FLOOR_HALF_WIDTH_HZ = 8.0
#: ... outside this distance (the line's own bins), Hz.
FLOOR_EXCLUDE_HZ = 2.0
#: Relative noise of a trend over the K_v range (:func:`cascade_tune.study.verdict.trend`).
TREND_MIN_CHANGE = 0.005
#: At dt/2 the line must stay within this distance of its frequency, Hz.
DT_SHIFT_TOL_HZ = 0.5
#: K_v of the study as multiples of the tuned value (the reproduction's K_v range).
KV_FACTORS = (0.5, 1.0, 2.0)
#: Multiples of the plausible value tried to find what a model would need.
ESCALATION = (3.0, 10.0, 30.0, 100.0)


@dataclass(frozen=True)
class Hypothesis:
    """One candidate cause: models at stated values.

    Attributes
    ----------
    name : str
    disturbances : Disturbances
    runout : tuple of float or None
        Radial runout per insert, m (the cutter's ``runout``).
    plausible : bool
        All values within the plausible ranges (:data:`cascade_tune.disturbances.PLAUSIBLE`).
    multiple : float
        The values as a multiple of the plausible ones (1 for ``plausible``).
    section : str or None
        Summarised section (None: the whole analysed window, e.g. with the transitions).
    damping : float or None
        Retune both axes (:func:`cascade_tune.tune`, K_v kept) so that the resonant
        closed-loop pole pair has this damping with the compliance peak at 19.4 Hz.
    scale : callable or None
        ``scale(m) -> Hypothesis`` at ``m`` times the plausible values (None: not scalable).
    """

    name: str
    disturbances: Disturbances
    parameters: dict
    runout: tuple | None = None
    plausible: bool = True
    multiple: float = 1.0
    section: str | None = "A"
    damping: float | None = None
    scale: Any = field(default=None, compare=False, repr=False)

    def apply(self, exp: Experiment) -> Experiment:
        """The experiment with this hypothesis' models (and gains).

        Raises
        ------
        cascade_tune.tuning.TuningError
            No gain set reaches the damping.
        """
        e = exp.with_disturbances(self.disturbances)
        if self.damping is not None:
            e = e.with_gains(tuned_gains(exp, self.damping))
        if self.runout is not None:
            cutter = dataclasses.replace(e.process.cutter, runout=tuple(self.runout))
            e = dataclasses.replace(e, process=dataclasses.replace(e.process, cutter=cutter))
        return e


#: Lowest damping of the resonant closed-loop pair of a commissioned servo axis taken as
#: plausible (speed-loop phase margin >= ~35 deg; Ellis, *Control System Design Guide*,
#: 4th ed., 2012, ch. 6: 35-60 deg, i.e. zeta ~ 0.3-0.6). The shipped gains give ~0.49.
PLAUSIBLE_MIN_DAMPING = 0.3

_TUNED: dict = {}


def _tuned_key(exp: Experiment, damping: float) -> tuple:
    return (exp.source, tuple(exp.axes[a].gains for a in ("x", "y")), float(damping))


def tuned_gains(exp: Experiment, damping: float) -> dict:
    """Gains of both axes with the compliance peak at 19.4 Hz and the resonant pole pair at
    ``damping``, K_v kept (:func:`cascade_tune.tune`; no margin demanded: the hypothesis is
    judged, its margins reported by :func:`tuned_margins`). Cached per experiment and damping
    (also filled ahead by :func:`prefetch_tuned_gains`)."""
    from ..tuning import tune

    key = _tuned_key(exp, damping)
    if key not in _TUNED:
        kv = exp.axes["x"].gains.kv
        _TUNED[key] = tune(exp.axes, kv=kv, resonance_hz=paper.MOTOR_RESONANCE_HZ,
                           damping=float(damping), min_phase_margin_deg=0.0,
                           min_gain_margin=0.0)
    return _TUNED[key]


def study_dampings(hypotheses=None, *, quick: bool = False) -> list[float]:
    """The damping targets the study may tune for: each damping hypothesis at its plausible
    value, then (not ``quick``: the search) at the multiples of :data:`ESCALATION` in the
    order the search tries them."""
    out = []
    for h in (hypotheses if hypotheses is not None else default_hypotheses()):
        if h.damping is None:
            continue
        out.append(h.damping)
        if h.scale is not None and not quick:
            out += [h.scale(m).damping for m in ESCALATION]
    return out


def prefetch_tuned_gains(exp: Experiment, dampings):
    """Tune for ``dampings`` (in order) in a forked process at the lowest CPU priority, so
    that it runs only on a core nothing else wants (a fresh install's kernel compile leaves
    one idle for several seconds); returns a function that moves the gains finished so far
    into :func:`tuned_gains`' cache and stops the process (None: no safe fork here). The
    gains are the same numbers :func:`tuned_gains` computes: the same code on the same
    inputs, only earlier."""
    import multiprocessing as mp

    from ..sweeps import default_start_method

    todo = [d for d in dampings if _tuned_key(exp, d) not in _TUNED]
    if not todo or default_start_method() != "fork":
        return None
    ctx = mp.get_context("fork")
    queue = ctx.SimpleQueue()
    stop = ctx.Event()
    proc = ctx.Process(target=_prefetch, args=(exp, todo, queue, stop), daemon=True)
    proc.start()

    def collect(wait: bool = False) -> int:
        """Take the gains sent so far (``wait``: all of them, when the process has done its
        list); the process stops after the tune it is in (it is not killed: a message cut
        in half would leave the queue unreadable). Returns how many were taken."""
        if wait:
            proc.join()
        stop.set()
        n = 0
        while not queue.empty():
            key, gains = queue.get()
            _TUNED.setdefault(key, gains)
            n += 1
        return n

    return collect


def _prefetch(exp: Experiment, dampings, queue, stop) -> None:
    from ..sweeps import _quiet_sigint
    from ..tuning import TuningError

    _quiet_sigint()
    os.nice(19)
    for d in dampings:
        if stop.is_set():
            return
        try:
            g = tuned_gains(exp, d)
        except (TuningError, ParameterError):  # the study reports it when it gets there
            continue
        if stop.is_set():
            return
        queue.put((_tuned_key(exp, d), g))


def tuned_margins(exp: Experiment, damping: float) -> dict:
    """Phase margins (deg) of the speed and position loops, and the resonant pair, of
    :func:`tuned_gains` per axis (:func:`cascade_tune.tuning.assess`)."""
    from ..tuning import assess

    g = tuned_gains(exp, damping)
    out = {}
    for ax in ("x", "y"):
        a = assess(exp.axes[ax], g[ax], min_phase_margin_deg=0.0, min_gain_margin=0.0)
        out[ax] = {"kp": g[ax].kp, "ti": g[ax].ti,
                   "speed_pm_deg": a.margins["speed"].phase_margin_deg,
                   "position_pm_deg": a.margins["position"].phase_margin_deg,
                   "pair_hz": a.resonant_pair_hz, "pair_damping": a.resonant_pair_damping}
    return out


def _hyp(name, make, section="A", scalable=True, m=1.0) -> Hypothesis:
    d, runout, params = make(m)
    damping = params.get("damping")
    scale = (lambda k: _hyp(name, make, section, scalable, k)) if scalable else None
    return Hypothesis(name=name if m == 1.0 else f"{name} x{m:g}", disturbances=d,
                      parameters=params, runout=runout, plausible=m <= 1.0, multiple=m,
                      section=section, damping=damping, scale=scale)


def _encoder(m):
    counts = max(4, int(round(PLAUSIBLE["encoder"]["counts_per_rev"][0] / m)))
    err = min(0.49, PLAUSIBLE["encoder"]["interpolation_error"][1] * m)
    return (Disturbances(encoder=Encoder(counts, 2048, err)), None,
            {"counts_per_rev": counts, "lines_per_rev": 2048, "interpolation_error": err})


def _current(m, i_max=20.0):
    o = PLAUSIBLE["current_sensor"]["offset"][1] * m
    g = min(0.49, PLAUSIBLE["current_sensor"]["gain_error"][1] * m)
    s = PLAUSIBLE["current_sensor"]["noise_rms"][1] * m
    fs = 2.5 * i_max
    cs = CurrentSensor(full_scale=fs, bits=12, offset=(o, -0.5 * o, -0.5 * o),
                       gain_error=(g, 0.0, -g), noise_rms=s)
    return (Disturbances(seed=1, current_sensor=cs), None,
            {"full_scale_A": fs, "bits": 12, "offset_A": list(cs.offset),
             "gain_error": list(cs.gain_error), "noise_rms_A": s})


def _ripple(m):
    ca = PLAUSIBLE["torque_ripple"]["cogging_amplitudes"][1] * m
    fa = PLAUSIBLE["torque_ripple"]["flux_amplitudes"][1] * m
    t = TorqueRipple(cogging_orders=(24, 72), cogging_amplitudes=(ca, 0.5 * ca),
                     flux_orders=(6, 12), flux_amplitudes=(fa, 0.5 * fa))
    return (Disturbances(torque_ripple=t), None,
            {"cogging_orders": [24, 72], "cogging_N_m": [ca, 0.5 * ca],
             "flux_orders": [6, 12], "flux_fraction": [fa, 0.5 * fa]})


def _force(m):
    s = min(0.9, PLAUSIBLE["force_noise"]["rms_fraction"][1] * m)
    return (Disturbances(seed=2, force_noise=ForceNoise(s, 100.0)), None,
            {"rms_fraction": s, "corner_hz": 100.0})


def _runout(m):
    e = PLAUSIBLE["runout"]["runout"][1] * m
    return Disturbances(), eccentric_runout(e, paper.TEETH), {"eccentricity_m": e}


def _rest(m):
    return Disturbances(start="rest"), None, {"start": "rest", "window": "A-C"}


def _drive_side(m):
    parts = [f(m) for f in (_encoder, _current, _ripple)]
    d = Disturbances(seed=4, encoder=parts[0][0].encoder,
                     current_sensor=parts[1][0].current_sensor,
                     torque_ripple=parts[2][0].torque_ripple)
    return d, None, {"encoder": parts[0][2], "current_sensor": parts[1][2],
                     "torque_ripple": parts[2][2]}


def _process_side(m):
    f, r = _force(m), _runout(m)
    return (Disturbances(seed=5, force_noise=f[0].force_noise), r[1],
            {"force_noise": f[2], "runout": r[2]})


def _all(m):
    parts = [f(m) for f in (_encoder, _current, _ripple, _force, _runout)]
    d = Disturbances(seed=3, start="rest", encoder=parts[0][0].encoder,
                     current_sensor=parts[1][0].current_sensor,
                     torque_ripple=parts[2][0].torque_ripple,
                     force_noise=parts[3][0].force_noise)
    params = {"encoder": parts[0][2], "current_sensor": parts[1][2],
              "torque_ripple": parts[2][2], "force_noise": parts[3][2],
              "runout": parts[4][2], "start": "rest", "window": "A-C"}
    return d, parts[4][1], params


def _resonance(m):
    """A lightly damped tuned resonance excited by all plausible models; ``m`` divides the
    damping (the needed value: ``PLAUSIBLE_MIN_DAMPING / m``)."""
    d, runout, params = _all(1.0)
    z = PLAUSIBLE_MIN_DAMPING / m
    return d, runout, {"damping": z, "resonance_hz": paper.MOTOR_RESONANCE_HZ,
                       "excitation": "all plausible models", **params}


def default_hypotheses() -> list[Hypothesis]:
    """The candidates of the study at their plausible values (each scalable but the start)."""
    return [
        _hyp("clean model", lambda m: (Disturbances(), None, {}), scalable=False),
        _hyp("encoder quantisation + interpolation error", _encoder),
        _hyp("current sensor offset / gain / noise", _current),
        _hyp("cogging + flux torque ripple", _ripple),
        _hyp("stochastic cutting force", _force),
        _hyp("spindle radial runout", _runout),
        _hyp("start from rest, transitions A-B-C in the window", _rest, section=None,
             scalable=False),
        _hyp("drive side: encoder + current sensor + torque ripple", _drive_side),
        _hyp("process side: stochastic force + runout", _process_side),
        _hyp("all plausible models together", _all, section=None),
        _hyp("lightly damped tuned resonance + all plausible models", _resonance,
             section=None),
    ]


# =========================================================================== measurement
def line_ratio(summary: dict, ax: str, f0: float = paper.MOTOR_RESONANCE_HZ):
    """``(frequency, amplitude, ratio to the local floor)`` of the line near ``f0`` on axis
    ``ax`` of a :func:`summarize` dict, or None without a local maximum there."""
    fl = summary.get(line_key(ax, "peaks", f0, "f"))
    if fl is None:
        return None
    a = summary[line_key(ax, "peaks", f0)]
    sp = summary["spectra"][f"{ax}.peaks"]
    f, s = np.asarray(sp["f"]), np.asarray(sp["a"])
    d = np.abs(f - f0)
    floor = float(np.median(s[(d <= FLOOR_HALF_WIDTH_HZ) & (d > FLOOR_EXCLUDE_HZ)]))
    return float(fl), float(a), float(a / floor) if floor > 0 else float("inf")


def _monotone(v, rising: bool, noise: float = TREND_MIN_CHANGE) -> bool:
    return trend(v, max(TREND_MIN_CHANGE, noise))[0] == ("rises" if rising else "falls")


def evaluate(summaries: list[dict], half: dict | None, noise: dict | None = None) -> dict:
    """Observations (a)-(d) per axis from the summaries over K_v (ascending; the tuned K_v
    in the middle; None for a failed run: no trend then) and the summary at dt/2 of the
    tuned K_v (or None).

    ``noise``: relative numerical uncertainty per ``(axis, k)`` (k = 0 the resonance line,
    1 and 2 the f_t and 2 f_t lines), as the reproduction measures it for Fig. 9 (numerical:
    the larger of the dt/2 change and the change in the record that starts half a tooth
    period later, :func:`cascade_tune.study.reproduction.kv_trend`); a trend counts
    only beyond ``max(TREND_MIN_CHANGE, noise)``, so the study and the Fig. 9 rows judge a
    trend by the same rule. Missing entries: :data:`TREND_MIN_CHANGE`.
    """
    noise = noise or {}
    mid = summaries[len(summaries) // 2]
    out: dict[str, dict] = {"line_above_floor": {}, "line_hz": {}, "falls_with_kv": {},
                            "ft_rises_with_kv": {}, "stays_at_dt_half": {}}
    f0 = paper.MOTOR_RESONANCE_HZ
    for ax in ("x", "y"):
        ln = line_ratio(mid, ax)
        out["line_above_floor"][ax] = None if ln is None else ln[2]
        out["line_hz"][ax] = None if ln is None else ln[0]
        has = ln is not None and ln[2] >= LINE_FLOOR_RATIO
        complete = all(s is not None for s in summaries)
        a19 = [s[line_key(ax, "peaks", f0)] for s in summaries] if complete else None
        out["falls_with_kv"][ax] = (_monotone(a19, False, noise.get((ax, 0), 0.0))
                                    if has and complete else None)
        if complete:
            out["ft_rises_with_kv"][ax] = all(
                _monotone([s[line_key(ax, "peaks", mid["lines_hz"][k])] for s in summaries],
                          True, noise.get((ax, k), 0.0)) for k in (1, 2))
        else:
            out["ft_rises_with_kv"][ax] = None
        if has and half is not None:
            lh = line_ratio(half, ax)
            out["stays_at_dt_half"][ax] = bool(lh is not None and lh[2] >= LINE_FLOOR_RATIO
                                               and abs(lh[0] - ln[0]) <= DT_SHIFT_TOL_HZ)
        else:
            out["stays_at_dt_half"][ax] = None
    return out


def verdict(obs: dict) -> str:
    """``explains all`` / ``line, but ...`` / ``no line`` from the observations."""
    lines = [ax for ax in "xy" if (obs["line_above_floor"][ax] or 0) >= LINE_FLOOR_RATIO]
    if not lines:
        return "no line"
    for ax in lines:
        if (obs["falls_with_kv"][ax] and obs["ft_rises_with_kv"][ax]
                and obs["stays_at_dt_half"][ax]):
            return f"explains all ({ax.upper()})"
    ax = lines[0]
    miss = [n for n, k in (("(b) falls with K_v", "falls_with_kv"),
                           ("(c) f_t rises", "ft_rises_with_kv"),
                           ("(d) stays at dt/2", "stays_at_dt_half")) if not obs[k][ax]]
    return f"line ({ax.upper()}), but not: " + ", ".join(miss)


def run_key(e: Experiment, kv: float) -> tuple:
    """What decides a co-simulation of the study: the experiment's window, step, models, cutter
    and gains (K_v of both axes set to ``kv``). Two runs with the same key are the same run."""
    gains = tuple(dataclasses.replace(e.axes[a].gains, kv=float(kv)) for a in ("x", "y"))
    return (e.source, e.t_start, e.t_end, e.warmup, e.dt, repr(e.disturbances),
            repr(e.process.cutter), gains)


def _shared_summary(shared, key):
    """A summary of the same run made elsewhere (the reproduction's K_v and dt/2 variants),
    if it holds the lines this study reads (19.4 Hz, f_t, 2 f_t first, as summarize's default)."""
    s = (shared or {}).get(key)
    if s is None or not s.get("f_t"):
        return None
    want = [paper.MOTOR_RESONANCE_HZ, s["f_t"], 2.0 * s["f_t"]]
    have = s.get("lines_hz", [])[:3]
    if len(have) < 3 or [line_key("x", "peaks", f) for f in have] != \
            [line_key("x", "peaks", f) for f in want] or "spectra" not in s:
        return None
    return s


def _summaries(exp, h: Hypothesis, kvs, max_workers, window, executor=None, shared=None,
               known=None):
    """The summaries of ``h`` applied to ``exp`` at ``kvs`` (and the experiment run, the
    errors); runs made already are not made again: ``shared`` (by :func:`run_key`, section A
    only; used when it holds every K_v, as its summaries read other lines) and ``known``
    (K_v -> summary of this hypothesis' own run, e.g. the search's run at the tuned K_v)."""
    e = h.apply(exp)
    if window is not None:
        e = e.with_window(t_end=e.t_start + window)
    elif h.section is not None and h.section in e.sections:
        # the summary reads this section only: the run ends with it (as the reproduction's
        # K_v variants do; the section's analysis is unchanged but for the envelope's last
        # carrier period, docs/model.md §7)
        e = e.with_window(t_end=min(e.t_end, e.sections[h.section][1]))
    if shared and h.section is not None:  # all or none: another analysis' lines
        from_shared = [_shared_summary(shared, run_key(e, kv)) for kv in kvs]
        if all(d is not None for d in from_shared):
            return e, from_shared, [None] * len(kvs)
    done = [(known or {}).get(kv) for kv in kvs]  # the same analysis: any of them
    errors = [None] * len(kvs)
    missing = [i for i, d in enumerate(done) if d is None]
    if not missing:
        return e, done, errors
    # the study reads the peak envelope's spectra only: no Hilbert envelope, no accuracy or
    # chatter keys (the cut's, not the line's)
    an = functools.partial(summarize, section=h.section, tol_hz=TOL_HZ,
                           extra_lines_hz=(paper.MOTOR_RESONANCE_HZ,), accuracy=False,
                           chatter=False, methods=("peaks",))
    res = sweep(e, kv=[kvs[i] for i in missing], analyse=an, max_workers=max_workers,
                executor=executor)
    for i, s, err in zip(missing, res.summaries, res.errors, strict=True):
        done[i] = s
        if err is not None:
            errors[i] = (f"K_v = {kvs[i]:.4g} 1/s: {err.get('type', 'error')}: "
                         f"{str(err.get('message', ''))[:120]}")
    return e, done, errors


def _has_line(summary) -> bool:
    if summary is None:
        return False
    return any((line_ratio(summary, ax) or (0, 0, 0))[2] >= LINE_FLOOR_RATIO for ax in "xy")


def study_one(exp: Experiment, h: Hypothesis, kvs, *, dt_half=True, max_workers=None,
              window=None, noise: dict | None = None, executor=None,
              shared: dict | None = None, known: dict | None = None) -> dict:
    """Co-simulate one hypothesis over ``kvs`` (and at dt/2 if it shows a line); ``noise``
    as in :func:`evaluate`; ``executor``: run the co-simulations there (:func:`sweep`);
    ``shared``: summaries of runs already made, by :func:`run_key` (not run again);
    ``known``: summaries of this hypothesis' runs already made, by K_v (not run again)."""
    from ..tuning import TuningError

    t0 = time.perf_counter()
    params = dict(h.parameters)
    base = {"name": h.name, "parameters": params, "plausible": h.plausible,
            "multiple_of_plausible": h.multiple, "section": h.section or "analysed window",
            "kv": list(kvs)}
    try:
        if h.damping is not None:
            params["tuned"] = tuned_margins(exp, h.damping)
        e, sums, errors = _summaries(exp, h, kvs, max_workers, window, executor, shared,
                                     known)
    except (TuningError, ParameterError) as err:  # no gain set / value out of its bound
        return _failed(base, f"not reachable: {err}", t0)
    # a K_v outside the stable range (e.g. the lightly damped tuning at 2 K_v) diverges: its
    # summary is None, the trends are then not judged; (a) at the tuned K_v still is
    half = None
    mid = sums[len(sums) // 2]
    if dt_half and _has_line(mid):
        kv0 = kvs[len(kvs) // 2]
        # h applied to the experiment at dt/2 (as `e` is h applied at dt): the gains of a
        # damping target are then the ones tuned for `e` (tuned_gains' cache), not tuned
        # again from them (the same gains, ~1 s)
        _, hs, _ = _summaries(exp.with_dt(exp.dt / 2), h, [kv0], 1, None, executor, shared)
        half = hs[0]
    if mid is None:
        return _failed(base, "co-simulation failed at the tuned K_v: " + errors[len(sums) // 2],
                       t0)
    obs = evaluate(sums, half, noise)
    v = verdict(obs)
    if any(errors):
        v += "; failed: " + "; ".join(x for x in errors if x)
    row = {**base, **obs, "verdict": v, "errors": [x for x in errors if x],
           "dt_half_run": half is not None,
           "amplitude_by_kv": {line_key(ax, "peaks", f): [None if s is None else
                                                          s[line_key(ax, "peaks", f)]
                                                          for s in sums]
                               for ax in "xy" for f in mid["lines_hz"]},
           "f_t_hz": mid["f_t"],  # of the run at the tuned K_v (summarize: spindle angle)
           "wall_s": time.perf_counter() - t0}
    row["_spectra"] = mid["spectra"]
    return row


def _failed(base: dict, why: str, t0: float) -> dict:
    none = {"x": None, "y": None}
    return {**base, "line_above_floor": none, "line_hz": none, "falls_with_kv": none,
            "ft_rises_with_kv": none, "stays_at_dt_half": none, "verdict": why,
            "errors": [why], "wall_s": time.perf_counter() - t0}


#: When the submitting thread's hypothesis started (``t0``, :func:`time.perf_counter`).
_STEP = threading.local()


class _LaterStepsFirst(cf.Executor):
    """Runs the co-simulations of the study on ``pool``, at most ``slots`` at a time, those of
    the hypothesis that has run longest first: a task's priority is the time its thread's
    hypothesis has taken when it is submitted (since :data:`_STEP` ``.t0``; 0 without). The
    search and dt/2 runs of a hypothesis wait for its runs before them, and a damping target
    for its tuning: first come, first served would queue each step behind every
    hypothesis' first runs, and the longest chain would end the study alone on one core.
    Ties go in the order submitted. Which run goes first changes the time only: each run is
    the same wherever and whenever it runs."""

    def __init__(self, pool: cf.Executor, slots: int):
        self._pool, self._slots = pool, max(1, slots)
        self._queue: list = []
        self._order = itertools.count()
        self._busy = 0
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._feed, daemon=True)
        self._thread.start()

    def submit(self, fn, /, *args, **kwargs):
        fut = cf.Future()
        with self._cond:
            t0 = getattr(_STEP, "t0", None)
            taken = 0.0 if t0 is None else time.perf_counter() - t0
            heapq.heappush(self._queue, (-taken, next(self._order), fut, fn, args, kwargs))
            self._cond.notify_all()
        return fut

    def _feed(self) -> None:
        while True:
            with self._cond:
                while not self._closed and not (self._queue and self._busy < self._slots):
                    self._cond.wait()
                if self._closed:
                    for *_, fut, _fn, _a, _k in self._queue:
                        fut.cancel()
                    return
                _, _, fut, fn, args, kwargs = heapq.heappop(self._queue)
                if not fut.set_running_or_notify_cancel():
                    continue
                self._busy += 1
            try:
                inner = self._pool.submit(fn, *args, **kwargs)
            except BaseException as e:  # noqa: BLE001 - e.g. the pool is broken: the run's
                fut.set_exception(e)    # error, reported by sweep
                with self._cond:
                    self._busy -= 1
                continue
            inner.add_done_callback(functools.partial(self._done, fut))

    def _done(self, fut, inner) -> None:
        with self._cond:
            self._busy -= 1
            self._cond.notify_all()
        if inner.cancelled():
            fut.cancel()
        elif inner.exception() is not None:
            fut.set_exception(inner.exception())
        else:
            fut.set_result(inner.result())

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join()


def run_study(exp: Experiment, *, quick: bool = False, hypotheses=None, max_workers=None,
              progress=None, noise: dict | None = None, executor=None,
              shared: dict | None = None) -> list[dict]:
    """Run every hypothesis at its plausible values and, where it gives no line, search the
    multiple of the plausible values that would be needed (:data:`ESCALATION`, at the tuned
    K_v; the first multiple with a line is then evaluated fully).

    ``quick``: 1.5 s of section A, no escalation, no dt/2 runs (a smoke run).
    ``noise``: the measured trend noise per ``(axis, k)`` (:func:`evaluate`).
    ``executor``: where the co-simulations run; default one process pool of ``max_workers``
    for the whole study (1: this process, one run after the other). With a pool, the
    hypotheses are followed concurrently (one thread each submits its runs to the pool), so
    the single runs of the search and of dt/2 fill the cores; every row is the same as in
    this process, in the same order.
    ``shared``: summaries of runs made elsewhere, by :func:`run_key` (the reproduction's K_v
    and dt/2 variants are the clean model's runs); they are not run again.
    Rows carry ``_spectra`` (envelope spectra at the tuned K_v) for the figures.
    """
    import multiprocessing as mp

    from ..sweeps import _quiet_sigint, default_start_method

    hyps = hypotheses if hypotheses is not None else default_hypotheses()
    workers = max_workers if max_workers is not None else (os.cpu_count() or 1)
    if executor is not None or workers <= 1:
        if executor is None:
            return [r for h in hyps for r in _study_hypothesis(exp, h, quick, 1, progress,
                                                               noise, None, shared)]
        pool, own = executor, False
    else:
        pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_quiet_sigint,
                                      mp_context=mp.get_context(default_start_method()))
        own = True
        # start the workers from this thread, before the hypotheses' threads exist (a fork
        # pool launches all of them at its first task)
        pool.submit(int).result()
    queue = _LaterStepsFirst(pool, workers) if own else pool
    try:
        with cf.ThreadPoolExecutor(max_workers=len(hyps) or 1) as threads:
            parts = list(threads.map(lambda h: _study_hypothesis(
                exp, h, quick, None, progress, noise, queue, shared), hyps))
    finally:
        if own:
            queue.shutdown()
            pool.shutdown(wait=True, cancel_futures=True)
    return [r for p in parts for r in p]


def _study_hypothesis(exp, h: Hypothesis, quick, max_workers, progress, noise,
                      executor, shared=None) -> list[dict]:
    """The rows of one hypothesis: at its plausible values and, without a line, at the first
    multiple of :data:`ESCALATION` that gives one."""
    from ..tuning import TuningError

    say = progress or (lambda *_: None)
    _STEP.t0 = time.perf_counter()  # this thread's hypothesis starts (_LaterStepsFirst)
    kv0 = exp.axes["x"].gains.kv
    kvs = [kv0 * f for f in KV_FACTORS]
    window = 1.5 if quick else None
    say(f"  hypothesis: {h.name}")
    row = study_one(exp, h, kvs, dt_half=not quick, max_workers=max_workers,
                    window=window, noise=noise, executor=executor, shared=shared)
    rows = [row]
    if quick or h.scale is None or row["verdict"] != "no line":
        return rows  # a line at plausible values is judged as it is, not scaled
    needed = None
    for m in ESCALATION:
        hm = h.scale(m)
        try:
            _, s, _ = _summaries(exp, hm, [kv0], 1, window, executor)
        except (TuningError, ParameterError) as err:  # beyond the model's bounds
            row["needed"] = f"no line below {m:g} x the plausible values ({err})"
            break
        if _has_line(s[0]):
            needed, found = hm, s[0]
            break
    if needed is None:
        row.setdefault("needed", f"no line up to {ESCALATION[-1]:g} x the plausible values")
        return rows
    say(f"  hypothesis: {needed.name} (needed for a line)")
    # its run at the tuned K_v is the search's run that found the line: not made again
    r2 = study_one(exp, needed, kvs, dt_half=True, max_workers=max_workers, window=window,
                   noise=noise, executor=executor, known={kv0: found})
    row["needed"] = f"a line from {needed.multiple:g} x the plausible values"
    return rows + [r2]


def public(rows: list[dict]) -> list[dict]:
    """The rows without the spectra (for ``report.json``)."""
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]


def _short(v) -> str:
    """Compact text of a parameter value (floats to 4 significant digits)."""
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_short(x)}" for k, x in v.items()) + "}"
    return str(v)


def _fmt_axes(d: dict, fmt) -> str:
    return " / ".join("-" if d[ax] is None else fmt(d[ax]) for ax in "xy")


#: Columns of the study's table.
COLUMNS = ("hypothesis", "parameters", "plausible?", "(a) line/floor X / Y",
           "(b) falls with K_v", "(c) f_t rises", "(d) stays at dt/2", "verdict")


def table_rows(rows: list[dict]) -> list[dict]:
    """One dict per hypothesis with the :data:`COLUMNS` as text (per axis ``X / Y``)."""
    yn = {True: "yes", False: "no"}
    out = []
    for r in rows:
        params = ", ".join(f"{k}={_short(v)}" for k, v in r["parameters"].items()
                           if k != "tuned") or "-"
        if len(params) > 160:
            params = params[:157] + "..."
        if "tuned" in r["parameters"]:
            t = r["parameters"]["tuned"]
            params = ("PM speed/position " + ", ".join(
                f"{ax.upper()} {t[ax]['speed_pm_deg']:.0f}/{t[ax]['position_pm_deg']:.0f} deg"
                for ax in "xy") + "; " + params)
        plaus = yn[r["plausible"]] + ("" if r["plausible"]
                                      else " ({:g} x)".format(r["multiple_of_plausible"]))
        out.append(dict(zip(COLUMNS, (
            r["name"], params, plaus,
            _fmt_axes(r["line_above_floor"], lambda v: f"{v:.1f}"),
            _fmt_axes(r["falls_with_kv"], yn.get), _fmt_axes(r["ft_rises_with_kv"], yn.get),
            _fmt_axes(r["stays_at_dt_half"], yn.get),
            r["verdict"] + (f"; {r['needed']}" if "needed" in r else "")), strict=True)))
    return out


def markdown_table(rows: list[dict]) -> str:
    """The study's table in Markdown (:func:`table_rows`)."""
    out = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for t in table_rows(rows):
        out.append("| " + " | ".join(str(t[c]).replace("|", "\\|") for c in COLUMNS) + " |")
    return "\n".join(out)


def criteria() -> str:
    """The study's method and thresholds in one paragraph (for the report and notebook)."""
    return (
        "Each hypothesis is a set of the models of cascade_tune.disturbances (and the "
        "cutter's runout) at the upper end of its plausible range (plausible = yes) or at the "
        "multiple of it that a line needs (for the tuned resonance the multiple divides the "
        f"damping {PLAUSIBLE_MIN_DAMPING:g}); co-simulated at K_v = "
        + " / ".join(f"{f:g}" for f in KV_FACTORS) + " x the tuned value, envelope spectrum "
        f"(one knot per carrier period) of section A. (a) ratio of the line within "
        f"{paper.MOTOR_RESONANCE_HZ} +- {TOL_HZ:g} Hz to the local floor (median within "
        f"+-{FLOOR_HALF_WIDTH_HZ:g} Hz outside +-{FLOOR_EXCLUDE_HZ:g} Hz), a line from "
        f">= {LINE_FLOOR_RATIO:g}; (b) its amplitude falls, (c) the f_t and 2 f_t lines "
        f"rise with K_v, beyond the noise of the same line that the Fig. 9 rows measure (at "
        f"least {TREND_MIN_CHANGE:.1%}); (d) the line "
        f"stays within {DT_SHIFT_TOL_HZ:g} Hz at dt/2. '-': no line to judge or not run.")


def conclusion(rows: list[dict]) -> str:
    """One sentence: which plausible hypotheses explain all observations, if any."""
    ok = [r["name"] for r in rows if r["plausible"] and r["verdict"].startswith("explains all")]
    if ok:
        return "plausible hypotheses that explain all observations: " + "; ".join(ok)
    return ("no plausible hypothesis explains all observations (a line at 19.4 +- 1 Hz at "
            f">= {LINE_FLOOR_RATIO:g} x the local floor that falls with K_v while the f_t "
            "lines rise and stays at dt/2)")


def best(rows: list[dict], n: int = 2) -> list[dict]:
    """The ``n`` hypotheses closest to a 19.4 Hz line (largest line/floor ratio on either
    axis; without a line, the largest envelope amplitude at 19.4 Hz), one per hypothesis
    (plausible or scaled), the clean model and failed runs aside."""
    def key(r):
        ratios = [v for v in r["line_above_floor"].values() if v is not None]
        amp = max(r["amplitude_by_kv"][line_key(ax, "peaks", paper.MOTOR_RESONANCE_HZ)]
                  [len(r["kv"]) // 2] or 0.0 for ax in "xy")
        return (max(ratios) if ratios else 0.0, amp)

    out, seen = [], set()
    for r in sorted((r for r in rows if r["parameters"] and "_spectra" in r), key=key,
                    reverse=True):
        base = r["name"].rsplit(" x", 1)[0] if r["multiple_of_plausible"] != 1 else r["name"]
        if base not in seen:
            seen.add(base)
            out.append(r)
    return out[:n]


def plot_best(rows: list[dict], n: int = 2, fmax: float = 150.0):
    """Envelope spectra (section A, tuned K_v) of the clean model and the ``n`` best
    hypotheses (:func:`best`), axis X above Y, log amplitude, the 19.4 +- 1 Hz band, f_t and
    2 f_t marked (the tooth passing frequency of the runs, ``f_t_hz``, not the paper's)."""
    import matplotlib.pyplot as plt

    clean = next((r for r in rows if not r["parameters"]), None)
    chosen = ([clean] if clean else []) + best(rows, n)
    fig, axes = plt.subplots(2, 1, figsize=(11, 8.5), sharex=True, layout="constrained")
    f0 = paper.MOTOR_RESONANCE_HZ
    f_t = next((r["f_t_hz"] for r in chosen if r.get("f_t_hz")), None)
    for a, ax in zip(axes, "xy", strict=True):
        for r in chosen:
            sp = r["_spectra"][f"{ax}.peaks"]
            f, amp = np.asarray(sp["f"]), np.asarray(sp["a"])
            keep = (f > 0) & (f <= fmax)
            ratio = r["line_above_floor"][ax]
            tag = "no local max. at 19.4 Hz" if ratio is None else f"19.4 Hz: {ratio:.1f} x floor"
            a.semilogy(f[keep], amp[keep], lw=1.0, label=f"{r['name']} ({tag})")
        a.axvspan(f0 - TOL_HZ, f0 + TOL_HZ, color="tab:red", alpha=0.15,
                  label=f"{f0} +- {TOL_HZ:g} Hz (paper's motor resonance)")
        for k, ls in ((1, "--"), (2, ":")) if f_t else ():
            a.axvline(k * f_t, color="0.3", ls=ls, lw=0.8,
                      label=f"{k} f_t = {k * f_t:.2f} Hz" if k > 1 else f"f_t = {f_t:.2f} Hz")
        a.set_ylabel("envelope amplitude / (m/s²)")
        a.set_title(f"axis {ax.upper()}: envelope spectrum of the table acceleration, "
                    "section A, tuned K_v", fontsize=10)
        a.grid(True, which="both", alpha=0.3)
        # below the panel, in columns: the spectra keep the figure's width
        a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.04 if ax == "x"
                                                                 else -0.14), ncol=2)
    axes[-1].set_xlabel("frequency f / Hz")
    axes[-1].set_xlim(0, fmax)
    return fig
