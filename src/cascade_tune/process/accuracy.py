"""Machining accuracy: contour error of the TCP and deviation of the machined wall.

Two figures a shop reads off a part program run, both per section of the program:

* **Contour error** ``e(t)``: the signed normal distance of the actual tool centre point (TCP)
  from the *programmed path* (the lines and arcs of the G-code, in the XY plane), not from the
  set-point of the same instant (that is the following error, mostly along the path). This is
  the standard definition of the contour error of a multi-axis feed drive (e.g. Koren, "Cross-
  coupled biaxial computer control for manufacturing systems", ASME J. Dyn. Syst. Meas.
  Control 102 (1980) 265-272; Altintas, *Manufacturing Automation*, 2nd ed., ch. 6).
* **Wall deviation** ``w``: the signed normal distance of the wall that the cut leaves in the
  final workpiece from the *programmed wall*, the programmed path offset by the tool radius
  ``R`` to the side where material remains.

Sign conventions (both in m)
----------------------------
``e > 0``: the TCP lies to the **left** of the programmed path, seen in the direction of
travel (the side of ``G41`` cutter compensation). On a counter-clockwise arc (``G3``) left is
towards the centre, so a TCP inside the arc has ``e > 0``; on a clockwise arc (``G2``) it has
``e < 0``.

``w > 0``: material stands beyond the programmed wall (**undercut**, the part is oversize,
stock left); ``w < 0``: the cut went past the programmed wall (**overcut**, the part is
undersize). Left and right walls use the same convention.

Geometry
--------
The programmed path is a sequence of :class:`PathElement` (lines and arcs, projected on XY,
from :class:`~cascade_tune.process.gcode.Segment`). The distance of a point to a line segment
is the distance to its foot point, clamped to the end points; to an arc, the radial distance
``|rho - r|`` when the point's polar angle lies within the swept angle, else the distance to
the nearer end point. For the LinuxCNC spiral (start and end radius differ by at most 0.1 %,
``gcode`` module) ``r`` is the radius at the point's angle; the radial distance then differs
from the true normal distance by a relative amount of order ``beta^2``,
``beta = (dr/dphi)/r`` (``beta <= 6.4e-4`` at the 0.1 % limit on a quarter turn; tested
below 10 beta^2 of the distance against a dense polyline), far below any figure here. The
distance to the whole path is the smallest over its elements; the sign is that of the nearest
element.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .workpiece import StockLayer

__all__ = ["PathElement", "StockLayer", "path_elements", "signed_distance_line",
           "signed_distance_arc", "signed_distance", "contour_error", "path_station", "offset_wall",
           "wall_deviation", "circular_radial_error", "path_meta", "elements_from_meta",
           "workpiece_layers", "accuracy_summary", "ACCURACY_KEYS"]

_TAU = 2.0 * math.pi


@dataclass(frozen=True)
class PathElement:
    """One programmed move projected on the XY plane (SI units).

    Attributes
    ----------
    kind : {"line", "arc"}
    start, end : (float, float)
        XY end points, m.
    z : float
        Z at the start of the move, m (the depth a 2.5-D move cuts at).
    center : (float, float) or None
        Arc centre, m.
    sweep : float
        Signed swept angle of an arc, rad (+ CCW, - CW); 0 for lines.
    radius_start, radius_end : float
        Arc radius at start and end, m (equal for circles).
    n : int or None
        The ``N`` number of the G-code line.
    line : int
        The 1-based source line.
    feed : bool
        A feed move (G1/G2/G3), False for a rapid (G0).
    """

    kind: str
    start: tuple[float, float]
    end: tuple[float, float]
    z: float = 0.0
    center: tuple[float, float] | None = None
    sweep: float = 0.0
    radius_start: float = 0.0
    radius_end: float = 0.0
    n: int | None = None
    line: int = 0
    feed: bool = True

    @property
    def length(self) -> float:
        """XY length, m (arcs: the mean radius times the swept angle)."""
        if self.kind == "arc":
            return abs(self.sweep) * 0.5 * (self.radius_start + self.radius_end)
        return math.dist(self.start, self.end)

    @property
    def phi0(self) -> float:
        """Polar angle of the arc's start point about its centre, rad."""
        return math.atan2(self.start[1] - self.center[1], self.start[0] - self.center[0])

    def point(self, u) -> np.ndarray:
        """XY points ``(n, 2)`` at the path parameter ``u`` in [0, 1] (as
        :meth:`~cascade_tune.process.gcode.Segment.point`)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        p0, p1 = np.asarray(self.start), np.asarray(self.end)
        if self.kind != "arc":
            return p0 + u[:, None] * (p1 - p0)
        phi = self.phi0 + self.sweep * u
        r = self.radius_start + (self.radius_end - self.radius_start) * u
        return np.column_stack([self.center[0] + r * np.cos(phi),
                                self.center[1] + r * np.sin(phi)])

    def left_normal(self, u) -> np.ndarray:
        """Unit normals ``(n, 2)`` to the left of the direction of travel at ``u``
        (circles; for a spiral the radial direction, see the module docstring)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        if self.kind != "arc":
            d = np.asarray(self.end) - np.asarray(self.start)
            t = d / np.hypot(*d)
            return np.broadcast_to([-t[1], t[0]], (len(u), 2)).copy()
        phi = self.phi0 + self.sweep * u
        radial = np.column_stack([np.cos(phi), np.sin(phi)])  # outwards
        return -radial if self.sweep > 0 else radial  # CCW: left = towards the centre


def path_elements(program, *, feed_only: bool = False) -> list[PathElement]:
    """The programmed path of a :class:`~cascade_tune.process.gcode.Program` on XY.

    Moves without XY motion (plunges, retracts) are left out; helices become their arc.

    Parameters
    ----------
    program : Program
    feed_only : bool
        Leave out the rapids (G0).
    """
    out = []
    for s in program.segments:
        if feed_only and not s.is_feed:
            continue
        kind = "arc" if s.kind == "arc" else "line"
        if kind == "line" and math.dist(s.start[:2], s.end[:2]) < 1e-12:
            continue
        out.append(PathElement(
            kind=kind, start=(float(s.start[0]), float(s.start[1])),
            end=(float(s.end[0]), float(s.end[1])), z=float(s.start[2]),
            center=None if s.center is None else (float(s.center[0]), float(s.center[1])),
            sweep=float(s.sweep), radius_start=float(s.radius_start),
            radius_end=float(s.radius_end), n=s.n, line=int(s.line), feed=bool(s.is_feed)))
    return out


# ------------------------------------------------------------------------- distances


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def signed_distance_line(points, start, end) -> np.ndarray:
    """Signed distance (m) of points ``(n, 2)`` to the segment ``start -> end``.

    ``|d|`` is the Euclidean distance to the nearest point of the segment (foot point clamped
    to the end points); ``d > 0`` to the left of the direction ``start -> end`` (sign of the
    cross product of the direction and ``point - start``; beyond the end points, the sign of
    the side of the line through the segment).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    d = b - a
    L2 = float(d @ d)
    rel = p - a
    u = np.clip((rel @ d) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(p))
    foot = a + u[:, None] * d
    dist = np.hypot(p[:, 0] - foot[:, 0], p[:, 1] - foot[:, 1])
    side = _cross(d[0], d[1], rel[:, 0], rel[:, 1])
    return np.where(side < 0, -dist, dist)


def signed_distance_arc(points, center, radius_start, radius_end, phi0, sweep) -> np.ndarray:
    """Signed distance (m) of points ``(n, 2)`` to an arc (or LinuxCNC spiral).

    The arc starts at polar angle ``phi0`` about ``center`` and sweeps ``sweep`` rad (+ CCW,
    - CW; more than a turn allowed); its radius varies linearly with angle from
    ``radius_start`` to ``radius_end``. A point whose polar angle lies in the swept range has
    the radial distance ``|rho - r(phi)|`` (the nearest of the turns); otherwise the distance
    to the nearer end point. Sign: ``d > 0`` left of the direction of travel, i.e. inside a
    CCW arc (``rho < r``) and outside a CW arc.
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    cx, cy = float(center[0]), float(center[1])
    r0, r1, sw = float(radius_start), float(radius_end), float(sweep)
    dx, dy = p[:, 0] - cx, p[:, 1] - cy
    rho = np.hypot(dx, dy)
    s = 1.0 if sw > 0 else -1.0
    span = abs(sw)
    # angle travelled from the start to the point's polar angle, in [0, 2 pi)
    alpha = np.mod(s * (np.arctan2(dy, dx) - phi0), _TAU)
    best = np.full(len(p), np.inf)
    best_signed = np.zeros(len(p))
    for k in range(int(span // _TAU) + 1):  # every turn that reaches this angle
        a = alpha + k * _TAU
        on = a <= span
        r = r0 + (r1 - r0) * np.minimum(a, span) / span
        d = np.where(on, np.abs(rho - r), np.inf)
        better = d < best
        best = np.where(better, d, best)
        best_signed = np.where(better, s * (r - rho), best_signed)
    # end points (for points outside the swept range; harmless for the others)
    pe = [(cx + r0 * math.cos(phi0), cy + r0 * math.sin(phi0)),
          (cx + r1 * math.cos(phi0 + sw), cy + r1 * math.sin(phi0 + sw))]
    for q, phi_q in zip(pe, (phi0, phi0 + sw), strict=True):
        d = np.hypot(p[:, 0] - q[0], p[:, 1] - q[1])
        better = d < best
        # side of the tangent line at the end point: tangent = s * (-sin, cos)
        tx, ty = -s * math.sin(phi_q), s * math.cos(phi_q)
        side = _cross(tx, ty, p[:, 0] - q[0], p[:, 1] - q[1])
        best_signed = np.where(better, np.where(side < 0, -d, d), best_signed)
        best = np.where(better, d, best)
    return best_signed


def signed_distance(points, element: PathElement) -> np.ndarray:
    """Signed distance (m) of points ``(n, 2)`` to one :class:`PathElement`."""
    if element.kind == "arc":
        return signed_distance_arc(points, element.center, element.radius_start,
                                   element.radius_end, element.phi0, element.sweep)
    return signed_distance_line(points, element.start, element.end)


def _bbox(e: PathElement) -> tuple[float, float, float, float]:
    if e.kind != "arc":
        (x0, y0), (x1, y1) = e.start, e.end
        return min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)
    r = max(e.radius_start, e.radius_end)
    cx, cy = e.center
    return cx - r, cy - r, cx + r, cy + r


#: Above this many elements :func:`contour_error` finds the candidates with an STRtree
#: (measured: with the 8 elements of the paper job the per-element masks are ~10x faster).
_TREE_ABOVE = 64


def contour_error(x, y, elements: Sequence[PathElement], search: float | None = None
                  ) -> np.ndarray:
    """Contour error (m) of the TCP ``(x, y)`` against the programmed path.

    The signed distance to the nearest element of ``elements`` (module docstring: ``> 0`` left
    of the direction of travel).

    Parameters
    ----------
    x, y : array_like
        TCP coordinates, m.
    elements : sequence of PathElement
        The programmed path (:func:`path_elements`).
    search : float, optional
        An upper bound of the distance of every point from the path, m (e.g. the largest
        distance of the TCP from its set-point, which lies on the path): only elements whose
        bounding box lies within ``search`` of a point are evaluated for it (for long
        programs an STRtree query: the cost grows with the points, not with points x
        elements). Default: every element for every point.

    Returns
    -------
    ndarray
        Same length as ``x``; NaN where no element lies within ``search``.
    """
    p = np.column_stack([np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()])
    best = np.full(len(p), np.inf)
    out = np.full(len(p), np.nan)
    if search is None:
        pairs = [(e, np.arange(len(p))) for e in elements]
    elif len(elements) <= _TREE_ABOVE:  # a few elements: a mask per element is cheaper
        pairs = []
        for e in elements:
            x0, y0, x1, y1 = _bbox(e)
            m = ((p[:, 0] >= x0 - search) & (p[:, 0] <= x1 + search)
                 & (p[:, 1] >= y0 - search) & (p[:, 1] <= y1 + search))
            pairs.append((e, np.flatnonzero(m)))
    else:  # candidate (point, element) pairs from an STRtree of the grown bounding boxes
        import shapely

        boxes = shapely.box(*np.array([_bbox(e) for e in elements]).T) if elements else []
        if not len(boxes) or not len(p):
            return out
        tree = shapely.STRtree(boxes)
        pi, ei = tree.query(shapely.points(p), predicate="dwithin", distance=float(search))
        order = np.argsort(ei, kind="stable")
        pi, ei = pi[order], ei[order]
        cuts = np.flatnonzero(np.diff(ei)) + 1
        pairs = [(elements[int(g[0])], idx) for g, idx in
                 zip(np.split(ei, cuts), np.split(pi, cuts), strict=True) if len(g)]
    for e, idx in pairs:
        d = signed_distance(p[idx], e)
        better = np.abs(d) < best[idx]
        j = idx[better]
        best[j] = np.abs(d[better])
        out[j] = d[better]
    return out


def path_station(x: float, y: float, path: Sequence[PathElement]) -> float:
    """Arc length (m) along ``path`` (in program order, all elements) of the point of the
    path nearest to ``(x, y)``."""
    p = np.array([[float(x), float(y)]])
    best, station, s0 = math.inf, 0.0, 0.0
    for e in path:
        d = abs(float(signed_distance(p, e)[0]))
        if d < best:
            if e.kind == "arc":
                phi = math.atan2(y - e.center[1], x - e.center[0])
                sgn = 1.0 if e.sweep > 0 else -1.0
                a = (sgn * (phi - e.phi0)) % _TAU
                u = a / abs(e.sweep) if a <= abs(e.sweep) else (
                    0.0 if _TAU - a < a - abs(e.sweep) else 1.0)
            else:
                dd = np.subtract(e.end, e.start)
                L2 = float(dd @ dd)
                u = float(np.clip((p[0] - e.start) @ dd / L2, 0.0, 1.0)) if L2 > 0 else 0.0
            best, station = d, s0 + u * e.length
        s0 += e.length
    return station


def circular_radial_error(radius: float, speed: float, kv: float) -> float:
    """Steady radial error (m) of a circle run by two equal first-order (type-1) position
    loops: ``R (1 - 1/sqrt(1 + (v/(R K_v))^2))``, the TCP inside the circle.

    Each axis is the closed loop ``G(s) = K_v/(s + K_v)``; on a circle of radius ``R`` at the
    path speed ``v`` both axes are sinusoids of ``omega = v/R``, so the TCP runs on a circle
    of radius ``R |G(j omega)|`` (textbook: e.g. Koren, *Computer Control of Manufacturing
    Systems*, 1983, ch. 9; Altintas, *Manufacturing Automation*, ch. 6; docs/model.md §9).
    """
    w = speed / (radius * kv)
    return radius * (1.0 - 1.0 / math.sqrt(1.0 + w * w))


# ------------------------------------------------------------------------- walls


def offset_wall(element: PathElement, offset: float, side: int, n: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points of the programmed wall: the element offset by ``offset`` to ``side``.

    Parameters
    ----------
    element : PathElement
    offset : float
        Tool radius, m.
    side : {+1, -1}
        +1 left of the direction of travel, -1 right.
    n : int
        Number of points (evenly in the path parameter, end points included).

    Returns
    -------
    path_pts, wall_pts, normals : ndarray (m, 2)
        Points on the path, the wall points ``path + side offset n_left``, and the unit
        normals pointing from the path to the wall. Empty if the offset passes through an
        arc's centre (an inner wall of radius <= 0: the tool covers the centre).
    u : ndarray (m,)
        Path parameter of the points.
    """
    u = np.linspace(0.0, 1.0, max(int(n), 2))
    pts = element.point(u)
    nrm = side * element.left_normal(u)
    if element.kind == "arc":
        r = element.radius_start + (element.radius_end - element.radius_start) * u
        inner = (side > 0) == (element.sweep > 0)
        if inner and np.any(r <= offset):
            keep = r > offset
            pts, nrm, u = pts[keep], nrm[keep], u[keep]
    return pts, pts + offset * nrm, nrm, u


def wall_deviation(layers: Sequence[StockLayer], section: Sequence[PathElement],
                   path: Sequence[PathElement], tool_radius: float, *,
                   spacing: float = 1e-4, probe: float | None = None,
                   reached: float | None = None) -> dict:
    """Deviation (m) of the machined walls of a section from the programmed walls.

    For every layer the section's feed moves cut (``element.z < layer.z_top``) and both sides
    of each element, points ``P_w`` of the programmed wall (:func:`offset_wall`, one per
    ``spacing`` of path, at least 50 per element) are kept where

    * material remains behind the wall: the point ``probe`` beyond ``P_w`` along the normal
      lies in the layer's polygon (default probe ``0.1 R``: walls thinner than that, and
      overcuts deeper than that, are not seen as walls);
    * no other programmed feed move of the layer (``path``) passes closer than
      ``R - 1 um`` to ``P_w`` (there another move cut the wall away, e.g. at an inner
      corner);
    * the tool has passed the point of the path beside ``P_w``: its arc length along
      ``section`` is at most ``reached`` (a run that ends within a section, or at its end with
      the TCP behind the set-point by the following error, has not cut the wall beyond).

    The deviation of a point is its distance from the layer's boundary, ``> 0`` if ``P_w`` lies
    in the material (undercut: stock left), ``< 0`` if it lies in the cut (overcut). The
    distance to the nearest boundary equals the normal distance to the machined wall for a
    smooth wall whose deviation is small against its curvature radius.

    Parameters
    ----------
    layers : sequence of StockLayer
        The final workpiece (:func:`workpiece_layers`).
    section : sequence of PathElement
        The programmed moves of the section.
    path : sequence of PathElement
        The whole programmed path (feed moves), for the exclusion above.
    tool_radius : float
        R, m.
    spacing : float
        Path length between wall points, m.
    probe : float, optional
        Default ``0.1 * tool_radius``, m.
    reached : float, optional
        Arc length along ``section`` (its elements, in order) up to which the tool has
        cut (:func:`path_station`), m; default: all of it.

    Returns
    -------
    dict
        ``rms``, ``max`` (largest ``|w|``), ``mean`` in m (None without wall points),
        ``points`` (number of wall points), ``layers`` (layers with wall points).
    """
    import shapely

    R = float(tool_radius)
    probe = 0.1 * R if probe is None else float(probe)
    feeds = [e for e in path if e.feed]
    s_start, s0 = {}, 0.0  # arc length at the start of each element of the section
    for e in section:
        s_start.setdefault(id(e), s0)
        s0 += e.length
    devs = []
    n_layers = 0
    for layer in layers:
        cut = [e for e in section if e.feed and e.z < layer.z_top]
        others = [e for e in feeds if e.z < layer.z_top]
        if not cut or layer.polygon is None or layer.polygon.is_empty:
            continue
        poly = layer.polygon
        shapely.prepare(poly)
        tree = None
        found = 0
        for e in cut:
            n = max(50, int(math.ceil(e.length / spacing)) + 1)
            for side in (+1, -1):
                _, pw, nrm, u = offset_wall(e, R, side, n)
                if not len(pw):
                    continue
                beyond = pw + probe * nrm
                keep = shapely.contains_xy(poly, beyond[:, 0], beyond[:, 1])
                if reached is not None:
                    keep &= s_start.get(id(e), 0.0) + u * e.length <= reached
                if others and keep.any():  # NaN: no other move within R
                    dmin = np.abs(contour_error(pw[:, 0], pw[:, 1], others, search=R))
                    keep &= np.nan_to_num(dmin, nan=np.inf) >= R - 1e-6
                if not keep.any():
                    continue
                q = pw[keep]
                tree = tree or _segment_tree(poly)
                _, d = tree.query_nearest(shapely.points(q), return_distance=True,
                                          all_matches=False)
                inside = shapely.contains_xy(poly, q[:, 0], q[:, 1])
                devs.append(np.where(inside, d, -d))
                found += len(q)
        n_layers += found > 0
    if not devs:
        return {"rms": None, "max": None, "mean": None, "points": 0, "layers": 0}
    w = np.concatenate(devs)
    return {"rms": float(np.sqrt(np.mean(w * w))), "max": float(np.max(np.abs(w))),
            "mean": float(np.mean(w)), "points": int(len(w)), "layers": int(n_layers)}


def _segment_tree(poly):
    """An STRtree of the boundary segments of a (Multi)Polygon: the distance of many points
    from the boundary in O(log n) each (``shapely.distance`` to the whole boundary is O(n))."""
    import shapely

    segs = []
    for ring in shapely.get_rings(shapely.get_parts(poly)):
        c = shapely.get_coordinates(ring)
        segs.append(np.stack([c[:-1], c[1:]], axis=1))
    return shapely.STRtree(shapely.linestrings(np.concatenate(segs)))


# ------------------------------------------------------------------------- results


def path_meta(program, sections: dict, tool_radius: float, a_p: float | None) -> dict:
    """JSON-serialisable description of the programmed path for a result's ``meta``
    (``meta["accuracy"]``), so that a saved result can be evaluated without its inputs."""
    els = []
    for e in path_elements(program):
        els.append({"kind": e.kind, "start": list(e.start), "end": list(e.end), "z": e.z,
                    "center": None if e.center is None else list(e.center), "sweep": e.sweep,
                    "radius_start": e.radius_start, "radius_end": e.radius_end, "n": e.n,
                    "line": e.line, "feed": e.feed})
    return {"path": els, "section_n": {k: int(v) for k, v in sections.items()},
            "tool_radius": float(tool_radius), "a_p": None if a_p is None else float(a_p)}


def elements_from_meta(acc: dict) -> list[PathElement]:
    """Inverse of the ``path`` part of :func:`path_meta`."""
    out = []
    for d in acc["path"]:
        out.append(PathElement(
            kind=d["kind"], start=tuple(d["start"]), end=tuple(d["end"]), z=float(d["z"]),
            center=None if d["center"] is None else tuple(d["center"]),
            sweep=float(d["sweep"]), radius_start=float(d["radius_start"]),
            radius_end=float(d["radius_end"]), n=d["n"], line=int(d["line"]),
            feed=bool(d["feed"])))
    return out


def workpiece_layers(result) -> tuple[StockLayer, ...]:
    """The final workpiece of a co-simulation result as a tuple of :class:`StockLayer`.

    The 2-D model has one layer without Z extent: ``StockLayer(-inf, inf, polygon_final)``.
    Empty if the result holds no workpiece (e.g. a drive-only result).
    """
    layers = getattr(result, "workpiece_final", None)
    if layers:
        return tuple(layers)
    poly = getattr(result, "polygon_final", None)
    if poly is None:
        return ()
    return (StockLayer(-math.inf, math.inf, poly),)


def _cut_until(result) -> int:
    """Sample index up to which every tooth has cut: one spindle revolution before the last
    sample (a tooth passes every direction once per revolution), the last if it stood."""
    k = len(result.t) - 1
    if "psi" in result:
        psi = np.abs(np.asarray(result["psi"]) - result["psi"][-1])
        before = np.flatnonzero(psi >= _TAU)
        k = int(before[-1]) if len(before) else 0
    return k


def _reached(result, k: int, t0: float, t1: float, sec) -> float | None:
    """Arc length along the section's moves that the tool has cut by sample ``k``: all of
    it (None) if the section ended before, 0 if it starts after, else the station of the
    TCP at ``k`` on the section's own moves (a later pass over the same line is not
    mistaken for an earlier one)."""
    tk = float(result.t[k])
    if t1 <= tk:
        return None
    if t0 >= tk:
        return -1.0
    return path_station(result["tcp_x"][k], result["tcp_y"][k], sec)


#: Keys of :func:`accuracy_summary` per section label ``{s}`` (values in m, or None).
ACCURACY_KEYS = ("contour.{s}.rms", "contour.{s}.max", "wall.{s}.rms", "wall.{s}.max")


def accuracy_summary(result) -> dict:
    """Contour error and wall deviation of every section of a co-simulation result.

    Keys (m; None where there is nothing to measure), for every section label ``s`` of
    ``meta["sections"]``:

    ``contour.{s}.rms``, ``contour.{s}.max``, ``contour.{s}.mean``
        RMS, largest magnitude and mean of the contour error (:func:`contour_error`) of the
        TCP samples whose time lies in the section (within the analysed window).
    ``wall.{s}.rms``, ``wall.{s}.max``, ``wall.{s}.mean``, ``wall.{s}.points``
        Deviation of the machined wall (:func:`wall_deviation`, final workpiece).

    Empty without ``meta["accuracy"]`` (written by :func:`cascade_tune.cosimulate`).
    Computed once per result (kept with it; a result is not changed after the run).
    """
    memo = getattr(result, "__dict__", {})  # a result without one: a throwaway memo
    if "_accuracy_summary" not in memo:
        memo["_accuracy_summary"] = _accuracy_summary(result)
    return dict(memo["_accuracy_summary"])


def _accuracy_summary(result) -> dict:
    acc = result.meta.get("accuracy")
    if not acc or "tcp_x" not in result:
        return {}
    path = elements_from_meta(acc)
    tx, ty = np.asarray(result["tcp_x"]), np.asarray(result["tcp_y"])
    search = None
    if "x_ref" in result and len(tx):
        dev = np.hypot(tx - np.asarray(result["x_ref"]), ty - np.asarray(result["y_ref"]))
        search = float(np.max(dev)) * 1.01 + 1e-9
    t = result.t
    t_an = result.meta.get("t_start", -math.inf)
    layers = workpiece_layers(result)
    k_cut = _cut_until(result) if len(tx) else None
    out = {}
    for label, (t0, t1) in result.meta.get("sections", {}).items():
        m = (t >= max(t0, t_an)) & (t <= t1)
        e = contour_error(tx[m], ty[m], path, search) if m.any() else np.zeros(0)
        e = e[np.isfinite(e)]
        out[f"contour.{label}.rms"] = float(np.sqrt(np.mean(e * e))) if len(e) else None
        out[f"contour.{label}.max"] = float(np.max(np.abs(e))) if len(e) else None
        out[f"contour.{label}.mean"] = float(np.mean(e)) if len(e) else None
        n = acc["section_n"].get(label)
        sec = [el for el in path if el.n == n]
        reached = -1.0 if k_cut is None else _reached(result, k_cut, t0, t1, sec)
        w = (wall_deviation(layers, sec, path, acc["tool_radius"], reached=reached)
             if layers and sec else {"rms": None, "max": None, "mean": None, "points": 0})
        for k in ("rms", "max", "mean", "points"):
            out[f"wall.{label}.{k}"] = w[k]
    return out
