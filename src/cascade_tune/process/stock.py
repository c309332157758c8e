"""The layered stock of the compiled engine: Z bands, each a tri-dexel field (:mod:`._stock`).

Layers (2.5-D, ``Workpiece(top=..., bottom=...)``): the band between ``bottom`` and ``top``
is split at every depth a feed move of the program visits (the Z of its end points), so that
each layer is either entirely above or entirely below the tool at every cutting step, and
the bands below the deepest feed move (never cut) are left out. A move at Z cuts the layers
with ``z_top > Z`` with the depth ``z_top - max(z_bottom, Z)`` each; the Kienzle force is
linear in the chip width (paper eq. 13), so the layers' forces add up.

2-D stock (``Workpiece(a_p=...)``, no ``top``): one layer with infinite bounds and the fixed
depth of cut a_p; Z is ignored (the paper's model).

shapely builds the lines' initial intervals (from the polygon's edges) and exports the final
part (:meth:`DexelStock.layers`); everything in between is compiled.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import shapely

from ..errors import ArgumentError
from . import _stock
from .workpiece import StockLayer, Workpiece

__all__ = ["DexelStock", "stock_bands", "DEFAULT_RESOLUTION"]

#: Default dexel spacing, m (docs/model.md §5.2: the chips agree with the shapely engine's to
#: rounding at most steps and within s at 99.5 % of them; the table acceleration at k f_t
#: within 0.010 % on the paper job and to rounding on the slot job, the mean force within
#: 0.2 % on random programs; a removal costs ~1/s: 10 um takes 1.2-1.25x the time per step).
DEFAULT_RESOLUTION = 20e-6

#: Phase of the lines within the spacing (an irrational fraction keeps the lines off the
#: round-number coordinates of programs and parts).
_PHASE = math.e - 2.0


def _edges_of(geom) -> np.ndarray:
    """Boundary edges (n, 4) of a (Multi)Polygon, every ring."""
    parts = shapely.get_parts(geom)
    rings = shapely.get_rings(parts)
    xy, idx = shapely.get_coordinates(rings, return_index=True)
    same = idx[1:] == idx[:-1]
    return np.ascontiguousarray(np.column_stack([xy[:-1][same], xy[1:][same]]))


def stock_bands(workpiece: Workpiece, program=None) -> list[tuple[float, float]]:
    """Z bands ``[(z_bottom, z_top), ...]`` (m, top first) of the stock for ``program``.

    2-D stock: ``[(-inf, inf)]``. 2.5-D: ``top`` and every end-point Z of a feed move strictly
    between ``bottom`` and ``top`` split the stock; the bands go down to the deepest of those
    (or ``bottom`` if a feed move reaches it).
    """
    if not workpiece.layered:
        return [(-math.inf, math.inf)]
    top, bottom = float(workpiece.top), float(workpiece.bottom)
    levels = {top}
    deepest = top
    for sg in (program.segments if program is not None else ()):
        if sg.kind == "rapid":
            continue
        for z in (sg.start[2], sg.end[2]):
            if z < top:
                zc = max(z, bottom)
                levels.add(zc)
                deepest = min(deepest, zc)
    lv = sorted((v for v in levels if v >= deepest), reverse=True)
    return [(lv[i + 1], lv[i]) for i in range(len(lv) - 1)]


@functools.lru_cache(maxsize=4)
def _initial_lines(seg_bytes: bytes, x0: float, y0: float, s: float, n0: int, n1: int):
    """The intervals ``(iv (2, nl, 4 cap), cnt (2, nl))`` of the lines of both families in
    the polygon of edges ``seg`` (bytes of an (n, 4) array), at the smallest capacity
    ``cap = 4 * 2^k`` that holds them. Memoised (read-only arrays): every run of a study on
    the same part builds the same lines (~6 ms for the paper's part at 10 um)."""
    seg = np.frombuffer(seg_bytes, dtype=np.float64).reshape(-1, 4)
    nl = max(n0, n1)
    gp = np.zeros(_stock.GP_SIZE)
    cap = 4
    while True:
        gp[:] = x0, y0, s, n0, n1, _PHASE, cap, 0.0
        iv1 = np.zeros((2, nl, 4 * cap))
        cnt1 = np.zeros((2, nl), dtype=np.int64)
        if (_stock.line_intervals(seg, gp, 0, n0, cap, iv1, cnt1)
                and _stock.line_intervals(seg, gp, 1, n1, cap, iv1, cnt1)):
            break
        cap *= 2
    iv1.flags.writeable = False
    cnt1.flags.writeable = False
    return iv1, cnt1


class DexelStock:
    """The workpiece as layered tri-dexels, the state of the compiled engagement kernel.

    Parameters
    ----------
    workpiece : Workpiece
    bands : list of (z_bottom, z_top)
        From :func:`stock_bands`; ``[(-inf, inf)]`` for the 2-D stock.
    resolution : float
        Line spacing s, m.
    a_p : float, optional
        Depth of cut of the 2-D stock, m (default ``workpiece.a_p``).
    """

    def __init__(self, workpiece: Workpiece, bands, resolution: float = DEFAULT_RESOLUTION,
                 a_p: float | None = None):
        s = float(resolution)
        if not (math.isfinite(s) and s > 0):
            raise ArgumentError("DexelStock", "resolution", f"must be > 0 m, got {resolution!r}")
        self.workpiece = workpiece
        poly = workpiece.polygon
        x0, y0, x1, y1 = poly.bounds
        x0 -= 2 * s
        y0 -= 2 * s
        n0 = int(math.ceil((y1 - y0) / s)) + 3  # horizontal lines (across y)
        n1 = int(math.ceil((x1 - x0) / s)) + 3  # vertical lines (across x)
        if n0 * n1 > 4e10 or max(n0, n1) > 5e7:
            raise ArgumentError("DexelStock", "resolution", f"{s:g} m gives {n0} x {n1} "
                                "lines for a part of "
                                f"{(x1 - x0) * 1e3:.4g} x {(y1 - y0) * 1e3:.4g} mm: too many")
        self.bands = [(float(a), float(b)) for a, b in bands]
        nl = max(n0, n1)
        self.gp = np.zeros(_stock.GP_SIZE)
        seg = np.ascontiguousarray(_edges_of(poly), dtype=np.float64)
        iv1, cnt1 = _initial_lines(seg.tobytes(), x0, y0, s, n0, n1)
        cap = iv1.shape[2] // 4
        self.gp[:] = x0, y0, s, n0, n1, _PHASE, cap, 0.0
        # room for the cuts: every slot through a line adds an interval
        cap_run = max(16, 2 * int(cnt1.max()) + 8)
        self.gp[6] = cap_run
        nlay = len(self.bands)
        # per line and interval: its end points and their boundary slopes (_stock)
        self.iv = np.zeros((nlay, 2, nl, 4 * cap_run))
        self.iv[:, :, :, :4 * cap] = iv1[None]
        self.cnt = np.ascontiguousarray(np.broadcast_to(cnt1, (nlay, 2, nl))).copy()
        self.zb = np.array([b[0] for b in self.bands])
        self.zt = np.array([b[1] for b in self.bands])
        if workpiece.layered:
            self.ap_fixed = 0.0
        else:
            ap = workpiece.a_p if a_p is None else a_p
            self.ap_fixed = float(ap)
        self.resolution = s

    @property
    def kernel_arrays(self):
        """``(iv, cnt, gp, zb, zt, ap_fixed)`` for the compiled functions."""
        return self.iv, self.cnt, self.gp, self.zb, self.zt, self.ap_fixed

    @property
    def n_layers(self) -> int:
        return len(self.bands)

    @property
    def nbytes(self) -> int:
        """Memory of the dexel arrays, bytes (bounded by the part, not by the run)."""
        return int(self.iv.nbytes + self.cnt.nbytes)

    def area(self, layer: int = 0) -> float:
        """Material area of a layer, m^2: the horizontal lines' interval lengths times s."""
        iv, cnt = self.iv[layer, 0], self.cnt[layer, 0]
        k = np.arange(iv.shape[1] // 4)  # interval m: a, b, and their slopes at 4 m ..
        mask = k[None, :] < cnt[:, None]
        return float(((iv[:, 1::4] - iv[:, 0::4]) * mask).sum() * self.resolution)

    def polygon(self, layer: int = 0):
        """The material of a layer as a shapely geometry (m).

        The initial workpiece minus the removed region, where the removed region is the
        workpiece minus the reconstruction of the lines (:meth:`reconstruction`) *opened* by
        the spacing s (eroded and dilated, mitred, and clipped to itself): the
        reconstruction's own errors, slivers under s/2 along faces about parallel to the
        lines and corners cut by s, are thinner than 2 s and vanish, so an uncut face stays
        exactly the workpiece's; the cut surfaces are the reconstruction's (chords between
        the lines' exact end points).
        """
        w0 = self.workpiece.polygon
        recon = self.reconstruction(layer)
        s = self.resolution
        removed = shapely.difference(w0, recon)
        if removed.is_empty:
            return w0
        opened = removed.buffer(-s, join_style="mitre", mitre_limit=10.0).buffer(
            s, join_style="mitre", mitre_limit=10.0)
        opened = shapely.intersection(opened, removed)  # mitres may reach past acute corners
        out = shapely.difference(w0, opened)
        return out if not out.is_empty else shapely.Polygon()

    def reconstruction(self, layer: int = 0):
        """The material of a layer as the lines see it: the trapezoids between neighbouring
        horizontal lines (the reconstruction the chip thickness uses), merged along runs of
        one-to-one matched intervals into one polygon each, then united. Every edge between
        two lines (and every cap) is refined by the exact crossings the vertical lines hold
        (:func:`._stock.side_points`), so a boundary about parallel to the horizontal lines is
        located as exactly as a steep one."""
        x0, y0, s, n0, _, ph = self.gp[:6]
        iv, cnt = self.iv[layer, 0], self.cnt[layer, 0]
        rows = np.flatnonzero(cnt)
        if rows.size == 0:
            return shapely.Polygon()
        v = y0 + (np.arange(int(n0)) + ph) * s
        args = (self.iv, self.cnt, self.gp, layer)

        def side(p, q):
            """Points strictly between p and q (lines one strip apart)."""
            if abs(q[0] - p[0]) < s:
                return []
            if p[1] <= q[1]:
                return [tuple(r) for r in _stock.side_points(*args, p[0], p[1], q[0], q[1])]
            pts = _stock.side_points(*args, q[0], q[1], p[0], p[1])
            return [tuple(r) for r in pts[::-1]]

        def cap(a0, a1, vline, up):
            """Boundary from (a0, vline) to (a1, vline) through the strip above (up) or
            below, increasing x if up."""
            vb = vline + s if up else vline - s
            lo, hi = (vline, vb) if up else (vb, vline)
            pts = _stock.side_points(*args, a0, lo, a1, hi)
            if len(pts) == 0:
                pts = np.array([[0.5 * (a0 + a1), vline + (0.5 * s if up else -0.5 * s)]])
            pts = [tuple(r) for r in pts]
            return pts if up else pts[::-1]

        def path(points):
            out = [points[0]]
            for p, q in zip(points[:-1], points[1:], strict=True):
                out.extend(side(p, q))
                out.append(q)
            return out

        polys = []
        chains = {}  # interval index on the current line -> (left points, right points, bottom)

        def close(ch, top):
            left, right, bottom = ch
            pts = path(left)
            if top is not None:
                pts.extend(top)
            pts.extend(reversed(path(right)))
            if bottom is not None:
                pts.extend(bottom)
            polys.append(pts)

        prev = np.empty((0, 2))
        i_lo, i_hi = int(rows.min()), int(rows.max())
        for i in range(i_lo, i_hi + 2):
            cur = (iv[i, 0:4 * cnt[i]].reshape(-1, 4)[:, :2] if i <= i_hi
                   else np.empty((0, 2)))
            m = ((prev[:, None, 0] <= cur[None, :, 1]) & (cur[None, :, 0] <= prev[:, None, 1])
                 if prev.size and cur.size else np.zeros((len(prev), len(cur)), bool))
            na, nb = m.sum(axis=1), m.sum(axis=0)
            new_chains = {}
            for p in range(len(prev)):
                ch = chains[p]
                if na[p] == 1:
                    q = int(np.flatnonzero(m[p])[0])
                    if nb[q] == 1:  # one-to-one: the run goes on
                        ch[0].append((cur[q, 0], v[i]))
                        ch[1].append((cur[q, 1], v[i]))
                        new_chains[q] = ch
                        continue
                a0, a1 = prev[p]
                close(ch, None if na[p] else cap(a0, a1, v[i - 1], True))
                for q in np.flatnonzero(m[p]):  # branching: one trapezoid per pair
                    b0, b1 = cur[q]
                    pa, pb = (a0, v[i - 1]), (a1, v[i - 1])
                    qa, qb = (b0, v[i]), (b1, v[i])
                    polys.append([pa, pb, *side(pb, qb), qb, qa, *side(qa, pa)])
            for q in range(len(cur)):
                if q in new_chains:
                    continue
                b0, b1 = cur[q]
                bottom = cap(b0, b1, v[i], False) if nb[q] == 0 else None
                new_chains[q] = ([(b0, v[i])], [(b1, v[i])], bottom)
            chains = new_chains
            prev = cur
        geoms = [shapely.Polygon(p) for p in polys if len(p) >= 3]
        geoms = [g if g.is_valid else shapely.make_valid(g) for g in geoms]
        return shapely.union_all([g for g in geoms if not g.is_empty])

    def layers(self) -> tuple[StockLayer, ...]:
        """Every layer as a :class:`StockLayer` (shapely polygon, SI)."""
        return tuple(StockLayer(zb, zt, self.polygon(i))
                     for i, (zb, zt) in enumerate(self.bands))
