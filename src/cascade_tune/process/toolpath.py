"""Program -> time-discrete set-points: the paper's matrix and the fixed-step version.

Ju et al. (2022), Sect. 3.2: "The file in G-Code format is firstly interpreted into a matrix
with discrete time steps, the coordinate points of the set toolpath, the spindle speed, the
feed rate and a logical value of the cutting state. The time steps are variable and are
adjusted to divide the designed tool path into an integer number of time steps."

Two generators share one motion plan:

:func:`paper_setpoints` -- **the paper's variable-step matrix**. Every segment ``k`` of
    duration ``T_k`` is split into ``n_k = max(1, round(T_k / dt))`` equal steps of
    ``T_k / n_k`` (close to ``dt``, never exactly between segments), so each segment ends
    exactly on a sample. With the paper's constant-feed profile the samples are equally
    spaced along the segment; the spindle angle advances by ``omega * T_k / n_k`` per step
    (this is how "both the rotational speed and the feed rate are taken into account").

:func:`fixed_step_setpoints` -- the same motion sampled at exactly ``t_k = k * dt``: what the
    fixed-step co-simulation (dt = 0.1 ms) and :func:`~cascade_tune.process.simulate_process`
    use. Segment ends fall between samples.

Feed profiles (``profile=``):

``"constant"`` (default, the paper's)
    The programmed feed from the first to the last point of every segment; the velocity
    jumps at segment junctions (and at the start and end).
``"trapezoid"``
    Acceleration-limited (``a_max``): a time-optimal trapezoidal speed profile along the
    path with look-ahead over the whole program (forward/backward pass, e.g. Biagiotti &
    Melchiorri, *Trajectory Planning for Automatic Machines and Robots*, 2008, ch. 3 & 9).
    Junctions whose tangents differ by less than ``corner_deg`` are passed at the lower of
    the two feeds (so section B of the paper starts at 199 mm/min), sharper corners and
    rapid <-> feed changes are exact stops; arcs are limited to ``sqrt(a_max r)``.
``"jerk"``
    The trapezoid filtered by a moving average of length ``T_j = 2 a_max / j_max`` (FIR
    jerk limitation, Biagiotti & Melchiorri sect. 4.6): ``s_f(t) = (1/T_j)
    int_{t-T_j}^{t} s``. The filter turns an acceleration jump ``Delta a`` into the jerk
    ``Delta a / T_j``; the largest jump of a trapezoid is a reversal, ``2 a_max``, hence the
    factor 2: acceleration <= a_max, jerk <= j_max, the path is unchanged. A dwell
    of ``T_j`` is inserted at every exact stop so corners are still reached at rest; at a
    tangent feed reduction the lower feed is reached up to ``T_j/2`` after the junction.

Rapid moves (G0) travel at ``rapid_rate`` (default 0.6 m/s = 36 m/min, the rapid traverse of
a DNM 500 class machine, assumed). Units: s, m, m/s, rad/s, rad.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .gcode import Program

__all__ = ["SetPoints", "SegmentSpan", "paper_setpoints", "fixed_step_setpoints", "PROFILES"]

PROFILES = ("constant", "trapezoid", "jerk")
_MAX_SAMPLES = 50_000_000


@dataclass(frozen=True)
class SegmentSpan:
    """Bookkeeping of one program segment in a :class:`SetPoints` series.

    Samples ``start+1 .. stop`` (inclusive) are the steps driven by this segment; the sample
    ``start`` is where it begins (the previous segment's last sample). ``line`` is the 1-based
    source line and ``n`` its ``N`` number (or None).
    """

    index: int
    kind: str
    line: int
    n: int | None
    start: int
    stop: int
    t_start: float
    t_end: float

    @property
    def samples(self) -> slice:
        """Slice of the samples driven by this segment (``start+1 .. stop``)."""
        return slice(self.start + 1, self.stop + 1)


@dataclass(frozen=True, eq=False)
class SetPoints:
    """Time series of set-points (SI). Arrays have one entry per sample.

    Attributes
    ----------
    t : (n,) s
    x, y, z : (n,) m -- TCP set-point
    vx, vy, vz : (n,) m/s -- velocity set-point (for velocity feed-forward)
    feed : (n,) m/s -- path speed set-point (programmed feed under the chosen profile)
    spindle_speed : (n,) rad/s -- magnitude
    spindle_dir : (n,) int8 -- +1 M4 (CCW seen from +Z), -1 M3 (CW), 0 stopped
    psi : (n,) rad -- spindle angle, CCW about +Z, psi[0] = psi0
    cutting : (n,) bool -- feed move (G1/G2/G3) with the spindle turning: the paper's
        "logical value of the cutting state" (programmed; actual engagement is geometry)
    segment : (n,) int32 -- index of the program segment driving the step into the sample
        (left-continuous: a sample on a junction belongs to the segment that ends there;
        sample 0 belongs to segment 0)
    spans : tuple of SegmentSpan -- per-segment sample ranges, lines and N numbers
    dt : float -- nominal step
    variable_step : bool -- True for :func:`paper_setpoints`
    profile : str
    program : Program
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vz: np.ndarray
    feed: np.ndarray
    spindle_speed: np.ndarray
    spindle_dir: np.ndarray
    psi: np.ndarray
    cutting: np.ndarray
    segment: np.ndarray
    spans: tuple[SegmentSpan, ...]
    dt: float
    variable_step: bool
    profile: str
    program: Program

    def __repr__(self) -> str:
        t = self.t
        span = f"t {t[0]:.4g}..{t[-1]:.4g} s" if len(t) else "empty"
        step = "variable step" if self.variable_step else f"dt {self.dt * 1e3:g} ms"
        return (f"SetPoints({len(t)} samples, {span}, {step}, {len(self.spans)} segments, "
                f"profile {self.profile!r})")

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Time of the last sample, s."""
        return float(self.t[-1])

    def matrix(self) -> np.ndarray:
        """The paper's matrix (Sect. 3.2), shape (n, 6), SI columns:
        ``t [s], x [m], y [m], spindle speed [rad/s], feed [m/s], cutting [0/1]``."""
        return np.column_stack([self.t, self.x, self.y, self.spindle_speed, self.feed,
                                self.cutting.astype(float)])

    def spans_of_n(self, n: int) -> list[SegmentSpan]:
        """The spans programmed on line ``N<n>``."""
        return [s for s in self.spans if s.n == n]

    def samples_of_n(self, n: int) -> slice:
        """Samples driven by the segment(s) of line ``N<n>`` (consecutive), as a slice."""
        sp = self.spans_of_n(n)
        if not sp:
            raise KeyError(f"no motion programmed on N{n}")
        return slice(sp[0].start + 1, sp[-1].stop + 1)

    def duration_of_n(self, n: int) -> float:
        """Programmed duration of the motion on line ``N<n>``, s."""
        sp = self.spans_of_n(n)
        if not sp:
            raise KeyError(f"no motion programmed on N{n}")
        return float(sum(s.t_end - s.t_start for s in sp))

    def span_of_sample(self, i: int) -> SegmentSpan:
        """The span (segment, line, N) of sample ``i``."""
        return self.spans[int(self.segment[i])]

    def slice(self, start: int, stop: int) -> SetPoints:
        """Samples ``start:stop`` as a new series (times kept; spans clipped and shifted)."""
        n = len(self)
        start, stop, _ = slice(start, stop).indices(n)
        if stop - start < 1:
            raise ValueError("empty slice")
        arrays = {k: getattr(self, k)[start:stop] for k in (
            "t", "x", "y", "z", "vx", "vy", "vz", "feed", "spindle_speed", "spindle_dir",
            "psi", "cutting", "segment")}
        m = stop - start - 1
        spans = tuple(dataclasses.replace(s, start=min(max(s.start - start, 0), m),
                                          stop=min(max(s.stop - start, 0), m))
                      for s in self.spans)
        return dataclasses.replace(self, **arrays, spans=spans)


# --------------------------------------------------------------------------------------
# motion plan
# --------------------------------------------------------------------------------------


@dataclass
class _Plan:
    lengths: np.ndarray  # (m,)
    s_start: np.ndarray  # (m+1,) cumulative arc length at segment starts
    ph_t0: np.ndarray  # phases: start time
    ph_s0: np.ndarray  # arc length at phase start
    ph_v0: np.ndarray
    ph_a: np.ndarray
    ph_dur: np.ndarray  # phase durations (the last phase holds the end point: inf)
    ph_S0: np.ndarray  # integral of s up to the phase start (for the FIR filter)
    t_total: float
    T_j: float  # 0 unless profile "jerk"
    seg_t0: np.ndarray  # (m+1,) time at which segment k starts (last entry: end time)

    def s_raw(self, t):
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.ph_t0, t, side="right") - 1, 0, self.ph_t0.size - 1)
        tau = np.clip(t - self.ph_t0[i], 0.0, self.ph_dur[i])
        s = self.ph_s0[i] + self.ph_v0[i] * tau + 0.5 * self.ph_a[i] * tau**2
        s = np.where(t <= 0.0, 0.0, s)
        return np.clip(s, 0.0, self.s_start[-1])

    def S_raw(self, t):
        """Integral of s from 0 to t (s = 0 before 0, constant after the end)."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.ph_t0, t, side="right") - 1, 0, self.ph_t0.size - 1)
        tau = np.maximum(t - self.ph_t0[i], 0.0)
        S = (self.ph_S0[i] + self.ph_s0[i] * tau + 0.5 * self.ph_v0[i] * tau**2
             + self.ph_a[i] * tau**3 / 6.0)
        return np.where(t <= 0.0, 0.0, S)

    def v_raw(self, t, left: bool = True):
        t = np.asarray(t, dtype=float)
        side = "left" if left else "right"
        i = np.clip(np.searchsorted(self.ph_t0, t, side=side) - 1, 0, self.ph_t0.size - 1)
        tau = np.clip(t - self.ph_t0[i], 0.0, self.ph_dur[i])
        v = self.ph_v0[i] + self.ph_a[i] * tau
        return np.where(t <= 0.0, 0.0, v)

    def s(self, t):
        if self.T_j <= 0:
            return self.s_raw(t)
        t = np.asarray(t, dtype=float)
        return np.clip((self.S_raw(t) - self.S_raw(t - self.T_j)) / self.T_j, 0.0,
                       self.s_start[-1])

    def v(self, t, left: bool = True):
        if self.T_j <= 0:
            return self.v_raw(t, left)
        t = np.asarray(t, dtype=float)
        return (self.s_raw(t) - self.s_raw(t - self.T_j)) / self.T_j

    def time_of_s(self, s_target):
        """Smallest time with s(t) >= s_target (bisection, s is monotone)."""
        s_target = np.asarray(s_target, dtype=float)
        lo = np.zeros_like(s_target)
        hi = np.full_like(s_target, self.t_total)
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            ok = self.s(mid) >= s_target - 1e-15
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid)
        return hi


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _plan(program: Program, rapid_rate: float, profile: str, a_max: float | None,
          j_max: float | None, corner_deg: float) -> _Plan:
    segs = program.segments
    if not segs:
        raise ValueError(f"{program.source}: the program has no motion")
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {PROFILES}, got {profile!r}")
    if not rapid_rate > 0:
        raise ValueError(f"rapid_rate must be > 0 m/s, got {rapid_rate!r}")
    m = len(segs)
    L = np.array([s.length for s in segs])
    vmax = np.array([s.feed if s.is_feed else rapid_rate for s in segs])
    for s, v in zip(segs, vmax, strict=True):
        if not v > 0:
            raise ValueError(f"{program.source}:{s.line}: feed move with zero feed rate")
    s_start = np.concatenate([[0.0], np.cumsum(L)])
    phases: list[tuple[float, float, float]] = []  # (duration, v0, a)
    seg_first_phase = np.zeros(m + 1, dtype=int)
    T_j = 0.0
    if profile == "constant":
        for k in range(m):
            seg_first_phase[k] = len(phases)
            phases.append((L[k] / vmax[k], vmax[k], 0.0))
        seg_first_phase[m] = len(phases)
    else:
        if a_max is None or not a_max > 0:
            raise ValueError(f"profile {profile!r} needs a_max > 0 (m/s^2)")
        if profile == "jerk":
            if j_max is None or not j_max > 0:
                raise ValueError("profile 'jerk' needs j_max > 0 (m/s^3)")
            T_j = 2.0 * a_max / j_max
        a = a_max
        for k, s in enumerate(segs):
            if s.kind == "arc":
                r = min(s.radius_start, s.radius_end)
                vmax[k] = min(vmax[k], math.sqrt(a * r))
        vj = np.zeros(m + 1)
        cos_tol = math.cos(math.radians(corner_deg))
        for k in range(1, m):
            s0, s1 = segs[k - 1], segs[k]
            if s0.is_feed != s1.is_feed:
                continue
            t0 = _unit(s0.derivative(np.array([1.0]))[0])
            t1 = _unit(s1.derivative(np.array([0.0]))[0])
            if float(np.dot(t0, t1)) >= cos_tol:
                vj[k] = min(vmax[k - 1], vmax[k])
        vb = vj.copy()
        for k in range(1, m + 1):
            vb[k] = min(vb[k], math.sqrt(vb[k - 1] ** 2 + 2 * a * L[k - 1]))
        for k in range(m - 1, -1, -1):
            vb[k] = min(vb[k], math.sqrt(vb[k + 1] ** 2 + 2 * a * L[k]))
        for k in range(m):
            seg_first_phase[k] = len(phases)
            v0, v1, vm = vb[k], vb[k + 1], vmax[k]
            vp = min(vm, math.sqrt(max(0.0, (2 * a * L[k] + v0**2 + v1**2) / 2)))
            vp = max(vp, v0, v1)
            d_acc = (vp**2 - v0**2) / (2 * a)
            d_dec = (vp**2 - v1**2) / (2 * a)
            d_cru = max(0.0, L[k] - d_acc - d_dec)
            if vp > v0:
                phases.append(((vp - v0) / a, v0, a))
            if d_cru > 0:
                phases.append((d_cru / vp, vp, 0.0))
            if vp > v1:
                phases.append(((vp - v1) / a, vp, -a))
            if T_j > 0 and v1 == 0.0:
                phases.append((T_j, 0.0, 0.0))  # dwell: the FIR filter completes the stop
        seg_first_phase[m] = len(phases)
    dur = np.array([p[0] for p in phases])
    v0 = np.array([p[1] for p in phases])
    acc = np.array([p[2] for p in phases])
    t0 = np.concatenate([[0.0], np.cumsum(dur)])
    ds = v0 * dur + 0.5 * acc * dur**2
    s0 = np.concatenate([[0.0], np.cumsum(ds)])
    # remove the rounding drift of the phase sums: scale to the exact path length
    if s0[-1] > 0:
        scale = s_start[-1] / s0[-1]
        s0 *= scale
        v0 = v0 * scale
        acc = acc * scale
    dS = s0[:-1] * dur + 0.5 * v0 * dur**2 + acc * dur**3 / 6.0
    S0 = np.concatenate([[0.0], np.cumsum(dS)])
    t_total = float(t0[-1])
    # a final phase holds the end point for ever (v = 0, s = L, S grows as L t)
    plan = _Plan(lengths=L, s_start=s_start, ph_t0=t0, ph_s0=s0,
                 ph_v0=np.append(v0, 0.0), ph_a=np.append(acc, 0.0),
                 ph_dur=np.append(dur, np.inf), ph_S0=S0, t_total=t_total, T_j=T_j,
                 seg_t0=t0[seg_first_phase])
    if T_j > 0:
        seg_t0 = plan.time_of_s(s_start)
        seg_t0[0] = 0.0
        seg_t0[-1] = t_total
        plan.seg_t0 = seg_t0
    return plan


# --------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------


def _sample(program: Program, plan: _Plan, t: np.ndarray, seg_of_sample: np.ndarray,
            dt: float, variable: bool, profile: str, psi0: float) -> SetPoints:
    segs = program.segments
    m = len(segs)
    s = plan.s(t)
    v = plan.v(t, left=True)
    # the segment of each sample comes from the time bookkeeping (left-continuous: a sample
    # on a junction belongs to the segment ending there); geometry is evaluated on it
    k = np.clip(seg_of_sample, 0, m - 1)
    pos = np.empty((t.size, 3))
    tan = np.empty((t.size, 3))
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(k)) + 1, [t.size]])
    for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True):
        kk = int(k[b0])
        seg = segs[kk]
        Lk = plan.lengths[kk]
        u = np.clip((s[b0:b1] - plan.s_start[kk]) / Lk, 0.0, 1.0)
        pos[b0:b1] = seg.point(u)
        tan[b0:b1] = seg.derivative(u) / Lk
    vel = tan * v[:, None]
    omega = np.array([sg.spindle_speed for sg in segs])
    sdir = np.array([sg.spindle_dir for sg in segs], dtype=np.int8)
    cutting_seg = np.array([sg.is_feed and sg.spindle_dir != 0 and sg.spindle_speed > 0
                            for sg in segs])
    # spindle angle: integral of dir*omega over the segment time intervals
    seg_t0 = plan.seg_t0
    rate = sdir.astype(float) * omega
    psi_start = psi0 + np.concatenate([[0.0], np.cumsum(rate * np.diff(seg_t0))])
    psi = psi_start[k] + rate[k] * (t - seg_t0[k])
    feed = np.abs(v)
    spans = []
    first = np.searchsorted(k, np.arange(m), side="left")
    last = np.searchsorted(k, np.arange(m), side="right") - 1
    for j, sg in enumerate(segs):
        if last[j] >= first[j]:
            stop = int(last[j])
            start = max(int(first[j]) - 1, 0)
        else:  # a segment shorter than a step in the fixed-step version: no own sample
            start = stop = max(int(first[j]) - 1, 0)
        spans.append(SegmentSpan(j, sg.kind, sg.line, sg.n, start, stop, float(seg_t0[j]),
                                 float(seg_t0[j + 1])))
    return SetPoints(
        t=t, x=pos[:, 0], y=pos[:, 1], z=pos[:, 2], vx=vel[:, 0], vy=vel[:, 1], vz=vel[:, 2],
        feed=feed, spindle_speed=omega[k], spindle_dir=sdir[k], psi=psi,
        cutting=cutting_seg[k], segment=k.astype(np.int32), spans=tuple(spans), dt=dt,
        variable_step=variable, profile=profile, program=program,
    )


def _check(dt, t_total, program):
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if t_total / dt > _MAX_SAMPLES:
        raise ValueError(f"{program.source}: {t_total:.4g} s of motion at dt = {dt:g} s is "
                         f"more than {_MAX_SAMPLES:,} samples")


def paper_setpoints(
    program: Program,
    dt: float = 1e-4,
    *,
    rapid_rate: float = 0.6,
    profile: str = "constant",
    a_max: float | None = 2.0,
    j_max: float | None = 50.0,
    corner_deg: float = 1.0,
    psi0: float = 0.0,
) -> SetPoints:
    """The paper's variable-step set-point matrix (Sect. 3.2).

    Each segment is divided into an integer number ``n_k = max(1, round(T_k/dt))`` of equal
    time steps, so sample times are ``dt``-like but variable, and every segment ends exactly
    on a sample.

    Parameters
    ----------
    program : Program
    dt : float
        Nominal step in s (the paper: 0.1 ms).
    rapid_rate : float
        Speed of G0 moves, m/s.
    profile : {"constant", "trapezoid", "jerk"}
        Feed profile (module docstring); ``"constant"`` is the paper's.
    a_max, j_max : float
        Path acceleration (m/s^2) and jerk (m/s^3) limits of the ``"trapezoid"``/``"jerk"``
        profiles (defaults assumed, typical of a machining centre).
    corner_deg : float
        Junctions with a tangent change below this angle are blended at the lower feed.
    psi0 : float
        Spindle angle at t = 0, rad.

    Returns
    -------
    SetPoints
        ``variable_step = True``; ``spans`` give each segment's samples, line and N number.
    """
    plan = _plan(program, rapid_rate, profile, a_max, j_max, corner_deg)
    _check(dt, plan.t_total, program)
    T = np.diff(plan.seg_t0)
    n = np.maximum(1, np.rint(T / dt)).astype(np.int64)
    t_parts = [np.zeros(1)]
    k_parts = [np.zeros(1, dtype=np.int64)]
    for j in range(len(program.segments)):
        frac = np.arange(1, n[j] + 1) / n[j]
        tj = plan.seg_t0[j] + frac * T[j]
        tj[-1] = plan.seg_t0[j + 1]
        t_parts.append(tj)
        k_parts.append(np.full(n[j], j))
    t = np.concatenate(t_parts)
    k = np.concatenate(k_parts)
    return _sample(program, plan, t, k, dt, True, profile, psi0)


def fixed_step_setpoints(
    program: Program,
    dt: float = 1e-4,
    *,
    rapid_rate: float = 0.6,
    profile: str = "constant",
    a_max: float | None = 2.0,
    j_max: float | None = 50.0,
    corner_deg: float = 1.0,
    psi0: float = 0.0,
) -> SetPoints:
    """The same motion as :func:`paper_setpoints`, sampled at exactly ``t_k = k * dt``.

    The co-simulation runs at this fixed step. The last sample is the first at or after the
    end of the motion (position held at the end point). Parameters as
    :func:`paper_setpoints`; ``variable_step = False``.
    """
    plan = _plan(program, rapid_rate, profile, a_max, j_max, corner_deg)
    _check(dt, plan.t_total, program)
    K = int(math.ceil(plan.t_total / dt - 1e-9))
    t = np.arange(K + 1) * dt
    k = np.searchsorted(plan.seg_t0, t, side="left") - 1
    k = np.clip(k, 0, len(program.segments) - 1)
    return _sample(program, plan, t, k, dt, False, profile, psi0)
