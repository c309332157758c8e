"""Vectorised loop algebra of the cascade for many gain candidates (:class:`CascadeEvaluator`).

The inner loops are built once with :func:`cascade_tune.linear.linear_model`'s blocks; the
outer loops, margins and compliance peaks of thousands of ``(K_v, K_p, T_i)`` candidates are
then batched numpy (tuning, :mod:`cascade_tune.optimize`).
"""

from __future__ import annotations

import numpy as np

from .filters import coefficient_response, coefficients, section_arrays
from .filters import state_space as filter_state_space
from .freqresp import default_omega, lft_delays, ss_frequency_response
from .linear import _connect, linear_model, setpoint_filter_ss
from .margins import Margins, grid_peak, margins_from_response
from .params import Axis, CascadeGains

__all__ = ["CascadeEvaluator"]


class CascadeEvaluator:
    """Vectorised loop algebra of the speed and position loops for many ``(K_v, K_p, T_i)``
    and current-setpoint filters.

    The inner part - plant, current loop with decoupling and voltage delay, speed filter -
    is built once with :func:`linear_model`'s blocks; its frequency response (exact delays)
    ``H`` from ``M_ref, F_L`` to ``omega_meas, x_meas, x_t, a_t, omega_m`` is computed once on
    the grid. The outer loops and the current-setpoint filter ``F(s)``
    (:func:`cascade_tune.filters.frequency_response`) are then scalar algebra in numpy,
    broadcast over candidates::

        C_w = K_p (1 + 1/(T_i s)),  D_M = exp(-s T_M),  D_w = exp(-s T_w)
        L_w = D_M F C_w H_wM                                 (speed open loop)
        L_x = D_w (K_v/r) D_M F C_w H_xM / (1 + L_w)         (position open loop)
        M_ref = -(D_M F C_w (omega_meas + D_w K_v/r x_meas))  (x_ref = 0)
        x_t / F_L = H_tF + H_tM M_ref/F_L                     (compliance)

    Closed-loop poles: the Padé state space of the inner part with the outer controllers
    (PI, filter, K_v) closed by batched matrix algebra, eigenvalues by one batched
    :func:`numpy.linalg.eigvals`. Tested against :func:`linear_model` (same responses, same
    poles).

    Filters of candidates (``filt`` arguments) are the tuple ``(f_num, zeta_num, f_den,
    zeta_den)`` of :func:`cascade_tune.filters.section_arrays`, arrays ``(n_sections,)`` or
    ``(n_candidates, n_sections)`` (Hz, ``f_num = inf``: low-pass); ``None`` uses the axis'
    own ``axis.filters``.

    Parameters
    ----------
    axis : Axis
    current : CascadeGains
        Supplies the current PI (``kp_i``, ``ti_i``); its outer gains are not used.
    omega : array_like, optional
        Grid (rad/s) for the responses; default :func:`default_omega`.
    rigid, pade_order, operating_point :
        As :func:`linear_model`.
    """

    def __init__(self, axis: Axis, current: CascadeGains | None = None, omega=None, *,
                 rigid: bool = False, pade_order: int = 3, operating_point=None):
        current = axis.gains if current is None else current
        self.axis = axis
        self.r = axis.r
        self.omega = default_omega() if omega is None else np.asarray(omega, float)
        self.filters = section_arrays(axis.filters)
        self._filter_coef = coefficients(*self.filters)
        lin = linear_model(axis, current, rigid=rigid, pade_order=pade_order,
                           operating_point=operating_point)
        self.lin = lin
        self.delays = lin.delays
        # the filter is applied per candidate: the inner part has a unit gain in its place
        blocks = dict(lin._blocks, isf=setpoint_filter_ss(None, "M_ref", "M_filt", "isf"))
        inner = ("plant", "ff", "sum_iq", "isf", "kT", "filt", "enc", "sum_id", "pi_id",
                 "pi_iq", "sum_ud", "sum_uq")
        outs = ["omega_meas", "x_meas", "x_t", "a_t", "omega_m"]
        self._outs = outs
        T = lin.delays.voltage
        if T > 0:
            aug = _connect([blocks[b] for b in inner], ["M_ref", "F_L", "u_d", "u_q"],
                           outs + ["u_d_star", "u_q_star"], ["i_d_ref"], name="inner_aug")
            self._aug = (aug.A, aug.B, aug.C, aug.D)
            self._aug_T = [T, T]
        else:
            aug = _connect([blocks[b] for b in inner + ("dl_ud", "dl_uq")], ["M_ref", "F_L"],
                           outs, ["i_d_ref"], name="inner_aug")
            self._aug = (aug.A, aug.B, aug.C, aug.D)
            self._aug_T = []
        self.H = self.inner_response(self.omega)
        # Padé state space of the open outer structure: inputs M_star, omega_star;
        # outputs e_w, x_meas
        open_sys = _connect(
            [blocks[b] for b in inner + ("dl_ud", "dl_uq", "dl_M", "dl_w", "sum_w")],
            ["M_star", "omega_star"], ["e_w", "x_meas"], ["i_d_ref", "F_L"], name="outer_open")
        self._open = (open_sys.A, open_sys.B, open_sys.C, open_sys.D)

    def inner_response(self, omega) -> np.ndarray:
        """``H(j omega)``, ``(n, 5, 2)``: outputs ``omega_meas x_meas x_t a_t omega_m``,
        inputs ``M_ref F_L`` (exact voltage delay, without the current-setpoint filter)."""
        omega = np.asarray(omega, float)
        H = ss_frequency_response(*self._aug, omega)
        return lft_delays(H, 5, 2, self._aug_T, omega)

    @staticmethod
    def _gains(kv, kp, ti):
        kv, kp, ti = np.broadcast_arrays(np.asarray(kv, float), np.asarray(kp, float),
                                         np.asarray(ti, float))
        return kv[..., None], kp[..., None], ti[..., None]

    def _filt(self, filt):
        return self.filters if filt is None else tuple(np.asarray(a, float) for a in filt)

    RESPONSES = ("speed_open", "speed_closed", "position_open", "position_closed",
                 "compliance", "compliance_acc")

    def responses(self, kv, kp, ti, omega=None, which=None,
                  filt=None) -> dict[str, np.ndarray]:
        """Frequency responses for gains broadcast against each other, shape ``(..., n_omega)``.

        Keys (``which``: a subset, default all): ``speed_open``, ``speed_closed``
        (omega_ref -> omega_m), ``position_open``, ``position_closed`` (x_ref -> x_t),
        ``compliance`` (F_L -> x_t), ``compliance_acc`` (F_L -> a_t). ``filt``: the
        current-setpoint filters (class docstring).
        """
        which = self.RESPONSES if which is None else tuple(which)
        if omega is None:
            w, H = self.omega, self.H
        else:
            w = np.asarray(omega, float)
            H = self.inner_response(w)
        kv, kp, ti = self._gains(kv, kp, ti)
        s = 1j * w
        DM = np.exp(-s * self.delays.torque)
        Dw = np.exp(-s * self.delays.speed_ref)
        coef = self._filter_coef if filt is None else coefficients(*self._filt(filt))
        a = DM * (kp + (kp / ti) / s) * coefficient_response(coef, w)  # D_M F C_w
        Lw = a * H[:, 0, 0]
        out = {}
        if "speed_open" in which:
            out["speed_open"] = Lw
        one_Lw = 1.0 + Lw
        if "speed_closed" in which:
            out["speed_closed"] = a * H[:, 4, 0] / one_Lw
        b = a * (Dw / self.r) * kv
        if "position_open" in which:
            out["position_open"] = b * H[:, 1, 0] / one_Lw
        if {"position_closed", "compliance", "compliance_acc"} & set(which):
            den = one_Lw + b * H[:, 1, 0]
            if "position_closed" in which:
                out["position_closed"] = b * H[:, 2, 0] / den
            if {"compliance", "compliance_acc"} & set(which):
                M_F = -(a * H[:, 0, 1] + b * H[:, 1, 1]) / den
                if "compliance" in which:
                    out["compliance"] = H[:, 2, 1] + H[:, 2, 0] * M_F
                if "compliance_acc" in which:
                    out["compliance_acc"] = H[:, 3, 1] + H[:, 3, 0] * M_F
        return out

    def poles(self, kv, kp, ti, filt=None) -> np.ndarray:
        """Closed-cascade poles for each candidate, ``(..., n_states)`` (Padé delays).

        The controller from ``y = [e_w, x_meas]`` to ``u = [M_star, omega_star]`` - PI
        (state ``z``), filter (states ``x_f``), ``-K_v/r`` - as a batched state space
        ``(A_k, B_k, C_k, D_k)`` closed around the open outer structure ``(A, B, C, D)``:
        ``y = V (C x + D C_k x_k)``, ``V = (I - D D_k)^-1``.
        """
        A, B, C, D = self._open
        kv, kp, ti = (g[..., 0] for g in self._gains(kv, kp, ti))
        shape = kv.shape
        kv, kp, ti = kv.ravel(), kp.ravel(), ti.ravel()
        m = len(kv)
        n = A.shape[0]
        fa = [np.broadcast_to(np.atleast_2d(a), (m, np.shape(a)[-1])) if np.size(a)
              else np.zeros((m, 0)) for a in self._filt(filt)]
        Af, Bf, Cf, Df = filter_state_space(*fa)
        nf = Af.shape[1]
        nk = 1 + nf
        Ak = np.zeros((m, nk, nk))
        Ak[:, 1:, :1] = Bf * (kp / ti)[:, None, None]
        Ak[:, 1:, 1:] = Af
        Bk = np.zeros((m, nk, 2))
        Bk[:, 0, 0] = 1.0
        Bk[:, 1:, :1] = Bf * kp[:, None, None]
        Ck = np.zeros((m, 2, nk))
        Ck[:, 0, 0] = Df[:, 0, 0] * kp / ti
        Ck[:, :1, 1:] = Cf
        Dk = np.zeros((m, 2, 2))
        Dk[:, 0, 0] = Df[:, 0, 0] * kp
        Dk[:, 1, 1] = -kv / self.r
        V = np.linalg.inv(np.eye(2) - D @ Dk)
        VC = V @ C
        VDCk = V @ D @ Ck
        Acl = np.zeros((m, n + nk, n + nk))
        Acl[:, :n, :n] = A + B @ Dk @ VC
        Acl[:, :n, n:] = B @ (Ck + Dk @ VDCk)
        Acl[:, n:, :n] = Bk @ VC
        Acl[:, n:, n:] = Ak + Bk @ VDCk
        return np.linalg.eigvals(Acl).reshape(shape + (n + nk,))

    def analyse(self, kv, kp, ti, freqs_hz=(),
                peak_range_hz=(1.0, 150.0), block: int = 64,
                filt=None) -> dict[str, np.ndarray]:
        """Stability, margins, compliance at ``freqs_hz`` and its peak, for many candidates.

        Returns a dict of arrays (leading shape of the broadcast gains): ``stable``,
        ``max_real_pole``, ``speed_*`` and ``position_*`` margins (see
        :func:`margins_from_response`), ``compliance_at`` (``..., len(freqs_hz)``, m/N),
        ``peak_hz``, ``peak`` (grid peak refined by a parabola in log-log).

        Candidates are processed in blocks of ``block`` (cache-sized temporaries).
        """
        kv, kp, ti = (g[..., 0] for g in self._gains(kv, kp, ti))
        shape = kv.shape
        kv, kp, ti = kv.ravel(), kp.ravel(), ti.ravel()
        filt = self._filt(filt)

        def fblock(i):
            return tuple(a[i:i + block] if a.ndim == 2 else a for a in filt)

        parts = [self._analyse(kv[i:i + block], kp[i:i + block], ti[i:i + block], freqs_hz,
                               peak_range_hz, fblock(i))
                 for i in range(0, max(len(kv), 1), block)]
        return {k: np.concatenate([q[k] for q in parts]).reshape(shape + parts[0][k].shape[1:])
                for k in parts[0]}

    def _analyse(self, kv, kp, ti, freqs_hz, peak_range_hz, filt) -> dict[str, np.ndarray]:
        R = self.responses(kv, kp, ti, which=("speed_open", "position_open", "compliance"),
                           filt=filt)
        p = self.poles(kv, kp, ti, filt)
        out: dict[str, np.ndarray] = {}
        out["max_real_pole"] = p.real.max(axis=-1)
        out["stable"] = out["max_real_pole"] < 0
        for loop in ("speed", "position"):
            m = margins_from_response(self.omega, R[f"{loop}_open"])
            for k, v in (m.as_dict() if isinstance(m, Margins) else m).items():
                out[f"{loop}_{k}"] = np.asarray(v)
        w_at = 2 * np.pi * np.asarray(freqs_hz, float)
        R_at = self.responses(kv, kp, ti, omega=w_at, which=("compliance",),
                              filt=filt)["compliance"]
        out["compliance_at"] = np.abs(R_at)
        out["peak_hz"], out["peak"], _ = grid_peak(self.omega, np.abs(R["compliance"]),
                                                   peak_range_hz)
        return out
