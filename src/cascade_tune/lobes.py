"""Stability lobes of regenerative milling chatter: tool modes + the feed axes' compliance.

The linearised milling process (Altintas & Budak 1995; Insperger & Stépán 2004)
------------------------------------------------------------------------------
The TCP displacement ``q = (q_x, q_y)`` relative to the workpiece (tool deflection plus the
feed axes' deviation) obeys the regenerative delay equation::

    q = G * F,    F(t) = -a_p H(t) [q(t) - q(t - tau)],    tau = 60 / (Z n)      (1)

with the spindle speed ``n`` (rpm), ``Z`` teeth and the axial depth ``a_p``. ``G`` is the
receptance of the TCP (m/N): the tool-tip modes (:class:`~cascade_tune.process.ToolDynamics`)
plus, by default, the closed cascade's compliance ``F_L -> x_t`` of each feed axis
(:attr:`cascade_tune.linear.LinearAxis.compliance`), both driven by the force on the tool.
The directional matrix, in machine X/Y (``r_j`` the unit vector to tooth ``j``, ``t_j`` its
edge velocity direction, ``g_j`` = 1 while the tooth cuts)::

    H(t) = sum_j g_j(t) (K_t t_j + K_r r_j) r_j^T                                     (2)

is the tooth force (:func:`cascade_tune.process.forces.forces_xy`, on the tool) per unit
depth and per unit dynamic chip ``r_j . (q(t) - q(t - tau))``. With the immersion angle
``phi`` of Altintas (0 where the edge is normal to the feed and entering, ``h = f_z sin
phi``), a feed direction ``beta`` and the spindle direction ``s`` (+1 CCW), tooth ``j`` lies at
``theta_j = beta + s (phi_j - pi/2)``; it cuts for ``phi_st < phi_j < phi_ex`` (down milling:
``phi_ex = pi``, up milling: ``phi_st = 0``). For the textbook frame (feed +x, cutter CW) eq. 2
is Altintas, *Manufacturing Automation*, 2nd ed., 2012, eq. 3.37, and its x-x entry is the
``h(t)`` of the 1-DOF model of Insperger & Stépán (2004), eq. 46.

Cutting coefficients: ``K_t, K_r`` are the force per unit depth and unit in-plane chip
(N/m^2). The linear model (``force_model = "linear"``) gives ``K_t = K_tc``, ``K_r = K_rc sin
kappa``; the edge terms do not depend on the chip and drop out of eq. 1. A Kienzle law is
linearised at the mean chip ``h_m`` of the analysed section: ``K_t = dF_c/d(a_p h_r) =
(1 - m_c) k_c(h_m)`` (the tangent, the coefficient of a small perturbation of the chip), and
likewise ``K_r`` (0 for ``"paper"``, tangential force only).

Methods
-------
``"fdm"`` (reference): the first-order full-discretization of Ding, Zhu, Zhang & Ding, "A
full-discretization method for prediction of milling stability", *Int. J. Machine Tools and
Manufacture* 50 (2010) 502-509: the tooth period is split into ``m`` steps; over each step
the exact exponential of the time-invariant part is kept (``Phi_0 = e^{A h}``) and the
periodic term ``B(t) (x(t) - x(t - tau))`` is interpolated linearly, both the coefficient and
the states (their eqs. 9-21)::

    (I - F_1) x_{k+1} = (Phi_0 + F_0) x_k - F_0 x_{k-m} - F_1 x_{k+1-m},
    F_1 = Phi_2 B_k + Phi_3 dB_k,   F_0 = (Phi_1 - Phi_2) B_k + (Phi_2 - Phi_3) dB_k,
    Phi_1 = int_0^h e^{A(h-s)} ds,  Phi_2 = int e^{A(h-s)} s/h ds,
    Phi_3 = int e^{A(h-s)} s^2/h^2 ds

(here ``B(t) = -a_p Bf H(t) C``, ``dB_k = B_{k+1} - B_k``; ``Phi_0..3`` from one block
exponential, Van Loan 1978). The product of the ``m`` step matrices is the monodromy matrix;
the cut is stable if its spectral radius is below 1 (Floquet).

Steps per tooth period (:func:`steps_per_speed`): ``m = max(steps, ceil(24 f_hi tau))``,
``f_hi`` the highest tool mode, i.e. at least :data:`SAMPLES_PER_PERIOD` = 24 steps per period
of the highest mode within the delay, with a floor ``steps`` (default 40, Ding et al.'s value).
The linear interpolation of the delayed state errs as ``(2 pi f h)^2``; a fixed ``m`` leaves
too few samples at low speed, where the tooth period spans many mode periods. Criterion:
doubling ``m`` changes the limit depth by less than 1 %. Measured on the textbook benchmark
below (``benchmarks/lobes_speed.py --convergence``): slotting at 5 000 rpm (5.5 mode periods
per tooth period) m = 136 -> 272: -0.62 % (12 samples: -2.1 %, m = 40: -7.0 %); at 25 000
rpm the floor, m = 40 -> 80: -0.16 % (m = 8 -> 16: -4.5 %); ``paper_2022_tool`` at 796 rpm
(11.8 periods of 780 Hz) m = 288 -> 568: -0.38 %. The cost grows as ``m`` to ``m^3`` at low
speed (the monodromy matrix has ``n + n_q m`` rows): one speed of ``paper_2022_tool`` at 796
rpm takes ~0.7 s at m = 288, ~1.4 s at m = 568.

Implementation: the monodromy matrix is built without forming the step matrices, vectorised
over the speeds of a batch and over depths (one block exponential per speed; the implicit
step solved by Woodbury with an ``n_q x n_q`` system; :func:`_fdm_monodromy_reference`
is the plain product, tested equal). Its critical multiplier comes from LAPACK ``geev`` up to
:data:`DENSE_MAX` rows, above from the six multipliers of largest modulus (ARPACK). Speed
batches run in parallel threads with one BLAS thread each. The limit depth is the first
crossing of ``rho = 1`` on a geometric depth grid refined by Illinois steps on ``log rho(log
a)``. FDM was chosen over the semi-discretization of Insperger & Stépán (2004) because it
needs one matrix exponential per speed instead of one per step and depth; both converge to
the same lobes (tested: within 2 %, measured 0.2-1.2 % at three speeds of the benchmark).

``"zoa"`` (fast): the zero-order approximation of Altintas & Budak, "Analytical prediction of
stability lobes in milling", *CIRP Annals* 44 (1995) 357-362: ``H(t)`` replaced by its mean
``H_0 = (Z / 2 pi) int_{phi_st}^{phi_ex} (K_t t + K_r r) r^T dphi``; at a chatter frequency
``omega`` the eigenvalues ``lambda`` of ``H_0 G(j omega)`` give ``Lambda = -1/lambda = a_p (1 -
e^{-j omega tau})``, so ``a_lim = |Lambda|^2 / (2 Re Lambda)`` and ``omega tau = 2
atan2(Re Lambda, Im Lambda) + 2 pi k`` (their eqs. 14-20 with their sign convention folded
in). It uses the exact frequency response of the axes (exact delays). It is exact for a
constant ``H`` and departs at low radial immersion, where ``H(t)`` is far from its mean and the
period-doubling (flip) lobes appear that it cannot give.

The chatter frequency at the limit (FDM): the critical Floquet multiplier ``mu`` fixes it up
to the tooth-passing harmonics, ``f = (+-arg mu / 2 pi + k) / tau``; reported is the one with
the largest ``|G|`` (the most compliant of the candidates), ``Re mu < 0`` and real means a flip.

The feed axes' compliance in FDM
--------------------------------
FDM needs a state space. The closed cascade's Padé state space (``linear_model``, ~20 states
per axis) is reduced by modal truncation: its poles are ranked by their peak contribution
``|residue| / |Re pole|`` and those above ``axes_rtol`` of the largest are kept (real
pairs), the rest dropped; the retained model is checked against the exact frequency response
(``LinearResult.axes_fit_error``). The compliance of the axes is small at the tool's modes
(~1e-11 m/N at 1 kHz against ~1e-7 for a tool), so the truncation error is far below the
difference it makes; the ZOA, which needs no state space, cross-checks it.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import ArgumentError, InputError, check_choice, check_integer, check_number
from .process.tool_dynamics import ToolDynamics

__all__ = ["CuttingConditions", "MillingDynamics", "LobesResult", "stability_lobes",
           "lobes", "cutting_conditions", "milling_dynamics", "directional_matrix",
           "METHODS"]

METHODS = ("fdm", "zoa")
_FN = "stability_lobes"


# ---------------------------------------------------------------------------- the process
@dataclass(frozen=True)
class CuttingConditions:
    """The linearised cut: coefficients, engagement and geometry of eq. 2 (module docstring).

    Attributes
    ----------
    teeth : int
    K_t, K_r : float
        Force per unit depth and unit in-plane chip, N/m^2.
    phi_st, phi_ex : float
        Entry and exit immersion angle, rad (Altintas' convention, module docstring).
    beta : float
        Feed direction in machine X/Y, rad (0: +X).
    spin : int
        +1 CCW (M4), -1 CW (M3) seen from +Z.
    rpm, a_p : float or None
        The operating point (spindle speed, axial depth in m), if known.
    note : str
        How the coefficients and the engagement were obtained.
    """

    teeth: int
    K_t: float
    K_r: float
    phi_st: float
    phi_ex: float
    beta: float = 0.0
    spin: int = -1
    rpm: float | None = None
    a_p: float | None = None
    note: str = ""

    def __post_init__(self):
        fn = "CuttingConditions"
        check_integer(fn, "teeth", self.teeth, ge=1)
        check_number(fn, "K_t", self.K_t, gt=0, unit="N/m^2")
        check_number(fn, "K_r", self.K_r, ge=0, unit="N/m^2")
        if not (0.0 <= self.phi_st < self.phi_ex <= math.pi + 1e-12):
            raise ArgumentError(fn, "phi_st", f"need 0 <= phi_st < phi_ex <= pi, got "
                                f"{self.phi_st!r}, {self.phi_ex!r}")
        if self.spin not in (-1, 1):
            raise ArgumentError(fn, "spin", f"must be +1 or -1, got {self.spin!r}")

    @classmethod
    def from_immersion(cls, teeth: int, K_t: float, K_r: float, ae_over_D: float,
                       milling: str = "down", **kw) -> CuttingConditions:
        """Entry/exit from the radial immersion ``a_e / D``: down milling ``phi_st =
        arccos(2 a_e/D - 1), phi_ex = pi``; up milling ``phi_st = 0, phi_ex = arccos(1 - 2
        a_e/D)`` (Insperger & Stépán 2004, Sect. 5)."""
        check_number("CuttingConditions.from_immersion", "ae_over_D", ae_over_D, gt=0, le=1)
        check_choice("CuttingConditions.from_immersion", "milling", milling, ("down", "up"))
        if milling == "down":
            st, ex = math.acos(2 * ae_over_D - 1), math.pi
        else:
            st, ex = 0.0, math.acos(1 - 2 * ae_over_D)
        return cls(teeth=teeth, K_t=K_t, K_r=K_r, phi_st=st, phi_ex=ex, **kw)

    @property
    def milling(self) -> str:
        """``"down"`` (exit at pi), ``"up"`` (entry at 0), or ``"slot"`` / ``"other"``."""
        down, up = abs(self.phi_ex - math.pi) < 1e-6, abs(self.phi_st) < 1e-6
        return "slot" if (down and up) else "down" if down else "up" if up else "other"

    @property
    def ae_over_D(self) -> float:
        """Radial immersion ``a_e / D`` of the engagement arc."""
        return 0.5 * (math.cos(self.phi_st) - math.cos(self.phi_ex))

    def _theta(self, phi):
        return self.beta + self.spin * (phi - math.pi / 2)


def directional_matrix(cond: CuttingConditions, phi) -> np.ndarray:
    """``H`` of eq. 2 (module docstring) with the first tooth at immersion ``phi`` (rad,
    any shape; teeth evenly pitched), N/m^2, shape ``phi.shape + (2, 2)``."""
    phi = np.asarray(phi, dtype=float)
    out = np.zeros(phi.shape + (2, 2))
    for j in range(cond.teeth):
        p = phi + 2 * math.pi * j / cond.teeth
        pm = np.mod(p, 2 * math.pi)
        g = (pm > cond.phi_st) & (pm < cond.phi_ex)
        th = cond._theta(p)
        r = np.stack([np.cos(th), np.sin(th)], -1)
        t = cond.spin * np.stack([-np.sin(th), np.cos(th)], -1)
        v = cond.K_t * t + cond.K_r * r
        out += g[..., None, None] * v[..., :, None] * r[..., None, :]
    return out


def _mean_directional(cond: CuttingConditions) -> np.ndarray:
    """``H_0 = (Z / 2 pi) int_{phi_st}^{phi_ex} (K_t t + K_r r) r^T dphi`` (Gauss-Legendre)."""
    x, w = np.polynomial.legendre.leggauss(64)
    half = 0.5 * (cond.phi_ex - cond.phi_st)
    phi = cond.phi_st + half * (x + 1)
    Hs = _single_tooth(cond, phi)
    return cond.teeth / (2 * math.pi) * half * np.einsum("k,kij->ij", w, Hs)


def _single_tooth(cond, phi):
    """``(K_t t + K_r r) r^T`` of one tooth at immersion ``phi`` (eq. 2 without g)."""
    th = cond._theta(phi)
    r = np.stack([np.cos(th), np.sin(th)], -1)
    t = cond.spin * np.stack([-np.sin(th), np.cos(th)], -1)
    v = cond.K_t * t + cond.K_r * r
    return v[..., :, None] * r[..., None, :]


# -------------------------------------------------------------------------- the structure
@dataclass(frozen=True, eq=False)
class MillingDynamics:
    """The TCP receptance of eq. 1: tool modes plus (optionally) each feed axis' compliance.

    Attributes
    ----------
    tool : ToolDynamics
    axes : dict or None
        ``{"x": LinearAxis, "y": LinearAxis}`` (closed cascades) or None (tool alone).
    axes_rtol : float
        Modal truncation threshold of the axes' state space (module docstring).
    """

    tool: ToolDynamics
    axes: dict | None = None
    axes_rtol: float = 1e-3

    def frf(self, omega) -> np.ndarray:
        """``G(j omega)``, (n, 2, 2), m/N: tool modes + axes (exact delays)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        G = self.tool.frf(omega)
        if self.axes:
            for i, d in enumerate(("x", "y")):
                G[:, i, i] += self.axes[d].frequency_response("compliance", omega)[:, 0, 0]
        return G

    def state_space(self):
        """``(A, Bf, C, fit_error)``: ``x' = A x + Bf F``, ``q = C x`` (tool modes, then the
        reduced axes); directions without dynamics have zero rows in ``C``."""
        blocks = []  # (A, B (n,1), C (1,n), direction index)
        for i, d in enumerate(("x", "y")):
            for m in self.tool.modes(d):
                A = np.array([[0.0, 1.0], [-m.omega_n ** 2, -2 * m.zeta * m.omega_n]])
                blocks.append((A, np.array([[0.0], [1.0 / m.m]]), np.array([[1.0, 0.0]]), i))
        err = 0.0
        if self.axes:
            for i, d in enumerate(("x", "y")):
                A, B, C, e = _reduced_compliance(self.axes[d], self.axes_rtol)
                blocks.append((A, B, C, i))
                err = max(err, e)
        n = sum(b[0].shape[0] for b in blocks)
        A = np.zeros((n, n))
        Bf = np.zeros((n, 2))
        C = np.zeros((2, n))
        k = 0
        for Ab, Bb, Cb, i in blocks:
            s = Ab.shape[0]
            A[k:k + s, k:k + s] = Ab
            Bf[k:k + s, i] = Bb[:, 0]
            C[i, k:k + s] = Cb[0]
            k += s
        return A, Bf, C, err

    @property
    def directions(self) -> tuple[int, ...]:
        """Indices (0: x, 1: y) of the directions that have any compliance."""
        out = []
        for i, d in enumerate(("x", "y")):
            if self.tool.modes(d) or self.axes:
                out.append(i)
        return tuple(out)

    def peak_frequencies(self) -> np.ndarray:
        """Natural frequencies of the tool modes (Hz)."""
        return np.array([m.f_hz for m in self.tool.x + self.tool.y])


def _reduced_compliance(lin, rtol: float):
    """Modal truncation of ``lin.compliance`` (module docstring): ``(A, B, C, rel_error)``."""
    sys = lin.compliance
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    lam, V = np.linalg.eig(A)
    W = np.linalg.solve(V, B[:, :1])
    res = (C[:1] @ V)[0] * W[:, 0]
    if np.any(lam.real >= 0):
        raise InputError(f"the closed cascade of axis {lin.axis.name!r} is not stable "
                         "(poles in the right half plane): no compliance to add")
    weight = np.abs(res) / np.abs(lam.real)
    keep = weight >= rtol * weight.max()
    blocks = []
    done = np.zeros(lam.size, bool)
    for i in np.argsort(-weight):
        if done[i] or not keep[i]:
            continue
        li, ri = lam[i], res[i]
        if abs(li.imag) < 1e-9 * abs(li):
            blocks.append((np.array([[li.real]]), np.array([[1.0]]), np.array([[ri.real]])))
            done[i] = True
        else:
            j = np.argmin(np.abs(lam - np.conj(li)) + done * 1e300 + (np.arange(lam.size) == i)
                          * 1e300)
            done[i] = done[j] = True
            s, w2 = 2 * li.real, abs(li) ** 2
            b1, b0 = 2 * ri.real, -2 * (ri * np.conj(li)).real
            blocks.append((np.array([[0.0, 1.0], [-w2, s]]), np.array([[0.0], [1.0]]),
                           np.array([[b0, b1]])))
    n = sum(b[0].shape[0] for b in blocks)
    Ar, Br, Cr = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    k = 0
    for Ab, Bb, Cb in blocks:
        s = Ab.shape[0]
        Ar[k:k + s, k:k + s], Br[k:k + s], Cr[0, k:k + s] = Ab, Bb, Cb[0]
        k += s
    w = 2 * math.pi * np.geomspace(1.0, 5000.0, 400)
    exact = lin.frequency_response("compliance", w)[:, 0, 0]
    red = np.array([(Cr @ np.linalg.solve(1j * wi * np.eye(n) - Ar, Br))[0, 0] for wi in w])
    err = float(np.max(np.abs(red - exact)) / np.max(np.abs(exact)))
    return Ar, Br, Cr, err


# ------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class LobesResult:
    """Limit depth and chatter frequency per spindle speed.

    Attributes
    ----------
    rpm : (n,) spindle speeds, rev/min
    a_lim_m : (n,) limit axial depth, m (``inf``: stable up to ``a_max``)
    chatter_hz : (n,) chatter frequency at the limit, Hz (``nan`` where ``a_lim`` is inf)
    method : str
    conditions : CuttingConditions
    axes_compliance : bool
    kind : (n,) ``"hopf"``, ``"flip"`` (FDM) or ``"zoa"``
    a_max : float
        Largest depth examined, m.
    axes_fit_error : float
        Relative error of the reduced axes' state space (FDM with axes), 0 otherwise.
    operating_point : dict or None
        ``{"rpm", "a_p_m", "a_lim_m", "stable"}`` of the experiment's own cut.
    steps : (n,) int array or None
        FDM steps per tooth period at each speed (:func:`steps_per_speed`); None for ZOA.
    """

    rpm: np.ndarray
    a_lim_m: np.ndarray
    chatter_hz: np.ndarray
    method: str
    conditions: CuttingConditions
    axes_compliance: bool
    kind: np.ndarray
    a_max: float
    axes_fit_error: float = 0.0
    operating_point: dict | None = None
    kv: float | None = None
    steps: np.ndarray | None = None

    def __repr__(self) -> str:
        i = int(np.nanargmin(self.a_lim_m))
        return (f"LobesResult({self.method}, {self.rpm.size} speeds {self.rpm[0]:g}.."
                f"{self.rpm[-1]:g} rpm, min a_lim {self.a_lim_m[i] * 1e3:.4g} mm at "
                f"{self.rpm[i]:.0f} rpm, chatter {self.chatter_hz[i]:.1f} Hz, axes "
                f"{'on' if self.axes_compliance else 'off'})")

    @property
    def a_min(self) -> float:
        """Smallest limit depth over the speeds (m)."""
        return float(np.min(self.a_lim_m))

    def to_dict(self) -> dict:
        """JSON-ready dict (``null`` for inf/nan)."""
        def lst(v):
            return [None if not np.isfinite(x) else float(x) for x in v]
        c = self.conditions
        return {"rpm": lst(self.rpm), "a_lim_m": lst(self.a_lim_m),
                "chatter_hz": lst(self.chatter_hz), "method": self.method,
                "kind": [str(k) for k in self.kind], "axes_compliance": self.axes_compliance,
                "kv": self.kv, "a_max_m": self.a_max, "axes_fit_error": self.axes_fit_error,
                "fdm_steps": None if self.steps is None else [int(m) for m in self.steps],
                "conditions": {"teeth": c.teeth, "K_t": c.K_t, "K_r": c.K_r,
                               "phi_st_deg": math.degrees(c.phi_st),
                               "phi_ex_deg": math.degrees(c.phi_ex), "milling": c.milling,
                               "ae_over_D": c.ae_over_D, "note": c.note},
                "operating_point": self.operating_point}


# ------------------------------------------------------------------------------- methods
def _fdm_operators(A, Bf, C, Hbar, h):
    """Per-speed FDM operators (module docstring): ``Phi_0`` (S, n, n) and the per-unit-depth
    ``W_0, W_1`` (S, m, n, nq) with ``F_0 = a W_0 C``, ``F_1 = a W_1 C``.

    ``A, Bf, C``: state space; ``Hbar``: (m, nq, nq) directional matrix averaged over each
    step (in the retained directions), so that ``dB_k = 0``; ``h``: (S,) step.
    """
    from scipy.linalg import expm

    n = A.shape[0]
    S = h.size
    # Van Loan: expm of [[A, I, 0], [0, 0, I], 0] h -> e^{Ah}, int e^{A(h-s)} ds, ... s ds
    M = np.zeros((S, 3 * n, 3 * n))
    M[:, :n, :n] = A[None] * h[:, None, None]
    for j in range(2):
        M[:, j * n:(j + 1) * n, (j + 1) * n:(j + 2) * n] = np.eye(n) * h[:, None, None]
    E = expm(M)
    Phi0 = E[:, :n, :n]
    Phi1 = E[:, :n, n:2 * n]
    Phi2 = E[:, :n, 2 * n:] / h[:, None, None]
    BH = np.einsum("iq,kqr->kir", Bf, Hbar)           # (m, n, nq)
    W1 = -np.einsum("sij,kjq->skiq", Phi2, BH)
    W0 = -np.einsum("sij,kjq->skiq", Phi1 - Phi2, BH)
    return Phi0, W0, W1


def _step_averages(cond: CuttingConditions, m: int, sub: int = 64) -> np.ndarray:
    """``H`` of eq. 2 averaged over each of the ``m`` steps of a tooth period (midpoint rule
    on ``sub`` points per step), (m, 2, 2)."""
    period = 2 * math.pi / cond.teeth
    phi = period * (np.arange(m)[:, None] + (np.arange(sub)[None, :] + 0.5) / sub) / m
    return directional_matrix(cond, phi).mean(axis=1)


def _fdm_monodromy(ops, C, a):
    """Critical Floquet multiplier (largest modulus) of the FDM monodromy matrix for the
    depths ``a`` (S, P) with the operators ``ops`` of :func:`_fdm_operators` (S speeds), (S, P)
    complex. :func:`_fdm_monodromy_reference` builds the same matrix step by step."""
    Phi0, W0, W1 = ops
    S, m, n, nq = W0.shape
    P = a.shape[1]
    D = n + nq * m
    X = np.zeros((S, P, n, D))
    X[:, :, :, :n] = np.eye(n)
    Q = np.zeros((m, S, P, nq, D))
    Q[0] = C @ X
    Iq = np.eye(nq)
    Phi0p = Phi0[:, None]  # (S, 1, n, n)
    for k in range(m):
        U1 = a[:, :, None, None] * W1[:, k][:, None]  # (S, P, n, nq)
        U0 = a[:, :, None, None] * W0[:, k][:, None]
        rhs = Phi0p @ X + U0 @ Q[k]  # Q[k] = C X_k
        # - U0 q_{k-m}: the delayed block m-k of z_0 (selector)
        c0 = n + (m - k - 1) * nq
        rhs[..., c0:c0 + nq] -= U0
        # - U1 q_{k+1-m}: block m-k-1 of z_0, or C X_0 for k = m-1
        if k < m - 1:
            c1 = n + (m - k - 2) * nq
            rhs[..., c1:c1 + nq] -= U1
        else:
            rhs -= U1 @ Q[0]
        # (I - U1 C)^-1 = I + U1 (I - C U1)^-1 C  (Woodbury; only nq x nq)
        X = rhs + U1 @ np.linalg.solve(Iq - C @ U1, C @ rhs)
        if k < m - 1:
            Q[k + 1] = C @ X
    Phi = np.concatenate([X] + [Q[j] for j in range(m - 1, -1, -1)], axis=2)  # (S,P,D,D)
    return _critical_multiplier(Phi)


#: Largest monodromy matrix whose eigenvalues are computed in full (LAPACK ``geev``); above,
#: only the six of largest modulus (ARPACK, implicitly restarted Arnoldi). Measured per
#: matrix (one BLAS thread), full vs ARPACK: 96 rows 2.7 vs 1.9 ms, 288 rows 35 vs 4.2 ms,
#: 592 rows 100 vs 5-16 ms, 1168 rows 500 vs 16-40 ms; the largest modulus equal to ~1e-14
#: (tested against the full problem).
DENSE_MAX = 80


def _critical_multiplier(Phi):
    """Eigenvalue of largest modulus of each matrix of ``Phi`` (..., D, D)."""
    D = Phi.shape[-1]
    if D <= DENSE_MAX:
        mu = np.linalg.eigvals(Phi)
        i = np.argmax(np.abs(mu), axis=-1)
        return np.take_along_axis(mu, i[..., None], -1)[..., 0]
    from scipy.sparse.linalg import ArpackNoConvergence, eigs

    flat = Phi.reshape(-1, D, D)
    out = np.empty(flat.shape[0], complex)
    v0 = np.full(D, D ** -0.5)  # fixed start: reproducible
    for j, M in enumerate(flat):
        try:
            w = eigs(M, k=6, which="LM", ncv=min(D - 1, 40), tol=1e-13, v0=v0,
                     return_eigenvectors=False)
        except ArpackNoConvergence:
            w = np.linalg.eigvals(M)
        out[j] = w[np.argmax(np.abs(w))]
    return out.reshape(Phi.shape[:-2])


def _fdm_monodromy_reference(A, Bf, C, Hbar, h, a):
    """The FDM monodromy matrix (module docstring; Ding et al. 2010, eqs. 9-21) of one speed
    (step ``h``) and one depth ``a``, written out: the product of the ``m`` explicit step
    matrices ``z_{k+1} = M_k z_k`` on ``z_k = (x_k, q_{k-1}, ..., q_{k-m})``, ``q = C x``.
    Slow and plain; :func:`_fdm_monodromy` computes the same matrix without forming the
    ``M_k``. Returns the (D, D) matrix."""
    from scipy.linalg import expm

    n, nq, m = A.shape[0], C.shape[0], Hbar.shape[0]
    D = n + nq * m
    E = expm(np.block([[A * h, np.eye(n) * h, np.zeros((n, n))],
                       [np.zeros((n, 2 * n)), np.eye(n) * h],
                       [np.zeros((n, 3 * n))]]))
    Phi0, Phi1, Phi2 = E[:n, :n], E[:n, n:2 * n], E[:n, 2 * n:] / h
    Phi = np.eye(D)
    for k in range(m):
        Bk = -a * Bf @ Hbar[k]  # B(t) over step k (averaged H: dB_k = 0)
        F1 = Phi2 @ Bk  # multiplies q_{k+1} - q_{k+1-m}
        F0 = (Phi1 - Phi2) @ Bk  # multiplies q_k - q_{k-m}
        L = np.linalg.inv(np.eye(n) - F1 @ C)
        M = np.zeros((D, D))
        M[:n, :n] = L @ (Phi0 + F0 @ C)
        M[:n, n + (m - 1) * nq:] -= L @ F0  # q_{k-m}: the last block of z_k
        M[:n, n + (m - 2) * nq:n + (m - 1) * nq] -= L @ F1  # q_{k+1-m}
        M[n:n + nq, :n] = C  # q_k
        M[n + nq:, n:n + (m - 1) * nq] = np.eye((m - 1) * nq)  # shift the history
        Phi = M @ Phi
    return Phi


def _chatter_frequency(mu, tau, dyn: MillingDynamics, f_hi: float):
    """The harmonic ``(+-arg mu / 2 pi + k) / tau`` with the largest ``|G|`` (module doc)."""
    if mu.size == 0:
        return np.zeros(0)
    base = np.angle(mu) / (2 * math.pi)
    k = np.arange(0, int(f_hi * tau.max()) + 2)
    f = np.concatenate([(base[:, None] + k) / tau[:, None], (-base[:, None] + k) / tau[:, None]],
                       axis=1)
    f = np.where((f > 0) & (f <= f_hi), f, np.nan)
    ok = np.isfinite(f)
    G = dyn.frf(2 * math.pi * f[ok])
    mag = np.full(f.shape, -1.0)
    mag[ok] = np.abs(G[:, 0, 0]) + np.abs(G[:, 1, 1])
    j = np.argmax(mag, axis=1)
    return f[np.arange(f.shape[0]), j]


#: Least FDM steps per period of the highest mode within the tooth period (the rule of
#: :func:`steps_per_speed`).
SAMPLES_PER_PERIOD = 24


def highest_frequency(dyn: MillingDynamics) -> float:
    """The frequency (Hz) whose period sets the FDM step (:func:`steps_per_speed`): the
    highest tool mode; without tool modes (the feed axes alone) the peak of ``|G|``."""
    f = dyn.peak_frequencies()
    if f.size:
        return float(f.max())
    w = _frequency_grid(dyn)
    G = dyn.frf(w)
    return float(w[np.argmax(np.abs(G[:, 0, 0]) + np.abs(G[:, 1, 1]))] / (2 * math.pi))


def steps_per_speed(dyn: MillingDynamics, cond: CuttingConditions, rpm, steps: int = 40,
                    samples: float = SAMPLES_PER_PERIOD) -> np.ndarray:
    """FDM steps per tooth period ``m`` at each speed: ``m = max(steps, ceil(samples f_hi
    tau))``, ``tau = 60 / (Z n)``, ``f_hi`` = :func:`highest_frequency`, rounded up to a
    multiple of 8 (speeds share batches). ``samples = 0``: ``steps`` at every speed.

    The first-order FDM interpolates the delayed displacement linearly over a step, an error
    of order ``(2 pi f h)^2``: at low speed the tooth period spans many periods of the mode,
    and a fixed ``m`` leaves fewer than a few samples per vibration period. The convergence
    of this rule is measured in docs/model.md §9 and tested (tests/test_lobes_fdm.py)."""
    tau = 60.0 / (cond.teeth * np.asarray(rpm, dtype=float))
    m = np.full(tau.shape, float(steps))
    if samples > 0:
        m = np.maximum(m, np.ceil(samples * highest_frequency(dyn) * tau))
    return (8 * np.ceil(m / 8)).astype(int)


def _one_blas_thread():
    """Context manager: one BLAS thread in the whole process (``threadpoolctl``). The FDM's
    matrices (~100 x 100) are far too small for a threaded BLAS: on a loaded 2-core machine
    its thread hand-offs made ``eigvals`` 5-20x slower; the FDM runs its speed batches in
    parallel threads instead."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _fdm_limits(ops, C, grid, n_refine):
    """Limit depth and critical multiplier of a batch of speeds (operators ``ops``): walk up
    the depth ``grid`` (a speed leaves at its first unstable depth; the deep, strongly
    unstable cuts are never evaluated), then refine the first crossing of ``rho = 1`` by
    ``n_refine`` Illinois (modified regula falsi) steps on ``log rho(log a)``."""
    S = ops[0].shape[0]
    n_grid = grid.size
    a_lim = np.full(S, np.inf)
    mu_lim = np.full(S, np.nan, complex)
    rho = np.full((S, n_grid), np.nan)
    mu_g = np.full((S, n_grid), np.nan, complex)
    first = np.full(S, -1)
    for j in range(n_grid):
        act = np.nonzero(first < 0)[0]
        if act.size == 0:
            break
        mu_j = _fdm_monodromy(tuple(o[act] for o in ops), C, np.full((act.size, 1), grid[j]))
        rho[act, j], mu_g[act, j] = np.abs(mu_j[:, 0]), mu_j[:, 0]
        first[act[rho[act, j] > 1.0]] = j
    idx = np.nonzero(first >= 0)[0]
    if idx.size == 0:
        return a_lim, mu_lim
    f_ = first[idx]
    # bracket [lo, hi] of log(a) and g = log(rho) on both ends; below the grid: a_lo/10
    lo = np.where(f_ > 0, grid[np.maximum(f_ - 1, 0)], grid[0] / 10.0)
    hi = grid[f_]
    g_hi = np.log(rho[idx, f_])
    mu_hi = mu_g[idx, f_]
    g_lo = np.where(f_ > 0, np.log(rho[idx, np.maximum(f_ - 1, 0)]), -1.0)
    ops_f = tuple(o[idx] for o in ops)
    x_lo, x_hi = np.log(lo), np.log(hi)
    side = np.zeros(idx.size)
    for _ in range(n_refine):
        x = np.where(g_hi - g_lo != 0, x_hi - g_hi * (x_hi - x_lo) / (g_hi - g_lo),
                     0.5 * (x_lo + x_hi))
        x = np.clip(x, x_lo + 0.02 * (x_hi - x_lo), x_hi - 0.02 * (x_hi - x_lo))
        mu = _fdm_monodromy(ops_f, C, np.exp(x)[:, None])[:, 0]
        g = np.log(np.abs(mu))
        up = g > 0
        x_hi, g_hi, mu_hi = np.where(up, x, x_hi), np.where(up, g, g_hi), np.where(up, mu, mu_hi)
        x_lo, g_lo = np.where(up, x_lo, x), np.where(up, g_lo, g)
        g_lo = np.where(up & (side > 0), g_lo / 2, g_lo)
        g_hi = np.where(~up & (side < 0), g_hi / 2, g_hi)
        side = np.where(up, 1.0, -1.0)
    a_lim[idx] = np.exp(0.5 * (x_lo + x_hi))
    mu_lim[idx] = mu_hi
    return a_lim, mu_lim


def _fdm(dyn, cond, rpm, steps, samples, a_lo, a_max, n_grid, n_refine, chunk, workers):
    from concurrent.futures import ThreadPoolExecutor

    A, Bf, C, fit_err = dyn.state_space()
    dirs = [i for i in (0, 1) if np.any(C[i])]
    C, Bf = C[dirs], Bf[:, dirs]
    tau = 60.0 / (cond.teeth * rpm)
    ms = steps_per_speed(dyn, cond, rpm, steps, samples)
    grid = np.geomspace(a_lo, a_max, n_grid)
    a_lim = np.full(rpm.size, np.inf)
    mu_lim = np.full(rpm.size, np.nan, complex)
    groups = []
    for m in np.unique(ms):
        members = np.nonzero(ms == m)[0]
        size = max(1, int(chunk * 40 / m))
        groups += [(int(m), members[i:i + size]) for i in range(0, members.size, size)]

    def run(group):
        m, sel = group
        Hk = _step_averages(cond, m)[:, dirs][:, :, dirs]
        ops = _fdm_operators(A, Bf, C, Hk, tau[sel] / m)
        return _fdm_limits(ops, C, grid, n_refine)

    workers = min(workers or os.cpu_count() or 1, len(groups))
    with _one_blas_thread():  # for all the batches' threads (the limit is per process)
        if workers > 1:
            with ThreadPoolExecutor(workers) as ex:
                out = list(ex.map(run, groups))
        else:
            out = [run(g) for g in groups]
    for (_, sel), (a_g, mu_g) in zip(groups, out, strict=True):
        a_lim[sel], mu_lim[sel] = a_g, mu_g
    f_hi = 3.0 * max(float(dyn.peak_frequencies().max(initial=0.0)), 500.0)
    fin = np.isfinite(a_lim)
    chatter = np.full(rpm.size, np.nan)
    chatter[fin] = _chatter_frequency(mu_lim[fin], tau[fin], dyn, f_hi)
    kind = np.where(~fin, "stable", np.where((np.abs(mu_lim.imag) < 1e-6 * np.abs(mu_lim))
                                             & (mu_lim.real < 0), "flip", "hopf"))
    return a_lim, chatter, kind, fit_err, ms


def _frequency_grid(dyn: MillingDynamics) -> np.ndarray:
    f = [np.geomspace(1.0, 3.0 * max(dyn.peak_frequencies().max(initial=0.0), 1000.0), 6000)]
    for m in dyn.tool.x + dyn.tool.y:
        f.append(m.f_hz * (1 + np.linspace(-12, 12, 1201) * max(m.zeta, 1e-3)))
    f = np.unique(np.concatenate(f))
    return 2 * math.pi * f[f > 0]


def _zoa(dyn, cond, rpm, a_max=np.inf):
    w = _frequency_grid(dyn)
    G = dyn.frf(w)
    H0 = _mean_directional(cond)
    M = np.einsum("ij,njk->nik", H0, G)  # H_0 G
    tr = M[:, 0, 0] + M[:, 1, 1]
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    disc = np.sqrt(tr * tr / 4 - det)
    a_lim = np.full(rpm.size, np.inf)
    f_lim = np.full(rpm.size, np.nan)
    z = cond.teeth
    for lam in (tr / 2 + disc, tr / 2 - disc):
        ok = np.abs(lam) > 1e-30
        Lam = np.where(ok, -1.0 / np.where(ok, lam, 1.0), 0.0)
        valid = ok & (Lam.real > 0)
        a = np.where(valid, np.abs(Lam) ** 2 / (2 * np.where(valid, Lam.real, 1.0)), np.inf)
        theta = 2 * np.arctan2(Lam.real, Lam.imag)
        tau_max = 60.0 / (z * rpm.min())
        for k in range(int(w.max() * tau_max / (2 * math.pi)) + 2):
            with np.errstate(divide="ignore", invalid="ignore"):
                n = 60.0 * w / (z * (theta + 2 * math.pi * k))  # rpm of this lobe at omega
            valid_k = valid & np.isfinite(n)
            n0, n1, a0, a1 = n[:-1], n[1:], a[:-1], a[1:]
            seg = valid_k[:-1] & valid_k[1:]
            lo_r, hi_r = rpm.min(), rpm.max()
            seg &= ~(((n0 < lo_r) & (n1 < lo_r)) | ((n0 > hi_r) & (n1 > hi_r)))
            cols = np.nonzero(seg)[0]
            if cols.size == 0:
                continue
            n0, n1, a0, a1 = n0[cols], n1[cols], a0[cols], a1[cols]
            wc0, wc1 = w[cols], w[cols + 1]
            r = rpm[:, None]
            hit = ((n0 - r) * (n1 - r) <= 0) & (n0 != n1)
            if not hit.any():
                continue
            t = np.where(hit, (r - n0) / np.where(n1 != n0, n1 - n0, 1.0), 0.0)
            aa = np.where(hit, a0 + t * (a1 - a0), np.inf)
            j = np.argmin(aa, axis=1)
            best = aa[np.arange(rpm.size), j]
            better = best < a_lim
            a_lim = np.where(better, best, a_lim)
            wf = wc0[j] + t[np.arange(rpm.size), j] * (wc1[j] - wc0[j])
            f_lim = np.where(better, wf / (2 * math.pi), f_lim)
    f_lim = np.where(np.isfinite(a_lim), f_lim, np.nan)
    return a_lim, f_lim, np.where(np.isfinite(a_lim), "zoa", "stable")


def lobes(dynamics: MillingDynamics, conditions: CuttingConditions, rpm, method: str = "fdm",
          *, steps: int = 40, samples_per_period: float = SAMPLES_PER_PERIOD,
          a_max: float | None = None, depth_points: int = 8, refinements: int = 6,
          workers: int | None = None) -> LobesResult:
    """Stability lobes of a given structure and cut (module docstring).

    Parameters
    ----------
    dynamics : MillingDynamics
    conditions : CuttingConditions
    rpm : array of spindle speeds, rev/min (> 0)
    method : {"fdm", "zoa"}
    steps : int
        Least FDM steps per tooth period ``m`` (the floor; Ding et al. 2010 use 40).
    samples_per_period : float
        FDM steps per period of the highest mode within the tooth period (more steps at low
        speed, :func:`steps_per_speed`); 0: ``steps`` at every speed.
    a_max : float, optional
        Deepest cut examined (m); default 20 x the smallest ZOA limit over ``rpm``.
    depth_points, refinements : int
        FDM depth grid (geometric, ``a_max/200 .. a_max``) and the regula-falsi (Illinois)
        steps on ``log rho(log a)`` that refine the first crossing of ``rho = 1``.
    workers : int, optional
        Threads over the FDM's speed batches (default: the CPU count), each with one BLAS
        thread.

    Returns
    -------
    LobesResult
    """
    method = check_choice("lobes", "method", method, METHODS)
    rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
    if rpm.ndim != 1 or rpm.size == 0 or not np.all(np.isfinite(rpm)) or np.any(rpm <= 0):
        raise ArgumentError("lobes", "rpm", "must be a non-empty 1-D array of speeds > 0")
    steps = check_integer("lobes", "steps", steps, ge=4, le=4000)
    samples_per_period = check_number("lobes", "samples_per_period", samples_per_period, ge=0,
                                      le=100)
    if workers is not None:
        workers = check_integer("lobes", "workers", workers, ge=1)
    if not dynamics.directions:
        raise InputError("stability lobes need a compliance: the tool is rigid and the feed "
                         "axes' compliance is off (give [process.tool_dynamics] modes, or "
                         "axes_compliance=True)")
    z_res = None
    if a_max is None or method == "zoa":
        z_res = _zoa(dynamics, conditions, rpm, np.inf)
    if a_max is None:
        fin = z_res[0][np.isfinite(z_res[0])]
        a_max = 20.0 * float(fin.min()) if fin.size else 1.0
    a_max = check_number("lobes", "a_max", a_max, gt=0, unit="m")
    if method == "zoa":
        a, f, kind = z_res
        far = a > a_max
        a, f = np.where(far, np.inf, a), np.where(far, np.nan, f)
        kind = np.where(far, "stable", kind)
        err, ms = 0.0, None
    else:
        a, f, kind, err, ms = _fdm(dynamics, conditions, rpm, steps, samples_per_period,
                               a_max / 200.0, a_max, depth_points, refinements, chunk=25,
                               workers=workers)
    return LobesResult(rpm=rpm, a_lim_m=a, chatter_hz=f, method=method, conditions=conditions,
                       axes_compliance=bool(dynamics.axes), kind=np.asarray(kind), a_max=a_max,
                       axes_fit_error=err, steps=ms)


# --------------------------------------------------------------------- from an experiment
def cutting_conditions(experiment, section: str | None = None, *, immersion: float | None = None,
                       milling: str | None = None) -> CuttingConditions:
    """The linearised cut of an experiment's section (module docstring).

    The engagement (entry/exit angle), the mean chip, the spindle speed and direction and
    the feed direction come from the process with ideal axes (the TCP on the set-point) over
    the five tooth periods... of the middle of ``section`` (default: the first section of the
    analysed window). ``immersion`` (``a_e/D``) and ``milling`` (``"down"``/``"up"``)
    override the engagement.
    """
    from .process.forces import CuttingCoefficients

    exp = experiment
    setup = exp.process
    if section is None:
        starts = {k: v for k, v in exp.sections.items() if v[0] >= exp.t_start - 1e-9}
        if not starts:
            raise InputError(f"{exp.source}: no [process.sections] in the analysed window; "
                             "give section= or the engagement (immersion=, milling=)")
        section = min(starts, key=lambda k: starts[k][0])
    if section not in exp.sections:
        raise ArgumentError("stability_lobes", "section", f"unknown section {section!r}; "
                            f"have {sorted(exp.sections)}")
    t0, t1 = exp.sections[section]
    t_mid = 0.5 * (t0 + t1)
    sp = exp.setpoints
    i_mid = int(np.searchsorted(sp.t, t_mid))
    omega = float(sp.spindle_speed[i_mid])
    spin = int(sp.spindle_dir[i_mid])
    if omega <= 0 or spin == 0:
        raise InputError(f"{exp.source}: the spindle stands still in section {section}")
    rpm_op = omega * 60 / (2 * math.pi)
    vx, vy = float(sp.vx[i_mid]), float(sp.vy[i_mid])
    beta = math.atan2(vy, vx)
    cutter = setup.cutter
    z = cutter.teeth
    f_z = math.hypot(vx, vy) / (omega / (2 * math.pi) * z)
    n_back = int(round(10 * 2 * math.pi / omega / setup.dt))  # 10 revolutions
    res = setup.simulate(t_end=t_mid)
    h = res.h[-n_back:]
    th = res.psi[-n_back:, None] + cutter.phi0[None, :]
    phi = np.mod(math.pi / 2 + spin * (th - beta), 2 * math.pi)
    on = h > 0
    where = f"section {section} (t = {t_mid:.3f} s)"
    if immersion is None and milling is None:
        if not on.any():
            raise InputError(f"{exp.source}: the tool does not cut in {where}; give the "
                             "engagement (immersion=, milling=)")
        dphi = omega * setup.dt
        st = max(float(phi[on].min()) - dphi / 2, 0.0)
        ex = min(float(phi[on].max()) + dphi / 2, math.pi)
        eng = f"engagement {math.degrees(st):.1f}..{math.degrees(ex):.1f} deg from the process " \
              f"with ideal axes in {where}"
    else:
        ae = immersion if immersion is not None else None
        if ae is None:
            raise ArgumentError("stability_lobes", "immersion", "give immersion (a_e/D) "
                                "with milling")
        mode = milling or "down"
        c = CuttingConditions.from_immersion(z, 1.0, 0.0, ae, mode)
        st, ex = c.phi_st, c.phi_ex
        eng = f"engagement overridden: a_e/D = {ae:g}, {mode} milling"
    law = setup.force_law
    sk = math.sin(cutter.kappa)
    h_m = float(h[on].mean()) if on.any() else f_z * 2 / math.pi * sk
    if isinstance(law, CuttingCoefficients):
        K_t, K_r = law.K_tc, law.K_rc * sk
        lin = "linear force model: K_t = K_tc, K_r = K_rc sin(kappa)"
    else:
        K_t = (1 - law.mc) * float(law.kc(h_m))
        K_r = 0.0
        if setup.force_model == "full":
            kn = law.kn11_N_mm2 * 1e6 * (h_m / 1e-3) ** (-law.mn) * law.K
            K_r = (1 - law.mn) * kn * sk
        lin = (f"Kienzle ({setup.force_model!r}) linearised at the section's mean chip h_m = "
               f"{h_m * 1e6:.2f} um: K_t = (1 - m_c) k_c(h_m) = {K_t:.4g} N/m^2, K_r = "
               f"{K_r:.4g} N/m^2")
    return CuttingConditions(teeth=z, K_t=K_t, K_r=K_r, phi_st=st, phi_ex=ex, beta=beta,
                             spin=spin, rpm=rpm_op, a_p=setup.a_p, note=f"{lin}; {eng}")


def milling_dynamics(experiment, axes_compliance: bool = True, kv: float | None = None,
                     axes_rtol: float = 1e-3) -> MillingDynamics:
    """The experiment's tool modes plus (default) the closed cascades' compliance with its
    gains and filters (``kv`` overrides K_v of both axes)."""
    from .linear import linear_model

    exp = experiment if kv is None else experiment.with_gains(kv=kv)
    axes = None
    if axes_compliance:
        axes = {d: linear_model(exp.axes[d]) for d in ("x", "y")}
    return MillingDynamics(tool=exp.tool_dynamics, axes=axes, axes_rtol=axes_rtol)


def stability_lobes(experiment, rpm, method: str = "fdm", *, axes_compliance: bool = True,
                    kv: float | None = None, section: str | None = None,
                    immersion: float | None = None, milling: str | None = None,
                    conditions: CuttingConditions | None = None, **kw) -> LobesResult:
    """Stability lobes of an experiment (module docstring): limit depth and chatter
    frequency per spindle speed.

    Parameters
    ----------
    experiment : Experiment
    rpm : array of spindle speeds (rev/min)
    method : {"fdm", "zoa"}
        Full discretization (reference) or the zero-order approximation (fast).
    axes_compliance : bool
        Add the feed axes' closed-cascade compliance to the tool's (default); False: the
        tool alone.
    kv : float, optional
        Position loop gain of both axes (1/s) instead of the experiment's.
    section, immersion, milling :
        The analysed section (default: the first of the analysed window) and overrides of
        its engagement (``a_e/D``, ``"down"``/``"up"``); see :func:`cutting_conditions`.
    conditions : CuttingConditions, optional
        The linearised cut itself (skips the process run).
    **kw
        :func:`lobes` options (``steps``, ``a_max``, ``depth_points``, ``bisections``).

    Returns
    -------
    LobesResult
        With ``operating_point``: the experiment's spindle speed and a_p, its own limit
        depth and whether it is stable.
    """
    from .experiment import Experiment

    if not isinstance(experiment, Experiment):
        raise ArgumentError(_FN, "experiment", f"must be an Experiment, got "
                            f"{type(experiment).__name__}")
    cond = conditions or cutting_conditions(experiment, section, immersion=immersion,
                                            milling=milling)
    dyn = milling_dynamics(experiment, axes_compliance, kv)
    rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
    res = lobes(dyn, cond, rpm, method, **kw)
    op = None
    if cond.rpm is not None and cond.a_p is not None:
        same = np.nonzero(rpm == cond.rpm)[0]
        if same.size:  # the operating speed is one of the speeds: no second run
            a_op = float(res.a_lim_m[same[0]])
        else:
            one = lobes(dyn, cond, np.array([cond.rpm]), method,
                        **{**kw, "a_max": res.a_max})
            a_op = float(one.a_lim_m[0])
        op = {"rpm": cond.rpm, "a_p_m": cond.a_p, "a_lim_m": a_op if np.isfinite(a_op) else None,
              "stable": bool(cond.a_p < a_op)}
    kv_used = kv if kv is not None else float(experiment.axes["x"].gains.kv)
    return dataclasses.replace(res, operating_point=op, kv=kv_used if axes_compliance else None)


# -------------------------------------------------------------------------------- figure
def lobes_figure(results, title: str = ""):
    """Limit depth (mm) and chatter frequency (Hz) over the spindle speed, one curve per
    :class:`LobesResult` (e.g. several K_v), the operating point marked stable or not.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = list(results)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.5, 7.5), sharex=True,
                                 gridspec_kw={"height_ratios": [2.2, 1]})
    a_min = min(r.a_min for r in results)
    op = results[0].operating_point
    styles = ("-", "--", ":", "-.")
    for i, r in enumerate(results):
        lab = (f"{r.method.upper()}, axes {'on' if r.axes_compliance else 'off'}"
               + (f", K_v = {r.kv:.4g} 1/s" if r.kv is not None else "")
               + f": min {r.a_min * 1e3:.3g} mm")
        y = np.where(np.isfinite(r.a_lim_m), r.a_lim_m * 1e3, np.nan)
        ln, = a1.plot(r.rpm, y, lw=2.2 - 0.5 * min(i, 2), ls=styles[i % 4], label=lab)
        a2.plot(r.rpm, r.chatter_hz, ".", ms=4.0 - min(i, 2), color=ln.get_color(),
                label=f"chatter frequency ({lab.split(':')[0]})")
    top = 3.0 * a_min * 1e3
    if op is not None:
        top = max(top, 1.6 * op["a_p_m"] * 1e3)
        ok = op["stable"]
        a_l = op["a_lim_m"]
        txt = (f"operating point {op['rpm']:.0f} rpm, a_p = {op['a_p_m'] * 1e3:.3g} mm: "
               + ("stable" if ok else "CHATTER")
               + (f" (limit {a_l * 1e3:.3g} mm)" if a_l is not None else " (no limit found)"))
        a1.plot([op["rpm"]], [op["a_p_m"] * 1e3], "o" if ok else "X", ms=10,
                color="tab:green" if ok else "tab:red", mec="k", label=txt, zorder=5)
    a1.fill_between(results[0].rpm, np.where(np.isfinite(results[0].a_lim_m),
                                             results[0].a_lim_m * 1e3, top * 10), top * 10,
                    color="tab:red", alpha=0.08, label="unstable (above the first curve)")
    a1.set_ylim(0, top)
    a1.set_ylabel("limit axial depth a_lim (mm)")
    a1.grid(True, alpha=0.3)
    a1.legend(fontsize=7, loc="upper left")
    a2.set_ylabel("chatter frequency (Hz)")
    a2.set_xlabel("spindle speed (rpm)")
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=7, loc="upper left", markerscale=3)
    c = results[0].conditions
    a1.set_title(title or f"Stability lobes: {c.teeth} teeth, a_e/D = {c.ae_over_D:.3g} "
                 f"({c.milling} milling)", fontsize=10)
    import textwrap

    fig.text(0.01, 0.005, "\n".join(textwrap.wrap(c.note, 150)), fontsize=6.5, va="bottom")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig
