"""Test helpers around the MotionController FMU: a smooth test reference, a minimal Gauss–Seidel
plant + controller loop on two FMU instances the test holds (so that it can set, read and step
each one directly between samples, which the real master, ejcosim.master, does not expose), and
an independent evaluation of the rigid-joint feedforward τ_FF2 (eq. 12) with pinocchio.

Test code only (moved here from the package). Units are SI
(rad, rad/s, …, V); arrays are indexed by joint 1…6 as ``[..., 0:6]``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from ejcosim.master.fmu import FMU
from ejcosim.model.pinocchio_reference import PinocchioArm

NJ = 6
#: Reference inputs of the controller, in derivative order (link side).
REF_NAMES: tuple[str, ...] = ("q_ref", "qd_ref", "qdd_ref", "qddd_ref", "qdddd_ref")


def poly7(t: np.ndarray | float, T: float) -> np.ndarray:
    """Rest-to-rest 7th-order polynomial s(t) from 0 to 1 in T (s) and its 4 derivatives.

    Returns an array (5, len(t)): s and its derivatives 1 to 4 (1/s^k); constant 0 / 1 outside
    [0, T]. Velocity, acceleration and jerk are zero at both ends.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    x = np.clip(t / T, 0.0, 1.0)
    poly = np.polynomial.Polynomial([0, 0, 0, 0, 35.0, -84.0, 70.0, -20.0])  # s(x)
    inside = (t > 0) & (t < T)
    out = np.zeros((5, len(t)))
    out[0] = poly(x)
    for k in range(1, 5):
        out[k] = np.where(inside, poly.deriv(k)(x) / T**k, 0.0)
    return out


def move_reference(q0: Sequence[float], dq: Sequence[float], T: float, t0: float = 0.0
                   ) -> Callable[[float], np.ndarray]:
    """Reference function t → (5, 6) array (q, q', q'', q''', q''''): a 7th-order move by dq (rad)
    from q0 (rad), starting at t0 (s), lasting T (s)."""
    q0 = np.asarray(q0, dtype=float)
    dq = np.asarray(dq, dtype=float)

    def ref(t: float) -> np.ndarray:
        s = poly7(t - t0, T)[:, 0]
        r = np.outer(s, dq)
        r[0] += q0
        return r

    return ref


def constant_reference(q0: Sequence[float]) -> Callable[[float], np.ndarray]:
    """Reference function of a constant posture q0 (rad)."""
    r = np.zeros((5, NJ))
    r[0] = np.asarray(q0, dtype=float)
    return lambda t: r


@dataclass
class LoopLog:
    """Signals of a closed-loop run, one row per sample k at t_k = k h (each array (n, 6))."""

    t: np.ndarray
    signals: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]


def closed_loop(plant: FMU, ctrl: FMU, ref: Callable[[float], np.ndarray], n: int, h: float = 0.00025,
                plant_out: Sequence[str] = ("theta_M", "omega_L"),
                ctrl_out: Sequence[str] = ("u",), feed_omega_M: bool = False) -> LoopLog:
    """Runs n Gauss–Seidel steps of h: at t_k the controller gets the reference at t_k and the
    plant's theta_M(t_k) (and omega_M(t_k) if ``feed_omega_M``), steps, and the plant integrates
    [t_k, t_k + h] with the controller's u.

    Both FMUs must be initialised already (the controller with the plant's theta_M and the
    reference at t0). Logs plant outputs at t_k (before its step) and controller outputs after
    its step (the command and estimates of the sample at t_k).
    """
    vr_ref = [ctrl.vrs(nm) for nm in REF_NAMES]
    vr_thM_c = ctrl.vrs("theta_M")
    vr_thM_p = plant.vrs("theta_M")
    if feed_omega_M:  # the plant's motor velocity as well (controller parameter use_omega_M)
        vr_thM_c = vr_thM_c + ctrl.vrs("omega_M")
        vr_thM_p = vr_thM_p + plant.vrs("omega_M")
    vr_u_c = ctrl.vrs("u")
    vr_u_p = plant.vrs("u")
    vr_pout = {nm: plant.vrs(nm) for nm in plant_out}
    vr_cout = {nm: ctrl.vrs(nm) for nm in ctrl_out}
    vr_pall = sorted({vr for v in vr_pout.values() for vr in v} | set(vr_thM_p))
    vr_call = sorted({vr for v in vr_cout.values() for vr in v} | set(vr_u_c))
    pidx = {vr: i for i, vr in enumerate(vr_pall)}
    cidx = {vr: i for i, vr in enumerate(vr_call)}
    log = {nm: np.zeros((n, len(v))) for nm, v in {**vr_pout, **vr_cout}.items()}
    ps, cs = plant.slave, ctrl.slave
    t0 = ctrl.time
    for k in range(n):
        t = t0 + k * h
        py = ps.getReal(vr_pall)
        r = ref(t)
        for j in range(5):
            cs.setReal(vr_ref[j], list(r[j]))
        cs.setReal(vr_thM_c, [py[pidx[vr]] for vr in vr_thM_p])
        ctrl.step(h)
        cy = cs.getReal(vr_call)
        ps.setReal(vr_u_p, [cy[cidx[vr]] for vr in vr_u_c])
        plant.step(h)
        for nm, v in vr_pout.items():
            log[nm][k] = [py[pidx[vr]] for vr in v]
        for nm, v in vr_cout.items():
            log[nm][k] = [cy[cidx[vr]] for vr in v]
    return LoopLog(t0 + h * np.arange(n), log)


def start_loop(plant: FMU, ctrl: FMU, ref: Callable[[float], np.ndarray], plant_values: dict | None = None,
               ctrl_values: dict | None = None) -> None:
    """Initialises plant and controller for a steady start at the reference's initial posture:
    plant q0 = q_ref(0) (links sagged), controller initialised from the plant's theta_M and the
    reference at t = 0 (set in initialisation mode)."""
    r = ref(0.0)
    plant.initialize(q0=r[0], **(plant_values or {}))
    for nm, val in (ctrl_values or {}).items():
        ctrl.set({nm: val})
    ctrl._call("fmi2SetupExperiment", ctrl.slave.setupExperiment, None, 0.0)
    ctrl._call("fmi2EnterInitializationMode", ctrl.slave.enterInitializationMode)
    ctrl.set({nm: r[j] for j, nm in enumerate(REF_NAMES)})
    ctrl.set(theta_M=plant.get("theta_M"))
    ctrl._call("fmi2ExitInitializationMode", ctrl.slave.exitInitializationMode)
    ctrl.t0, ctrl.k = 0.0, 0


def rigid_feedforward(arm: PinocchioArm, p: dict[str, np.ndarray], q: np.ndarray, qd: np.ndarray,
                      qdd: np.ndarray) -> np.ndarray:
    """τ_FF2 (V) of eq. (12) computed independently with pinocchio: the rigid-joint model (3)–(5)
    along (q, qd, qdd) (rad, rad/s, rad/s²), motor terms added, mapped through N_G and E⁻¹.

    ``p``: m_M, d_M, d_L, f_M, n_G, e (arrays of 6); arm's gravity is the model's.
    """
    n = p["n_G"]
    tau = (arm.rnea(q, qd, qdd) + p["m_M"] / n**2 * qdd + (p["d_L"] + p["d_M"] / n**2) * qd)
    return (n * tau + p["f_M"] * np.sign(qd / n)) / p["e"]
