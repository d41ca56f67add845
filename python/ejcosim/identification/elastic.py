"""Step 4: nonlinear least squares of the 42 physical parameters on closed-loop velocity steps.

Data: motor-velocity step responses (one :class:`~.data.Log` of kind ``step`` per joint; θ_M, u
and the reference q_ref the controller used, servos only). Model: the closed-loop simulator of
:mod:`.simulator` (the FMUs' own generated robot model, smooth friction). Cost, the paper's
eq. (7) sampled every ``decimate`` control periods::

    E_V = Σ_experiments Σ_k Σ_i (r Δθ̇_Mi(t_k)² + Δu_i(t_k)²) · decimate · Ts,   r = 0.1

with Δ = simulated − measured (θ̇_M the drive's backward difference in both).

Unknowns: the 42 parameters of :data:`.simulator.P_NAMES`, as z = log(p / p_init) (positivity).
A weak prior z ~ N(0, ``prior``²) (default: a factor e) around the step-3 values is added in the
units of E_V (scaled by the start's residual variance): it changes nothing the data determine and
keeps the directions they do not (e.g. d_M4, whose d_M4/n_G4² is 0.7 % of FV4) from wandering.
Solver: Levenberg–Marquardt (trust region |Δz|∞ ≤ ``max_step``) on the exact Jacobian (forward
sensitivities through the simulator), the experiments shared between ``workers`` processes.

Physical consistency is enforced: a step is accepted only if M_L(θ) stays positive definite
(smallest eigenvalue ≥ ``pd_margin``) on a fixed set of postures over the joint limits (the plant
FMU's own check grid plus random postures). M_L is affine in the ZZ terms and each ZZ_j adds
ZZ_j a_j a_jᵀ, a positive semi-definite rank-one term (a_j the components of joint j's axis on
the axes of joints 1…j), so the ZZ terms that keep M_L positive definite form a convex,
upward-closed set: a feasible start stays feasible along accepted steps. An infeasible start has
its ZZ terms raised (by the least common increment found by bisection) first.

Identifiability at the solution: the Gauss–Newton covariance of the estimate gives each
parameter's relative standard deviation (the prior's 100 % where the data say nothing); the
strongest correlation partner and the parameter's sensitivity (column norm of the Jacobian) say
why a parameter is poorly identifiable. The residuals do not share one variance: the measured θ̇_M
carries the record's noise (σ_θ √2 / Ts), the command u only the quantisation the servo passes on,
and the encoder's quantisation adds to both only while the motor moves, where the sensitivities
are large; the weight r of eq. (7) is not their variance ratio. So the covariance is the
least-squares sandwich with each residual's own square (White's heteroscedasticity-consistent
estimate, HC1): A⁻¹ (n/(n − 42) Σ_k r_k² J_kᵀJ_k + σ² prior) A⁻¹, A = JᵀJ + prior (σ² (JᵀJ + prior)⁻¹
for residuals of one variance). One pooled σ² put m_M3's σ/p at 2.0 % on the nominal robot's
steps; the spread of its estimate over 300 realisations of the record's noise is 2.24 % (the
sandwich on one realisation: 2.10 %), over 5 of the quantisation (noise-free runs, q0 moved by a
fraction of a count) 0.7 %: together 2.35 %; the sandwich on the logs says 2.5 %.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from ejcosim.identification import simulator as sm
from ejcosim.identification.data import IdentificationError, Log
from ejcosim.model import control_law as cl
from ejcosim.model import symbolic
from ejcosim.model.consistency import Consistency
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.paramsets import PlantParameters

R_WEIGHT = 0.1  #: r of eq. (7)


@dataclass
class Experiment:
    """One step-response record prepared for the simulator."""

    name: str
    th_m0: np.ndarray  #: motor angles at the start (rad)
    th_mr: np.ndarray  #: motor-angle reference per sample (N × 6, rad)
    w: np.ndarray  #: measured motor velocity (N × 6, rad/s)
    u: np.ndarray  #: measured command (N × 6, V)
    joint: int


def experiments_from_logs(logs: dict[str, Log]) -> list[Experiment]:
    """The step logs as :class:`Experiment` (motor-side reference θ_MR = q_ref / n_G)."""
    out = []
    for name, log in logs.items():
        if log.kind != "step":
            continue
        if "q_ref" not in log.signals:
            raise IdentificationError(f"{name}: a step log needs the reference q_ref[1..6]")
        n_g = np.asarray(log.meta["n_G"], float)
        out.append(
            Experiment(
                name,
                log["theta_M"][0].copy(),
                log["q_ref"] / n_g,
                log.omega_M(),
                log["u"].copy(),
                int(log.meta.get("joint", 0)),
            )
        )
    if not out:
        raise IdentificationError("no step-response logs")
    return out


def controller_values(log: Log) -> dict:
    """The parameters of the controller that ran a closed-loop log: ``meta["controller"]`` (read
    from the controller FMU or its .ssv when the experiment ran), else the log's flat gain entries
    (``k_PP``, ``k_FV``, ``t_IV``, ``k_PV``, ``lpf5_fc``, ``enable_*``: the older CSV layout)."""
    m = log.meta
    if "controller" in m:
        return dict(m["controller"])
    need = ("k_PP", "k_FV", "t_IV", "k_PV", "n_G")
    missing = [k for k in need if k not in m]
    if missing:
        raise KeyError(f"log {m.get('kind', '?')}: no controller parameters (meta 'controller' or {missing})")
    return {
        "Ts": log.Ts, **{k: m[k] for k in need}, "k_TV": [0.0] * NJ, "lpf5_fc": m.get("lpf5_fc", 100.0),
        "enable_TVFB": m.get("enable_TVFB", False), "enable_FF": m.get("enable_FF1", False),
        "enable_FF1": m.get("enable_FF1", False), "enable_FF2": m.get("enable_FF2", False),
    }


def setup_from(params: PlantParameters, log: Log) -> sm.Setup:
    """The simulator's fixed part: link parameters of ``params``, drive data (n_G, e) and the
    gains of the controller that ran ``log`` (:func:`controller_values`)."""
    m = log.meta
    gains = cl.gains_from_values(controller_values(log), where=f"log {m.get('kind', '?')}")
    return sm.Setup(params.pi_vector(), np.asarray(m["n_G"], float), np.asarray(m["e"], float), gains)


def p_vector(params: PlantParameters) -> np.ndarray:
    """The 42 physical parameters of a set, in :data:`.simulator.P_NAMES` order."""
    return np.concatenate([[params.pi[z] for z in sm.ZZ_NAMES]] + [params.array(g) for g in sm.JOINT_GROUPS])


def with_p(params: PlantParameters, p: np.ndarray, name: str, description: str = "") -> PlantParameters:
    """A copy of ``params`` with the 42 physical parameters replaced by ``p``."""
    pi = dict(params.pi)
    for k, z in enumerate(sm.ZZ_NAMES):
        pi[z] = float(p[k])
    kw = {g: tuple(float(v) for v in p[6 + 6 * k : 12 + 6 * k]) for k, g in enumerate(sm.JOINT_GROUPS)}
    return PlantParameters(
        name=name, pi=pi, n_G=params.n_G, e=params.e, description=description, author=params.author, **kw
    )


# ----------------------------------------------------------------------------- workers

_W: dict = {}


def _worker_init(
    exps: list[Experiment], c: np.ndarray, compiled: bool | str, decimate: int, r: float
) -> None:
    # one BLAS thread per worker: the workers are the parallelism, and J^T J must not depend on
    # the machine's thread count
    _W.update(sim=sm.Simulator(compiled=compiled), exps=exps, c=c, dec=decimate, r=r,
              blas=threadpool_limits(1))


def _weights(n: int, dec: int, ts: float, r: float) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(0, n, dec)
    wrow = np.sqrt(dec * ts) * np.concatenate([np.full(NJ, np.sqrt(r)), np.ones(NJ)])
    return k, wrow


def _residual(exp: Experiment, y: np.ndarray, k: np.ndarray, wrow: np.ndarray) -> np.ndarray:
    meas = np.hstack([exp.w, exp.u])[k]
    return (y[k] - meas) * wrow


def _eval(p: np.ndarray, sens: bool) -> list[tuple]:
    """Per experiment: (E_V part, JᵀJ, Jᵀr, number of residuals, Σ_k r_k² J_kᵀJ_k) — the
    matrices with sensitivities only, else None."""
    sim, c, dec, r = _W["sim"], _W["c"], _W["dec"], _W["r"]
    ts = float(c[sm.C_TS])
    out = []
    for exp in _W["exps"]:
        k, wrow = _weights(len(exp.th_mr), dec, ts, r)
        if sens:
            y, dy = sim.run_sens(exp.th_m0, exp.u[0], exp.th_mr, p, c)
            res = _residual(exp, y, k, wrow)
            jac = (dy[k] * wrow[None, :, None]).reshape(-1, sm.NP)
            rv = res.reshape(-1)
            score = jac * rv[:, None]
            out.append((float(rv @ rv), jac.T @ jac, jac.T @ rv, len(rv), score.T @ score))
        else:
            y = sim.run(exp.th_m0, exp.u[0], exp.th_mr, p, c)
            rv = _residual(exp, y, k, wrow).reshape(-1)
            out.append((float(rv @ rv), None, None, len(rv), None))
    return out


def _eval_task(args: tuple) -> list[tuple]:
    return _eval(*args)


class Objective:
    """E_V and its Gauss–Newton quantities over the experiments, in ``workers`` processes. After a
    call with sensitivities, :attr:`meat` holds Σ_k r_k² J_kᵀJ_k (in p) for the covariance."""

    def __init__(
        self,
        exps: list[Experiment],
        c: np.ndarray,
        compiled: bool | str = True,
        decimate: int = 4,
        r: float = R_WEIGHT,
        workers: int = 2,
    ) -> None:
        self.workers = max(1, min(workers, len(exps)))
        self.n_exps = len(exps)
        self.n_evals = 0
        self.n_sens = 0
        self.meat: np.ndarray | None = None
        if compiled is True:
            compiled = sm.compiled_library()  # compile (or find) once, before the workers load it
        if self.workers == 1:
            _worker_init(exps, c, compiled, decimate, r)
            self.pool = None
        else:
            chunks = [exps[i :: self.workers] for i in range(self.workers)]
            ctx = mp.get_context("fork")
            self.pool = [ctx.Pool(1, _worker_init, (ch, c, compiled, decimate, r)) for ch in chunks]

    def __call__(
        self, p: np.ndarray, sens: bool = False
    ) -> tuple[float, np.ndarray | None, np.ndarray | None, int]:
        if sens:
            self.n_sens += 1
        else:
            self.n_evals += 1
        if self.pool is None:
            parts = _eval(p, sens)
        else:
            asyncs = [pl.apply_async(_eval_task, ((p, sens),)) for pl in self.pool]
            got = [a.get() for a in asyncs]
            # back into the experiments' order (worker w holds experiments w, w + workers, ...):
            # the sums below then add the same terms in the same order whatever the number of
            # workers, so E_V, H and g are bit-identical for 1, 2, ... workers
            parts = [got[i % self.workers][i // self.workers] for i in range(self.n_exps)]
        cost = sum(x[0] for x in parts)
        n = sum(x[3] for x in parts)
        if not sens:
            return cost, None, None, n
        h = sum(x[1] for x in parts)
        g = sum(x[2] for x in parts)
        self.meat = sum(x[4] for x in parts)
        return cost, h, g, n

    def close(self) -> None:
        if self.pool is not None:
            for pl in self.pool:
                pl.close()
                pl.join()
            self.pool = None


# ----------------------------------------------------------------------------- consistency






def _pi_with(pi: np.ndarray, p: np.ndarray) -> np.ndarray:
    out = pi.copy()
    for k, idx in enumerate(sm.ZZ_INDEX):
        out[idx] = p[k]
    return out


def raise_zz(pi: np.ndarray, p: np.ndarray, cons: Consistency, margin: float,
             max_steps: int = 50) -> tuple[np.ndarray, float]:
    """Raise single ZZ terms of p, each step the one that lifts the smallest eigenvalue of M_L most
    at its worst posture (M_L is affine in each ZZ_j, adding ZZ_j a_j a_jᵀ), by what that posture
    needs (×1.2), until M_L is positive definite with ``margin`` on the posture set; returns (p,
    smallest eigenvalue). Unlike :func:`make_consistent` it leaves the ZZ terms that are not in
    the way untouched (a poorly excited ZZR4 does not double ZZR1)."""
    mass = symbolic.functions()["mass"]
    q = p.copy()
    lam, qw = cons.min_eig(_pi_with(pi, q))
    for _ in range(max_steps):
        if lam >= margin:
            break
        m0 = np.asarray(mass(qw, _pi_with(pi, q)))
        w, v = np.linalg.eigh(m0)
        gains = []
        for k in range(6):
            e = np.zeros_like(q)
            e[k] = 1.0
            dm = np.asarray(mass(qw, _pi_with(pi, q + e))) - m0
            gains.append(float(v[:, 0] @ dm @ v[:, 0]))
        k = int(np.argmax(gains))
        if gains[k] <= 0:
            raise IdentificationError("no ZZ term raises the smallest eigenvalue of M_L")
        q[k] += 1.2 * (margin - w[0]) / gains[k]
        lam, qw = cons.min_eig(_pi_with(pi, q))
    return q, lam


def make_consistent(
    pi: np.ndarray, p: np.ndarray, cons: Consistency, margin: float
) -> tuple[np.ndarray, float]:
    """Raise the ZZ terms of p (proportionally, the least factor found by bisection) until M_L is
    positive definite with ``margin`` on the posture set; returns (p, smallest eigenvalue)."""
    lam, _ = cons.min_eig(_pi_with(pi, p))
    if lam >= margin:
        return p, lam
    lo, hi = 0.0, 1.0
    zz0 = p[:6].copy()
    for _ in range(60):
        q = p.copy()
        q[:6] = zz0 + hi * (np.abs(zz0) + 1e-3)
        if cons.min_eig(_pi_with(pi, q))[0] >= margin:
            break
        hi *= 2
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        q = p.copy()
        q[:6] = zz0 + mid * (np.abs(zz0) + 1e-3)
        if cons.min_eig(_pi_with(pi, q))[0] >= margin:
            hi = mid
        else:
            lo = mid
    q = p.copy()
    q[:6] = zz0 + hi * (np.abs(zz0) + 1e-3)
    return q, cons.min_eig(_pi_with(pi, q))[0]


# ----------------------------------------------------------------------------- the fit


@dataclass
class ElasticResult:
    """Step 4's estimate and diagnostics."""

    params: PlantParameters  #: the identified set
    p0: np.ndarray  #: initial values (step 3, made consistent)
    p: np.ndarray  #: identified values
    cost0: float  #: E_V at the start
    cost: float  #: E_V at the solution
    iterations: int
    n_sens: int  #: simulations with sensitivities
    n_evals: int  #: simulations without
    seconds: float
    rel_std: np.ndarray  #: relative standard deviation of each parameter (Gauss–Newton)
    sensitivity: np.ndarray  #: column norm of the weighted Jacobian in log parameters, / max
    partner: list[tuple[str, float]]  #: strongest correlation partner and coefficient
    min_eig: float  #: smallest eigenvalue of M_L over the posture set (kg m²)
    min_eig_posture: np.ndarray
    history: list[tuple[int, float, float, float]] = field(default_factory=list)
    #: (iteration, E_V, lambda, wall time s)
    p_history: list[np.ndarray] = field(default_factory=list)  #: p after each iteration
    cov: np.ndarray | None = None  #: covariance of log p (42 × 42, P_NAMES order; log_covariance)


def log_covariance(
    h: np.ndarray, p: np.ndarray, cost: float, n_res: int, s2p: float, meat: np.ndarray | None = None
) -> np.ndarray:
    """The Gauss–Newton covariance (42 × 42) of z = log p (data and prior) at the solution ``p``,
    from the Gauss–Newton matrix ``h`` (in p); with ``meat`` (Σ_k r_k² J_kᵀJ_k, in p) each residual
    has its own variance (the sandwich of the module docstring), else one pooled σ²."""
    hz = h * np.outer(p, p)
    dof = max(n_res - sm.NP, 1)
    s2 = cost / dof
    # posterior covariance of z (data and prior): a parameter the data do not determine shows
    # the prior's σ (100 %), not a spurious 0 from a pseudo-inverse
    prior = max(s2p, 1e-12 * np.max(np.diag(hz)))
    a_inv = np.linalg.inv(hz + prior * np.eye(sm.NP))
    if meat is None:
        return s2 * a_inv
    # with the pooled σ²'s degrees-of-freedom correction (HC1); the prior's pseudo-residuals
    # keep the pooled σ², so a direction the data do not see still shows the prior's σ
    mid = meat * np.outer(p, p) * (n_res / dof) + s2 * prior * np.eye(sm.NP)
    return a_inv @ mid @ a_inv


def covariance_path(ssv: Path) -> Path:
    """Where the step-4 covariance of an identified set ``X.ssv`` is written: ``X_covariance.csv``."""
    return ssv.with_name(ssv.stem + "_covariance.csv")


def write_covariance(path: Path, cov: np.ndarray) -> Path:
    """The covariance of log p as CSV: a header ``name,`` + :data:`~.simulator.P_NAMES`, then one
    row per parameter (its name, then its row); complete or not written."""
    if cov.shape != (sm.NP, sm.NP) or not np.all(np.isfinite(cov)):
        raise IdentificationError(f"{path}: the covariance must be finite {sm.NP} x {sm.NP}")
    lines = [",".join(("name", *sm.P_NAMES))]
    lines += [",".join((n, *(repr(float(x)) for x in row))) for n, row in zip(sm.P_NAMES, cov, strict=True)]
    tmp = path.with_suffix(".csv.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path


def read_covariance(path: Path) -> np.ndarray:
    """The covariance of :func:`write_covariance` (ValueError naming the file and what is wrong):
    the names in P_NAMES order, finite, symmetric, positive semi-definite."""
    try:
        rows = [ln.split(",") for ln in path.read_text().splitlines() if ln.strip()]
    except OSError as e:
        raise IdentificationError(f"{path}: cannot be read: {e.strerror}") from None
    if not rows or tuple(rows[0][1:]) != sm.P_NAMES or len(rows) != sm.NP + 1:
        raise IdentificationError(
            f"{path}: expected a header 'name,' + the {sm.NP} step-4 parameter names and one "
                         "row per parameter")
    try:
        cov = np.array([[float(x) for x in r[1:]] for r in rows[1:]])
    except ValueError:
        raise IdentificationError(f"{path}: a value is not a number") from None
    names = [r[0] for r in rows[1:]]
    if tuple(names) != sm.P_NAMES or cov.shape != (sm.NP, sm.NP):
        raise IdentificationError(f"{path}: the rows must be the {sm.NP} step-4 parameters in header order")
    if not np.all(np.isfinite(cov)) or np.max(np.abs(cov - cov.T)) > 1e-9 * max(np.max(np.abs(cov)), 1e-300):
        raise IdentificationError(f"{path}: the covariance is not finite and symmetric")
    if np.min(np.linalg.eigvalsh(cov)) < -1e-9 * np.max(np.abs(cov)):
        raise IdentificationError(f"{path}: the covariance is not positive semi-definite")
    return cov


def identifiability(
    h: np.ndarray, p: np.ndarray, cost: float, n_res: int, s2p: float, meat: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, list[tuple[str, float]]]:
    """Relative standard deviations (the square roots of :func:`log_covariance`'s diagonal),
    normalised sensitivities and each parameter's most correlated partner, from the Gauss–Newton
    matrix ``h`` (in p) at the solution ``p``."""
    hz = h * np.outer(p, p)
    cov = log_covariance(h, p, cost, n_res, s2p, meat)
    rel_std = np.sqrt(np.abs(np.diag(cov)))
    sens_norm = np.sqrt(np.diag(hz))
    sens_norm = sens_norm / sens_norm.max()
    sd = np.where(rel_std > 0, rel_std, 1.0)
    corr = cov / np.outer(sd, sd)
    partner = []
    for i in range(sm.NP):
        row = np.abs(corr[i]).copy()
        row[i] = 0
        j = int(np.argmax(row))
        partner.append((sm.P_NAMES[j], float(corr[i, j])))
    return rel_std, sens_norm, partner


def fit(
    exps: list[Experiment],
    start: PlantParameters,
    setup: sm.Setup,
    compiled: bool | str = True,
    workers: int = 2,
    decimate: int = 4,
    r: float = R_WEIGHT,
    max_iter: int = 30,
    pd_margin: float = 2e-4,
    max_step: float = 1.0,
    bound: float = np.log(1e3),
    tol: float = 1e-5,
    prior: float = 1.0,
    progress: Callable[[str], None] | None = None,
    name: str = "identified",
) -> ElasticResult:
    """Levenberg–Marquardt on E_V from ``start`` (see the module docstring)."""
    say = progress or (lambda s: None)
    t0 = time.perf_counter()
    cons = Consistency()
    pi_fixed = setup.pi.copy()
    p_start = p_vector(start)
    p0, lam0 = make_consistent(pi_fixed, p_start, cons, pd_margin)
    if not np.array_equal(p0, p_start):
        say(f"start made physically consistent (ZZ raised; smallest eig of M_L {lam0:.3g} kg m²)")
    c = setup.vector()
    obj = Objective(exps, c, compiled=compiled, decimate=decimate, r=r, workers=workers)
    try:
        z = np.zeros(sm.NP)

        def p_of(zz: np.ndarray) -> np.ndarray:
            return p0 * np.exp(zz)

        cost, h, g, n_res = obj(p_of(z), sens=True)
        cost0 = cost
        if not (np.isfinite(cost) and np.all(np.isfinite(h)) and np.all(np.isfinite(g))):
            raise IdentificationError(
                "step 4: the simulated step responses of the start set (step 3) are not finite "
                             "(E_V = nan or inf): the start is not a usable model")
        # weak prior: z ~ N(0, prior²) around the step-3 values, in the units of E_V (s² = the
        # start's residual variance); it only holds the directions the data do not determine
        s2p = cost0 / n_res / prior**2 if prior > 0 else 0.0

        def total(cst: float, zz: np.ndarray) -> float:
            return cst + s2p * float(zz @ zz)

        lam = 1e-3
        history = [(0, cost, lam, time.perf_counter() - t0)]
        p_hist = [p_of(z)]
        say(f"step 4: start E_V = {cost:.6g}")
        it = 0
        f_cur = total(cost, z)
        for it in range(1, max_iter + 1):
            d = p_of(z)
            hz = h * np.outer(d, d) + s2p * np.eye(sm.NP)
            gz = g * d + s2p * z
            dh = np.diag(hz).copy()
            accepted = False
            for _ in range(30):
                a = hz + lam * np.diag(dh)
                try:
                    dz = -np.linalg.solve(a, gz)
                except np.linalg.LinAlgError:
                    lam *= 10
                    continue
                if np.max(np.abs(dz)) > max_step:  # trust region: damp more
                    lam *= 4
                    continue
                zn = np.clip(z + dz, -bound, bound)
                pn = p_of(zn)
                ev, _ = cons.min_eig(_pi_with(pi_fixed, pn))
                if ev < pd_margin:
                    lam *= 4
                    continue
                cn, *_ = obj(pn)
                fn = total(cn, zn)
                if fn < f_cur:
                    accepted = True
                    break
                lam *= 4
            if not accepted:
                say(f"  iteration {it}: no decrease (lambda {lam:.2g}): converged")
                break
            rel = (f_cur - fn) / f_cur
            z = zn
            cost, h, g, n_res = obj(p_of(z), sens=True)
            f_cur = total(cost, z)
            lam = max(lam / 5, 1e-9)
            history.append((it, cost, lam, time.perf_counter() - t0))
            p_hist.append(p_of(z))
            say(
                f"  iteration {it}: E_V = {cost:.6g} (-{100 * rel:.3g} %), |dz| = {np.max(np.abs(dz)):.3g}, "
                f"lambda {lam:.2g}, {time.perf_counter() - t0:.1f} s"
            )
            if rel < tol:
                break
        p = p_of(z)
        rel_std, sens_norm, partner = identifiability(h, p, cost, n_res, s2p, obj.meat)
        cov = log_covariance(h, p, cost, n_res, s2p, obj.meat)
        ev, qev = cons.min_eig(_pi_with(pi_fixed, p))
        params = with_p(
            start,
            p,
            name,
            "ejcosim identification, step 4: nonlinear least squares of the 42 "
            "physical parameters on closed-loop motor-velocity step responses (cost 7, r = "
            f"{r}); the other link base parameters from step 2",
        )
        secs = time.perf_counter() - t0
        return ElasticResult(params, p0, p, cost0, cost, it, obj.n_sens, obj.n_evals, secs,
                             rel_std, sens_norm, partner, ev, qev, history, p_hist, cov)
    finally:
        obj.close()


def link_pi(params: PlantParameters) -> np.ndarray:
    return np.array([params.pi[n] for n in ALL_BASE_NAMES])
