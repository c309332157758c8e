"""Compiled (numba) per-step kernel of the milling process: chip thickness and forces.

Everything here takes plain numbers and float64/int64 arrays only, so it can be called from
another ``@njit`` function (the co-simulation loop). Nothing allocates.

Chip thickness (docs/model.md §2.8, paper Sect. 3.2): for tooth ``j`` at step ``k`` the ray from the
tool centre point ``T`` to the edge tip ``E = T + r_j (cos theta_j, sin theta_j)`` is
intersected with the workpiece boundary as left after the last material removal. If ``E`` is
inside the material, the chip thickness in the tool plane is the distance from ``E`` back to
the nearest boundary crossing on the segment ``[T, E]`` (``r_j`` if the whole segment is in
material), otherwise 0.

Point location without the whole polygon: the *window* (built by
:meth:`cascade_tune.process.MillingProcess.prepare_block`) holds the boundary edges within
``reach = r_max + rho`` of a reference point ``C`` (the centre of the block's TCP range,
radius ``rho``) and whether ``C`` is inside the material (exact, shapely). The status of ``T``
is that of ``C`` flipped once per edge crossing of the segment ``[C, T]`` (only "core" edges
within ``rho`` of ``C`` can cross it), the status of ``E`` that of ``T`` flipped once per
crossing of ``[T, E]`` (Jordan curve theorem, crossing-number test with the half-open rule
of Shimrat 1962 / Haines 1994 so that a ray through a vertex counts once). Edges are sorted
into angular bins around ``C`` padded by ``asin(rho / d_min)``, so a ray with direction
``theta`` only tests the edges of one bin: the hit point ``X`` of a ray from any ``T`` within
``rho`` of ``C`` has a polar angle about ``C`` within ``asin(rho/|X - C|)`` of ``theta`` (law
of sines in the triangle C, T, X).

Window layout
-------------
seg : float64[n, 4]     edges (x0, y0, x1, y1), m
bin_ptr : int64[nb+1]   CSR pointers into ``bin_seg`` per angular bin (bin of angle a about C:
                        ``floor(a mod 2 pi / (2 pi) * nb)``)
bin_seg : int64[:]      edge indices per bin
core : int64[:]         edges within ``rho`` of C (tested for the TCP's own status)
wpar : float64[8]       ``[cx, cy, inside_C (0/1), rho, nb, reach, 0, 0]``
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .forces import kienzle_tooth_force

__all__ = ["process_step", "run_block", "build_bins", "segment_distances", "convex_hull",
           "hull_into", "lex_order", "fan_hulls", "WPAR_SIZE"]

WPAR_SIZE = 8
_TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _line_crossing(ox, oy, ux, uy, ax, ay, bx, by):
    """Does the edge (a, b) cross the line through o with direction u (half-open rule:
    an end point on the line counts on the non-negative side, Haines 1994)? Returns
    ``(hit, (p - o) . u)`` with ``p`` the crossing point."""
    sa = ux * (ay - oy) - uy * (ax - ox)
    sb = ux * (by - oy) - uy * (bx - ox)
    if (sa >= 0.0) == (sb >= 0.0):
        return False, 0.0
    w = sa / (sa - sb)
    px = ax + w * (bx - ax)
    py = ay + w * (by - ay)
    return True, (px - ox) * ux + (py - oy) * uy


@njit(cache=True)
def _tcp_inside(tx, ty, seg, core, wpar):
    """Material status (True = inside) of the point (tx, ty) from the window's C."""
    cx = wpar[0]
    cy = wpar[1]
    st = wpar[2] != 0.0
    dx = tx - cx
    dy = ty - cy
    d2 = dx * dx + dy * dy
    if d2 == 0.0:
        return st
    for q in range(core.size):
        e = core[q]
        ax = seg[e, 0]
        ay = seg[e, 1]
        bx = seg[e, 2]
        by = seg[e, 3]
        hit, proj = _line_crossing(cx, cy, dx, dy, ax, ay, bx, by)
        if hit and proj >= 0.0 and proj < d2:
            st = not st
    return st


@njit(cache=True)
def process_step(tcp_x, tcp_y, psi, spin_dir, seg, bin_ptr, bin_seg, core, wpar,
                 phi0, r_tooth, coef, a_p, h_out, f_out, touched):
    """One process step: per-tooth chip thickness and forces, total force on the tool.

    Parameters
    ----------
    tcp_x, tcp_y : float
        Tool centre point relative to the workpiece (machine X/Y), m. Must lie within
        ``rho`` of the window centre (else the result is NaN).
    psi : float
        Spindle angle, rad (CCW about +Z); tooth ``j`` is at ``theta_j = psi + phi0[j]``.
    spin_dir : float
        +1 (M4, CCW), -1 (M3, CW), 0 (stopped: chips are computed, forces are zero).
    seg, bin_ptr, bin_seg, core, wpar : arrays
        The window (module docstring), from ``MillingProcess.prepare_block``.
    phi0, r_tooth : float64[Z]
        Tooth angles on the body (rad) and edge-tip radii (m) (``Cutter.phi0``,
        ``Cutter.tooth_radii``).
    coef : float64[8]
        Force coefficients (``Kienzle.coefficients``, includes sin kappa and the model).
    a_p : float
        Axial depth of cut, m.
    h_out : float64[Z]
        Output: Kienzle chip thickness ``h = h_r sin(kappa)`` per tooth, m.
    f_out : float64[Z, 4]
        Output per tooth: ``F_x, F_y`` (N, on the tool, machine axes), ``F_c`` (tangential,
        N) and ``F_r`` (radial in-plane normal force, N; 0 in the paper model).
    touched : uint8[Z]
        In/out: set to 1 for a tooth whose segment TCP -> edge tip met material (never
        cleared here; used to skip the material removal of idle teeth).

    Returns
    -------
    (F_x, F_y) : float
        Total force of the workpiece on the tool, N, machine X/Y. NaN if the TCP is outside
        the window (``rho`` exceeded).
    """
    z = phi0.size
    cx = wpar[0]
    cy = wpar[1]
    rho = wpar[3]
    nb = bin_ptr.size - 1
    ddx = tcp_x - cx
    ddy = tcp_y - cy
    if ddx * ddx + ddy * ddy > rho * rho * (1.0 + 1e-12):
        for j in range(z):
            h_out[j] = np.nan
            for c in range(4):
                f_out[j, c] = np.nan
        return np.nan, np.nan
    st = _tcp_inside(tcp_x, tcp_y, seg, core, wpar)
    fx_tot = 0.0
    fy_tot = 0.0
    for j in range(z):
        th = psi + phi0[j]
        c = math.cos(th)
        s = math.sin(th)
        r = r_tooth[j]
        a = th % _TWO_PI
        b = int(a * (nb / _TWO_PI))
        if b >= nb:
            b = nb - 1
        elif b < 0:
            b = 0
        par = False
        dmin = np.inf
        for q in range(bin_ptr[b], bin_ptr[b + 1]):
            e = bin_seg[q]
            ax = seg[e, 0]
            ay = seg[e, 1]
            bx = seg[e, 2]
            by = seg[e, 3]
            hit, d = _line_crossing(tcp_x, tcp_y, c, s, ax, ay, bx, by)
            if not hit or d < 0.0 or d >= r:
                continue
            par = not par
            if r - d < dmin:
                dmin = r - d
        inside = st != par
        if st or dmin < np.inf:
            touched[j] = 1
        h_r = 0.0
        if inside:
            h_r = dmin if dmin < np.inf else r
        h, fc, fr = kienzle_tooth_force(h_r, a_p, coef)
        fx = fc * spin_dir * s - fr * c
        fy = -fc * spin_dir * c - fr * s
        if spin_dir == 0.0:
            fx = 0.0
            fy = 0.0
            fc = 0.0
            fr = 0.0
        h_out[j] = h
        f_out[j, 0] = fx
        f_out[j, 1] = fy
        f_out[j, 2] = fc
        f_out[j, 3] = fr
        fx_tot += fx
        fy_tot += fy
    return fx_tot, fy_tot


@njit(cache=True)
def run_block(x, y, psi, spin_dir, seg, bin_ptr, bin_seg, core, wpar, phi0, r_tooth, coef,
              a_p, H, FT, F, touched):
    """:func:`process_step` over a block of steps with ideal axes (TCP = given x, y).

    ``x, y, psi, spin_dir`` are float64[n]; outputs ``H`` (n, Z), ``FT`` (n, Z, 4) and
    ``F`` (n, 2) are written in place; ``touched`` (uint8[Z]) accumulates.
    """
    for k in range(x.size):
        fx, fy = process_step(x[k], y[k], psi[k], spin_dir[k], seg, bin_ptr, bin_seg, core,
                              wpar, phi0, r_tooth, coef, a_p, H[k], FT[k], touched)
        F[k, 0] = fx
        F[k, 1] = fy


@njit(cache=True)
def segment_distances(seg, px, py):
    """Distance (m) from the point (px, py) to each edge of ``seg`` (n, 4)."""
    n = seg.shape[0]
    out = np.empty(n)
    for i in range(n):
        ax = seg[i, 0]
        ay = seg[i, 1]
        ex = seg[i, 2] - ax
        ey = seg[i, 3] - ay
        l2 = ex * ex + ey * ey
        t = 0.0
        if l2 > 0.0:
            t = ((px - ax) * ex + (py - ay) * ey) / l2
            if t < 0.0:
                t = 0.0
            elif t > 1.0:
                t = 1.0
        qx = ax + t * ex - px
        qy = ay + t * ey - py
        out[i] = math.sqrt(qx * qx + qy * qy)
    return out


@njit(cache=True)
def build_bins(seg, dist, cx, cy, rho, nb):
    """Angular bins (CSR) of the edges about (cx, cy) and the core edge list.

    ``dist`` are the edge distances from C. An edge within ``rho`` of C is a core edge and
    goes into every bin; any other edge into the bins of its polar-angle interval about C
    padded by ``asin(rho / dist)`` (module docstring).
    """
    n = seg.shape[0]
    lo_b = np.empty(n, dtype=np.int64)
    cnt_b = np.empty(n, dtype=np.int64)
    counts = np.zeros(nb + 1, dtype=np.int64)
    ncore = 0
    scale = nb / _TWO_PI
    for i in range(n):
        if dist[i] <= rho * (1.0 + 1e-9) + 1e-15:
            lo_b[i] = 0
            cnt_b[i] = nb
            ncore += 1
        else:
            a0 = math.atan2(seg[i, 1] - cy, seg[i, 0] - cx)
            a1 = math.atan2(seg[i, 3] - cy, seg[i, 2] - cx)
            da = a1 - a0
            while da > math.pi:
                da -= _TWO_PI
            while da < -math.pi:
                da += _TWO_PI
            lo = min(a0, a0 + da)
            hi = max(a0, a0 + da)
            pad = math.asin(min(1.0, rho / dist[i])) + 1e-9
            lo -= pad
            hi += pad
            ib0 = int(math.floor(lo * scale))
            ib1 = int(math.floor(hi * scale))
            k = ib1 - ib0 + 1
            if k > nb:
                k = nb
            lo_b[i] = ib0
            cnt_b[i] = k
        for m in range(cnt_b[i]):
            counts[(lo_b[i] + m) % nb + 1] += 1
    for b in range(nb):
        counts[b + 1] += counts[b]
    bin_seg = np.empty(counts[nb], dtype=np.int64)
    fill = counts[:nb].copy()
    core = np.empty(ncore, dtype=np.int64)
    ic = 0
    for i in range(n):
        if cnt_b[i] == nb and dist[i] <= rho * (1.0 + 1e-9) + 1e-15:
            core[ic] = i
            ic += 1
        for m in range(cnt_b[i]):
            b = (lo_b[i] + m) % nb
            bin_seg[fill[b]] = i
            fill[b] += 1
    return counts, bin_seg, core


@njit(cache=True)
def _cross(ox, oy, ax, ay, bx, by):
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@njit(cache=True, inline="always")
def _before(px, py, a, b):
    """Point ``a`` before point ``b`` in (x, y) order."""
    return px[a] < px[b] or (px[a] == px[b] and py[a] < py[b])


@njit(cache=True)
def lex_order(px, py):
    """Indices that sort the points by (x, y): a natural merge sort (Knuth, TAOCP vol. 3,
    5.2.4), the input's monotone runs (descending ones reversed) merged pairwise.

    ``O(n log r)`` for ``r`` runs: the points of a tooth's sweep (edge tips along an arc,
    the TCP along the path) come in a few monotone runs, so the sort is about linear.
    """
    n = px.size
    a = np.arange(n)
    starts = np.empty(n + 1, dtype=np.int64)
    nr = 0
    i = 0
    while i < n:
        starts[nr] = i
        nr += 1
        j = i + 1
        if j < n and _before(px, py, j, i):  # strictly descending run: reverse it
            while j < n and _before(px, py, j, j - 1):
                j += 1
            lo = i
            hi = j - 1
            while lo < hi:
                t = a[lo]
                a[lo] = a[hi]
                a[hi] = t
                lo += 1
                hi -= 1
        else:
            while j < n and not _before(px, py, j, j - 1):
                j += 1
        i = j
    starts[nr] = n
    b = np.empty(n, dtype=np.int64)
    while nr > 1:
        m = 0
        for r in range(0, nr, 2):
            lo = starts[r]
            mid = starts[r + 1]
            hi = starts[r + 2] if r + 2 <= nr else mid
            p = lo
            q = mid
            w = lo
            while p < mid and q < hi:
                if _before(px, py, a[q], a[p]):
                    b[w] = a[q]
                    q += 1
                else:
                    b[w] = a[p]
                    p += 1
                w += 1
            while p < mid:
                b[w] = a[p]
                p += 1
                w += 1
            while q < hi:
                b[w] = a[q]
                q += 1
                w += 1
            starts[m] = lo
            m += 1
        starts[m] = n
        a, b = b, a
        nr = m
    return a


@njit(cache=True)
def hull_into(px, py, hx, hy):
    """Convex hull (Andrew's monotone chain, 1979) of the points into ``hx, hy`` (length
    ``>= 2 n + 1``); returns the number ``k`` of vertices, CCW, not closed.

    Collinear points are dropped. Used for the sweep polygons (docs/model.md §2.7).
    """
    n = px.size
    order = lex_order(px, py)
    k = 0
    for i in range(n):
        x = px[order[i]]
        y = py[order[i]]
        while k >= 2 and _cross(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], x, y) <= 0.0:
            k -= 1
        hx[k] = x
        hy[k] = y
        k += 1
    lower = k + 1
    for i in range(n - 2, -1, -1):
        x = px[order[i]]
        y = py[order[i]]
        while k >= lower and _cross(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], x, y) <= 0.0:
            k -= 1
        hx[k] = x
        hy[k] = y
        k += 1
    return max(k - 1, 0)  # the last point equals the first


@njit(cache=True)
def convex_hull(px, py):
    """Convex hull of the points (:func:`hull_into`) as a (k, 2) array, CCW, not closed."""
    n = px.size
    hx = np.empty(2 * n + 1)
    hy = np.empty(2 * n + 1)
    k = hull_into(px, py, hx, hy)
    out = np.empty((k, 2))
    for i in range(k):
        out[i, 0] = hx[i]
        out[i, 1] = hy[i]
    return out


@njit(cache=True)
def fan_hulls(x, y, psi, phi0, r_tooth):
    """Sweep polygons of all teeth over a block: per tooth the convex hull of the TCP
    positions and its edge tips ``(x, y) + r_j (cos, sin)(psi + phi0_j)``.

    Returns ``(coords (K, 2), counts (Z,))``: the hull vertices of tooth ``j`` are the
    ``counts[j]`` rows after those of the teeth before it (CCW, not closed).
    """
    n = x.size
    z = phi0.size
    px = np.empty(2 * n)
    py = np.empty(2 * n)
    out = np.empty((z * (2 * n + 1), 2))
    counts = np.zeros(z, dtype=np.int64)
    k = 0
    for j in range(z):
        for i in range(n):
            th = psi[i] + phi0[j]
            px[i] = x[i]
            py[i] = y[i]
            px[n + i] = x[i] + r_tooth[j] * math.cos(th)
            py[n + i] = y[i] + r_tooth[j] * math.sin(th)
        h = convex_hull(px, py)
        m = h.shape[0]
        for i in range(m):
            out[k + i, 0] = h[i, 0]
            out[k + i, 1] = h[i, 1]
        counts[j] = m
        k += m
    return out[:k], counts
