"""Milling cutter: diameter, teeth, pitch, entering angle, runout.

Geometry of the 2-D process model (Ju et al. 2022, Sect. 3.2, Fig. 3): each cutting edge is a
point (the edge tip) at radius ``r_j`` from the tool centre point (TCP), at the angle

    theta_j(t) = psi(t) + phi0_j,

where ``psi`` is the spindle angle (counter-clockwise about +Z, the machine convention; an
``M3`` spindle turns clockwise so ``psi`` decreases) and ``phi0_j`` the fixed angular position
of tooth ``j`` on the tool body. The pitch angles are listed in the order in which the teeth
pass a fixed point for the cutter's cutting direction ``M3`` (right-hand cutter): tooth
``j+1`` trails tooth ``j`` by ``pitch[j]``, i.e. ``phi0_{j+1} = phi0_j + pitch_j`` (trailing
in clockwise rotation means a larger counter-clockwise angle).

The entering angle kappa (DIN 6581 kappa_r) enters the force model only through the chip
cross-section (Kienzle; e.g. Klocke, *Manufacturing Processes 2*, ch. 8; Altintas,
*Manufacturing Automation*, 2nd ed., sect. 2.4): chip width ``b = a_p / sin(kappa)``, uncut
chip thickness ``h = h_r * sin(kappa)`` with ``h_r`` the thickness in the tool plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._toml import ParameterError, field, validate

__all__ = ["Cutter"]


@dataclass(frozen=True)
class Cutter:
    """An end/face milling cutter in the 2-D model (SI units).

    Parameters
    ----------
    diameter : float
        Cutting diameter D in m (edge tips at radius D/2 without runout).
    teeth : int
        Number of cutting edges Z.
    pitch_deg : tuple of float, optional
        Pitch angles in degrees between consecutive teeth (see module docstring), summing to
        360. Default: even pitch 360/Z.
    kappa_deg : float
        Entering (lead) angle kappa in degrees, 0 < kappa <= 90; 90 deg for a square-shoulder
        cutter.
    runout : tuple of float, optional
        Radial runout per tooth in m: tooth ``j`` sits at radius ``D/2 + runout[j]``.
        Default none. ``|runout| < D/20``.
    name : str
        Free text (e.g. the catalogue designation).
    """

    diameter: float = field(unit="m", gt=0, doc="cutting diameter D")
    teeth: int = field(unit="-", ge=1, kind="count", doc="number of cutting edges Z")
    pitch_deg: tuple[float, ...] | None = field(
        unit="deg", default=None, doc="pitch angles (default even)"
    )
    kappa_deg: float = field(unit="deg", gt=0, le=90, default=90.0, doc="entering angle")
    runout: tuple[float, ...] | None = field(unit="m", default=None, doc="radial runout/tooth")
    name: str = field(default="", doc="designation")

    def __post_init__(self):
        validate(self)
        if isinstance(self.teeth, bool) or not isinstance(self.teeth, int | np.integer):
            raise ParameterError(None, "teeth", f"must be an integer, got {self.teeth!r}")
        if self.pitch_deg is not None:
            p = tuple(float(v) for v in self.pitch_deg)
            object.__setattr__(self, "pitch_deg", p)
            if len(p) != self.teeth:
                raise ParameterError(None, "pitch_deg",
                                     f"needs {self.teeth} angles (one per tooth), got {len(p)}")
            if any(not math.isfinite(v) or v <= 0 for v in p):
                raise ParameterError(None, "pitch_deg", f"angles must be > 0, got {list(p)}")
            if abs(sum(p) - 360.0) > 1e-6:
                raise ParameterError(None, "pitch_deg",
                                     f"angles must sum to 360 deg, got {sum(p):.6g}")
        if self.runout is not None:
            e = tuple(float(v) for v in self.runout)
            object.__setattr__(self, "runout", e)
            if len(e) != self.teeth:
                raise ParameterError(None, "runout",
                                     f"needs {self.teeth} values (one per tooth), got {len(e)}")
            if any(not math.isfinite(v) or abs(v) >= self.diameter / 20 for v in e):
                raise ParameterError(None, "runout",
                                     f"|runout| must be < D/20 = {self.diameter / 20:.4g} m")

    @property
    def radius(self) -> float:
        """Nominal radius R = D/2 in m."""
        return 0.5 * self.diameter

    @property
    def pitch(self) -> np.ndarray:
        """Pitch angles in rad, shape (Z,)."""
        if self.pitch_deg is None:
            return np.full(self.teeth, 2.0 * math.pi / self.teeth)
        return np.radians(np.asarray(self.pitch_deg, dtype=float))

    @property
    def phi0(self) -> np.ndarray:
        """Angular tooth positions on the body, rad: ``theta_j = psi + phi0_j``, shape (Z,)."""
        return np.concatenate([[0.0], np.cumsum(self.pitch)[:-1]])

    @property
    def tooth_radii(self) -> np.ndarray:
        """Edge-tip radii ``D/2 + runout_j`` in m, shape (Z,)."""
        r = np.full(self.teeth, self.radius)
        if self.runout is not None:
            r = r + np.asarray(self.runout, dtype=float)
        return r

    @property
    def r_max(self) -> float:
        """Largest edge-tip radius in m."""
        return float(self.tooth_radii.max())

    @property
    def kappa(self) -> float:
        """Entering angle in rad."""
        return math.radians(self.kappa_deg)

    @property
    def min_pitch(self) -> float:
        """Smallest pitch angle in rad."""
        return float(self.pitch.min())

    def chip_width(self, a_p: float) -> float:
        """Chip width ``b = a_p / sin(kappa)`` in m (paper eq. 14, DIN 6580 chip geometry)."""
        return a_p / math.sin(self.kappa)

    def feed_per_tooth(self, feed: float, spindle_speed: float) -> float:
        """f_z = v_f / (n Z) in m, with v_f in m/s and the spindle speed in rad/s."""
        return feed * 2.0 * math.pi / (spindle_speed * self.teeth)

    def tooth_passing_frequency(self, spindle_speed: float) -> float:
        """f_t = n Z in Hz (paper eq. 19, corrected: 796 rpm, Z = 5 -> 66.33 Hz)."""
        return spindle_speed / (2.0 * math.pi) * self.teeth
