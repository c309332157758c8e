"""Tool-tip modes in the time domain: exact zero-order-hold discretisation and the compiled
modal step of the co-simulation.

Every mode ``i`` of ``[process.tool_dynamics]``
(:class:`~cascade_tune.process.tool_dynamics.ToolMode`: natural frequency ``f_n``, damping
ratio ``zeta``, modal stiffness ``k`` at the tool tip, in machine direction X or Y) is one
mass-spring-damper driven by the force on the tool in its direction (Altintas, *Manufacturing
Automation*, 2nd ed., 2012, eqs. 3.1 and 3.9: the tool-tip FRF is the sum of the modal
compliances ``1 / (k_i (1 - r^2 + 2 j zeta_i r))``)::

    q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = (omega_i^2 / k_i) F_d(t),   omega_i = 2 pi f_n,i

and the tool deflection in direction ``d`` is the sum of the ``q_i`` of its modes. With the
state ``s = (q, q')``, ``s' = A s + B F``, ``A = [[0, 1], [-omega^2, -2 zeta omega]]``,
``B = [0, omega^2 / k]``. Over a step ``dt`` with the force held (zero-order hold, as the
co-simulation holds the cutting force of step ``k`` until step ``k + 1``) the exact discrete
system is (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., §4.3.3)::

    s[k+1] = Phi s[k] + Gamma F[k],   Phi = e^{A dt},   Gamma = int_0^dt e^{A t} dt B

both read from one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``
(Van Loan 1978), computed once at set-up with :func:`scipy.linalg.expm`.

Conventions: the force is the one **by the workpiece on the tool** (machine X/Y, N; the
convention of :mod:`cascade_tune.process.milling`), so the tool deflects along it (statically
``q = F / k``); the TCP relative to the workpiece is the table position plus this deflection.

Layout of the packed arrays (plain float64, callable from another ``@njit`` function):

tp : float64[n, 7]  per mode ``[Phi00, Phi01, Phi10, Phi11, Gamma0, Gamma1, d]``, ``d`` = 0 (X)
                    or 1 (Y)
tq : float64[n, 2]  per mode the state ``(q, q')`` (m, m/s), advanced in place
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

from .._jit import njit
from .tool_dynamics import DIRECTIONS, ToolDynamics

__all__ = ["ToolKernel", "tool_kernel", "modal_zoh", "tool_deflection", "tool_advance",
           "removal_chunk", "tip_paths_convex", "tip_path_convex", "TP_SIZE",
           "CHUNK_STEPS_PER_PERIOD"]

#: Columns of the packed per-mode parameters ``tp``.
TP_SIZE = 7


def modal_zoh(f_hz: float, zeta: float, k_N_m: float, dt: float) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """Exact zero-order-hold discretisation of one tool mode over ``dt``.

    ``Phi = e^{A dt}``, ``Gamma = (int_0^dt e^{A t} dt) B`` from ``expm([[A, B], [0, 0]] dt)``
    (Van Loan 1978; module docstring for ``A``, ``B``).

    Parameters
    ----------
    f_hz : float
        Undamped natural frequency, Hz.
    zeta : float
        Damping ratio, 1.
    k_N_m : float
        Modal stiffness at the tool tip, N/m.
    dt : float
        Step, s.

    Returns
    -------
    Phi : (2, 2) ndarray
    Gamma : (2,) ndarray
        In m/N and m/(N s) (state ``(q, q')`` per newton of held force).
    """
    w = 2.0 * math.pi * float(f_hz)
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, 0] = -w * w
    M[1, 1] = -2.0 * float(zeta) * w
    M[1, 2] = w * w / float(k_N_m)
    E = scipy.linalg.expm(M * float(dt))
    return E[:2, :2].copy(), E[:2, 2].copy()


class ToolKernel(NamedTuple):
    """Packed tool modes for the compiled step (layout in the module docstring)."""

    tp: np.ndarray
    tq: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.tp.shape[0]


def tool_kernel(tool_dynamics: ToolDynamics | None, dt: float) -> ToolKernel:
    """Pack the modes of ``tool_dynamics`` (``None`` or no modes: rigid) for a step ``dt``;
    states at rest."""
    modes = []
    if tool_dynamics is not None:
        for d, name in enumerate(DIRECTIONS):
            for m in tool_dynamics.modes(name):
                Phi, Gam = modal_zoh(m.f_hz, m.zeta, m.k_N_m, dt)
                modes.append([Phi[0, 0], Phi[0, 1], Phi[1, 0], Phi[1, 1], Gam[0], Gam[1], d])
    tp = np.array(modes, dtype=np.float64).reshape(len(modes), TP_SIZE)
    return ToolKernel(tp=tp, tq=np.zeros((len(modes), 2)))


@njit(cache=True, inline="always")
def tool_deflection(tq, tp):
    """Tool-tip deflection ``(dx, dy)`` (m): the sum of the modal displacements per direction."""
    dx = 0.0
    dy = 0.0
    for i in range(tp.shape[0]):
        if tp[i, 6] == 0.0:
            dx += tq[i, 0]
        else:
            dy += tq[i, 0]
    return dx, dy


@njit(cache=True, inline="always")
def tool_advance(tq, tp, fx, fy):
    """Advance every mode by one step with the force ``(fx, fy)`` on the tool held (N)."""
    for i in range(tp.shape[0]):
        f = fx if tp[i, 6] == 0.0 else fy
        q = tq[i, 0]
        v = tq[i, 1]
        tq[i, 0] = tp[i, 0] * q + tp[i, 1] * v + tp[i, 4] * f
        tq[i, 1] = tp[i, 2] * q + tp[i, 3] * v + tp[i, 5] * f


#: Steps per period of the highest tool mode per removal chunk (docs/model.md §11.2): a chunk of
#: ``m`` steps spans ``m / N`` of the period, so the convex hull of its edge tips misses a
#: trough of the vibration by at most ``A (1 - cos(pi m / N))``: 1.2 % of the amplitude ``A``
#: for ``m = N / 20``, and exactly nothing for one step (the per-step sweep).
CHUNK_STEPS_PER_PERIOD = 20


def removal_chunk(tool_dynamics: ToolDynamics | None, dt: float) -> int | None:
    """Longest material-removal chunk (steps) for the tool's highest mode, ``None`` if rigid:
    ``max(1, floor(N / CHUNK_STEPS_PER_PERIOD))`` with ``N = 1 / (f_max dt)`` steps a period."""
    if tool_dynamics is None or tool_dynamics.is_rigid:
        return None
    return max(1, int(1.0 / (tool_dynamics.f_max * dt)) // CHUNK_STEPS_PER_PERIOD)


def tip_paths_convex(x, y, psi, phi0, r_tooth) -> bool:
    """Do the edge-tip paths of all teeth over these samples turn one way only?

    Tooth ``j``'s tip is ``(x, y) + r_j (cos, sin)(psi + phi0_j)``; its polyline is convex
    when the cross product of consecutive segments has the sign of the rotation at every
    sample. Then the convex hull of a block's tips (the fast path's sweep) is the union of the
    per-step sweeps, and the removal need not be split (docs/model.md §11.2). Every tooth by
    :func:`tip_path_convex` (the compiled engine's test of one tooth).
    """
    x, y, psi = (np.ascontiguousarray(v, dtype=np.float64) for v in (x, y, psi))
    phi0 = np.asarray(phi0, dtype=np.float64)
    r_tooth = np.asarray(r_tooth, dtype=np.float64)
    return all(tip_path_convex(x, y, psi, 0, x.size - 1, float(phi0[j]), float(r_tooth[j]))
               for j in range(phi0.size))


@njit(cache=True)
def tip_path_convex(x, y, psi, k0, k1, phi0_j, r_j):
    """Is the edge-tip path of one tooth over the samples ``k0 .. k1`` (inclusive) convex?

    The tip is ``(x, y) + r_j (cos, sin)(psi + phi0_j)``; convex: the cross product of every
    two consecutive segments has the sign of the rotation ``psi[k1] - psi[k0]`` (fewer than
    three samples: convex; no rotation: not).
    """
    if k1 - k0 < 2:
        return True
    s = psi[k1] - psi[k0]
    if s == 0.0:
        return False
    sg = 1.0 if s > 0.0 else -1.0
    th = psi[k0] + phi0_j
    ex0 = x[k0] + r_j * math.cos(th)
    ey0 = y[k0] + r_j * math.sin(th)
    th = psi[k0 + 1] + phi0_j
    ex1 = x[k0 + 1] + r_j * math.cos(th)
    ey1 = y[k0 + 1] + r_j * math.sin(th)
    dx0 = ex1 - ex0
    dy0 = ey1 - ey0
    for k in range(k0 + 2, k1 + 1):
        th = psi[k] + phi0_j
        ex2 = x[k] + r_j * math.cos(th)
        ey2 = y[k] + r_j * math.sin(th)
        dx1 = ex2 - ex1
        dy1 = ey2 - ey1
        if not sg * (dx0 * dy1 - dy0 * dx1) > 0.0:
            return False
        ex1 = ex2
        ey1 = ey2
        dx0 = dx1
        dy0 = dy1
    return True
