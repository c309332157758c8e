"""The process part of experiment files: strict loading, pass-through tables, the paper."""

import math

import numpy as np
import pytest
import shapely
from process_files import MINIMAL_PROCESS
from shapely.geometry import LineString

from cascade_tune._toml import ParameterError, data_path
from cascade_tune.process import Cutter, load_process_setup

MM = 1e-3


@pytest.fixture(scope="module")
def paper():
    return load_process_setup("paper_2022")


def test_paper_setup_matches_section_4(paper):
    assert paper.dt == 1e-4 and paper.force_model == "paper"
    c = paper.cutter
    assert (c.diameter, c.teeth, c.kappa_deg) == (40 * MM, 5, 90.0)
    assert paper.a_p == pytest.approx(2 * MM)
    assert paper.workpiece.area == pytest.approx(0.06**2)
    assert paper.material.kienzle.kc11_N_mm2 == 2000.0
    assert paper.sections == {"A": 110, "B": 120, "C": 130}
    # the co-simulation's tables (if present) are passed through, never interpreted here
    assert set(paper.passthrough) <= {"machine", "gains", "cosim", "paper"}
    assert paper.rapid_rate == pytest.approx(0.6)


def test_paper_geometry_path_at_45_deg_with_ae_8mm_climb(paper):
    prog = paper.program
    segs = [s for s in prog if s.n in (110, 120, 130)]
    start, end = segs[0].start[:2], segs[-1].end[:2]
    d = np.subtract(end, start)
    assert math.degrees(math.atan2(d[1], d[0])) == pytest.approx(-45.0, abs=1e-6)
    assert np.hypot(*d) == pytest.approx(44.7 * MM, abs=1e-9)  # the paper's total length
    part = paper.workpiece.polygon
    u = d / np.hypot(*d)
    right = np.array([u[1], -u[0]])
    R = paper.cutter.radius
    # the part lies to the right of the path (climb with M3), 12 mm from it: a_e = 8 mm
    for s in segs:
        p = np.array(s.end[:2])
        assert part.distance(shapely.Point(*p)) == pytest.approx(R - 8 * MM, abs=1e-8)
        assert part.contains(shapely.Point(*(p + right * (R - 7.9 * MM))))
    # A starts 0.35 mm before the part's corner passes the tool centre line
    assert part.distance(shapely.Point(*start)) == pytest.approx(
        math.hypot(0.35 * MM, R - 8 * MM), abs=1e-8)
    # ... and sections A-C are in the steady cut to within 0.35 mm at both ends
    ray = LineString([start - 30 * MM * u, end + 30 * MM * u]).offset_curve(-(R - 8 * MM))
    edge = ray.intersection(part.boundary.buffer(1e-9))
    e0, e1 = shapely.get_coordinates(edge)[[0, -1]]
    xi = lambda p: float(np.dot(np.asarray(p) - start, u))  # noqa: E731
    L_front = math.sqrt(R**2 - (R - 8 * MM) ** 2)  # 16 mm: front of the cut ahead of TCP
    assert xi(e0) - 0.0 == pytest.approx(0.35 * MM, abs=1e-6)  # full engagement at +0.35
    assert xi(e1) - L_front - 44.7 * MM == pytest.approx(-0.35 * MM, abs=1e-6)
    assert prog.segments[0].spindle_dir in (-1, 0)
    assert all(s.spindle_dir == -1 for s in segs)  # M3


def test_section_labels_of_samples(paper):
    sp = paper.setpoints()
    lab = paper.section_of_samples(sp)
    for label, n in paper.sections.items():
        sl = sp.samples_of_n(n)
        assert (lab[sl] == label).all()
        assert (lab == label).sum() == sl.stop - sl.start
    assert lab[0] == "" and lab[-1] == ""


def _exp(tmp_path, body, name="e.toml"):
    f = tmp_path / name
    f.write_text(body)
    return f


GOOD = MINIMAL_PROCESS


def test_minimal_file_defaults_and_passthrough(exp_dir):
    body = GOOD + """
[machine]
file = "dnm500"
[gains.x]
kv = 33.3
[cosim]
anything = [1, 2]
[paper]
fig = 8
"""
    s = load_process_setup(_exp(exp_dir, body))
    assert s.dt == 1e-4 and s.profile == "constant" and s.force_model == "paper"
    assert set(s.passthrough) == {"machine", "gains", "cosim", "paper"}
    assert s.passthrough["gains"] == {"x": {"kv": 33.3}}
    assert s.gcode_path == exp_dir / "g.ngc"
    assert s.workpiece.bounds == pytest.approx((-5 * MM, -10 * MM, 5 * MM, 10 * MM))
    assert isinstance(s.cutter, Cutter) and s.cutter.teeth == 2
    sp = s.setpoints(fixed=False)
    assert sp.variable_step and sp.duration == pytest.approx(10 / 100 * 60)


def test_polygon_workpiece_and_cutter_options(exp_dir):
    body = GOOD.replace(
        'shape = "rectangle"\nwidth_mm = 10.0\nheight_mm = 20.0\ncenter_mm = [0.0, 0.0]',
        'shape = "polygon"\npolygon_mm = [[0, 0], [10, 0], [10, 10], [0, 10]]\n'
        'holes_mm = [[[2, 2], [4, 2], [4, 4]]]\nangle_deg = 90.0',
    ) + "pitch_deg = [170.0, 190.0]\nrunout_um = [3.0, -2.0]\nkappa_deg = 45.0\n"
    s = load_process_setup(_exp(exp_dir, body))
    assert s.workpiece.area == pytest.approx((100 - 2) * MM**2)
    assert s.cutter.runout == pytest.approx((3e-6, -2e-6))
    assert s.cutter.pitch_deg == (170.0, 190.0) and s.cutter.kappa_deg == 45.0


@pytest.mark.parametrize(
    "old, new, key, msg",
    [
        ('name = "t"', 'name = "t"\nmachin = 1', "machin", "did you mean 'machine'"),
        ("teeth = 2", "teeth = 2\nflutes = 2", "process.cutter.flutes", "unknown key"),
        ("teeth = 2", "teeth = 0", "process.cutter.teeth", ">= 1"),
        ("teeth = 2", 'teeth = "2"', "process.cutter.teeth", "integer"),
        ("a_p_mm = 1.0", "", "process.workpiece.a_p_mm", "missing"),
        ('shape = "rectangle"', 'shape = "circle"', "process.workpiece.shape", "one of"),
        ("width_mm = 10.0\n", "", "process.workpiece.width_mm", "missing required"),
        ("center_mm = [0.0, 0.0]", "center_mm = [0.0]", "process.workpiece.center_mm",
         "[x, y]"),
        ('gcode = "g.ngc"', 'gcode = "nope.ngc"', "process.gcode", "not found"),
        ('material = "x2crnimo17-12-2"', 'material = "unobtainium"', "process.material",
         "not found"),
        ("[process.cutter]", "[process.toolpath]\nprofile = \"s\"\n[process.cutter]",
         "process.toolpath.profile", "one of"),
        ("[process.cutter]", "[process.sections]\nA = 99\n[process.cutter]",
         "process.sections.A", "no motion on N99"),
        ('material = "x2crnimo17-12-2"', 'material = "x2crnimo17-12-2"\ndt = -1.0',
         "process.dt", "> 0"),
        ("teeth = 2", "teeth = 2\npitch_deg = [100.0, 100.0]", "process.cutter.pitch_deg",
         "sum to 360"),
    ],
)
def test_strict_errors_name_file_and_key(exp_dir, old, new, key, msg):
    assert old in GOOD
    f = _exp(exp_dir, GOOD.replace(old, new, 1))
    with pytest.raises(ParameterError) as e:
        load_process_setup(f)
    assert e.value.key == key, str(e.value)
    assert msg in str(e.value) and str(f) in str(e.value)


def test_invalid_polygon_and_gcode_errors(exp_dir):
    body = GOOD.replace(
        'shape = "rectangle"\nwidth_mm = 10.0\nheight_mm = 20.0\ncenter_mm = [0.0, 0.0]',
        'shape = "polygon"\npolygon_mm = [[0, 0], [10, 10], [10, 0], [0, 10]]')
    with pytest.raises(ParameterError, match="Self-intersection") as e:
        load_process_setup(_exp(exp_dir, body))
    assert e.value.key == "process.workpiece.polygon"
    (exp_dir / "g.ngc").write_text("G1 X1 F1\nG41 X2\n")
    with pytest.raises(ParameterError, match=r"g\.ngc:2:1: cutter radius compensation") as e:
        load_process_setup(_exp(exp_dir, GOOD))
    assert e.value.key == "process.gcode"
    with pytest.raises(ParameterError, match="missing required table"):
        load_process_setup(_exp(exp_dir, 'name = "x"\n'))
    with pytest.raises(ParameterError, match="file not found"):
        load_process_setup(exp_dir / "missing.toml")


def test_shipped_file_is_the_default_and_found_by_stem():
    s = load_process_setup()
    assert s.source == str(data_path("experiments", "paper_2022.toml"))
