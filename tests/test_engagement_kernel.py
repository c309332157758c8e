"""The compiled engagement kernel (tri-dexel stock, issue 19) against the shapely reference
engine: chips per tooth and step, forces, removed area on seeded random programs and on the
paper job; its primitives against exact set arithmetic; the 2.5-D stock (two passes, plunges,
rapids above the top); """

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from cascade_tune.process import (
    Cutter,
    ProcessError,
    Workpiece,
    _stock,
    load_material,
    load_process_setup,
    parse_gcode,
    simulate_process,
)
from cascade_tune.process.stock import DEFAULT_RESOLUTION, DexelStock, stock_bands

MM = 1e-3
S = DEFAULT_RESOLUTION
#: The issue's agreement target for the aggregate figures (mean force, RMS chip, area).
REL = 0.005


@pytest.fixture(scope="module")
def steel():
    return load_material()


def _rms(h):
    return float(np.sqrt(np.mean(h[h > 0] ** 2)))


def _agree(c, r):
    """Compiled ``c`` against shapely ``r``: the per-step chip bound and the aggregates."""
    eng = (c.h > 0) | (r.h > 0)
    assert eng.sum() > 200  # the comparison covers real cutting
    dh = np.abs(c.h - r.h)[eng]
    # the boundary a ray meets is located to within s/2 across the lines of the family it is
    # about parallel to, and exactly along the other's: a chip is off by at most s, except
    # where the tip meets a corner of the material (the lines cut corners by up to s) with
    # the ray nearly along one of its faces (the error grows as 1 / sin of that angle):
    # isolated first contacts, fewer than 0.5 % of the engaged steps
    assert np.quantile(dh, 0.995) <= S
    # exact (to rounding) wherever the boundary is a straight edge or a tooth path chord
    assert np.median(dh) < 1e-12
    assert abs(_rms(c.h) / _rms(r.h) - 1) < REL
    Fc, Fr = np.linalg.norm(c.F.mean(axis=0)), np.linalg.norm(r.F.mean(axis=0))
    assert abs(Fc / Fr - 1) < REL
    assert abs(c.area_removed / r.area_removed - 1) < REL
    return float(dh.max())


def _random_job(seed):
    """A line into a block then an arc (CW or CCW), the whole setup rotated at random:
    a_e from a sliver to a full slot, climb or conventional, 2 to 6 teeth."""
    rng = np.random.default_rng(seed)
    teeth = int(rng.choice([2, 3, 4, 6]))
    D = float(rng.uniform(10, 30)) * MM
    R = D / 2
    rpm = float(rng.uniform(2000, 6000))
    fz = float(rng.uniform(0.04, 0.15)) * MM
    feed_mm_min = fz * teeth * rpm / MM
    a_e = float(rng.choice([0.2 * MM, rng.uniform(0.1, 0.9) * D, D]))
    side = float(rng.choice([-1.0, 1.0]))  # material to the right (-1) or left (+1)
    ang = float(rng.uniform(0, 2 * math.pi))
    c, s = math.cos(ang), math.sin(ang)

    def rot(p):
        return (c * p[0] - s * p[1], s * p[0] + c * p[1])

    # block in path coordinates: along [0, 80 mm], across from the wall at side*(R - a_e)
    wall = side * (R - a_e)
    far = side * 60 * MM
    block = [rot(p) for p in ((0, wall), (80 * MM, wall), (80 * MM, far), (0, far))]
    start = rot((-R - 0.3 * MM, 0.0))
    p1 = rot((6 * MM, 0.0))
    turn = float(rng.choice([-1.0, 1.0]))  # arc centre to the left (+1, G3) or right
    ra = float(rng.uniform(1.2, 3.0)) * R
    cen = rot((6 * MM, turn * ra))
    phi = math.radians(float(rng.uniform(40, 120)))
    a0 = math.atan2(p1[1] - cen[1], p1[0] - cen[0])
    a1 = a0 + turn * phi
    p2 = (cen[0] + ra * math.cos(a1), cen[1] + ra * math.sin(a1))
    g = "G3" if turn > 0 else "G2"
    text = (f"M{3 if rng.random() < 0.5 else 4} S{rpm:.3f}\n"
            f"G1 X{p1[0] / MM:.6f} Y{p1[1] / MM:.6f} F{feed_mm_min:.4f}\n"
            f"{g} X{p2[0] / MM:.6f} Y{p2[1] / MM:.6f} I{(cen[0] - p1[0]) / MM:.6f} "
            f"J{(cen[1] - p1[1]) / MM:.6f}\nM30")
    prog = parse_gcode(text, initial_position=(start[0], start[1], 0.0))
    wp = Workpiece(Polygon(block), a_p=1.0 * MM)
    return prog, Cutter(D, teeth), wp, 6 * MM / (feed_mm_min * MM / 60) + 0.25


@pytest.mark.parametrize("seed", range(8))
def test_compiled_equals_shapely_on_random_programs(seed, steel):
    prog, cutter, wp, t_end = _random_job(seed)
    c = simulate_process(prog, cutter, wp, steel, t_end=t_end)
    r = simulate_process(prog, cutter, wp, steel, t_end=t_end, engine="shapely")
    assert c.engine == "compiled" and r.engine == "shapely"
    _agree(c, r)


def test_compiled_equals_shapely_on_the_paper_job():
    setup = load_process_setup("paper_2022")
    t_end = setup.setpoints().t[setup.setpoints().samples_of_n(110).start] + 0.8
    c = setup.simulate(t_end=t_end)
    r = setup.simulate(t_end=t_end, engine="shapely")
    _agree(c, r)


def test_agreement_check_can_fail(steel):
    """The comparison is not vacuous: a coarse spacing breaks the per-step bound at s."""
    prog, cutter, wp, t_end = _random_job(0)
    c = simulate_process(prog, cutter, wp, steel, t_end=t_end, resolution=200e-6)
    r = simulate_process(prog, cutter, wp, steel, t_end=t_end, engine="shapely")
    with pytest.raises(AssertionError):
        _agree(c, r)


def test_insertion_sort_equals_numpy_sort():
    """The crossings of a line are sorted in place (``line_intervals``): empty, one, ties,
    sorted, reversed and random rows."""
    from cascade_tune.process._stock import _insertion_sort

    rng = np.random.default_rng(5)
    rows = [np.empty(0), np.array([3.0]), np.array([2.0, 1.0, 2.0, 1.0]),
            np.arange(9.0), np.arange(9.0)[::-1].copy()]
    rows += [rng.normal(size=m) for m in rng.integers(2, 40, 30)]
    rows += [rng.integers(0, 4, 25).astype(float)]
    for a in rows:
        ref = np.sort(a)
        _insertion_sort(a)
        assert np.array_equal(a, ref)


def test_subtract_equals_set_arithmetic():
    """Interval subtraction against set arithmetic on a grid; every end point keeps its
    slope (interval m: a, b, g_a, g_b at 4 m ..), the two new ones get the cut's."""
    rng = np.random.default_rng(1)
    grid = np.linspace(0, 1, 2001)
    for _ in range(300):
        n = int(rng.integers(0, 5))
        ends = np.sort(rng.uniform(0, 1, 2 * n))
        line = np.zeros(4 * 8)
        line[0:4 * n:4], line[1:4 * n:4] = ends[0::2], ends[1::2]
        line[2:4 * n:4], line[3:4 * n:4] = ends[0::2] + 10.0, ends[1::2] + 10.0  # slope tags
        lo, hi = np.sort(rng.uniform(-0.1, 1.1, 2))
        mask = np.zeros(grid.size, bool)
        for k in range(n):
            mask |= (grid > ends[2 * k]) & (grid < ends[2 * k + 1])
        want = mask & ~((grid >= lo) & (grid <= hi))
        m = _stock._subtract(line[None], 0, n, lo, hi, 8, -1.0, -2.0)
        got = np.zeros(grid.size, bool)
        for k in range(m):
            assert line[4 * k] < line[4 * k + 1]
            got |= (grid > line[4 * k]) & (grid < line[4 * k + 1])
        assert np.array_equal(got, want)
        for k in range(m):
            for u, g in ((line[4 * k], line[4 * k + 2]), (line[4 * k + 1], line[4 * k + 3])):
                assert g == (-1.0 if u == lo else (-2.0 if u == hi else u + 10.0))
    # a split beyond the capacity is reported, not written
    line = np.array([0.0, 1.0, 0, 0, 2.0, 3.0, 0, 0])
    assert _stock._subtract(line[None], 0, 2, 0.4, 0.6, 2, 0.0, 0.0) == -1


def test_convex_hull_equals_qhull_on_fans_and_degenerate_sets():
    """The hull of the sweep polygons (natural merge sort + monotone chain) against qhull
    (scipy): tooth fans (runs of edge tips and TCPs, both spin directions), random points,
    repeated points and collinear runs. (GEOS is not the reference here: on some fans with
    near-collinear TCP points its hull misses ~1 % of the area that qhull and ours cover.)"""
    from scipy.spatial import ConvexHull

    from cascade_tune.process._kernel import convex_hull, lex_order

    rng = np.random.default_rng(7)
    sets = []
    for _ in range(40):  # fans: TCP along a short line, tips over up to a quarter turn
        n = int(rng.integers(2, 120))
        t = np.linspace(0.0, 1.0, n)
        th = rng.uniform(-np.pi, np.pi) + rng.choice([-1, 1]) * rng.uniform(0.01, 1.6) * t
        cx = 1e-3 * t * rng.normal()
        cy = 1e-3 * t * rng.normal()
        r = 0.01
        sets.append((np.r_[cx + r * np.cos(th), cx], np.r_[cy + r * np.sin(th), cy]))
    for _ in range(40):
        n = int(rng.integers(3, 60))
        sets.append((rng.normal(size=n), rng.normal(size=n)))
    g = rng.integers(0, 4, (30, 2)).astype(float)  # repeated and collinear grid points
    sets.append((g[:, 0], g[:, 1]))
    for px, py in sets:
        order = lex_order(px, py)
        keys = list(zip(px[order], py[order], strict=True))
        assert keys == sorted(keys)
        h = convex_hull(px, py)
        ref = ConvexHull(np.column_stack([px, py]))
        pts = set(zip(px.tolist(), py.tolist(), strict=True))
        assert all(tuple(v) in pts for v in h.tolist())  # vertices are input points
        got = Polygon(h)
        assert got.is_valid and got.exterior.is_ccw
        assert abs(got.area - ref.volume) <= 1e-12 * ref.volume  # qhull: volume is area
    assert convex_hull(np.linspace(0, 1, 9), 2 * np.linspace(0, 1, 9)).shape[0] == 2  # a line
    g = sets[-1]
    assert convex_hull(*g).shape[0] == len(ConvexHull(np.column_stack(g)).vertices)


def test_stocks_of_one_part_are_independent():
    """Two stocks of the same part share the memoised initial lines, not their material:
    cutting one leaves the other whole."""
    wp = Workpiece.rectangle(0.02, 0.01, center=(0.0, 0.0), a_p=1e-3)
    a = DexelStock(wp, [(-np.inf, np.inf)])
    b = DexelStock(wp, [(-np.inf, np.inf)])
    full = b.area()
    assert full == pytest.approx(2e-4, rel=1e-9)
    sq = np.array([[-0.005, -0.005], [0.005, -0.005], [0.005, 0.005], [-0.005, 0.005]])
    assert _stock.remove_convex(a.iv, a.cnt, a.gp, 0, sq[:, 0].copy(), sq[:, 1].copy())
    assert a.area() == pytest.approx(full - 1e-4, rel=1e-6)
    assert b.area() == full
    assert DexelStock(wp, [(-np.inf, np.inf)]).area() == full


def test_stock_area_point_location_and_convex_removal():
    poly = Point(0.0, 0.0).buffer(20 * MM, quad_segs=64).difference(
        Polygon([(-5 * MM, -5 * MM), (5 * MM, -5 * MM), (0, 8 * MM)]))
    st = DexelStock(Workpiece(poly, a_p=MM), [(-math.inf, math.inf)])
    # the lines' interval lengths integrate the area (midpoint rule, error ~ perimeter * s^2)
    assert st.area() == pytest.approx(poly.area, rel=1e-4)
    rng = np.random.default_rng(2)
    iv, cnt, gp = st.iv, st.cnt, st.gp
    b = shapely.boundary(poly)
    for x, y in rng.uniform(-22 * MM, 22 * MM, (400, 2)):
        if b.distance(Point(x, y)) > S:  # away from the boundary by more than the spacing
            assert _stock.point_in_material(iv, cnt, gp, 0, x, y) == poly.contains(Point(x, y))
    # removing a convex polygon removes its area from the material
    sq = Polygon([(2 * MM, 2 * MM), (15 * MM, 4 * MM), (12 * MM, 14 * MM), (3 * MM, 11 * MM)])
    xy = np.asarray(sq.exterior.coords)[:-1]
    a0 = st.area()
    assert _stock.remove_convex(iv, cnt, gp, 0, xy[:, 0].copy(), xy[:, 1].copy())
    assert a0 - st.area() == pytest.approx(poly.intersection(sq).area, rel=1e-3)
    assert st.polygon().symmetric_difference(poly.difference(sq)).area < 1e-3 * sq.area


@pytest.mark.parametrize("angle_deg, frac", [(45.0, 0.5), (0.9, 0.5), (60.0, 0.3),
                                              (80.0, 0.3)])
def test_a_corner_between_two_lines_is_kept(angle_deg, frac):
    """A cut's vertex between two lines (a wedge pointing into the material, its edges at
    ``angle_deg`` to the lines' normal, its apex at ``frac`` of the strip) is where the two
    edges through the lines' end points meet: a ray along the lines through the apex
    measures the exact depth to it (rounding). The chord between the lines cuts that corner
    by ``2 d1 d2 tan(angle) / s`` (d1, d2: the apex's distances to the lines; 5 um for a
    right angle midway, 78 nm for the 1.8 deg turn of an edge-tip sample per step), which is
    what the lines give without the end points' slopes, and what they keep where the corner
    lies farther than s from the chord (80 deg: 24 um; ``_stock._kink``)."""
    wp = Workpiece.rectangle(0.01, 0.01, center=(0.005, 0.005), a_p=1e-3)
    st = DexelStock(wp, [(-np.inf, np.inf)])
    iv, cnt, gp = st.iv, st.cnt, st.gp
    s = gp[2]
    i = int(gp[3]) // 2  # a line across the middle of the part
    y_v = gp[1] + (i + gp[5] + frac) * s  # the apex, between lines i and i + 1
    x_v = 0.005
    t = math.tan(math.radians(angle_deg))  # |du/dv| of the edges
    h = 2e-3
    wedge = np.array([[x_v - h * t, y_v - h], [x_v, y_v], [x_v - h * t, y_v + h],
                      [x_v - h * t - 3e-3, y_v + h], [x_v - h * t - 3e-3, y_v - h]])
    assert _stock.remove_convex(iv, cnt, gp, 0, wedge[:, 0].copy(), wedge[:, 1].copy())
    ex = x_v + 1e-3
    d1, d2 = frac * s, (1 - frac) * s
    corner = 2 * d1 * d2 * t / s  # the chord's error at the apex
    depth = _stock._ray_chip(iv, cnt, gp, 0, ex, y_v, -1.0, 0.0, 5e-3)
    if corner <= s:
        assert depth == pytest.approx(1e-3, abs=1e-12)
    else:  # a corner farther than s from the chord: the chord
        assert depth - 1e-3 == pytest.approx(corner, rel=1e-6)
    # the same cut without the slopes: the chord's corner error
    iv[..., 2::4] = np.nan
    iv[..., 3::4] = np.nan
    chord = _stock._ray_chip(iv, cnt, gp, 0, ex, y_v, -1.0, 0.0, 5e-3)
    assert chord - 1e-3 == pytest.approx(corner, rel=1e-6)


@pytest.mark.parametrize("slope", [-0.004, -0.0007, 0.0007, 0.004])
def test_oblique_rays_near_a_corner_between_lines(slope):
    """Rays slightly oblique to the lines (crossing strips up and down) towards a wedge's
    apex between two lines: the depth equals the exact distance to the wedge (shapely), also
    where the ray crosses the strip that holds the corner."""
    wp = Workpiece.rectangle(0.01, 0.01, center=(0.005, 0.005), a_p=1e-3)
    st = DexelStock(wp, [(-np.inf, np.inf)])
    iv, cnt, gp = st.iv, st.cnt, st.gp
    s = gp[2]
    i = int(gp[3]) // 2
    y_v = gp[1] + (i + gp[5] + 0.4) * s
    x_v = 0.005
    t = 0.3  # |du/dv| of the edges
    h = 2e-3
    wedge = np.array([[x_v - h * t, y_v - h], [x_v, y_v], [x_v - h * t, y_v + h],
                      [x_v - h * t - 3e-3, y_v + h], [x_v - h * t - 3e-3, y_v - h]])
    assert _stock.remove_convex(iv, cnt, gp, 0, wedge[:, 0].copy(), wedge[:, 1].copy())
    for off in np.linspace(-1.5 * s, 1.5 * s, 13):  # rays ending around the apex
        d = np.array([-1.0, slope]) / math.hypot(1.0, slope)
        e = np.array([x_v + 1e-3, y_v + off]) - 1e-3 * slope * np.array([0.0, 1.0])
        r = 5e-3
        ray = shapely.LineString([tuple(e), tuple(e + r * d)])
        hit = ray.intersection(Polygon(wedge).boundary)
        pts = np.array([p.coords[0] for p in getattr(hit, "geoms", [hit])])
        want = float(np.min(np.hypot(*(pts - e).T)))
        got = _stock._ray_chip(iv, cnt, gp, 0, e[0], e[1], d[0], d[1], r)
        assert got == pytest.approx(want, abs=1e-11), off


def test_two_pass_job_second_pass_cuts_with_the_force_of_the_first():
    setup = load_process_setup("two_pass")
    res = setup.simulate()
    sec = setup.section_of_samples(res.setpoints)
    F = {}
    for lab in ("P1", "P2"):
        t = res.setpoints.t[sec == lab]
        sel = (res.t > t[0] + 1.2) & (res.t < t[-1] - 1.0)  # steady: in the block, full arc
        F[lab] = res.F[sel].mean(axis=0)
        assert np.linalg.norm(F[lab]) > 100  # real cutting in both passes
    # the same engagement and 1.5 mm of new material: the same mean force (0.5 %)
    assert np.linalg.norm(F["P2"] - F["P1"]) / np.linalg.norm(F["P1"]) < REL
    # both bands end with the strip removed along the wall, the rapid at Z+5 removed nothing
    layers = res.workpiece_final
    assert [(L.z_bottom, L.z_top) for L in layers] == [(-1.5 * MM, 0.0), (-3 * MM, -1.5 * MM)]
    strip = 40 * MM * 5 * MM
    for L in layers:
        assert L.polygon.area == pytest.approx(setup.workpiece.area - strip, rel=REL)
    assert layers[0].polygon.symmetric_difference(layers[1].polygon).area < 1e-3 * strip


def _two_pass_variant(text_from, text_to, steel):
    setup = load_process_setup("two_pass")
    src = setup.gcode_path.read_text().replace(text_from, text_to)
    prog = parse_gcode(src, source="two_pass_variant.ngc")
    return simulate_process(prog, setup.cutter, setup.workpiece, steel)


def test_plunge_and_rapid_into_material_are_errors_naming_the_line(steel):
    with pytest.raises(ProcessError, match=r"two_pass_variant.ngc:.*N150.*plunges"):
        _two_pass_variant("N150 G1 Z-3 F600 ", "N145 G0 X10 Y5\nN150 G1 Z-3 F600 ", steel)
    with pytest.raises(ProcessError, match=r"two_pass_variant.ngc:.*N130.*rapid move"):
        _two_pass_variant("N120 G0 Z5", "N120 G0 Z-1", steel)


def test_stock_bands_and_2d_meaning():
    prog = parse_gcode("G0 Z5\nG1 Z-1 F100\nG1 X10\nG1 Z-2.5\nG1 X0\nG1 Z-30\nM30")
    wp = Workpiece.rectangle(0.02, 0.02, top=0.0, bottom=-0.01)
    assert stock_bands(wp, prog) == [(-1e-3, 0.0), (-2.5e-3, -1e-3), (-0.01, -2.5e-3)]
    assert stock_bands(Workpiece.rectangle(0.02, 0.02, a_p=1e-3), prog) == [
        (-math.inf, math.inf)]
