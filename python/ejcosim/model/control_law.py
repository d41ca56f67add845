"""The MotionController's sample law, written once in CasADi (SPEC 4; ``MotionController/model.c``).

One control sample at time t, from the inputs sampled at t and the controller's memory:

* measured motor velocity w: the backward difference (θ_M − θ_M,prev)/Ts (0 at the first sample),
  or the ``omega_M`` input if ``use_omega_M``;
* FF–I–P servo with the outer P position loop (6): v_MR = k_PP (θ_MR − θ_M),
  I_v += Ts (v_MR − w), u_servo = k_PV (k_FV v_MR + I_v/t_IV − w);
* torsion-angular-velocity feedback (11) from the observer's estimates at t:
  τ_TVFB = −k_TV (ω̂_L/n_G − ω̂_M);
* feedforward (12): τ_FF1 = k_PV (θ̇_MR + I_ff/t_IV) (I_ff the trapezoidal integral of θ̇_MR since
  t0) and the model-based term ``ff`` — an **argument**: the rigid-joint feedforward of
  :func:`rigid_feedforward` by default, any other feedforward (elastic-joint, none) likewise;
* u_raw = u_servo + τ_TVFB + τ_FF1 + ff, joint 5 through the step-invariant first-order low-pass
  (``lpf5_fc``), saturation at ±u_max;
* the observer's input (10): τ_obs = k_PV (e + I_obs/t_IV) + u with e = w − ω̂_M (joint 5's PI
  correction through the same low-pass if ``lpf5_in_observer``).

The observer's own advance over [t, t + Ts] — the elastic-joint model (8)–(9) driven by τ_obs —
is not part of the law: it is the plant model (``robot_model/elastic_joint.c`` in C, the
linearisation's discretised model here). :func:`sample` takes the observer's estimates at t as
an input and returns τ_obs.

The same function serves the linearisation of the loop (:mod:`ejcosim.model.closed_loop`, through
:func:`jacobians`) and the identification's closed-loop simulator
(:mod:`ejcosim.identification.simulator`), and a test replays a PTP run through it against the
MotionController FMU sample by sample.

Vectors (all SI: rad, rad/s, V, s):

* memory ``m`` (:data:`NM`): I_v (6), I_obs (6), I_ff (6), θ̇_MR,prev (6), θ_M,prev (6),
  joint-5 filter states of the command and of the observer correction (2), ``started`` (0 before
  the first sample, 1 after); slices :data:`M_IV` …;
* gains ``g`` (:data:`NG`): see :func:`gain_vector` and the slices :data:`G_TS` ….
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ejcosim.constants import GRAVITY
from ejcosim.model import symbolic
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES

J5 = 4  #: index of joint 5, whose command is low-pass filtered

#: Layout of the memory vector.
M_IV, M_IOBS, M_IFF, M_WMR, M_PREV = (slice(6 * k, 6 * k + 6) for k in range(5))
M_L5, M_L5O, M_STARTED = 30, 31, 32
NM = 33

#: Layout of the gain vector.
G_TS = 0
G_KPP, G_KFV, G_TIV, G_KPV, G_KTV, G_UMAX, G_NG = (slice(1 + 6 * k, 7 + 6 * k) for k in range(7))
G_A5, G_LPF, G_LPFO, G_TVFB, G_FF1, G_OMEGA = 43, 44, 45, 46, 47, 48
NG = 49

#: Output names of :func:`sample` after (u, memory): the MotionController FMU's output names.
OUTPUTS: tuple[str, ...] = ("u_raw", "u_servo", "tau_TVFB", "tau_FF1", "tau_FF2", "tau_FF",
                            "omega_M_meas", "tau_obs")


def gain_vector(
    Ts: float,
    k_PP: Sequence[float],
    k_FV: Sequence[float],
    t_IV: Sequence[float],
    k_PV: Sequence[float],
    k_TV: Sequence[float],
    n_G: Sequence[float],
    lpf5_fc: float = 100.0,
    lpf5_in_observer: bool = True,
    tvfb: bool = True,
    ff1: bool = True,
    use_omega_M: bool = False,
    u_max: Sequence[float] | float = 1.0e6,
) -> np.ndarray:
    """The gain vector g of :func:`sample` from the MotionController's parameters (SI units).

    ``n_G``: the controller model's gear ratios (TVFB refers ω̂_L to the motor side); ``tvfb``,
    ``ff1``: τ_TVFB and τ_FF1 on (the FMU's ``enable_TVFB``, ``enable_FF and enable_FF1``);
    ``lpf5_fc`` (Hz, 0: off). The model-based feedforward is switched by what is passed as ``ff``.
    """
    a5 = float(np.exp(-2.0 * np.pi * lpf5_fc * Ts)) if lpf5_fc > 0 else 0.0
    g = np.zeros(NG)
    g[G_TS] = Ts
    for sl, v in ((G_KPP, k_PP), (G_KFV, k_FV), (G_TIV, t_IV), (G_KPV, k_PV), (G_KTV, k_TV),
                  (G_UMAX, u_max), (G_NG, n_G)):
        g[sl] = np.broadcast_to(np.asarray(v, dtype=float), (NJ,))
    g[G_A5] = a5
    g[G_LPF] = float(lpf5_fc > 0)
    g[G_LPFO] = float(lpf5_fc > 0 and lpf5_in_observer)
    g[G_TVFB], g[G_FF1], g[G_OMEGA] = float(tvfb), float(ff1), float(use_omega_M)
    return g


def _law(m: ca.SX, xo: ca.SX, th_m: ca.SX, w_in: ca.SX, th_mr: ca.SX, w_mr: ca.SX, ff: ca.SX,
         g: ca.SX) -> tuple[ca.SX, ca.SX, dict[str, ca.SX]]:
    """The sample law on SX symbols: (u, next memory, outputs by :data:`OUTPUTS` name)."""
    ts = g[G_TS]
    started = m[M_STARTED]
    # measured motor velocity: the encoder's backward difference, 0 at the first sample
    w = ca.if_else(g[G_OMEGA], w_in, ca.if_else(started, (th_m - m[M_PREV]) / ts, 0.0))
    # (6) FF-I-P servo; the integral by rectangles including this sample
    v_mr = g[G_KPP] * (th_mr - th_m)
    iv = m[M_IV] + ts * (v_mr - w)
    us = g[G_KPV] * (g[G_KFV] * v_mr + iv / g[G_TIV] - w)
    # (11) TVFB from the observer's estimates at t (state [th_M, om_M, th_L, om_L])
    tv = ca.if_else(g[G_TVFB], -g[G_KTV] * (xo[18:24] / g[G_NG] - xo[6:12]), 0.0)
    # (12) tau_FF1 = K_PV [th'_MR + t_IV^-1 int th'_MR dt], the integral by trapezoids from t0
    iff = ca.if_else(started, m[M_IFF] + 0.5 * ts * (w_mr + m[M_WMR]), m[M_IFF])
    f1 = ca.if_else(g[G_FF1], g[G_KPV] * (w_mr + iff / g[G_TIV]), 0.0)
    ur = us + tv + f1 + ff
    # joint 5: step-invariant first-order low-pass, then saturation
    a5 = g[G_A5]
    l5 = ca.if_else(g[G_LPF], a5 * m[M_L5] + (1.0 - a5) * ur[J5], m[M_L5])
    uf = ca.vertcat(ur[0:J5], ca.if_else(g[G_LPF], l5, ur[J5]), ur[J5 + 1:])
    u = ca.fmax(-g[G_UMAX], ca.fmin(g[G_UMAX], uf))
    # (10) the observer's input: PI correction on the motor-velocity error plus the command
    err = w - xo[6:12]
    io = m[M_IOBS] + ts * err
    corr = g[G_KPV] * (err + io / g[G_TIV])
    l5o = ca.if_else(g[G_LPFO], a5 * m[M_L5O] + (1.0 - a5) * corr[J5], m[M_L5O])
    corr = ca.vertcat(corr[0:J5], ca.if_else(g[G_LPFO], l5o, corr[J5]), corr[J5 + 1:])
    m1 = ca.vertcat(iv, io, iff, w_mr, th_m, l5, l5o, 1.0)
    y = {"u_raw": ur, "u_servo": us, "tau_TVFB": tv, "tau_FF1": f1, "tau_FF2": ff, "tau_FF": f1 + ff,
         "omega_M_meas": w, "tau_obs": corr + u}
    return u, m1, y


#: Input names of :func:`sample`, in order.
INPUTS: tuple[str, ...] = ("m", "x_obs", "theta_M", "omega_M", "theta_MR", "omega_MR", "ff", "g")


@functools.cache
def sample() -> ca.Function:
    """The sample law as a CasADi Function ``mc_sample(m, x_obs, theta_M, omega_M, theta_MR,
    omega_MR, ff, g) -> (u, m_next, u_raw, u_servo, tau_TVFB, tau_FF1, tau_FF2, tau_FF,
    omega_M_meas, tau_obs)`` (see the module docstring; built once, immutable)."""
    sizes = (NM, 4 * NJ, NJ, NJ, NJ, NJ, NJ, NG)
    args = [ca.SX.sym(n, k) for n, k in zip(INPUTS, sizes)]
    u, m1, y = _law(*args)
    return ca.Function("mc_sample", args, [u, m1, *(y[k] for k in OUTPUTS)], list(INPUTS),
                       ["u", "m_next", *OUTPUTS])


@functools.cache
def _jacobian_function() -> ca.Function:
    """d(u, m_next, tau_obs)/d(m, x_obs, theta_M, theta_MR) as a Function of the gains."""
    f = sample()
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    res = f(*args)
    out = ca.vertcat(res[0], res[1], res[2 + OUTPUTS.index("tau_obs")])
    m, xo, th, thr = args[0], args[1], args[2], args[4]
    jac = [ca.jacobian(out, v) for v in (m, xo, th, thr)]
    return ca.Function("mc_sample_jac", args, jac)


def jacobians(g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The law's Jacobians after the first sample (``started`` = 1), all other inputs 0:
    rows [u (6), m_next (NM), tau_obs (6)], columns m (NM), x_obs (24), θ_M (6), θ_MR (6).

    The law is affine while the saturation is inactive, so these are its exact small-signal
    maps about any operating point inside the saturation."""
    m0 = np.zeros(NM)
    m0[M_STARTED] = 1.0
    z6 = np.zeros(NJ)
    jm, jx, jt, jr = _jacobian_function()(m0, np.zeros(4 * NJ), z6, z6, z6, z6, z6, g)
    return np.asarray(jm), np.asarray(jx), np.asarray(jt), np.asarray(jr)


# ----------------------------------------------------------------------------- references


@dataclass(frozen=True)
class ControllerModel:
    """The controller's copy of the robot model (the FMU's model parameters, SI units)."""

    pi: np.ndarray  #: 36 link base parameters (ALL_BASE_NAMES order)
    m_M: np.ndarray  #: motor inertias (kg m²)
    k_G: np.ndarray  #: gear stiffnesses (N m/rad)
    d_M: np.ndarray  #: motor viscous friction (N m s/rad)
    d_L: np.ndarray  #: link viscous friction (N m s/rad)
    f_M: np.ndarray  #: motor Coulomb friction (N m)
    n_G: np.ndarray  #: gear ratios (1)
    e: np.ndarray  #: torque coefficients (N m/V)
    gravity: float = GRAVITY  #: gravity acceleration (m/s²)


#: The MotionController's control parameters (its variables.h names), apart from its model.
CONTROL_PARAMETERS: tuple[str, ...] = (
    "Ts", "k_PP", "k_FV", "t_IV", "k_PV", "k_TV", "u_max", "lpf5_fc", "lpf5_in_observer", "enable_TVFB",
    "enable_FF", "enable_FF1", "enable_FF2", "deflection_compensation", "use_omega_M", "observer_gravity",
    "observer_substeps", "observer_friction", "observer_omega_c",
)
#: The controller's copy of the robot model (the plant's names, so one .ssv binds to both).
MODEL_PARAMETERS: tuple[str, ...] = (*ALL_BASE_NAMES, "m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e",
                                     "gravity")


def read_parameters(fmu: Any) -> dict[str, Any]:
    """Every control and model parameter of a MotionController instance (an :class:`ejcosim.master.fmu.FMU`),
    as plain JSON-able values (lists for arrays): what a drive's parameter file holds."""
    out: dict[str, Any] = {}
    for name in (*CONTROL_PARAMETERS, *MODEL_PARAMETERS):
        v = fmu.get(name)
        out[name] = np.asarray(v).tolist() if np.ndim(v) else (v if isinstance(v, bool) else float(v))
    for name in ("lpf5_in_observer", "enable_TVFB", "enable_FF", "enable_FF1", "enable_FF2",
                 "deflection_compensation", "use_omega_M", "observer_gravity"):
        out[name] = bool(out[name])
    out["observer_substeps"] = int(out["observer_substeps"])
    out["observer_friction"] = int(out["observer_friction"])
    return out


def _need(values: Mapping[str, Any], name: str, where: str) -> Any:
    if name not in values:
        raise KeyError(f"{where}: the controller parameter {name!r} is missing")
    return values[name]


def model_from_values(values: Mapping[str, Any], where: str = "controller parameters") -> ControllerModel:
    """The controller's model from parameter values (names of :data:`MODEL_PARAMETERS`)."""
    names = ("m_M", "k_G", "d_M", "d_L", "f_M", "n_G", "e")
    arr = {k: np.asarray(_need(values, k, where), float) for k in names}
    pi = np.array([float(_need(values, k, where)) for k in ALL_BASE_NAMES])
    return ControllerModel(pi=pi, gravity=float(values.get("gravity", GRAVITY)), **arr)


def gains_from_values(values: Mapping[str, Any], where: str = "controller parameters") -> np.ndarray:
    """The gain vector of :func:`sample` from parameter values (names of :data:`CONTROL_PARAMETERS`)."""
    v = {k: _need(values, k, where) for k in ("Ts", "k_PP", "k_FV", "t_IV", "k_PV", "k_TV", "n_G")}
    return gain_vector(
        float(v["Ts"]), v["k_PP"], v["k_FV"], v["t_IV"], v["k_PV"], v["k_TV"], v["n_G"],
        lpf5_fc=float(values.get("lpf5_fc", 100.0)),
        lpf5_in_observer=bool(values.get("lpf5_in_observer", True)),
        tvfb=bool(_need(values, "enable_TVFB", where)),
        ff1=bool(_need(values, "enable_FF", where)) and bool(values.get("enable_FF1", True)),
        use_omega_M=bool(values.get("use_omega_M", False)),
        u_max=values.get("u_max", 1.0e6),
    )


def motor_reference(model: ControllerModel, q: np.ndarray, qd: np.ndarray,
                    deflection_compensation: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """θ_MR (rad) and θ̇_MR (rad/s) from the link references q, q' (rad, rad/s): θ_MR = q/n_G, or
    with the static deflection compensation (SPEC 4.6) (q + K_G⁻¹ g_L(q))/n_G."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    if deflection_compensation:
        f = symbolic.functions()
        gl = np.asarray(f["gravity"](q, model.pi, model.gravity)).ravel()
        jg = np.asarray(f["gravity_jacobian"](q, model.pi, model.gravity))
        q, qd = q + gl / model.k_G, qd + (jg @ qd) / model.k_G
    return q / model.n_G, qd / model.n_G


def rigid_feedforward(model: ControllerModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      w_mr: np.ndarray) -> np.ndarray:
    """τ_FF2 (V), eqs. (3)–(5) and (12): E⁻¹ {N_G [M(q) q'' + c_L + g_L + D q'] + f_M sgn(θ̇_MR)},
    with the motor inertias m_M/n_G² on M's diagonal and D = d_L + d_M/n_G²."""
    q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
    tau_l = np.asarray(symbolic.functions()["rnea"](q, qd, qdd, model.pi, model.gravity)).ravel()
    n = model.n_G
    tau = tau_l + model.m_M / (n * n) * qdd + (model.d_L + model.d_M / (n * n)) * qd
    return (n * tau + model.f_M * np.sign(w_mr)) / model.e


def static_equilibrium(model: ControllerModel, q0: np.ndarray, gravity: float | None = None,
                       tol: float = 1e-9, max_iter: int = 30) -> np.ndarray:
    """Link angles θ_L (rad) at rest with the gear input side at q0: K_G (q0 − θ_L) = g_L(θ_L)
    (Newton from θ_L = q0 until the step is at rounding level; the residual must then be below
    ``tol`` N m, as in the FMUs)."""
    f = symbolic.functions()
    grav = model.gravity if gravity is None else gravity
    q0 = np.asarray(q0, dtype=float)
    th = q0.copy()

    def residual(x: np.ndarray) -> np.ndarray:
        return model.k_G * (q0 - x) - np.asarray(f["gravity"](x, model.pi, grav)).ravel()

    for _ in range(max_iter):
        jac = -np.diag(model.k_G) - np.asarray(f["gravity_jacobian"](th, model.pi, grav))
        step = np.linalg.solve(jac, residual(th))
        th = th - step
        if np.max(np.abs(step)) <= 1e-15 * max(1.0, float(np.max(np.abs(th)))):
            break
    r = float(np.max(np.abs(residual(th))))
    if not r < tol:
        raise ValueError(f"static equilibrium not found at q0 = {np.round(q0, 4).tolist()} rad "
                         f"(residual {r:.3g} N m)")
    return th


def steady_start(model: ControllerModel, g: np.ndarray, theta_M: np.ndarray, q_ref: np.ndarray,
                 ff2_gravity: bool, observer_gravity: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The controller's steady start (SPEC 4.5, ``steady_start`` in model.c): (memory (NM),
    observer state (24)) from the measured motor angles and the reference at initialisation.

    The controller model's links rest sagged at q0 = n_G θ_M; the servo integral makes the first
    command the torque holding them (e u = n_G τ_G) less the gravity part the feedforward supplies
    (``ff2_gravity``: the rigid feedforward τ_FF2 is on); the observer rests in its own
    equilibrium (gravity per ``observer_gravity``) with its integral in torque balance."""
    th_m = np.asarray(theta_M, float)
    n, e = model.n_G, model.e
    q0 = n * th_m
    th_l = static_equilibrium(model, q0)
    th_lo = th_l if observer_gravity else static_equilibrium(model, q0, gravity=0.0)
    gr = (np.asarray(symbolic.functions()["gravity"](q_ref, model.pi, model.gravity)).ravel()
          if ff2_gravity else np.zeros(NJ))
    ki = g[G_KPV] / g[G_TIV]
    u_hold = n * (model.k_G * (q0 - th_l)) / e
    m = np.zeros(NM)
    safe = np.where(ki > 0, ki, 1.0)
    m[M_IV] = np.where(ki > 0, (u_hold - n * gr / e) / safe, 0.0)
    m[M_IOBS] = np.where(ki > 0, (n * (model.k_G * (q0 - th_lo)) / e - u_hold) / safe, 0.0)
    m[M_PREV] = th_m
    m[M_L5] = u_hold[J5]
    m[M_L5O] = ki[J5] * m[M_IOBS][J5]
    xo = np.concatenate([th_m, np.zeros(NJ), th_lo, np.zeros(NJ)])
    return m, xo
