"""Compiled (numba) engagement kernel: the layered stock as a tri-dexel field.

The material of every layer (Z band) is stored as *dexels* (van Hook 1986; Benouamer &
Michelucci 1997 for the tri-dexel form): two families of parallel lines at spacing ``s``,
horizontal lines ``y = y_i`` (family 0, intervals in x) and vertical lines ``x = x_j``
(family 1, intervals in y), each holding the sorted material intervals along it. In the
functions below a family is written in its own coordinates: ``u`` along the lines, ``v``
across them (``(u, v) = (x, y)`` for family 0, ``(y, x)`` for family 1); line ``i`` lies at
``v_i = v0 + (i + phase) s``.

Material removal is exact on every line: the convex sweep polygon of a tooth over a block
(docs/model.md §2.7) cuts one interval out of each line it crosses, and each new end point
keeps the slope of the polygon edge that made it. Between two lines the material is
reconstructed by *trapezoids*: every interval on line ``i`` that overlaps an interval on line
``i + 1`` spans with it the trapezoid of their end points; an interval overlapping none ends
in a triangle reaching half way to the next line. For a straight boundary the trapezoid
edges lie on it; for a curved one of radius ``R`` the chord error is ``s^2 / (8 R sin^2 a)``
at the angle ``a`` between boundary and lines. Where the lines of the two end points of a
side run on edges that meet between the lines (a vertex of a polygon, e.g. an edge-tip
sample, or the crossing of two cuts), the side is the two edges up to their intersection
(:func:`_kink`): the trapezoid's chord would cut that corner by up to ``(s/2) tan(d/2)``
at a turn ``d`` of the boundary.

Chip thickness (docs/model.md §2.8, paper Sect. 3.2): the distance from the edge tip ``E``
back along the ray to the tool centre ``T`` to the first point outside the material, 0 if
``E`` is outside, the ray length if the whole segment is material. The walk uses the family
whose lines are closest to parallel to the ray (the boundary a ray meets, the previous
tooth's edge path, is close to perpendicular to the ray, so it crosses those lines steeply);
it visits the strips between lines that the ray crosses, clips the ray against each strip's
trapezoids and follows the union of the clipped intervals from ``E`` on.

Array layout
------------
iv : float64[L, 2, nl, 4 K]  per layer, family and line, interval ``m`` in ``4 m .. 4 m + 3``:
                             its end points ``a, b`` and the slopes ``du/dv`` of the boundary
                             there (NaN: not known); an end point and its slope share a cache
                             line
cnt : int64[L, 2, nl]        number of intervals per line
gp : float64[8]              ``[x0, y0, s, n0, n1, phase, K, 0]``: origin, spacing, number of
                             lines of each family, phase of the lines, capacity
zb, zt : float64[L]          bottom and top of each layer, m (2-D stock: -inf, +inf)
ap_fixed : float             the 2-D depth of cut a_p (m) of a single unbounded layer, else 0
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import NO_REFCOUNT, njit
from ._kernel import hull_into
from .forces import kienzle_tooth_force
from .tool_kernel import tip_path_convex

__all__ = ["stock_step", "tooth_directions", "remove_fan", "disc_has_material", "point_in_material",
           "line_intervals", "end_block", "run_process", "GP_SIZE",
           "ST_OK", "ST_NOCUT", "ST_PLUNGE", "ST_OVERFLOW"]

GP_SIZE = 8
#: Status codes of the compiled loops.
ST_OK = 0
ST_NOCUT = 4     # the tool engages material in a rapid move or with the spindle stopped
ST_PLUNGE = 5    # the tool centre in the material, or the tool moving down into it
ST_OVERFLOW = 6  # a line holds more intervals than its capacity

_EPS_T = 1e-12  # relative tolerance of the ray parameter at strip borders
#: Removal reaches this multiple of a tooth's largest chip in the block (plus two line
#: spacings) in from the edge path: the chip between two samples exceeds the larger of
#: theirs by far less (its change per step is a fraction of f_z).
DEPTH_MARGIN = 1.5


# ------------------------------------------------------------------------------------
# one line
# ------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _find(iv, lay, fam, i, n, u):
    """Index of the interval of line ``iv[lay, fam, i]`` (n intervals) containing ``u``, else
    -1. (Lines are indexed in place, as in :func:`_subtract`.)"""
    lo = 0
    hi = n - 1
    k = -1
    while lo <= hi:  # last interval with a <= u
        m = (lo + hi) >> 1
        if iv[lay, fam, i, 4 * m] <= u:
            k = m
            lo = m + 1
        else:
            hi = m - 1
    if k >= 0 and u <= iv[lay, fam, i, 4 * k + 1]:
        return k
    return -1


@njit(cache=True, inline="always")
def _overlaps(iv, lay, fam, i, n, lo, hi):
    """Does any interval of line ``iv[lay, fam, i]`` overlap [lo, hi] (open overlap)?"""
    a = 0
    b = n - 1
    k = -1
    while a <= b:  # last interval with start < hi
        m = (a + b) >> 1
        if iv[lay, fam, i, 4 * m] < hi:
            k = m
            a = m + 1
        else:
            b = m - 1
    return k >= 0 and iv[lay, fam, i, 4 * k + 1] > lo


@njit(cache=True, **NO_REFCOUNT)
def _subtract(rows, i, n, lo, hi, cap, g_lo, g_hi):
    """Remove [lo, hi] from the ``n`` sorted intervals of line ``rows[i]``; returns the new
    count, or -1 if a split exceeds the capacity ``cap``. ``g_lo``, ``g_hi``: the slopes
    ``du/dv`` of the removed region's boundary at ``lo`` and ``hi`` (NaN: not known), kept
    with the new end points. (The line is indexed in place: a view of the row per call costs
    the reference counting of a new array.)"""
    if n == 0:
        return n
    k0 = _first_cut(rows, i, n, lo, hi)
    if k0 < 0:
        return n
    return _cut_from(rows, i, n, k0, lo, hi, cap, g_lo, g_hi)


@njit(cache=True, inline="always")
def _first_cut(rows, i, n, lo, hi):
    """The first interval of line ``rows[i]`` (``n > 0`` intervals) that ``[lo, hi]`` cuts
    (the first ending after ``lo``, if it starts before ``hi``), or -1: ``[lo, hi]`` lies
    outside the line's material or in a gap of it."""
    if hi <= rows[i, 0] or lo >= rows[i, 4 * n - 3]:
        return -1
    k0 = 0  # some interval ends after lo (the last one does)
    while rows[i, 4 * k0 + 1] <= lo:
        k0 += 1
    if rows[i, 4 * k0] >= hi:
        return -1
    return k0


@njit(cache=True, inline="always")
def _cut_from(rows, i, n, k0, lo, hi, cap, g_lo, g_hi):
    """:func:`_subtract` once ``k0``, the first interval ending after ``lo``, is known to
    start before ``hi``. End points move with their slopes (the four values of an
    interval)."""
    # last interval starting before hi
    k1 = k0
    while k1 + 1 < n and rows[i, 4 * (k1 + 1)] < hi:
        k1 += 1
    a0 = rows[i, 4 * k0]
    b1 = rows[i, 4 * k1 + 1]
    g_b1 = rows[i, 4 * k1 + 3]
    keep_left = a0 < lo
    keep_right = b1 > hi
    n_new = (1 if keep_left else 0) + (1 if keep_right else 0)
    removed = k1 - k0 + 1
    delta = n_new - removed
    if n + delta > cap:
        return -1
    if delta != 0:  # shift the tail
        if delta > 0:
            for q in range(n - 1, k1, -1):
                _move_interval(rows, i, 4 * q, 4 * (q + delta))
        else:
            for q in range(k1 + 1, n):
                _move_interval(rows, i, 4 * q, 4 * (q + delta))
    w = k0
    if keep_left:  # a0 and its slope stay where they are
        rows[i, 4 * w + 1] = lo
        rows[i, 4 * w + 3] = g_lo
        w += 1
    if keep_right:
        rows[i, 4 * w] = hi
        rows[i, 4 * w + 1] = b1
        rows[i, 4 * w + 2] = g_hi
        rows[i, 4 * w + 3] = g_b1
    return n + delta


@njit(cache=True, inline="always")
def _move_interval(rows, i, src, dst):
    """Copy the four values of an interval (end points, slopes) of line ``rows[i]``."""
    a = rows[i, src]
    b = rows[i, src + 1]
    ga = rows[i, src + 2]
    gb = rows[i, src + 3]
    rows[i, dst] = a
    rows[i, dst + 1] = b
    rows[i, dst + 2] = ga
    rows[i, dst + 3] = gb


@njit(cache=True, inline="always")
def cut_line(iv, cnt, lay, fam, i, lo, hi, cap):
    """Subtract [lo, hi] from line ``i`` of family ``fam`` of layer ``lay`` (the slopes at the
    new end points not known: a curved cut, the pre-cut's disc); False on capacity
    overflow."""
    n = cnt[lay, fam, i]
    if n == 0:
        return True
    nn = _subtract(iv[lay, fam], i, n, lo, hi, cap, math.nan, math.nan)
    if nn < 0:
        return False
    cnt[lay, fam, i] = nn
    return True


# ------------------------------------------------------------------------------------
# ray against the trapezoids of one strip
# ------------------------------------------------------------------------------------


# _clip_side, _clip_piece, _kink and _side_u are plain compiled callees, not inline="always":
# numba's IR inlining typed and lowered each call site again (_clip_side sits 16 times in the
# strip pass), ~2 s of a first compile; LLVM inlines them into their callers anyway (both jobs
# bit-identical, equally fast).
@njit(cache=True)
def _clip_side(alpha, beta, t0, t1):
    """Restrict [t0, t1] to alpha + beta t >= 0 (empty: t0 > t1). The side is tested at both
    ends first: only a side that crosses the interval costs a division."""
    if t0 > t1:
        return t0, t1
    g0 = alpha + beta * t0
    g1 = alpha + beta * t1
    if g0 >= 0.0 and g1 >= 0.0:
        return t0, t1
    if g0 < 0.0 and g1 < 0.0:
        return 1.0, 0.0  # empty
    t = -alpha / beta  # g0, g1 differ in sign: beta != 0
    if beta > 0.0:
        if t > t0:
            t0 = t
    elif t < t1:
        t1 = t
    return t0, t1


@njit(cache=True)
def _clip_piece(eu, du, w0, dw, wa, wb, a0, a1, b0, b1, t0, t1):
    """Ray ``u = eu + du t``, ``w = w0 + dw t`` (w in strip units) against the convex piece
    between ``w = wa`` and ``w = wb`` whose left side runs from ``a0`` (at wa) to ``a1`` (at
    wb) and right side from ``b0`` to ``b1``. Returns the clipped [t0, t1] (empty if t0 > t1)."""
    t0, t1 = _clip_side(w0 - wa, dw, t0, t1)
    t0, t1 = _clip_side(wb - w0, -dw, t0, t1)
    g = 1.0 / (wb - wa)
    # left: u - a0 - (a1 - a0) (w - wa) g >= 0
    ka = (a1 - a0) * g
    t0, t1 = _clip_side(eu - a0 - ka * (w0 - wa), du - ka * dw, t0, t1)
    kb = (b1 - b0) * g
    t0, t1 = _clip_side(b0 + kb * (w0 - wa) - eu, kb * dw - du, t0, t1)
    return t0, t1


@njit(cache=True)
def _kink(a, ga, c, gc, s):
    """Where the side from ``u = a`` on one line (slope ``ga = du/dv`` there) to ``u = c`` on
    the next (slope ``gc``) turns: ``w`` in (0, 1) (strip units) at which the straight edges
    through the two end points meet, or -1 for a straight side (a slope not known, parallel
    edges - one edge through both points -, a meeting point outside the strip or farther
    than s from the chord)."""
    if ga == gc:  # one edge through both (the common case along a cut), or both unknown
        return -1.0
    if not (math.isfinite(ga) and math.isfinite(gc)):
        return -1.0
    dg = ga - gc
    if abs(dg) <= 1e-9 * (abs(ga) + abs(gc)) + 1e-15:
        return -1.0
    w = (c - a - gc * s) / (dg * s)
    if not (1e-9 < w < 1.0 - 1e-9):
        return -1.0
    if abs(w * (ga * s - (c - a))) > s:  # the corner's distance from the chord
        return -1.0
    return w


@njit(cache=True)
def _side_u(a, ga, c, gc, wk, w, s):
    """``u`` at ``w`` of the side from ``a`` to ``c`` (turning at ``wk``, -1: straight)."""
    if wk < 0.0:
        return a + (c - a) * w
    if w <= wk:
        return a + ga * s * w
    return c + gc * s * (w - 1.0)


@njit(cache=True, **NO_REFCOUNT)  # not inlined: rare (a turn between two lines)
def _clip_kinked(eu, du, w0, dw, a, ga, c, gc, b, gb, d, gd, wl, wr, s, ts_lo, ts_hi, cur,
                 tol):
    """:func:`_clip_piece` of a piece whose left side turns at ``wl`` and/or right side at
    ``wr`` (:func:`_kink`), as up to three trapezoids split at the turns, taken in the order
    the ray crosses them so that their ray intervals chain: the largest ``tout`` reached from
    ``cur`` (``cur`` itself if no part holds it)."""
    w1 = wl if wl >= 0.0 else wr
    w2 = wr if (wl >= 0.0 and wr >= 0.0) else 1.0
    if w2 < w1:
        w1, w2 = w2, w1
    reach = cur
    for part in range(3):
        k = part if dw >= 0.0 else 2 - part  # the ray's order
        wa = 0.0 if k == 0 else (w1 if k == 1 else w2)
        wb = w1 if k == 0 else (w2 if k == 1 else 1.0)
        if wb <= wa:
            continue
        x0, x1 = _clip_piece(eu, du, w0, dw, wa, wb,
                             _side_u(a, ga, c, gc, wl, wa, s),
                             _side_u(a, ga, c, gc, wl, wb, s),
                             _side_u(b, gb, d, gd, wr, wa, s),
                             _side_u(b, gb, d, gd, wr, wb, s), ts_lo, ts_hi)
        if x0 <= x1 and x0 <= reach + tol and x1 > reach:
            reach = x1
    return reach


@njit(cache=True, **NO_REFCOUNT)
def _strip_pass(rows, ia, na, nb, eu, du, w0, dw, umin, umax, ts_lo, ts_hi, cur, tol, s):
    """One pass over the pieces of the strip between lines ``rows[ia]`` and ``rows[ia + 1]``
    (``na``, ``nb`` intervals; module docstring): the largest ray parameter
    ``tout`` of a piece whose interval ``[tin, tout]`` holds ``cur`` (within ``tol``).

    Returns ``(best, best_is_cap, has_cap)``; ``best = cur`` if no piece holds ``cur``."""
    best = cur
    best_cap = False
    has_cap = False
    for p in range(na):
        a = rows[ia, 4 * p]
        b = rows[ia, 4 * p + 1]
        matched = False
        for q in range(nb):
            c = rows[ia + 1, 4 * q]
            d = rows[ia + 1, 4 * q + 1]
            if c <= b and a <= d:
                matched = True
                # a turning side stays within s of its chord (_kink)
                if min(a, c) - s > umax or max(b, d) + s < umin:
                    continue
                ga = rows[ia, 4 * p + 2]
                gb = rows[ia, 4 * p + 3]
                gc = rows[ia + 1, 4 * q + 2]
                gd = rows[ia + 1, 4 * q + 3]
                wl = _kink(a, ga, c, gc, s)
                wr = _kink(b, gb, d, gd, s)
                if wl < 0.0 and wr < 0.0:
                    if min(a, c) > umax or max(b, d) < umin:  # a trapezoid off the ray
                        continue
                    x0, x1 = _clip_piece(eu, du, w0, dw, 0.0, 1.0, a, c, b, d, ts_lo, ts_hi)
                    if x0 <= x1 and x0 <= cur + tol and x1 > best:
                        best = x1
                        best_cap = False
                else:
                    x1 = _clip_kinked(eu, du, w0, dw, a, ga, c, gc, b, gb, d, gd, wl, wr,
                                      s, ts_lo, ts_hi, cur, tol)
                    if x1 > best:
                        best = x1
                        best_cap = False
        if not matched and not (a > umax or b < umin):
            has_cap = True
            mid = 0.5 * (a + b)
            x0, x1 = _clip_piece(eu, du, w0, dw, 0.0, 0.5, a, mid, b, mid, ts_lo, ts_hi)
            if x0 <= x1 and x0 <= cur + tol and x1 > best:
                best = x1
                best_cap = True
    for q in range(nb):
        c = rows[ia + 1, 4 * q]
        d = rows[ia + 1, 4 * q + 1]
        matched = False
        for p in range(na):
            if c <= rows[ia, 4 * p + 1] and rows[ia, 4 * p] <= d:
                matched = True
                break
        if not matched and not (c > umax or d < umin):
            has_cap = True
            mid = 0.5 * (c + d)
            x0, x1 = _clip_piece(eu, du, w0, dw, 0.5, 1.0, mid, c, mid, d, ts_lo, ts_hi)
            if x0 <= x1 and x0 <= cur + tol and x1 > best:
                best = x1
                best_cap = True
    return best, best_cap, has_cap


@njit(cache=True, **NO_REFCOUNT)
def _strip_reach(iv, cnt, lay, fam, i, nl, eu, du, ev, dv, v0, s, ph, t_lo, t_hi, ts_lo, ts_hi):
    """Material along the ray within the strip between lines ``i`` and ``i + 1``.

    The ray is ``(u, v) = (eu + du t, ev + dv t)``; it lies in the strip for
    t in [ts_lo, ts_hi]. Starting from ``t_lo``, follow the union of the pieces' ray
    intervals; returns ``(inside, reach, capped)``: whether ``t_lo`` is in material, the
    largest t (<= t_hi) up to which the material continues, and whether that end (or, when
    outside, the status) was decided by a cap piece.
    """
    vi = v0 + (i + ph) * s
    w0 = (ev - vi) / s
    dw = dv / s
    na = cnt[lay, fam, i] if 0 <= i < nl else 0
    nb = cnt[lay, fam, i + 1] if 0 <= i + 1 < nl else 0
    rows = iv[lay, fam]
    ua = eu + du * ts_lo
    ub = eu + du * ts_hi
    umin = min(ua, ub)
    umax = max(ua, ub)
    # tolerance of the ray parameter: a strip border is located to ~1e-12 s in v, i.e. to
    # 1e-12 s / |dv| along a ray nearly parallel to the lines
    tol = 1e-9 * s / max(abs(dv), 1e-6)
    cur = t_lo
    inside = False
    cap_end = False
    has_cap = False
    while True:
        best, bcap, hc = _strip_pass(rows, i, na, nb, eu, du, w0, dw, umin, umax, ts_lo, ts_hi,
                                     cur, tol, s)
        has_cap = has_cap or hc
        if best <= cur:
            break
        inside = True
        cur = best
        cap_end = bcap
        if na <= 1 and nb <= 1:  # a single piece: nothing can continue it
            break
    if cur > t_hi:
        cur = t_hi
    return inside, cur, (cap_end if inside else has_cap)


@njit(cache=True, **NO_REFCOUNT)
def _walk(iv, cnt, gp, lay, fam, ex, ey, dx, dy, r):
    """:func:`_ray_chip` in one family; returns ``(depth, capped)``: ``capped`` if the result
    was decided by an interval that ends between two lines (a boundary about parallel to
    the lines, located only to within s / 2)."""
    if fam == 0:
        eu, ev, du, dv = ex, ey, dx, dy
        v0 = gp[1]
        nl = int(gp[3])
    else:
        eu, ev, du, dv = ey, ex, dy, dx
        v0 = gp[0]
        nl = int(gp[4])
    s = gp[2]
    ph = gp[5]
    # quick rejection: E inside no interval of its two lines is outside the material
    fv = (ev - v0) / s - ph
    i = int(math.floor(fv))
    n_i = cnt[lay, fam, i] if 0 <= i < nl else 0
    n_j = cnt[lay, fam, i + 1] if 0 <= i + 1 < nl else 0
    if (n_i == 0 or _find(iv, lay, fam, i, n_i, eu) < 0) and (
            n_j == 0 or _find(iv, lay, fam, i + 1, n_j, eu) < 0):
        return 0.0, False
    t = 0.0
    first = True
    while t < r:
        pv = ev + dv * t
        fv = (pv - v0) / s - ph
        i = int(math.floor(fv))
        # on a line (strip border): take the strip the ray is heading into
        vi = v0 + (i + ph) * s
        if dv < 0.0 and abs(pv - vi) <= _EPS_T * s:
            i -= 1
        elif dv > 0.0 and abs(pv - (vi + s)) <= _EPS_T * s:
            i += 1
        if i + 1 < 0 or i >= nl:
            return (t if not first else 0.0), False
        vi = v0 + (i + ph) * s
        if dv > 0.0:
            t_exit = (vi + s - ev) / dv
        elif dv < 0.0:
            t_exit = (vi - ev) / dv
        else:
            t_exit = r
        if t_exit > r:
            t_exit = r
        if t_exit < t:
            t_exit = t
        inside, reach, capped = _strip_reach(iv, cnt, lay, fam, i, nl, eu, du, ev, dv, v0, s,
                                             ph, t, t_exit, t, t_exit)
        if not inside:
            return (t if not first else 0.0), capped
        first = False
        if reach < t_exit - 1e-9 * s / max(abs(dv), 1e-6) or t_exit >= r:
            return reach, capped
        t = t_exit
    return r, False


@njit(cache=True, **NO_REFCOUNT)
def _ray_chip(iv, cnt, gp, lay, ex, ey, dx, dy, r):
    """Material depth along the ray from ``E = (ex, ey)`` in the unit direction ``(dx, dy)``
    (towards the tool centre), at most ``r``: 0 if E is outside the material.

    The family with lines closest to parallel to the ray first; if its answer was decided by
    a boundary about parallel to its lines, the other family's (which crosses that boundary
    steeply) unless that one is no better."""
    fam = 0 if abs(dx) >= abs(dy) else 1
    h, capped = _walk(iv, cnt, gp, lay, fam, ex, ey, dx, dy, r)
    if capped:
        h2, capped2 = _walk(iv, cnt, gp, lay, 1 - fam, ex, ey, dx, dy, r)
        if not capped2:
            return h2
    return h


@njit(cache=True, **NO_REFCOUNT)
def point_in_material(iv, cnt, gp, lay, px, py):
    """Is the point (px, py) in the material of layer ``lay`` (family-0 reconstruction)?"""
    v0 = gp[1]
    s = gp[2]
    ph = gp[5]
    nl = int(gp[3])
    fv = (py - v0) / s - ph
    i = int(math.floor(fv))
    n_i = cnt[lay, 0, i] if 0 <= i < nl else 0
    n_j = cnt[lay, 0, i + 1] if 0 <= i + 1 < nl else 0
    if (n_i == 0 or _find(iv, lay, 0, i, n_i, px) < 0) and (
            n_j == 0 or _find(iv, lay, 0, i + 1, n_j, px) < 0):
        return False
    # family 0 as np.int64, not the literal 0: numba would compile the callee for it apart
    inside, _, _ = _strip_reach(iv, cnt, lay, np.int64(0), i, nl, px, 1.0, py, 0.0, v0, s,
                                ph, 0.0, s, 0.0, s)
    return inside


@njit(cache=True, **NO_REFCOUNT)
def _centre_in_material(iv, cnt, gp, lay, px, py):
    """The tool centre is in the material: the point and the four points 3 s around it are
    (so that a remnant thinner than the lines resolve does not count as a plunge)."""
    if not point_in_material(iv, cnt, gp, lay, px, py):
        return False
    d = 3.0 * gp[2]
    return (point_in_material(iv, cnt, gp, lay, px + d, py)
            and point_in_material(iv, cnt, gp, lay, px - d, py)
            and point_in_material(iv, cnt, gp, lay, px, py + d)
            and point_in_material(iv, cnt, gp, lay, px, py - d))


@njit(cache=True, **NO_REFCOUNT)
def disc_has_material(iv, cnt, gp, lay, cx, cy, rad):
    """Does the disc of radius ``rad`` about (cx, cy) hold material of layer ``lay``? (Any
    family-0 line crossing the disc with an interval overlapping its chord.)"""
    v0 = gp[1]
    s = gp[2]
    ph = gp[5]
    nl = int(gp[3])
    i0 = int(math.ceil((cy - rad - v0) / s - ph))
    i1 = int(math.floor((cy + rad - v0) / s - ph))
    if i0 < 0:
        i0 = 0
    if i1 > nl - 1:
        i1 = nl - 1
    for i in range(i0, i1 + 1):
        n = cnt[lay, 0, i]
        if n == 0:
            continue
        dv = v0 + (i + ph) * s - cy
        c2 = rad * rad - dv * dv
        if c2 <= 0.0:
            continue
        c = math.sqrt(c2)
        if _overlaps(iv, lay, 0, i, n, cx - c, cx + c):
            return True
    return False


# ------------------------------------------------------------------------------------
# removal of a convex polygon
# ------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _chain_at(pu, pv, m, step, it, p, n, g, first, v):
    """One chain of a convex polygon (vertex index step +1 or ``m - 1``, up to the top vertex
    ``it``) on line ``v``: its edge ``p -> n`` moved on to the first with ``v(p) < v <= v(n)``
    (``first``: the edge is the chain's first), the edge's slope ``g = du/dv`` (computed when
    the edge changes; NaN for an edge along the lines) and ``u`` there; past the top: ``u`` of
    the top vertex and the last slope. Returns ``(p, n, g, u)``."""
    moved = first
    while p != it and v > pv[n]:
        p = n
        n = (n + step) % m
        moved = True
    if p == it:
        return p, n, g, pu[it]
    dv = pv[n] - pv[p]
    if moved:
        g = (pu[n] - pu[p]) / dv if dv > 0.0 else math.nan
    return p, n, g, pu[p] + (g * (v - pv[p]) if dv > 0.0 else 0.0)


@njit(cache=True, **NO_REFCOUNT)
def _remove_convex_family(ivf, cntf, nl, v0, s, ph, cap, pu, pv, m):
    """Subtract the convex polygon (its ``m`` vertices ``pu, pv`` in family coordinates, in
    order) from every line of one family it crosses; ``ivf, cntf`` are the family's lines
    (``iv[lay, fam], cnt[lay, fam]``). Returns False on capacity overflow.

    A scan line from the lowest vertex to the highest, following both chains: on line ``v``
    each chain's edge ``p -> n`` with ``v(p) < v <= v(n)`` (the first such edge; past the
    chain's top: its top vertex and the last edge's slope) gives ``u`` and the slope
    ``du/dv`` that the new end point keeps; ``[lo, hi]`` is cut from each line whose material
    reaches into it.
    """
    ib = 0
    it = 0
    for k in range(m):
        if pv[k] < pv[ib]:
            ib = k
        if pv[k] > pv[it]:
            it = k
    i0 = int(math.ceil((pv[ib] - v0) / s - ph))
    i1 = int(math.floor((pv[it] - v0) / s - ph))
    if i0 < 0:
        i0 = 0
    if i1 > nl - 1:
        i1 = nl - 1
    if i1 < i0:
        return True
    # forward (index +1) and backward (index -1) chain: current edge p -> n, its slope
    pf, nf, gf = ib, (ib + 1) % m, math.nan
    pb, nb, gb = ib, (ib + m - 1) % m, math.nan
    for i in range(i0, i1 + 1):
        v = v0 + (i + ph) * s
        pf, nf, gf, ua = _chain_at(pu, pv, m, 1, it, pf, nf, gf, i == i0, v)
        pb, nb, gb, ub = _chain_at(pu, pv, m, m - 1, it, pb, nb, gb, i == i0, v)
        n = cntf[i]
        if n == 0:
            continue
        sw = ua > ub
        lo = ub if sw else ua
        hi = ua if sw else ub
        if hi <= lo:
            continue
        q = _first_cut(ivf, i, n, lo, hi)
        if q < 0:
            continue
        nn = _cut_from(ivf, i, n, q, lo, hi, cap, gb if sw else gf, gf if sw else gb)
        if nn < 0:
            return False
        cntf[i] = nn
    return True


@njit(cache=True)
def _remove_hull(iv, cnt, gp, lay, hx, hy, m):
    """Subtract the convex polygon of the ``m`` vertices ``hx, hy`` (in order) from layer
    ``lay``, both families. Returns False on capacity overflow."""
    cap = int(gp[6])
    s = gp[2]
    ph = gp[5]
    ok = _remove_convex_family(iv[lay, 0], cnt[lay, 0], int(gp[3]), gp[1], s, ph, cap,
                               hx, hy, m)
    ok2 = _remove_convex_family(iv[lay, 1], cnt[lay, 1], int(gp[4]), gp[0], s, ph, cap,
                                hy, hx, m)
    return ok and ok2


@njit(cache=True)
def remove_convex(iv, cnt, gp, lay, px, py):
    """Subtract the convex polygon ``(px, py)`` (vertices in order) from layer ``lay``, both
    families. Returns False on capacity overflow."""
    return _remove_hull(iv, cnt, gp, lay, px, py, px.size)


@njit(cache=True)
def remove_fan(iv, cnt, gp, lay, x, y, psi, k0, k1, phi0_j, r_j, depth):
    """Remove the sweep of one tooth over the samples ``k0..k1`` (inclusive). Returns False on
    overflow.

    The sweep is the convex hull of the edge tips and of the points at ``r_j - depth`` on
    the first and the last tooth ray (docs/model.md §2.7, §5.2): the fan of the TCP positions
    and edge tips cut back to the band the chips reach. The material in the fan lies within
    the chip depth of the edge path (a ray from the tip meets the material's end at the chip
    thickness; only material behind an air gap is deeper); ``depth >= r_j`` gives the whole
    fan (TCP positions instead of the inner points).
    """
    n = k1 - k0 + 1
    if n < 2:
        return True
    whole = depth >= r_j
    m = 2 * n if whole else n + 2
    px = np.empty(m)
    py = np.empty(m)
    for q in range(n):
        k = k0 + q
        th = psi[k] + phi0_j
        px[q] = x[k] + r_j * math.cos(th)
        py[q] = y[k] + r_j * math.sin(th)
        if whole:
            px[n + q] = x[k]
            py[n + q] = y[k]
    if not whole:
        ri = r_j - depth
        for q, k in ((0, k0), (1, k1)):
            th = psi[k] + phi0_j
            px[n + q] = x[k] + ri * math.cos(th)
            py[n + q] = y[k] + ri * math.sin(th)
    hx = np.empty(2 * m + 1)
    hy = np.empty(2 * m + 1)
    h = hull_into(px, py, hx, hy)
    if h < 3:
        return True
    return _remove_hull(iv, cnt, gp, lay, hx, hy, h)


@njit(cache=True)
def end_block(iv, cnt, gp, x, y, psi, kb, ke, phi0, r_tooth, first, last, carry, depth,
              split=0):
    """Remove the sweeps of a finished block of samples ``kb .. ke - 1``.

    ``first[l, j]`` / ``last[l, j]`` are the first and last samples of the block where tooth
    ``j`` met the material of layer ``l`` (-1: never), ``depth[l, j]`` its largest chip
    along the ray (m). The sweep removed runs from the sample before ``first`` to the one
    after ``last`` (a tooth that met no material sweeps none), down to ``DEPTH_MARGIN`` times
    that depth plus two line spacings (:func:`remove_fan`); when ``last`` is the block's last
    sample, the next block starts with that tooth engaged (``carry``), so the step across the
    block border is swept too. Resets the arrays for the next block. Returns False on
    capacity overflow.

    ``split > 0`` (a vibrating tool, docs/model.md §11.2): a tooth whose edge-tip path over
    its range is not convex (:func:`~.tool_kernel.tip_path_convex`) has its sweep removed in
    chunks of ``split`` steps (consecutive chunks share a sample), so that the hull does not
    fill the troughs of the vibration.
    """
    nlay = first.shape[0]
    z = first.shape[1]
    s = gp[2]
    ok = True
    for lay in range(nlay):
        for j in range(z):
            f = first[lay, j]
            if f < 0:
                carry[lay, j] = 0
                continue
            lst = last[lay, j]
            k0 = f - 1 if f - 1 >= 0 else 0
            k1 = lst + 1 if lst + 1 <= ke - 1 else ke - 1
            # the whole fan: a band of DEPTH_MARGIN x the chip left the previous walls' feed
            # marks behind an air gap along grazing rays (remnants that piled up on the lines
            # of a 10-pass program); kept for depth[] >= r_j, which a plunge-free cut reaches
            dep = max(DEPTH_MARGIN * depth[lay, j] + 2.0 * s, r_tooth[j])
            if split > 0 and k1 - k0 > split and not tip_path_convex(x, y, psi, k0, k1,
                                                                     phi0[j], r_tooth[j]):
                for a in range(k0, k1, split):
                    if not remove_fan(iv, cnt, gp, lay, x, y, psi, a, min(a + split, k1),
                                      phi0[j], r_tooth[j], dep):
                        ok = False
            elif not remove_fan(iv, cnt, gp, lay, x, y, psi, k0, k1, phi0[j], r_tooth[j],
                                dep):
                ok = False
            carry[lay, j] = 1 if lst >= ke - 1 else 0
    for lay in range(nlay):
        for j in range(z):
            if carry[lay, j]:
                first[lay, j] = ke
                last[lay, j] = ke
            else:
                first[lay, j] = -1
                last[lay, j] = -1
                depth[lay, j] = 0.0
    return ok


# ------------------------------------------------------------------------------------
# one step
# ------------------------------------------------------------------------------------


@njit(cache=True)
def tooth_directions(phi0):
    """``(cos phi0, sin phi0)`` of the teeth, for :func:`stock_step`."""
    return np.cos(phi0), np.sin(phi0)


@njit(cache=True, **NO_REFCOUNT)
def stock_step(k, tx, ty, tz, psi, spin_dir, iv, cnt, gp, zb, zt, ap_fixed, phi0, r_tooth,
               coef, h_out, f_out, first, last, depth, cph, sph):
    """One process step against the layered stock: chips, forces, engagement bookkeeping.

    Parameters
    ----------
    k : int
        Global sample index (for the block's engagement ranges ``first``/``last``).
    tx, ty, tz : float
        Tool centre point relative to the workpiece, m (``tz``: the tool's lowest point).
    psi, spin_dir : float
        Spindle angle (rad, CCW about +Z) and direction (+1, -1, 0: forces zero).
    iv, cnt, gp, zb, zt, ap_fixed :
        The stock (module docstring).
    phi0, r_tooth, coef :
        As :func:`cascade_tune.process._kernel.process_step`.
    h_out : float64[Z]
        Output: Kienzle chip thickness per tooth, m (the largest over the layers).
    f_out : float64[Z, 4]
        Output per tooth: ``F_x, F_y, F_c, F_r`` (N), summed over the layers.
    first, last : int64[L, Z]
        In/out: engagement range of each tooth and layer in the current block.
    depth : float64[L, Z]
        In/out: the largest chip along the ray (m) of each tooth and layer in the block.
    cph, sph : float64[Z]
        ``cos`` and ``sin`` of ``phi0`` (:func:`tooth_directions`): tooth ``j`` points along
        ``(cos psi, sin psi)`` turned by ``phi0[j]``, one ``sincos`` per step for all teeth.

    Returns
    -------
    (F_x, F_y, flags) :
        Total force on the tool (N); ``flags`` bit 0: a tooth met material, bit 1: the tool
        centre is inside the material of an engaged layer.
    """
    z = phi0.size
    nlay = zb.size
    for j in range(z):
        h_out[j] = 0.0
        for c in range(4):
            f_out[j, c] = 0.0
    flags = 0
    fx_tot = 0.0
    fy_tot = 0.0
    c_psi = math.cos(psi)
    s_psi = math.sin(psi)
    for lay in range(nlay):
        if ap_fixed > 0.0:
            a_p = ap_fixed
        else:
            if tz >= zt[lay]:
                continue
            a_p = zt[lay] - max(zb[lay], tz)
            if a_p <= 0.0:
                continue
        if _centre_in_material(iv, cnt, gp, lay, tx, ty):
            flags |= 2
        for j in range(z):
            c = c_psi * cph[j] - s_psi * sph[j]   # cos(psi + phi0_j)
            sn = s_psi * cph[j] + c_psi * sph[j]  # sin(psi + phi0_j)
            r = r_tooth[j]
            h_r = _ray_chip(iv, cnt, gp, lay, tx + r * c, ty + r * sn, -c, -sn, r)
            if h_r <= 0.0:
                continue
            flags |= 1
            if first[lay, j] < 0:
                first[lay, j] = k
            last[lay, j] = k
            if h_r > depth[lay, j]:
                depth[lay, j] = h_r
            h, fc, fr = kienzle_tooth_force(h_r, a_p, coef)
            if h > h_out[j]:
                h_out[j] = h
            if spin_dir == 0.0:
                continue
            fx = fc * spin_dir * sn - fr * c
            fy = -fc * spin_dir * c - fr * sn
            f_out[j, 0] += fx
            f_out[j, 1] += fy
            f_out[j, 2] += fc
            f_out[j, 3] += fr
            fx_tot += fx
            fy_tot += fy
    return fx_tot, fy_tot, flags


@njit(cache=True, **NO_REFCOUNT)
def check_step(k, tx, ty, tz, tz_prev, mode, iv, cnt, gp, zb, zt, ap_fixed, r_max, flags):
    """Status of step ``k`` after :func:`stock_step` returned ``flags``: a rapid or a stopped
    spindle (``mode`` 1 / 2) with material in the tool disc is :data:`ST_NOCUT`; the tool
    centre in the material, or the tool moving down into a layer with material under its disc,
    is :data:`ST_PLUNGE`."""
    if flags & 2:
        return ST_PLUNGE if mode == 0 else ST_NOCUT
    nlay = zb.size
    if mode != 0:
        if flags & 1:
            return ST_NOCUT
        for lay in range(nlay):
            if ap_fixed <= 0.0 and tz >= zt[lay]:
                continue
            if disc_has_material(iv, cnt, gp, lay, tx, ty, r_max):
                return ST_NOCUT
        return ST_OK
    if ap_fixed <= 0.0 and tz < tz_prev:
        for lay in range(nlay):
            if tz < zt[lay] and tz_prev > zb[lay]:
                if disc_has_material(iv, cnt, gp, lay, tx, ty, r_max):
                    return ST_PLUNGE
    return ST_OK


@njit(cache=True)
def run_process(k0, k1, x, y, z, psi, spin, mode, nblock, iv, cnt, gp, zb, zt, ap_fixed,
                phi0, r_tooth, coef, H, FT, F, first, last, carry, depth):
    """Steps ``k0 .. k1 - 1`` with ideal axes (TCP = given x, y, z); material removed every
    ``nblock`` samples (counted from 0) and at ``k1``. Returns ``(k, status)``: the step
    reached and a status code (:data:`ST_OK` ...)."""
    r_max = 0.0
    for j in range(r_tooth.size):
        r_max = max(r_max, r_tooth[j])
    kb = k0
    cph, sph = tooth_directions(phi0)
    k_rem = (k0 // nblock + 1) * nblock  # the next removal: (k + 1) % nblock == 0
    for k in range(k0, k1):
        fx, fy, fl = stock_step(k, x[k], y[k], z[k], psi[k], spin[k], iv, cnt, gp, zb, zt,
                                ap_fixed, phi0, r_tooth, coef, H[k], FT[k], first, last,
                                depth, cph, sph)
        F[k, 0] = fx
        F[k, 1] = fy
        st = check_step(k, x[k], y[k], z[k], z[k - 1] if k > 0 else z[k], mode[k], iv, cnt,
                        gp, zb, zt, ap_fixed, r_max, fl)
        if st != ST_OK:
            return k, st
        if k + 1 == k_rem or k + 1 == k1:
            if k + 1 == k_rem:
                k_rem += nblock
            if not end_block(iv, cnt, gp, x, y, psi, kb, k + 1, phi0, r_tooth, first, last,
                             carry, depth):
                return k, ST_OVERFLOW
            kb = k + 1
    return k1, ST_OK


@njit(cache=True)
def _insertion_sort(a):
    """Sort ``a`` in place, ascending (straight insertion, Knuth, TAOCP vol. 3, 5.2.1 S):
    ``O(m^2)`` for the ``m`` crossings of one line with the part's edges, a handful, where
    numba's ``np.sort`` costs ~2 s of compile."""
    for i in range(1, a.size):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v


@njit(cache=True)
def line_intervals(seg, gp, fam, nl, cap, iv_out, cnt_out):
    """Initial intervals of the lines of one family from the polygon edges ``seg`` (n, 4)
    (crossing-number rule, half-open in v). Returns False if a line needs more than ``cap``
    intervals."""
    if fam == 0:
        v0 = gp[1]
    else:
        v0 = gp[0]
    s = gp[2]
    ph = gp[5]
    xs = np.empty((nl, 2 * cap + 2))
    nx = np.zeros(nl, dtype=np.int64)
    ok = True
    for e in range(seg.shape[0]):
        if fam == 0:
            ua, va, ub, vb = seg[e, 0], seg[e, 1], seg[e, 2], seg[e, 3]
        else:
            ua, va, ub, vb = seg[e, 1], seg[e, 0], seg[e, 3], seg[e, 2]
        if va == vb:
            continue
        lo = min(va, vb)
        hi = max(va, vb)
        i0 = int(math.ceil((lo - v0) / s - ph))
        i1 = int(math.floor((hi - v0) / s - ph))
        for i in range(max(i0, 0), min(i1, nl - 1) + 1):
            v = v0 + (i + ph) * s
            if not (lo <= v < hi):  # half-open: an end point on the line counts once
                continue
            u = ua + (ub - ua) * (v - va) / (vb - va)
            if nx[i] >= xs.shape[1]:
                ok = False
                continue
            xs[i, nx[i]] = u
            nx[i] += 1
    for i in range(nl):
        m = nx[i]
        if m % 2 == 1:
            m -= 1
        row = xs[i, :m]
        _insertion_sort(row)
        c = 0
        for q in range(0, m, 2):
            if row[q + 1] > row[q]:
                if c >= cap:
                    ok = False
                    break
                iv_out[fam, i, 4 * c] = row[q]
                iv_out[fam, i, 4 * c + 1] = row[q + 1]
                iv_out[fam, i, 4 * c + 2] = math.nan  # the part's edges: slope not kept
                iv_out[fam, i, 4 * c + 3] = math.nan
                c += 1
        cnt_out[fam, i] = c
    return ok


@njit(cache=True)
def side_points(iv, cnt, gp, lay, ua, va, ub, vb):
    """Boundary points between two horizontal lines from the vertical ones (export).

    A reconstructed boundary edge from ``(ua, va)`` to ``(ub, vb)`` (family 0, ``va < vb``
    one strip apart, or a cap with ``vb = va + s``) crosses the vertical lines ``x_j``
    strictly between ``ua`` and ``ub``; each of those holds the boundary's exact crossing as an
    interval end point strictly between ``va`` and ``vb`` (the one nearest the straight edge
    if there are several). Returns those points, (m, 2), ordered from ``ua`` to ``ub``.
    """
    x0 = gp[0]
    s = gp[2]
    ph = gp[5]
    n1 = int(gp[4])
    lo = min(ua, ub)
    hi = max(ua, ub)
    j0 = int(math.floor((lo - x0) / s - ph)) + 1
    j1 = int(math.ceil((hi - x0) / s - ph)) - 1
    if j0 < 0:
        j0 = 0
    if j1 > n1 - 1:
        j1 = n1 - 1
    m = max(j1 - j0 + 1, 0)
    out = np.empty((m, 2))
    k = 0
    for q in range(m):
        j = j0 + q if ub >= ua else j1 - q
        xj = x0 + (j + ph) * s
        if not (lo < xj < hi):
            continue
        n = cnt[lay, 1, j]
        line = iv[lay, 1, j]
        v_lin = va + (vb - va) * (xj - ua) / (ub - ua) if ub != ua else 0.5 * (va + vb)
        best = 0.0
        dbest = np.inf
        for p in range(2 * n):
            e = line[4 * (p >> 1) + (p & 1)]
            if va < e < vb and abs(e - v_lin) < dbest:
                dbest = abs(e - v_lin)
                best = e
        if dbest < np.inf:
            out[k, 0] = xj
            out[k, 1] = best
            k += 1
    return out[:k]
