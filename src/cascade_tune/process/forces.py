"""Cutting forces (Kienzle, paper eqs. 13-14) and the screw load torque (eqs. 15-17).

Kienzle's specific cutting force (Kienzle 1952; Klocke, *Manufacturing Processes 2*, 2011,
sect. 8.1; paper eq. 13)::

    k_c = k_c1.1 * (h / 1 mm)^(-m_c) * K_gamma * C_v * K_st * K_ver * K_ss * K_kss
    F_c = k_c * h * b                                                    (eq. 14)

with the uncut chip thickness ``h`` and chip width ``b``. ``k_c1.1`` is ``k_c`` at
``h = b = 1 mm``; the six correction factors are for rake angle, cutting speed, chip upsetting,
tool wear, cutting material and cooling lubricant (paper Table 2 for X2CrNiMo17-12-2).

Force models (docs/model.md §2.6)
--------------------------
``"paper"``
    Tangential (cutting) force ``F_c`` only, as the paper applies it.
``"full"``
    ``F_c`` plus the cutting normal force ``F_cN = k_n1.1 * (h/1 mm)^(-m_n) * K * h * b``
    (same Kienzle form; Klocke sect. 8.1 "Schnittnormalkraft"), the corrections ``K`` applied
    to both components. ``F_cN`` acts normal to the cutting edge in the plane of ``F_c`` and
    the edge normal; its component in the tool plane (radial) is ``F_cN * sin(kappa)``, the
    axial part ``F_cN * cos(kappa)`` is not used by the 2-D model.
``"linear"``
    The linear mechanistic (edge-force) model of Altintas, *Manufacturing Automation*, 2nd ed.,
    2012, Sect. 2.4 (eq. 2.29 there): ``F_t = K_tc b h + K_te b`` tangential and
    ``F_n = K_rc b h + K_re b`` normal to the edge, with the cutting coefficients ``K_tc,
    K_rc`` (N/m^2) and the edge coefficients ``K_te, K_re`` (N/m) of
    :class:`CuttingCoefficients` (``[process.cutting_coefficients]`` of an experiment);
    the in-plane radial part is ``F_n sin(kappa)`` as for ``"full"`` (for ``kappa = 90 deg``
    exactly Altintas' ``F_r``).

Chip geometry: ``b = a_p / sin(kappa)`` and ``h = h_r * sin(kappa)``, with ``h_r`` the chip
thickness measured in the tool plane along the ray TCP -> edge tip (docs/model.md §2.8). The corner
radius of the insert does not change the chip cross-section ``A = h * b`` (paper eq. 18).

Minimum chip thickness: ``k_c`` is singular for ``h -> 0`` (``h^-m_c``) although ``F_c ~
h^(1-m_c)`` is not. Below ``h_min`` (default 1 µm, an assumption: no chip forms, ploughing and
rubbing are not modelled) the force is exactly zero. The time-mean force error this causes is
of the order ``(h_min/h_max)^(2-m_c)``, negligible for ``h_max ~ 0.1 mm``.

Sign convention: forces returned in machine X/Y are the force exerted by the workpiece **on
the tool**, in N. The tangential part opposes the edge velocity (``-F_c * t_hat``), the radial
part pushes the tool away from the material, towards the tool centre (``-F_cN,r * r_hat``).

Load torque on the ball screw (paper eqs. 15-17)::

    M_D = F_ax * P / (2 pi eta),    F_ax = F_c,axis + mu m g,    M_L = M_D + M_P + M_F
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._jit import NO_REFCOUNT, njit
from .._toml import ParameterError, build, field, read_toml, resolve_data_file, validate
from ..errors import ArgumentError, InputError

__all__ = [
    "Kienzle",
    "CuttingCoefficients",
    "Material",
    "load_material",
    "material_from_dict",
    "FORCE_MODELS",
    "forces_xy",
    "kienzle_tooth_force",
    "mean_cutting_force",
    "COEF_SIZE",
]


FORCE_MODELS = ("paper", "full", "linear")

#: Length of the coefficient array of :meth:`Kienzle.coefficients` (kernel layout).
COEF_SIZE = 10


@dataclass(frozen=True)
class Kienzle:
    """Kienzle force law with the six correction factors of paper eq. 13.

    Non-SI units are in the field names (``kc11_N_mm2``: N/mm^2, ``h_min_mm``: mm); the
    methods take and return SI (m, N, Pa).
    """

    kc11_N_mm2: float = field(unit="N/mm^2", gt=0, doc="specific cutting force k_c1.1")
    mc: float = field(unit="-", ge=0, lt=1, doc="Kienzle exponent m_c")
    K_gamma: float = field(unit="-", gt=0, default=1.0, kind="correction factor",
                   doc="rake angle correction")
    C_v: float = field(unit="-", gt=0, default=1.0, kind="correction factor",
                   doc="cutting speed correction")
    K_st: float = field(unit="-", gt=0, default=1.0, kind="correction factor",
                   doc="chip upsetting correction")
    K_ver: float = field(unit="-", gt=0, default=1.0, kind="correction factor",
                   doc="tool wear correction")
    K_ss: float = field(unit="-", gt=0, default=1.0, kind="correction factor",
                   doc="cutting material correction")
    K_kss: float = field(unit="-", gt=0, default=1.0, kind="correction factor",
                   doc="cooling lubricant correction")
    kn11_N_mm2: float | None = field(
        unit="N/mm^2", gt=0, default=None, doc="specific cutting normal force k_n1.1 ('full')"
    )
    mn: float | None = field(unit="-", ge=0, lt=1, default=None, doc="exponent m_n ('full')")
    h_min_mm: float = field(unit="mm", ge=0, default=1e-3, doc="minimum chip thickness")

    def __post_init__(self):
        validate(self)
        if (self.kn11_N_mm2 is None) != (self.mn is None):
            raise ParameterError(None, "kn11_N_mm2",
                                 "give kn11_N_mm2 and mn together (normal force) or neither")

    @property
    def K(self) -> float:
        """Product of the six correction factors K_gamma C_v K_st K_ver K_ss K_kss."""
        return self.K_gamma * self.C_v * self.K_st * self.K_ver * self.K_ss * self.K_kss

    @property
    def h_min(self) -> float:
        """Minimum chip thickness in m."""
        return self.h_min_mm * 1e-3

    @property
    def has_normal(self) -> bool:
        """True if the normal-force parameters (model ``"full"``) are given."""
        return self.kn11_N_mm2 is not None

    def kc(self, h) -> np.ndarray:
        """Specific cutting force k_c in Pa at chip thickness ``h`` (m), paper eq. 13."""
        h = np.asarray(h, dtype=float)
        with np.errstate(divide="ignore"):
            return self.kc11_N_mm2 * 1e6 * (h / 1e-3) ** (-self.mc) * self.K

    def cutting_force(self, h, b) -> np.ndarray:
        """Tangential cutting force F_c = k_c h b in N (eq. 14); 0 where ``h < h_min``."""
        h = np.asarray(h, dtype=float)
        hh = np.where(h >= self.h_min, h, 0.0)
        f = self.kc11_N_mm2 * 1e6 * self.K * (1e-3) ** self.mc * hh ** (1 - self.mc) * b
        return np.where((h >= self.h_min) & (h > 0), f, 0.0)

    def normal_force(self, h, b) -> np.ndarray:
        """Cutting normal force F_cN in N (model ``"full"``); 0 where ``h < h_min``."""
        if not self.has_normal:
            raise ParameterError(None, "kn11_N_mm2",
                                 "the 'full' force model needs kn11_N_mm2 and mn")
        h = np.asarray(h, dtype=float)
        hh = np.where(h >= self.h_min, h, 0.0)
        f = self.kn11_N_mm2 * 1e6 * self.K * (1e-3) ** self.mn * hh ** (1 - self.mn) * b
        return np.where((h >= self.h_min) & (h > 0), f, 0.0)

    def coefficients(self, model: str = "paper", kappa: float = math.pi / 2) -> np.ndarray:
        """Flat float64 array for the compiled kernel (:func:`kienzle_tooth_force`).

        Layout: ``[kc_eff, 1-m_c, kn_eff, 1-m_n, h_min, sin(kappa), full, K_te, K_re, 0]``
        with ``kc_eff = k_c1.1 * 1e6 * K * (1e-3)^m_c`` so that ``F_c = kc_eff * b *
        h^(1-m_c)`` in SI (h, b in m), likewise ``kn_eff``; ``full`` is 1.0 for the ``"full"``
        model; the edge coefficients ``K_te, K_re`` are 0 for Kienzle (slots of the
        ``"linear"`` model, :meth:`CuttingCoefficients.coefficients`).
        """
        if model == "linear":
            raise ParameterError(None, "force_model", "the 'linear' force model takes its "
                                 "coefficients from [process.cutting_coefficients] "
                                 "(CuttingCoefficients), not from the Kienzle law")
        if model not in FORCE_MODELS:
            raise InputError(f"force model must be one of {FORCE_MODELS}, got {model!r}")
        c = np.zeros(COEF_SIZE)
        c[0] = self.kc11_N_mm2 * 1e6 * self.K * (1e-3) ** self.mc
        c[1] = 1.0 - self.mc
        if model == "full":
            if not self.has_normal:
                raise ParameterError(None, "kn11_N_mm2",
                                     "the 'full' force model needs kn11_N_mm2 and mn")
            c[2] = self.kn11_N_mm2 * 1e6 * self.K * (1e-3) ** self.mn
            c[3] = 1.0 - self.mn
            c[6] = 1.0
        else:
            c[3] = 1.0
        c[4] = self.h_min
        c[5] = math.sin(kappa)
        return c


@dataclass(frozen=True)
class CuttingCoefficients:
    """Linear mechanistic cutting law (force model ``"linear"``).

    Altintas, *Manufacturing Automation*, 2nd ed., Cambridge University Press 2012, Sect. 2.4,
    eq. 2.29 (orthogonal-to-oblique mechanistic model with edge forces)::

        F_t = K_tc b h + K_te b        (tangential, opposing the edge velocity)
        F_n = K_rc b h + K_re b        (normal to the edge; in the tool plane: F_n sin kappa)

    with the uncut chip thickness ``h`` and width ``b`` (``b = a_p / sin kappa``, ``h = h_r
    sin kappa`` as for Kienzle). The edge (ploughing) terms act wherever the tooth is in
    the material (``h > h_min``). Orders of magnitude: ``K_tc ~ 1e9 N/m^2`` (aluminium
    ~0.8e9, steels ~2e9), ``K_rc ~ 0.2 .. 0.5 K_tc``, edge coefficients ``~1e4 N/m``.
    """

    K_tc: float = field(unit="N/m^2", ge=0, kind="cutting coefficient",
                        doc="tangential cutting coefficient")
    K_rc: float = field(unit="N/m^2", ge=0, kind="cutting coefficient",
                        doc="radial (edge-normal) cutting coefficient")
    K_te: float = field(unit="N/m", ge=0, default=0.0, kind="edge coefficient",
                        doc="tangential edge coefficient")
    K_re: float = field(unit="N/m", ge=0, default=0.0, kind="edge coefficient",
                        doc="radial edge coefficient")
    h_min_mm: float = field(unit="mm", ge=0, default=0.0,
                            doc="no force below this chip thickness (0: any chip)")

    def __post_init__(self):
        validate(self)
        if self.K_tc == 0 and self.K_rc == 0:
            raise ParameterError(None, "K_tc", "K_tc and K_rc are both 0: no cutting force")

    @property
    def h_min(self) -> float:
        """Minimum chip thickness in m."""
        return self.h_min_mm * 1e-3

    has_normal = True

    def _engaged(self, h):
        h = np.asarray(h, dtype=float)
        return h, (h >= self.h_min) & (h > 0)

    def cutting_force(self, h, b) -> np.ndarray:
        """``F_t = K_tc b h + K_te b`` in N; 0 where ``h <= h_min``."""
        h, on = self._engaged(h)
        return np.where(on, (self.K_tc * h + self.K_te) * b, 0.0)

    def normal_force(self, h, b) -> np.ndarray:
        """``F_n = K_rc b h + K_re b`` in N; 0 where ``h <= h_min``."""
        h, on = self._engaged(h)
        return np.where(on, (self.K_rc * h + self.K_re) * b, 0.0)

    def coefficients(self, model: str = "linear", kappa: float = math.pi / 2) -> np.ndarray:
        """Kernel array (:meth:`Kienzle.coefficients` layout) of the ``"linear"`` model:
        ``[K_tc, 1, K_rc, 1, h_min, sin(kappa), 1, K_te, K_re, 0]``."""
        if model != "linear":
            raise ParameterError(None, "force_model", f"cutting coefficients are the 'linear' "
                                 f"force model, got {model!r}")
        c = np.zeros(COEF_SIZE)
        c[:7] = (self.K_tc, 1.0, self.K_rc, 1.0, self.h_min, math.sin(kappa), 1.0)
        c[7] = self.K_te
        c[8] = self.K_re
        return c


@dataclass(frozen=True)
class Material:
    """A work material: designation and its Kienzle parameters."""

    name: str = field(doc="designation, e.g. X2CrNiMo17-12-2")
    kienzle: Kienzle = field(doc="Kienzle force law")
    number: str = field(default="", doc="material number, e.g. 1.4404")
    description: str = field(default="", doc="free text, sources")
    source: str = field(default="<python>", doc="file it was read from")


def material_from_dict(data, file=None) -> Material:
    """Build a :class:`Material` from a parsed TOML mapping, strictly (errors name the key)."""
    data = dict(data)
    if "source" in data:
        raise ParameterError(file, "source", "unknown key (set by the loader)")
    return build(Material, {**data, "source": str(file) if file else "<python>"}, file)


def load_material(path: str | Path = "x2crnimo17-12-2") -> Material:
    """Load a material TOML file (a path, or the stem of a shipped ``data/materials`` file).

    Raises
    ------
    ParameterError
        Naming the file and the dotted key of the first problem.
    """
    p = resolve_data_file(path, "materials")
    return material_from_dict(read_toml(p), p)


@njit(cache=True, **NO_REFCOUNT)
def kienzle_tooth_force(h_r, a_p, coef):
    """Cutting force and in-plane radial force of one tooth, compiled (no allocation).

    Parameters
    ----------
    h_r : float
        Chip thickness in the tool plane (along the ray TCP -> edge tip), m.
    a_p : float
        Axial depth of cut, m.
    coef : float64[COEF_SIZE]
        :meth:`Kienzle.coefficients` layout (Kienzle, or the linear law with edge terms
        ``coef[7], coef[8]``: ``F_c = coef[0] b h^coef[1] + coef[7] b``).

    Returns
    -------
    (h, F_c, F_r) : floats
        Kienzle chip thickness ``h = h_r sin(kappa)`` (m), tangential force ``F_c`` (N) and
        the radial (in-plane) part of the normal force ``F_cN sin(kappa)`` (N); forces are 0
        for ``h < h_min``.
    """
    sk = coef[5]
    h = h_r * sk
    if h < coef[4] or h <= 0.0:
        return h, 0.0, 0.0
    b = a_p / sk
    fc = coef[0] * b * h ** coef[1] + coef[7] * b
    fr = 0.0
    if coef[6] != 0.0:
        fr = (coef[2] * b * h ** coef[3] + coef[8] * b) * sk
    return h, fc, fr


def mean_cutting_force(coef, a_p: float, f_z: float, phi_engaged: float, teeth: int) -> float:
    """Magnitude of the time-mean force on the cutter for the textbook chip h = f_z sin(phi).

    Average milling force (Altintas, *Manufacturing Automation*, 2nd ed., Sect. 2.4.1): with the
    immersion angle ``phi`` of a tooth (0 where the edge moves along the feed) and the chip
    ``h = f_z sin(phi)`` of a circular tooth path, the tooth forces ``F_c`` (tangential) and
    ``F_r`` (radial, ``"full"`` model) of :func:`kienzle_tooth_force` averaged over one
    revolution give the mean force vector

        F_mean = Z / (2 pi) | int_engagement (i F_c(phi) + F_r(phi)) e^{i phi} dphi |,

    independent of where the engagement arc lies; in climb milling it ends at ``phi = pi``
    (``h = 0`` at the exit), so the arc is ``[pi - phi_engaged, pi]``.

    Parameters
    ----------
    coef : float64[COEF_SIZE]
        :meth:`Kienzle.coefficients` or :meth:`CuttingCoefficients.coefficients`.
    a_p : float
        Axial depth of cut, m.
    f_z : float
        Feed per tooth, m.
    phi_engaged : float
        Engagement arc, rad (``arccos(1 - a_e / R)`` for a radial depth ``a_e`` at the wall).
    teeth : int
        Number of teeth Z.

    Returns
    -------
    float
        ``|F_mean|``, N.
    """
    from scipy.integrate import quad

    if not (0.0 < phi_engaged <= math.pi):
        raise ArgumentError("mean_cutting_force", "phi_engaged",
                            f"must be in (0, pi], got {phi_engaged}")

    def comp(phi, part):
        _, fc, fr = kienzle_tooth_force(f_z * math.sin(phi), a_p, coef)
        z = (1j * fc + fr) * complex(math.cos(phi), math.sin(phi))
        return z.real if part == 0 else z.imag

    lo, hi = math.pi - phi_engaged, math.pi
    re = quad(comp, lo, hi, args=(0,), limit=200)[0]
    im = quad(comp, lo, hi, args=(1,), limit=200)[0]
    return teeth / (2.0 * math.pi) * math.hypot(re, im)


def forces_xy(F_c, F_r, theta, spin_dir):
    """Resolve tooth forces into machine X/Y: the force of the workpiece on the tool (N).

    ``F = -F_c * t_hat - F_r * r_hat`` with the edge direction ``r_hat = (cos theta,
    sin theta)`` and the edge velocity direction ``t_hat = spin_dir * (-sin theta, cos theta)``
    (``spin_dir`` = +1 for M4/CCW, -1 for M3/CW seen from +Z). Broadcasts over arrays.

    Returns
    -------
    (F_x, F_y) : arrays
    """
    F_c = np.asarray(F_c, dtype=float)
    F_r = np.asarray(F_r, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return F_c * spin_dir * s - F_r * c, -F_c * spin_dir * c - F_r * s
