"""RS274/NGC (LinuxCNC dialect) interpreter for the subset a 2-D milling study needs.

The paper (Ju et al. 2022, Sect. 3.2, Fig. 2) starts from "the file in G-code format"; this
module turns such a file into motion segments in SI units. It is our own interpreter (the
PyPI ones are GPL or unmaintained) and follows the LinuxCNC G-code reference
(https://linuxcnc.org/docs/html/gcode/overview.html, "G-code overview" and "G codes").

Supported
---------
* Motion (modal group 1): ``G0`` rapid, ``G1`` linear feed, ``G2``/``G3`` arcs (clockwise /
  counter-clockwise seen from +Z) in centre format (``I``/``J``, full circles when the end
  point equals the start point) and radius format (``R``, negative R = arc > 180 deg), with
  optional ``Z`` (helix) and ``P`` (number of turns, LinuxCNC). ``G80`` cancels the modal
  motion. Axis words on a line without a G word repeat the active motion mode (modal motion).
* ``G17`` (XY plane, the only plane), ``G20``/``G21`` (inch / mm), ``G90``/``G91``
  (absolute / incremental), ``G90.1``/``G91.1`` (absolute / incremental arc centre, default
  ``G91.1`` as LinuxCNC), ``G94`` (units per minute feed, the only feed mode).
* ``G40``, ``G49``, ``G54``: accepted because within this subset they are identities
  (cutter compensation is never on, no tool length offset, G54 is the only -- zero -- work
  offset). They appear in almost every CAM safety line. ``G41``/``G42``/``G43``/``G55``... are
  errors.
* ``F`` (feed in units/min), ``S`` (spindle speed in rpm), ``M3``/``M4``/``M5`` (spindle
  CW / CCW / stop), ``M2``/``M30`` (end of program: later lines are not executed).
* ``N`` line numbers (first word of a line), ``( )`` and ``;`` comments, block delete ``/`` as
  the first character, ``%`` program delimiters (a file that starts with ``%`` ends at the
  next ``%``), upper/lower case, spaces and tabs anywhere outside comments.

Semantics follow LinuxCNC: the order of execution within a line (F and S before M3/M4/M5,
plane and units before distance mode, motion last, M2/M30 after the motion), at most one word
of each modal group per line, the same letter at most once, ``N`` first. Feed, positions and
spindle speed are converted to SI when read, so a later ``G20``/``G21`` does not change a feed
already in effect (modern LinuxCNC behaviour). Note the LinuxCNC consequence: in ``G20 F10``
after ``G21`` the ``F10`` is still read in mm/min (F is executed before G20/G21); axis words on
that line are in inches.

Arc checks are LinuxCNC's (``interp_arc.cc``, ``interp_internal.hh``): for centre-format arcs
the start and end radius may differ by at most ``2*0.01*sqrt(2)`` mm (``2*0.001*sqrt(2)`` inch)
*and* by at most 0.1 % of the radius, otherwise "radius to end of arc differs from radius to
start"; radii below 0.00127 mm (5e-5 inch) are zero-radius errors; an R-format arc whose half
chord exceeds ``|R|`` by more than 0.00127 mm cannot reach its end point. A small accepted
mismatch is executed, as LinuxCNC does, as a spiral with the radius varying linearly with
angle (the arc keeps the programmed centre and reaches the programmed end point).

Everything else -- unknown letters, unsupported G/M codes, cutter compensation ``G41``/``G42``,
canned cycles ``G81``..``G89``, dwell, tool change, coolant, parameters ``#``, expressions
``[ ]``, O-words -- raises :class:`GCodeError` naming the line and column. Nothing is ignored
silently.

Units of the result: metres, metres per second (feed), radians per second (spindle speed,
``spindle_speed``; ``spindle_rpm`` gives rpm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import read_text

__all__ = ["GCodeError", "Segment", "Program", "parse_gcode", "read_gcode"]

MM = 1e-3
INCH = 25.4e-3

# LinuxCNC interp_internal.hh tolerances, in program units (mm resp. inch).
_SPIRAL_ABS_TOL = {"mm": 2 * 0.01 * math.sqrt(2), "inch": 2 * 0.001 * math.sqrt(2)}
_SPIRAL_REL_TOL = 0.001
_RADIUS_TOL = {"mm": 0.00005 * 25.4, "inch": 0.00005}
_TINY = 1e-12  # LinuxCNC TINY, for the semicircle allowance of R-format arcs
_MAX_TURNS = 10_000


class GCodeError(InputError):
    """A G-code program is invalid or outside the supported subset.

    Attributes
    ----------
    source : str
        File name or ``"<string>"``.
    line : int
        1-based line number in the source text.
    column : int
        1-based column of the offending character or word (0 when the whole line is meant).
    reason : str
        The message without the location.
    """

    def __init__(self, reason: str, line: int, column: int = 0, source: str | None = None):
        self.source = source or "<string>"
        self.line = int(line)
        self.column = int(column)
        self.reason = reason
        where = f"{self.source}:{self.line}" + (f":{self.column}" if column else "")
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Segment:
    """One motion of the program, SI units.

    Attributes
    ----------
    kind : {"rapid", "line", "arc"}
    start, end : tuple of float
        (x, y, z) in m.
    feed : float
        Programmed path feed rate in m/s (0.0 for rapids, which move at the machine's rapid
        rate chosen when set-points are generated).
    spindle_speed : float
        Spindle speed magnitude in rad/s (``S`` converted from rpm; 0 when stopped).
    spindle_dir : int
        +1 counter-clockwise seen from +Z (``M4``), -1 clockwise (``M3``), 0 stopped (``M5``).
    line : int
        1-based source line.
    n : int or None
        The ``N`` number of the line, if any.
    center : tuple of float or None
        Arc centre (x, y) in m.
    sweep : float
        Signed swept angle of an arc in rad (+ CCW, - CW), full turns included; 0 for lines.
    radius_start, radius_end : float
        Arc radii at start and end in m (equal up to the LinuxCNC spiral tolerance).
    """

    kind: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    feed: float
    spindle_speed: float
    spindle_dir: int
    line: int
    n: int | None = None
    center: tuple[float, float] | None = None
    sweep: float = 0.0
    radius_start: float = 0.0
    radius_end: float = 0.0

    @property
    def spindle_rpm(self) -> float:
        """Spindle speed in rpm."""
        return self.spindle_speed * 60.0 / (2.0 * math.pi)

    @property
    def is_feed(self) -> bool:
        """True for feed moves (G1/G2/G3), False for rapids (G0)."""
        return self.kind != "rapid"

    @property
    def length(self) -> float:
        """Path length in m (arcs: spiral/helix length by 16-point Gauss-Legendre)."""
        if self.kind != "arc":
            return math.dist(self.start, self.end)
        u, w = np.polynomial.legendre.leggauss(16)
        u = 0.5 * (u + 1.0)
        d = self.derivative(u)
        return float(0.5 * np.sum(w * np.linalg.norm(d, axis=1)))

    def point(self, u) -> np.ndarray:
        """Position (..., 3) in m at the path parameter ``u`` in [0, 1].

        Lines: linear in ``u``. Arcs: angle, radius and z linear in ``u``
        (``phi = phi0 + sweep*u``, ``r = r0 + (r1 - r0)*u``), i.e. a circle, helix or the
        LinuxCNC spiral; ``u`` is proportional to arc length for circles and helices.
        """
        u = np.asarray(u, dtype=float)
        p0 = np.asarray(self.start)
        p1 = np.asarray(self.end)
        if self.kind != "arc":
            return p0 + u[..., None] * (p1 - p0)
        cx, cy = self.center
        phi0 = math.atan2(p0[1] - cy, p0[0] - cx)
        phi = phi0 + self.sweep * u
        r = self.radius_start + (self.radius_end - self.radius_start) * u
        z = p0[2] + (p1[2] - p0[2]) * u
        return np.stack([cx + r * np.cos(phi), cy + r * np.sin(phi), z], axis=-1)

    def derivative(self, u) -> np.ndarray:
        """dP/du (..., 3) in m at ``u`` (divide by :attr:`length` for the unit tangent)."""
        u = np.asarray(u, dtype=float)
        p0 = np.asarray(self.start)
        p1 = np.asarray(self.end)
        if self.kind != "arc":
            return np.broadcast_to(p1 - p0, u.shape + (3,)).copy()
        cx, cy = self.center
        phi0 = math.atan2(p0[1] - cy, p0[0] - cx)
        phi = phi0 + self.sweep * u
        r = self.radius_start + (self.radius_end - self.radius_start) * u
        dr = self.radius_end - self.radius_start
        c, s = np.cos(phi), np.sin(phi)
        return np.stack(
            [dr * c - r * self.sweep * s, dr * s + r * self.sweep * c,
             np.full_like(u, p1[2] - p0[2])],
            axis=-1,
        )


@dataclass(frozen=True)
class Program:
    """An interpreted program: the motion segments in SI units.

    Attributes
    ----------
    segments : tuple of Segment
        In execution order; zero-length moves are dropped.
    source : str
        File name or ``"<string>"``.
    ended : bool
        True if the program ended with ``M2``/``M30`` (or a closing ``%``).
    initial_position : tuple of float
        Position (m) before the first move.
    final_spindle : tuple
        (spindle_speed rad/s, spindle_dir) at the end.
    """

    segments: tuple[Segment, ...]
    source: str = "<string>"
    ended: bool = False
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    final_spindle: tuple[float, int] = (0.0, 0)
    n_lines: int = 0

    def __len__(self) -> int:
        return len(self.segments)

    def __iter__(self):
        return iter(self.segments)

    def __getitem__(self, i):
        return self.segments[i]

    @property
    def length(self) -> float:
        """Total path length in m."""
        return float(sum(s.length for s in self.segments))

    def segments_of_n(self, n: int) -> list[int]:
        """Indices of the segments programmed on the line(s) numbered ``N<n>``."""
        return [i for i, s in enumerate(self.segments) if s.n == n]


# --------------------------------------------------------------------------------------
# lexical analysis
# --------------------------------------------------------------------------------------

_LETTERS_SUPPORTED = set("GMXYZIJRFSPN")
_LETTER_HINT = {
    "A": "rotary/extra axis A is not supported (2-D XY milling; X, Y, Z only)",
    "B": "rotary/extra axis B is not supported (2-D XY milling; X, Y, Z only)",
    "C": "rotary/extra axis C is not supported (2-D XY milling; X, Y, Z only)",
    "U": "extra axis U is not supported (X, Y, Z only)",
    "V": "extra axis V is not supported (X, Y, Z only)",
    "W": "extra axis W is not supported (X, Y, Z only)",
    "K": "K word: only the XY plane (G17) is supported, where arcs take I and J only",
    "T": "tool selection (T) is not supported (one cutter per simulation)",
    "D": "D word (cutter compensation register) is not supported",
    "H": "H word (tool length offset register) is not supported",
    "L": "L word is not supported (no G10 / canned cycles)",
    "Q": "Q word is not supported (no canned cycles)",
    "O": "O-words (subroutines, loops) are not supported",
    "E": "E word is not supported",
}

_G_SUPPORTED = {
    0: ("motion", "G0"), 10: ("motion", "G1"), 20: ("motion", "G2"), 30: ("motion", "G3"),
    800: ("motion", "G80"),
    170: ("plane", "G17"),
    200: ("units", "G20"), 210: ("units", "G21"),
    900: ("distance", "G90"), 910: ("distance", "G91"),
    901: ("arc_distance", "G90.1"), 911: ("arc_distance", "G91.1"),
    940: ("feed_mode", "G94"),
    400: ("cutter_comp", "G40"),
    490: ("tool_length", "G49"),
    540: ("coord_system", "G54"),
}
_G_UNSUPPORTED = {
    40: "dwell G4", 50: "G5 spline", 51: "G5.1 spline", 52: "G5.2 NURBS", 70: "lathe G7",
    80: "lathe G8", 100: "G10 data setting", 180: "plane G18 (only G17 is supported)",
    190: "plane G19 (only G17 is supported)", 171: "plane G17.1", 181: "plane G18.1",
    191: "plane G19.1", 280: "G28 homing", 281: "G28.1", 300: "G30 homing", 301: "G30.1",
    330: "spindle-synchronised motion G33", 331: "rigid tapping G33.1", 382: "probing G38.2",
    383: "probing G38.3", 384: "probing G38.4", 385: "probing G38.5",
    410: "cutter radius compensation G41", 411: "cutter radius compensation G41.1",
    420: "cutter radius compensation G42", 421: "cutter radius compensation G42.1",
    430: "tool length offset G43", 431: "tool length offset G43.1",
    432: "tool length offset G43.2", 520: "local offset G52", 530: "machine coordinates G53",
    550: "work offset G55", 560: "work offset G56", 570: "work offset G57",
    580: "work offset G58", 590: "work offset G59", 591: "work offset G59.1",
    592: "work offset G59.2", 593: "work offset G59.3", 610: "exact path G61",
    611: "exact stop G61.1", 640: "path blending G64", 730: "canned cycle G73",
    740: "canned cycle G74", 760: "threading cycle G76", 810: "canned cycle G81",
    820: "canned cycle G82", 830: "canned cycle G83", 840: "canned cycle G84",
    850: "canned cycle G85", 860: "canned cycle G86", 870: "canned cycle G87",
    880: "canned cycle G88", 890: "canned cycle G89", 920: "offset G92", 921: "offset G92.1",
    922: "offset G92.2", 923: "offset G92.3", 930: "inverse-time feed G93",
    950: "feed per revolution G95", 960: "constant surface speed G96", 970: "rpm mode G97",
    980: "canned cycle return G98", 990: "canned cycle return G99",
}
_M_SUPPORTED = {2: ("stop", "M2"), 30: ("stop", "M30"), 3: ("spindle", "M3"),
                4: ("spindle", "M4"), 5: ("spindle", "M5")}
_M_UNSUPPORTED = {
    0: "program pause M0", 1: "optional pause M1", 60: "pallet change pause M60",
    6: "tool change M6", 61: "M61 tool number", 7: "coolant M7", 8: "coolant M8",
    9: "coolant M9", 19: "spindle orient M19", 48: "override M48", 49: "override M49",
    50: "override M50", 51: "override M51", 52: "override M52", 53: "override M53",
}


@dataclass
class _Word:
    letter: str
    value: float
    text: str
    col: int  # 1-based column of the letter in the original line


def _strip_line(raw: str, lineno: int, source: str) -> list[tuple[str, int]]:
    """Characters of a line outside comments, upper case, without blanks, with columns."""
    out: list[tuple[str, int]] = []
    i = 0
    n = len(raw)
    while i < n:
        ch = raw[i]
        if ch == "(":
            j = i + 1
            while j < n and raw[j] not in "()":
                j += 1
            if j >= n:
                raise GCodeError("unclosed comment '(' (no ')' on this line)", lineno, i + 1,
                                 source)
            if raw[j] == "(":
                raise GCodeError("nested comment: '(' inside a comment", lineno, j + 1, source)
            i = j + 1
            continue
        if ch == ")":
            raise GCodeError("')' without a matching '('", lineno, i + 1, source)
        if ch == ";":
            break
        if ch in " \t\r\f\v":
            i += 1
            continue
        if not ch.isprintable() or ord(ch) > 127:
            raise GCodeError(f"invalid character {ch!r}", lineno, i + 1, source)
        out.append((ch.upper(), i + 1))
        i += 1
    return out


def _read_words(chars: list[tuple[str, int]], lineno: int, source: str) -> list[_Word]:
    words: list[_Word] = []
    i = 0
    n = len(chars)
    while i < n:
        ch, col = chars[i]
        if ch == "#":
            raise GCodeError("parameters (#) are not supported", lineno, col, source)
        if ch == "[":
            raise GCodeError("expressions ([ ]) are not supported", lineno, col, source)
        if ch == "%":
            raise GCodeError("'%' must stand alone on its line", lineno, col, source)
        if not ch.isalpha():
            raise GCodeError(f"expected a word letter, got {ch!r}", lineno, col, source)
        if ch not in _LETTERS_SUPPORTED:
            hint = _LETTER_HINT.get(ch, f"unknown word letter {ch!r}")
            raise GCodeError(hint, lineno, col, source)
        j = i + 1
        num = []
        if j < n and chars[j][0] in "+-":
            num.append(chars[j][0])
            j += 1
        digits = 0
        dots = 0
        while j < n and (chars[j][0].isdigit() or chars[j][0] == "."):
            if chars[j][0] == ".":
                dots += 1
            else:
                digits += 1
            num.append(chars[j][0])
            j += 1
        text = "".join(num)
        if digits == 0 or dots > 1:
            if j < n and chars[j][0] in "[#":
                raise GCodeError(
                    f"{ch} word: expressions and parameters are not supported", lineno,
                    chars[j][1], source)
            raise GCodeError(f"{ch} word needs a number, got {ch}{text!r}", lineno, col, source)
        value = float(text)
        if not math.isfinite(value):
            raise GCodeError(f"{ch} word: number out of range", lineno, col, source)
        words.append(_Word(ch, value, text, col))
        i = j
    return words


def _code10(w: _Word, lineno: int, source: str) -> int:
    """G/M number times ten as an integer (G90.1 -> 901), LinuxCNC style."""
    v = abs(w.value) * 10.0
    r = round(v)
    if w.value < 0 or abs(v - r) > 1e-6 or r > 100000:
        raise GCodeError(f"invalid {w.letter} code {w.letter}{w.text}", lineno, w.col, source)
    return int(r)


# --------------------------------------------------------------------------------------
# interpretation
# --------------------------------------------------------------------------------------


@dataclass
class _State:
    units: str = "mm"
    absolute: bool = True
    ij_absolute: bool = False
    motion: int | None = None  # 0, 10, 20, 30 (G code *10) or None (G80 / start)
    feed: float = 0.0  # m/s
    spindle_speed: float = 0.0  # rad/s (S)
    spindle_dir: int = 0
    pos: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


def parse_gcode(
    text: str,
    source: str | None = None,
    *,
    units: str = "mm",
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0),
    block_delete: bool = True,
) -> Program:
    """Interpret RS274/NGC text (LinuxCNC dialect, the subset of the module docstring).

    Parameters
    ----------
    text : str
        The program.
    source : str, optional
        Name used in error messages (e.g. the file name).
    units : {"mm", "inch"}
        Length units before the first G20/G21 (the machine's default; LinuxCNC takes it from
        the INI file). Default mm.
    initial_position : tuple of float
        Tool position in m before the first move (the interpreter does not know the machine
        position; LinuxCNC would use the current one).
    block_delete : bool
        The block-delete switch: True skips lines whose first character is ``/``; False
        executes them as if the ``/`` were absent.

    Returns
    -------
    Program

    Raises
    ------
    GCodeError
        With the line and column of the first problem.
    """
    src = source or "<string>"
    if not isinstance(text, str):
        raise GCodeError(f"program text must be a str, got {type(text).__name__}", 1, 0, src)
    if units not in ("mm", "inch"):
        raise ValueError(f"units must be 'mm' or 'inch', got {units!r}")
    if text.startswith("\ufeff"):  # UTF-8 byte-order mark (Windows CAM output)
        text = text[1:]
    st = _State(units=units, pos=[float(v) for v in initial_position])
    segments: list[Segment] = []
    lines = text.splitlines()
    ended = False
    percent_open = False
    first_content = True
    for idx, raw in enumerate(lines):
        lineno = idx + 1
        stripped = raw.strip()
        if stripped.startswith("%"):
            if stripped != "%":
                raise GCodeError("'%' must stand alone on its line", lineno,
                                 raw.index("%") + 1, src)
            if first_content:
                percent_open = True
                first_content = False
                continue
            if percent_open:
                ended = True
                break
            raise GCodeError("'%' closes a program that did not open with '%'", lineno, 1, src)
        if stripped:
            first_content = False
        chars = _strip_line(raw, lineno, src)
        if not chars:
            continue
        if chars[0][0] == "/":
            if block_delete:
                continue
            chars = chars[1:]
            if not chars:
                continue
        words = _read_words(chars, lineno, src)
        stop = _execute_line(words, st, segments, lineno, src)
        if stop:
            ended = True
            break
    return Program(
        segments=tuple(segments),
        source=src,
        ended=ended,
        initial_position=tuple(float(v) for v in initial_position),
        final_spindle=(st.spindle_speed, st.spindle_dir),
        n_lines=len(lines),
    )


def read_gcode(path: str | Path, **kwargs) -> Program:
    """Read and interpret a G-code file (see :func:`parse_gcode`); errors name the file."""
    p = Path(path)
    text = read_text(p, lambda msg: GCodeError(msg, 1, 0, str(p)))
    return parse_gcode(text, source=str(p), **kwargs)


def _execute_line(words: list[_Word], st: _State, segments: list[Segment], lineno: int,
                  src: str) -> bool:
    """Execute one line in LinuxCNC order; return True at M2/M30."""

    def err(msg: str, w: _Word | None = None):
        raise GCodeError(msg, lineno, w.col if w else 0, src)

    n_number = None
    groups: dict[str, tuple[int, _Word]] = {}
    letters: dict[str, _Word] = {}
    m_count = 0
    for k, w in enumerate(words):
        if w.letter == "N":
            if k != 0:
                err("line number N must be the first word of the line", w)
            if "." in w.text or w.value < 0:
                err(f"line number must be a non-negative integer, got N{w.text}", w)
            n_number = int(w.value)
            continue
        if w.letter == "G":
            code = _code10(w, lineno, src)
            if code in _G_UNSUPPORTED:
                err(f"{_G_UNSUPPORTED[code]} is not supported", w)
            if code not in _G_SUPPORTED:
                err(f"unknown G code G{w.text}", w)
            group, name = _G_SUPPORTED[code]
            if group in groups:
                err(f"two G codes of the same modal group ({group}): "
                    f"{groups[group][1].letter}{groups[group][1].text} and {name}", w)
            groups[group] = (code, w)
            continue
        if w.letter == "M":
            code = _code10(w, lineno, src)
            if code % 10:
                err(f"unknown M code M{w.text}", w)
            code //= 10
            if code in _M_UNSUPPORTED:
                err(f"{_M_UNSUPPORTED[code]} is not supported", w)
            if code not in _M_SUPPORTED:
                err(f"unknown or unsupported M code M{w.text}", w)
            group, name = _M_SUPPORTED[code]
            key = "m_" + group
            if key in groups:
                err(f"two M codes of the same modal group ({group}): "
                    f"M{groups[key][1].text} and {name}", w)
            groups[key] = (code, w)
            m_count += 1
            if m_count > 4:
                err("too many M codes on one line (LinuxCNC allows 4)", w)
            continue
        if w.letter in letters:
            err(f"more than one {w.letter} word on the line", w)
        letters[w.letter] = w

    # LinuxCNC order of execution --------------------------------------------------
    # 3. feed rate mode: only G94 (no state to change)
    # 4. feed rate F (read in the units in effect *before* this line's G20/G21)
    scale_old = MM if st.units == "mm" else INCH
    if "F" in letters:
        f = letters["F"]
        if f.value < 0:
            err("negative feed rate", f)
        st.feed = f.value * scale_old / 60.0
    # 5. spindle speed S (rpm)
    if "S" in letters:
        s = letters["S"]
        if s.value < 0:
            err("negative spindle speed", s)
        st.spindle_speed = s.value * 2.0 * math.pi / 60.0
    # 9. spindle on/off
    if "m_spindle" in groups:
        code = groups["m_spindle"][0]
        st.spindle_dir = {3: -1, 4: +1, 5: 0}[code]
    # 15. plane (G17 only) -- nothing to do
    # 16. length units
    if "units" in groups:
        st.units = "inch" if groups["units"][0] == 200 else "mm"
    # 17-19. G40 / G49 / G54: identities here
    # 21. distance mode
    if "distance" in groups:
        st.absolute = groups["distance"][0] == 900
    # 22. arc distance mode
    if "arc_distance" in groups:
        st.ij_absolute = groups["arc_distance"][0] == 901
    # 25. motion
    if "motion" in groups:
        st.motion = None if groups["motion"][0] == 800 else groups["motion"][0]
        motion_word = groups["motion"][1]
    else:
        motion_word = None
    scale = MM if st.units == "mm" else INCH
    axis = {a: letters[a] for a in "XYZ" if a in letters}
    arc_words = {a: letters[a] for a in "IJRP" if a in letters}
    if st.motion in (None, 0, 10):
        for a, w in arc_words.items():
            what = "G2/G3" if a != "P" else "a G code that uses it (G2/G3 turns)"
            err(f"{a} word with no {what}", w)
    if axis and st.motion is None:
        w = next(iter(axis.values()))
        err("axis words with no active motion mode (G0/G1/G2/G3; G80 cancels it)", w)
    executes = st.motion is not None and bool(
        axis or ("motion" in groups and st.motion in (20, 30)))
    if arc_words and not executes:
        w = next(iter(arc_words.values()))
        err(f"{w.letter} word with no G2/G3 motion on the line (axis words or G2/G3 needed)", w)
    if executes:
        _motion(st, axis, arc_words, scale, segments, lineno, n_number, src,
                motion_word or next(iter(axis.values()), None))
    # 26. stop
    if "m_stop" in groups:
        return True
    return False


def _target(st: _State, axis: dict[str, _Word], scale: float) -> list[float]:
    end = list(st.pos)
    for k, a in enumerate("XYZ"):
        if a in axis:
            v = axis[a].value * scale
            end[k] = v if st.absolute else st.pos[k] + v
    return end


def _motion(st, axis, arc_words, scale, segments, lineno, n_number, src, word) -> None:
    def err(msg: str, w: _Word | None = None):
        raise GCodeError(msg, lineno, (w or word).col if (w or word) else 0, src)

    start = list(st.pos)
    end = _target(st, axis, scale)
    if not all(math.isfinite(v) and abs(v) < 1e6 for v in end):
        err("position out of range (|coordinate| must be below 1000 km)")
    if st.motion == 0:
        if end != start:
            segments.append(Segment("rapid", tuple(start), tuple(end), 0.0, st.spindle_speed,
                                    st.spindle_dir, lineno, n_number))
        st.pos = end
        return
    if st.feed <= 0.0:
        err(f"cannot do G{st.motion // 10} with zero feed rate (program an F word)")
    if st.motion == 10:
        if end != start:
            segments.append(Segment("line", tuple(start), tuple(end), st.feed, st.spindle_speed,
                                    st.spindle_dir, lineno, n_number))
        st.pos = end
        return
    # arcs ------------------------------------------------------------------------
    units = st.units
    has_r = "R" in arc_words
    has_ij = "I" in arc_words or "J" in arc_words
    if has_r and has_ij:
        err("mixed radius (R) and centre (I/J) format for an arc", arc_words["R"])
    if not has_r and not has_ij:
        err("arc needs I/J (centre format) or R (radius format)")
    turns = 1
    if "P" in arc_words:
        p = arc_words["P"]
        if p.value < 1 or p.value != int(p.value):
            err(f"P (number of turns) must be a positive integer, got P{p.text}", p)
        turns = int(p.value)
        if turns > _MAX_TURNS:
            err(f"P (number of turns) above {_MAX_TURNS}", p)
    ccw = st.motion == 30
    x0, y0 = start[0], start[1]
    x1, y1 = end[0], end[1]
    rtol = _RADIUS_TOL[units] * scale
    if has_r:
        if "X" not in axis and "Y" not in axis:
            err("X and Y words both missing for an R-format arc in the XY plane")
        R = arc_words["R"].value * scale
        if x0 == x1 and y0 == y1:
            err("R-format arc with end point equal to the current point (use I/J for a "
                "full circle)", arc_words["R"])
        absR = abs(R)
        if absR == 0.0:
            err("zero-radius arc", arc_words["R"])
        mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        half = math.hypot(mx - x1, my - y1)
        if half - absR > rtol:
            err(f"arc radius too small to reach end point (|R| = {absR / scale:.6g}, half "
                f"chord = {half / scale:.6g} {units})", arc_words["R"])
        if half / absR > 1.0 - _TINY:
            half = absR
        chord_dir = math.atan2(y1 - y0, x1 - x0)
        if (not ccw and R > 0) or (ccw and R < 0):
            theta = chord_dir - math.pi / 2
        else:
            theta = chord_dir + math.pi / 2
        off = absR * math.cos(math.asin(min(1.0, half / absR)))
        cx, cy = mx + off * math.cos(theta), my + off * math.sin(theta)
        r0 = math.hypot(x0 - cx, y0 - cy)
        r1 = math.hypot(x1 - cx, y1 - cy)
    else:
        i = arc_words["I"].value * scale if "I" in arc_words else 0.0
        j = arc_words["J"].value * scale if "J" in arc_words else 0.0
        if st.ij_absolute:
            cx, cy = i, j
        else:
            cx, cy = x0 + i, y0 + j
        r0 = math.hypot(x0 - cx, y0 - cy)
        r1 = math.hypot(x1 - cx, y1 - cy)
        w0 = arc_words.get("I") or arc_words.get("J")
        if r0 < rtol or r1 < rtol:
            err(f"zero-radius arc (r_start = {r0 / scale:.6g}, r_end = {r1 / scale:.6g} "
                f"{units})", w0)
        abs_err = abs(r0 - r1)
        rel_err = abs_err / max(r0, r1)
        if abs_err > _SPIRAL_ABS_TOL[units] * scale or rel_err > _SPIRAL_REL_TOL:
            err(f"radius to end of arc differs from radius to start: r_start = "
                f"{r0 / scale:.6g}, r_end = {r1 / scale:.6g} {units} (difference "
                f"{abs_err / scale:.4g} {units}, {rel_err * 100:.4f} %; LinuxCNC allows "
                f"{_SPIRAL_ABS_TOL[units]:.4g} {units} and 0.1 %)", w0)
    if not all(math.isfinite(v) for v in (cx, cy, r0, r1)) or max(abs(cx), abs(cy)) > 1e6:
        err("arc centre out of range")
    a0 = math.atan2(y0 - cy, x0 - cx)
    a1 = math.atan2(y1 - cy, x1 - cx)
    if ccw:
        sweep = (a1 - a0) % (2 * math.pi)
    else:
        sweep = -((a0 - a1) % (2 * math.pi))
    if (x0 == x1 and y0 == y1) or abs(sweep) < 1e-12:
        sweep = 2 * math.pi if ccw else -2 * math.pi
    sweep += (turns - 1) * 2 * math.pi * (1 if ccw else -1)
    segments.append(Segment("arc", tuple(start), tuple(end), st.feed, st.spindle_speed,
                            st.spindle_dir, lineno, n_number, center=(cx, cy), sweep=sweep,
                            radius_start=r0, radius_end=r1))
    st.pos = end
