"""Torsional multi-mass chain of a ball-screw feed axis, modes, element frequencies, calibration.

The feed axis (paper Sect. 3.1: "serial combination of torsional oscillators") is a chain of
N inertias ``J_i`` joined by N-1 torsional springs ``k_i`` with dampers ``d_i``::

    J ddtheta + D dtheta + K theta = tau

with ``K`` (and ``D``) the tridiagonal stiffness (damping) matrix of a serial chain
(e.g. Den Hartog, *Mechanical Vibrations*, ch. 5; Weck & Brecher, *Werkzeugmaschinen 5*).

An :class:`~cascade_tune.params.Axis` maps to the chain (see :func:`axis_chain`)::

    motor (J_m + J_c/2) -- k_c -- screw drive end (J_c/2 + J_s/2) -- k_s -- nut end + table
                                                                         (J_s/2 + m r^2)

with the table mass reflected through the lead, ``m r^2``, ``r = P/(2 pi)``. With an axial
stiffness ``k_ax`` the table becomes a fourth mass on the spring ``k_ax r^2``. The screw's
distributed inertia is lumped half/half onto its ends (the lowest consistent lumping).

The paper's four eigenfrequencies are single-element values ``sqrt(k/J)/(2 pi)``
(docs/model.md §2.4; :func:`element_frequencies`); the coupled chain's modes differ
(:func:`modal_analysis`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from .params import Axis, ParameterError, get_path

__all__ = [
    "Chain",
    "Modes",
    "modal_analysis",
    "axis_chain",
    "element_frequencies",
    "calibrate",
    "Calibration",
    "damping_from_ratio",
]


@dataclass(frozen=True)
class Chain:
    """Serial torsional chain: ``N`` inertias, ``N-1`` springs and dampers.

    Parameters
    ----------
    J : sequence of float
        Inertias, kg m^2 (all > 0).
    k : sequence of float
        Spring stiffnesses between neighbours, N m/rad (all > 0), length N-1.
    d : sequence of float, optional
        Damper coefficients parallel to the springs, N m s/rad (>= 0); default zero.
    names : sequence of str, optional
        Names of the inertias (default ``m0, m1, ...``).
    """

    J: tuple
    k: tuple
    d: tuple | None = None
    names: tuple | None = None

    def __post_init__(self):
        J = tuple(float(v) for v in np.atleast_1d(self.J))
        k = tuple(float(v) for v in np.atleast_1d(self.k)) if len(np.atleast_1d(self.k)) else ()
        if len(J) < 1:
            raise ValueError("Chain needs at least one inertia")
        if len(k) != len(J) - 1:
            raise ValueError(
                f"Chain with {len(J)} inertias needs {len(J) - 1} springs, got {len(k)}")
        if any(not (v > 0) for v in J):
            raise ValueError(f"Chain inertias must be > 0, got {J}")
        if any(not (v > 0) for v in k):
            raise ValueError(f"Chain stiffnesses must be > 0, got {k}")
        d = (0.0,) * len(k) if self.d is None else tuple(float(v) for v in np.atleast_1d(self.d))
        if len(d) != len(k) or any(v < 0 for v in d):
            raise ValueError(f"Chain dampers must be {len(k)} values >= 0, got {d}")
        names = (tuple(self.names) if self.names is not None
                 else tuple(f"m{i}" for i in range(len(J))))
        if len(names) != len(J):
            raise ValueError(f"Chain needs {len(J)} names, got {len(names)}")
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "d", d)
        object.__setattr__(self, "names", names)

    @property
    def n(self) -> int:
        """Number of inertias."""
        return len(self.J)

    @property
    def M(self) -> np.ndarray:
        """Mass (inertia) matrix diag(J)."""
        return np.diag(self.J)

    @staticmethod
    def _tridiag(c: Sequence[float], n: int) -> np.ndarray:
        A = np.zeros((n, n))
        for i, ci in enumerate(c):
            A[i, i] += ci
            A[i + 1, i + 1] += ci
            A[i, i + 1] -= ci
            A[i + 1, i] -= ci
        return A

    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix (tridiagonal, singular: free-free chain)."""
        return self._tridiag(self.k, self.n)

    @property
    def D(self) -> np.ndarray:
        """Damping matrix (tridiagonal)."""
        return self._tridiag(self.d, self.n)

    def index(self, name_or_index) -> int:
        """Index of an inertia given by name or index."""
        if isinstance(name_or_index, (int, np.integer)):
            if not -self.n <= name_or_index < self.n:
                raise IndexError(f"chain has {self.n} inertias, index {name_or_index}")
            return int(name_or_index) % self.n
        try:
            return self.names.index(name_or_index)
        except ValueError:
            raise KeyError(f"no inertia named {name_or_index!r}; names: {self.names}") from None

    def energy(self, theta, omega) -> np.ndarray:
        """Kinetic + potential energy ``1/2 w^T M w + 1/2 th^T K th`` (vectorised over rows), J."""
        theta, omega = np.atleast_2d(theta), np.atleast_2d(omega)
        kin = 0.5 * np.einsum("ij,j,ij->i", omega, np.asarray(self.J), omega)
        pot = 0.5 * np.einsum("ij,jk,ik->i", theta, self.K, theta)
        return kin + pot


@dataclass(frozen=True)
class Modes:
    """Result of :func:`modal_analysis`.

    Attributes
    ----------
    frequencies_hz : ndarray
        Undamped natural frequencies, ascending, Hz (a free chain's first is 0).
    shapes : ndarray
        Mass-normalised mode shapes as columns (``shapes[:, i]``), over all inertias
        (a clamped inertia has zero amplitude).
    names : tuple of str
        Inertia names (rows of ``shapes``).
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    names: tuple


def modal_analysis(chain: Chain, clamped=None) -> Modes:
    """Undamped modes of a chain: the generalised eigenproblem ``K phi = w^2 M phi``.

    Parameters
    ----------
    chain : Chain
    clamped : int, str or sequence, optional
        Inertia(s) held fixed (e.g. ``"motor"`` for a motor held by a stiff speed loop).
        ``None``: free-free, whose first mode is the rigid-body mode at 0 Hz.

    Notes
    -----
    Solved with :func:`scipy.linalg.eigh` (symmetric-definite pencil).
    """
    if clamped is None:
        fixed: list[int] = []
    elif isinstance(clamped, (str, int, np.integer)):
        fixed = [chain.index(clamped)]
    else:
        fixed = sorted({chain.index(c) for c in clamped})
    free = [i for i in range(chain.n) if i not in fixed]
    if not free:
        raise ValueError("all inertias clamped: no modes")
    K = chain.K[np.ix_(free, free)]
    M = chain.M[np.ix_(free, free)]
    w2, phi = scipy.linalg.eigh(K, M)
    # rigid-body mode: eigh returns +-1e-9 round-off instead of 0
    w2 = np.where(np.abs(w2) < 1e-12 * np.abs(w2).max(), 0.0, np.clip(w2, 0.0, None))
    shapes = np.zeros((chain.n, len(free)))
    shapes[free, :] = phi
    return Modes(frequencies_hz=np.sqrt(w2) / (2 * math.pi), shapes=shapes, names=chain.names)


def damping_from_ratio(zeta: float, k: float, J_a: float, J_b: float) -> float:
    """Damper of a two-inertia element with damping ratio ``zeta``: ``2 zeta sqrt(k J_red)``.

    ``J_red = J_a J_b / (J_a + J_b)`` is the reduced inertia of the element's own mode.
    """
    J_red = J_a * J_b / (J_a + J_b)
    return 2.0 * zeta * math.sqrt(k * J_red)


def axis_chain(axis: Axis, rigid: bool = False) -> Chain:
    """The torsional chain of a feed axis (module docstring), referred to the screw angle.

    Parameters
    ----------
    axis : Axis
    rigid : bool
        ``True``: one inertia ``J_total`` (rigid-body variant).
    """
    if rigid:
        return Chain(J=[axis.J_total], k=[], names=("axis",))
    m, c, s, t = axis.motor, axis.coupling, axis.screw, axis.table
    J = [m.J + c.J / 2, c.J / 2 + s.J / 2]
    k = [c.k, s.k]
    zeta = [c.zeta, s.zeta]
    names = ["motor", "screw", "table"]
    if t.axial_stiffness is None:
        J.append(s.J / 2 + axis.J_table)
    else:
        J += [s.J / 2, axis.J_table]
        k.append(t.axial_stiffness * axis.r**2)
        zeta.append(t.axial_zeta)
        names = ["motor", "screw", "nut", "table"]
    d = [damping_from_ratio(z, ki, J[i], J[i + 1])
         for i, (z, ki) in enumerate(zip(zeta, k, strict=True))]
    return Chain(J=J, k=k, d=d, names=tuple(names))


def element_frequencies(axis: Axis) -> dict[str, float]:
    """The paper's four eigenfrequencies as single-element values ``sqrt(k/J)/(2 pi)``, Hz.

    docs/model.md §2.4: the values 425.9 / 1154.2 / 279.9 / 199.1 Hz (paper Sect. 4) fit only as

    * ``ball_screw``: the screw alone, ``sqrt(k_s/J_s)`` (= ``sqrt(G/rho)/L``);
    * ``rotor_on_coupling`` ("serially connected mechanical elements"): the motor rotor on the
      coupling spring, ``sqrt(k_c/J_m)``;
    * ``axis_<name>``: the screw spring carrying screw plus reflected table,
      ``sqrt(k_s/(J_s + m r^2))``.
    """

    def f(k, J):
        return math.sqrt(k / J) / (2 * math.pi)

    s = axis.screw
    return {
        "ball_screw": f(s.k, s.J),
        "rotor_on_coupling": f(axis.coupling.k, axis.motor.J),
        f"axis_{axis.name}": f(s.k, s.J + axis.J_table),
    }


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate`: the fitted axis and the fit's figures."""

    axis: Axis
    values: dict[str, float]
    frequencies_hz: dict[str, float]
    targets_hz: dict[str, float]

    @property
    def relative_errors(self) -> dict[str, float]:
        """``f/f_target - 1`` per target."""
        return {k: self.frequencies_hz[k] / v - 1.0 for k, v in self.targets_hz.items()}


def calibrate(
    axis: Axis,
    targets: Mapping[str, float],
    unknowns: Sequence[str],
    *,
    frequencies=element_frequencies,
    rtol: float = 1e-10,
) -> Calibration:
    """Fit chosen parameters of an axis to target frequencies (scipy least squares).

    Parameters
    ----------
    axis : Axis
        Start values (also the scale of the fit).
    targets : mapping
        Frequency name -> target in Hz, names as returned by ``frequencies(axis)``
        (default :func:`element_frequencies`: ``ball_screw``, ``rotor_on_coupling``,
        ``axis_<name>``).
    unknowns : sequence of str
        Dotted parameter paths of the axis to fit, e.g. ``["screw.length", "motor.J",
        "table.mass"]``. Fitted in log space, so they stay positive.
    frequencies : callable
        ``axis -> dict`` of named frequencies; e.g. a function of coupled modes.

    Returns
    -------
    Calibration
        ``.axis`` with the fitted values; ``.relative_errors`` per target.

    Raises
    ------
    ParameterError
        Unknown target name or parameter path.
    """
    have = frequencies(axis)
    for name in targets:
        if name not in have:
            raise ParameterError(None, name, f"unknown target frequency; have {sorted(have)}")
    x0 = []
    for path in unknowns:
        try:
            v = get_path(axis, path)
        except AttributeError:
            raise ParameterError(None, path, "no such axis parameter") from None
        if not isinstance(v, (int, float)) or not v > 0:
            raise ParameterError(None, path, f"must be a positive number to calibrate, got {v!r}")
        x0.append(math.log(v))
    names = list(targets)

    def with_values(z):
        return axis.replace(**{p: float(math.exp(zi)) for p, zi in zip(unknowns, z, strict=False)})

    def residual(z):
        f = frequencies(with_values(z))
        return np.array([math.log(f[n] / targets[n]) for n in names])

    sol = scipy.optimize.least_squares(residual, np.array(x0), xtol=rtol, ftol=rtol, gtol=rtol)
    fitted = with_values(sol.x)
    f = frequencies(fitted)
    return Calibration(
        axis=fitted,
        values={p: get_path(fitted, p) for p in unknowns},
        frequencies_hz={n: f[n] for n in names},
        targets_hz=dict(targets),
    )
