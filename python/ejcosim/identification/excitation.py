"""Step 2's exciting trajectory: a finite Fourier series per joint, optimised for the condition
number of the rigid-model regressor within joint, speed and acceleration limits.

The trajectory is the TrajectoryGenerator's mode 4 (``fmu_src/TrajectoryGenerator/README.md``)::

    q_i(t) = q0_i + w(t) Σ_{k=1..5} a_ik sin(2π k f0 t') + b_ik cos(2π k f0 t'),   t' = t − t_start

with w a 9th-order smoothstep fade-in over ``ramp`` s. The design variables are the 60
coefficients (a, b). The objective is log cond(W̃) of the column-normalised regressor
(:func:`.rigid.regressor`, all 52 parameters, sgn(q̇) smoothed to tanh(q̇/0.05) for the gradient)
at ``n_points`` instants of one period after the fade-in; its gradient is exact: the singular
vectors of the extreme singular values give d σ = uᵀ dW v, pulled back to (a, b) by one
reverse-mode AD sweep through the CasADi regressor. The limits, sampled finely over the fade-in
and one period, are linear in (a, b): |q − q0| ≤ ``q_max``, |q̇| ≤ ``qd_max``, |q̈| ≤ ``qdd_max``
(link side); the TrajectoryGenerator's own check Σ_k |a_ik| + |b_ik| ≤ distance to the joint
limit is a smooth nonlinear constraint, and so is the floor clearance of the tool centre point
(height ≥ ``z_min`` at twice as many instants). Solver: SLSQP from seeded random starts.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.optimize as so

from ejcosim.constants import FLANGE_TCP
from ejcosim.identification import rigid
from ejcosim.identification.blas import one_blas_thread
from ejcosim.model import symbolic
from ejcosim.model.geometry import JOINT_LIMITS, NJ
from ejcosim.model.resonances import ID_POSTURE

NH = 5  #: harmonics per joint
#: Default limits (link side): excursion (rad), speed (rad/s: 250 rad/s at the motor) and
#: acceleration (rad/s²).
Q_MAX = np.array([1.5, 0.9, 1.2, 1.8, 1.5, 2.25])
QD_MAX = 250.0 * np.array([1 / 121.5, 1 / 120.0, 1 / 100.0, 1 / 82.1667, 1 / 59.5, 1 / 50.0])
QDD_MAX = np.array([12.0, 12.0, 15.0, 25.0, 25.0, 30.0])
#: Least height of the tool centre point above the floor along the trajectory (m).
Z_MIN = 0.25


def smoothstep9(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s9(x) = 126x⁵ − 420x⁶ + 540x⁷ − 315x⁸ + 70x⁹ and its first two derivatives (x clamped)."""
    x = np.clip(x, 0.0, 1.0)
    p = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    return p(x), p.deriv(1)(x), p.deriv(2)(x)


def basis(t: np.ndarray, f0: float, ramp: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matrices (len(t) × 2·NH) mapping one joint's [a_1..a_5, b_1..b_5] to q − q0, q̇, q̈ at times
    t (s, from the start of the fade-in), the window included if ``ramp`` > 0."""
    t = np.asarray(t, float)[:, None]
    w0 = 2 * np.pi * f0 * np.arange(1, NH + 1)[None, :]
    s, c = np.sin(w0 * t), np.cos(w0 * t)
    f = np.hstack([s, c])
    fd = np.hstack([w0 * c, -w0 * s])
    fdd = np.hstack([-(w0**2) * s, -(w0**2) * c])
    if ramp <= 0:
        return f, fd, fdd
    w, wd, wdd = smoothstep9(t[:, 0] / ramp)
    wd, wdd = wd / ramp, wdd / ramp**2
    return (
        w[:, None] * f,
        wd[:, None] * f + w[:, None] * fd,
        wdd[:, None] * f + 2 * wd[:, None] * fd + w[:, None] * fdd,
    )


@dataclass
class Design:
    """An excitation design: coefficients (6 × 5 each, rad), base frequency (Hz), fade-in (s),
    centre posture (rad), and the condition numbers it reaches (design points, smooth sgn)."""

    a: np.ndarray
    b: np.ndarray
    f0: float
    ramp: float
    q0: np.ndarray
    cond: float
    cond_start: float
    seconds: float = 0.0
    iterations: int = 0

    def trajectory(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (len(t) × 6) at times t (s) from the start of the fade-in."""
        f, fd, fdd = basis(t, self.f0, self.ramp)
        c = np.hstack([self.a, self.b])  # 6 × 10
        return self.q0 + f @ c.T, fd @ c.T, fdd @ c.T


def _split(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = c.reshape(NJ, 2 * NH)
    return c[:, :NH], c[:, NH:]


class _Objective:
    """log cond of the column-normalised regressor at the design points, with exact gradient."""

    def __init__(self, q0: np.ndarray, f0: float, n_points: int, smooth: float) -> None:
        t = np.arange(n_points) / (n_points * f0)
        self.f, self.fd, self.fdd = basis(t, f0)
        self.q0 = q0
        n = n_points
        c = ca.MX.sym("c", NJ * 2 * NH)
        cm = ca.reshape(c, 2 * NH, NJ)  # column i = joint i's coefficients (row-major c)
        q = ca.repmat(ca.DM(q0).T, n, 1) + ca.mtimes(ca.DM(self.f), cm)
        qd = ca.mtimes(ca.DM(self.fd), cm)
        qdd = ca.mtimes(ca.DM(self.fdd), cm)
        wf = rigid.regressor_function(smooth).map(n)
        w = wf(q.T, qd.T, qdd.T)  # 6 × 52 n
        # stack to (6 n) × 52: sample k's block rows 6k..6k+5
        blocks = ca.horzsplit(w, [52 * k for k in range(n + 1)])
        wm = ca.vertcat(*blocks)
        norms = ca.sqrt(ca.sum1(wm**2))
        wt = wm / ca.repmat(norms, wm.shape[0], 1)
        s = ca.MX.sym("s", wm.shape[0], wm.shape[1])
        self.w_fn = ca.Function("w", [c], [wt])
        self.g_fn = ca.Function("g", [c, s], [ca.jtimes(wt, c, s, True)])
        self.calls = 0

    def __call__(self, c: np.ndarray) -> tuple[float, np.ndarray]:
        self.calls += 1
        wt = np.asarray(self.w_fn(c))
        u, s, vt = np.linalg.svd(wt, full_matrices=False)
        g_mat = np.outer(u[:, 0], vt[0]) / s[0] - np.outer(u[:, -1], vt[-1]) / s[-1]
        g = np.asarray(self.g_fn(c, g_mat)).ravel()
        return float(np.log(s[0] / s[-1])), g


class _TipHeight:
    """Tool-centre-point height (m) at the design points of one period, and its Jacobian."""

    def __init__(self, q0: np.ndarray, f0: float, n: int) -> None:
        t = np.arange(n) / (n * f0)
        f, _, _ = basis(t, f0)
        c = ca.MX.sym("c", NJ * 2 * NH)
        q = ca.repmat(ca.DM(q0).T, n, 1) + ca.mtimes(ca.DM(f), ca.reshape(c, 2 * NH, NJ))
        tip = symbolic.functions()["tip_position"].map(n)
        z = tip(q.T, ca.DM(FLANGE_TCP))[2, :].T
        self.fn = ca.Function("tip_z", [c], [z, ca.jacobian(z, c)])

    def __call__(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z, j = self.fn(c)
        return np.asarray(z).ravel(), np.asarray(j)


@one_blas_thread
def design_excitation(
    q0: np.ndarray = ID_POSTURE,
    f0: float = 0.5,
    ramp: float = 2.0,
    q_max: np.ndarray = Q_MAX,
    qd_max: np.ndarray = QD_MAX,
    qdd_max: np.ndarray = QDD_MAX,
    n_points: int = 80,
    starts: int = 3,
    maxiter: int = 150,
    seed: int = 0,
    smooth: float = 0.05,
    margin: float = 0.9,
    z_min: float | None = Z_MIN,
) -> Design:
    """Optimise the Fourier coefficients (see the module docstring); deterministic for a seed:
    BLAS runs on one thread meanwhile (a multi-threaded SVD differs in the last bits with the
    thread count, and SLSQP's 100 iterations amplify that into a different design)."""
    t0 = time.perf_counter()
    q0 = np.asarray(q0, float)
    obj = _Objective(q0, f0, n_points, smooth)
    # limits: the amplitude sums bound |q - q0|, |q̇|, |q̈| of the periodic part (conservative, smooth);
    # Σ|a|+|b| ≤ distance to the joint limit is the TrajectoryGenerator's own check
    dist = np.minimum(q0 - JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1] - q0) * margin
    w0 = 2 * np.pi * f0 * np.arange(1, NH + 1)
    eps = 1e-6

    def amp(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ab = c.reshape(NJ, 2, NH)
        r = np.sqrt(ab[:, 0] ** 2 + ab[:, 1] ** 2 + eps**2)  # 6 × 5 harmonic amplitudes
        return ab, r

    limits = np.concatenate([q_max, qd_max, qdd_max, dist]) * np.r_[[margin] * 18, [1.0] * 6]

    def con(c: np.ndarray) -> np.ndarray:
        ab, r = amp(c)
        l1 = np.sqrt(ab**2 + eps**2).sum(axis=(1, 2))
        return limits - np.concatenate([r.sum(1), (r * w0).sum(1), (r * w0**2).sum(1), l1])

    def con_jac(c: np.ndarray) -> np.ndarray:
        ab, r = amp(c)
        jac = np.zeros((24, c.size))
        for i in range(NJ):
            sl = slice(i * 2 * NH, (i + 1) * 2 * NH)
            dr = (ab[i] / r[i]).reshape(-1)  # d r_k / d(a_k, b_k)
            wk = np.tile(w0, 2)
            jac[i, sl] = -dr
            jac[6 + i, sl] = -dr * wk
            jac[12 + i, sl] = -dr * wk**2
            jac[18 + i, sl] = -(ab[i] / np.sqrt(ab[i] ** 2 + eps**2)).reshape(-1)
        return jac

    cons = [{"type": "ineq", "fun": con, "jac": con_jac}]
    if z_min is not None:  # floor clearance of the tool centre point at the design points
        tip = _TipHeight(q0, f0, 2 * n_points)
        cons.append({"type": "ineq", "fun": lambda c: tip(c)[0] - z_min, "jac": lambda c: tip(c)[1]})
    rng = np.random.default_rng(seed)
    best: tuple[float, np.ndarray, float, int] | None = None
    for _ in range(starts):
        c = rng.normal(size=(NJ, 2, NH)) / np.arange(1, NH + 1) ** 1.5
        c = c.reshape(-1)
        # scale into the feasible set, with slack
        c *= 0.8 / np.max(1.0 - con(c) / limits)
        j0 = obj(c)[0]
        r = so.minimize(
            obj, c, jac=True, method="SLSQP", constraints=cons, options={"maxiter": maxiter, "ftol": 1e-6}
        )
        x = r.x
        usage = np.max(1.0 - con(x) / limits)
        if usage > 1.0:  # stopped slightly outside (iteration limit): scale back in
            x = x / usage
        val = obj(x)[0]
        if best is None or val < best[0]:
            best = (val, x, j0, int(r.nit))
    assert best is not None
    a, b = _split(best[1])
    return Design(
        a=a,
        b=b,
        f0=f0,
        ramp=ramp,
        q0=q0,
        cond=float(np.exp(best[0])),
        cond_start=float(np.exp(best[2])),
        seconds=time.perf_counter() - t0,
        iterations=best[3],
    )
