"""The entry cut of the compiled engine in one sweep: the tool's disc along the path.

Before the drives start, the tool runs on the ideal path with the material already engaged.
Cutting that entry tooth by tooth costs as much per step as the co-simulated window.
Instead, up to two spindle revolutions before the drives start, the tool's disc (radius
``R``: the largest tooth radius) is swept along the path at once. This is what the shapely
engine does too (:meth:`cascade_tune.process.MillingProcess.precut`): the union of the tooth
sweeps differs from the disc sweep only by the feed marks behind the tool (depth
``f_z^2 / (8 R)``) and by the crescent that the next teeth remove within a revolution, so the
per-step cut of the last two revolutions restores the surface the teeth meet.

Geometry. The path is a polyline of the samples. Runs of samples within :data:`CHORD_TOL`
of their chord become one chord, and the disc swept along a chord is a capsule (the Minkowski
sum of the segment and the disc): convex, so every dexel line meets it in one interval,
found exactly from its two end discs and its middle rectangle, and subtracted
(:func:`._stock.cut_line`). Exact on lines; on an arc of path radius ``rho`` each chord is
``sqrt(8 rho CHORD_TOL)`` long and stays within ``CHORD_TOL`` of the arc.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ._stock import cut_line

__all__ = ["sweep_disc", "chord_points", "precut_range", "precut_end", "CHORD_TOL",
           "PRECUT_REVOLUTIONS"]

#: Largest distance of a path sample from the chord that replaces it, m (1 nm: far below any
#: chip thickness; the shapely engine's pre-cut simplifies its path to the same tolerance).
CHORD_TOL = 1e-9


@njit(cache=True)
def _off_chord(x, y, a, b, tol):
    """Does a sample between ``a`` and ``b`` lie farther than ``tol`` from the chord a-b?"""
    dx = x[b] - x[a]
    dy = y[b] - y[a]
    L = math.hypot(dx, dy)
    for k in range(a + 1, b):
        ex = x[k] - x[a]
        ey = y[k] - y[a]
        if L > 0.0:
            t = (ex * dx + ey * dy) / (L * L)
            if t < 0.0 or t > 1.0:
                return True
            d = abs(ex * dy - ey * dx) / L
        else:
            d = math.hypot(ex, ey)
        if d > tol:
            return True
    return False


@njit(cache=True)
def chord_points(x, y, k0, k1, tol):
    """Indices of the samples ``k0 .. k1 - 1`` that the chords join: the first, then greedily
    the farthest sample whose chord keeps every sample in between within ``tol`` (found by
    doubling the step, then bisection), down to the last."""
    out = np.empty(k1 - k0, dtype=np.int64)
    m = 0
    a = k0
    out[m] = a
    m += 1
    last = k1 - 1
    while a < last:
        step = 1
        while a + 2 * step <= last and not _off_chord(x, y, a, a + 2 * step, tol):
            step *= 2
        lo = a + step  # a chord that holds
        hi = min(a + 2 * step, last + 1)  # the first that fails (or past the end)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if _off_chord(x, y, a, mid, tol):
                hi = mid
            else:
                lo = mid
        a = lo
        out[m] = a
        m += 1
    return out[:m]


@njit(cache=True, inline="always")
def _span(c_lo, c_hi, lo, hi):
    """The u-range where ``lo <= c_lo + c_hi u <= hi`` as (u0, u1); empty: u0 > u1."""
    if c_hi == 0.0:
        if lo <= c_lo <= hi:
            return -math.inf, math.inf
        return math.inf, -math.inf
    u0 = (lo - c_lo) / c_hi
    u1 = (hi - c_lo) / c_hi
    return (u0, u1) if u0 <= u1 else (u1, u0)


@njit(cache=True)
def _capsule_family(iv, cnt, lay, fam, nl, v0, s, ph, cap, au, av, bu, bv, R):
    """Subtract the capsule of radius ``R`` about the segment (au, av)-(bu, bv) (family
    coordinates: u along the lines, v across) from every line of one family. False on
    capacity overflow."""
    i0 = int(math.ceil((min(av, bv) - R - v0) / s - ph))
    i1 = int(math.floor((max(av, bv) + R - v0) / s - ph))
    if i0 < 0:
        i0 = 0
    if i1 > nl - 1:
        i1 = nl - 1
    du = bu - au
    dv = bv - av
    L = math.hypot(du, dv)
    for i in range(i0, i1 + 1):
        if cnt[lay, fam, i] == 0:
            continue
        v = v0 + (i + ph) * s
        lo = math.inf
        hi = -math.inf
        for cu, cv in ((au, av), (bu, bv)):  # the end discs
            w = R * R - (v - cv) * (v - cv)
            if w > 0.0:
                c = math.sqrt(w)
                lo = min(lo, cu - c)
                hi = max(hi, cu + c)
        if L > 0.0:  # the rectangle: |n.(p - a)| <= R, 0 <= d.(p - a) <= L^2, p = (u, v)
            r0, r1 = _span(du * (v - av) / L + dv * au / L, -dv / L, -R, R)
            t0, t1 = _span(dv * (v - av) - du * au, du, 0.0, L * L)
            u0 = max(r0, t0)
            u1 = min(r1, t1)
            if u0 < u1:
                lo = min(lo, u0)
                hi = max(hi, u1)
        if hi <= lo:
            continue
        if not cut_line(iv, cnt, lay, fam, i, lo, hi, cap):
            return False
    return True


@njit(cache=True)
def sweep_disc(iv, cnt, gp, zb, zt, ap_fixed, x, y, z, k0, k1, R, tol):
    """Remove the disc of radius ``R`` swept along the samples ``k0 .. k1 - 1`` of the path
    ``x, y`` (tool at the constant height ``z[k0]``) from every layer the tool reaches
    (2-D stock, ``ap_fixed > 0``: its one layer; 2.5-D: the layers above the tool's lowest
    point). Returns False on capacity overflow."""
    cap = int(gp[6])
    s = gp[2]
    ph = gp[5]
    pts = chord_points(x, y, k0, k1, tol)
    for lay in range(zb.size):
        if ap_fixed <= 0.0 and z[k0] >= zt[lay]:
            continue
        for q in range(max(pts.size - 1, 1)):
            a = pts[q]
            b = pts[q + 1] if pts.size > 1 else a
            for fam in range(2):  # a loop index, not a literal: one compile of the callee
                u_a, v_a, u_b, v_b = ((x[a], y[a], x[b], y[b]) if fam == 0 else
                                      (y[a], x[a], y[b], x[b]))
                if not _capsule_family(iv, cnt, lay, fam, int(gp[3 + fam]), gp[1 - fam], s,
                                       ph, cap, u_a, v_a, u_b, v_b, R):
                    return False
    return True


#: Spindle revolutions before the drives start that are cut step by step after a pre-cut (by
#: both engines): the teeth restore the surface the disc sweep leaves within one.
PRECUT_REVOLUTIONS = 2


def precut_end(spindle_speed, k_cut: int, dt: float) -> int:
    """The sample :data:`PRECUT_REVOLUTIONS` spindle revolutions (at the fastest speed before
    ``k_cut``) before ``k_cut``, where a pre-cut ends; 0 where none applies (no revolution
    before ``k_cut``, or the spindle stands)."""
    if k_cut < 2:
        return 0
    w = float(np.max(spindle_speed[:k_cut]))
    if not w > 0:
        return 0
    k_b = k_cut - int(math.ceil(PRECUT_REVOLUTIONS * 2 * math.pi / w / dt))
    return k_b if k_b >= 2 else 0


def precut_range(mode, z, spindle_speed, k_cut: int, dt: float) -> tuple[int, int]:
    """The samples ``(k_a, k_b)`` whose cut :func:`sweep_disc` replaces: up to
    :func:`precut_end`, back to the last rapid, stopped spindle or change of Z (those the
    per-step cut checks: a rapid or a plunge into the material is an error naming the G-code
    line). ``(0, 0)`` when nothing is left to sweep."""
    k_b = precut_end(spindle_speed, k_cut, dt)
    if k_b == 0:
        return 0, 0
    bad = np.asarray(mode[:k_b]) != 0
    bad[1:] |= np.asarray(z[1:k_b]) != np.asarray(z[:k_b - 1])
    idx = np.flatnonzero(bad)
    k_a = int(idx[-1]) + 1 if idx.size else 0
    return (k_a, k_b) if k_b - k_a >= 2 else (0, 0)
