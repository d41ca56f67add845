"""Derivation of the physically consistent nominal TV800 parameter set (SPEC 3.2).

Run ``python -m ejcosim.model.nominal_fit`` (``PYTHONPATH=python`` from the repository root;
about 10 s, the fit itself about 1 s). It writes, deterministically:

* ``ssp/parameters/TV800_nominal.ssv`` — the nominal set (the plant FMU's defaults);
* ``ssp/parameters/Table1_rigid.ssv``, ``Table3_before.ssv``, ``Table3_after.ssv`` — the
  paper's own sets (:mod:`ejcosim.model.paramsets`);
* ``ssp/parameters/TV800_nominal.md`` — the report: standard parameters per link, deviations
  from the paper, frequencies, workspace checks, and why things deviate;
* ``fmu_src/robot_model/nominal_parameters.h`` — C99 initialiser macros generated from
  the ``.ssv`` alone (``--header-only`` regenerates just this file, :func:`header_from_ssv`).

Method
------
1. **Base-parameter map.** Pinocchio's joint-torque regressor ``Y(q, qd, qdd)`` (6×60: the 60
   standard parameters ``[M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ]`` of the 6 links, first and
   second moments about the link-frame origins) is evaluated on random states. The columns of
   the 36 base parameters in their standard slots, ``Y_b``, have rank 36, and ``K`` (36×60)
   solves ``Y = Y_b K`` by least squares, verified to 1e-10 on fresh states. ``pi = K phi``
   maps standard to base parameters (SYMORO's regrouping, derived, not typed in).
2. **Physically consistent bodies.** Each link's 4×4 pseudo-inertia
   ``J = [[Σ, m c], [m cᵀ, m]]`` (``Σ = ∫ x xᵀ dm`` about the frame origin) is parameterised by
   10 log-Cholesky numbers (Rucker & Wensing 2022): ``m = e^{2α}``, COM ``c = t``, mass
   covariance ``C = R Rᵀ + r_min² 1`` with ``R`` upper triangular, diagonal ``e^{d_i}``. Every
   value is a realisable body with margin: J positive definite, the central inertia's triangle
   inequalities hold with margin ``2 m r_min²``. A constraint ``tr C <= rms_max²`` keeps each
   body's size plausible (:data:`LINKS`). Link 6 is its own body plus the 2.5 kg payload: a
   uniform sphere of radius 42 mm (a 2.5 kg steel ball) centred on the z6 axis beyond the
   85 mm flange, its position ``z_p`` a fit variable.
3. **Frequencies.** At the identification posture the six targets are eigen-frequencies of
   the undamped linearisation (:mod:`ejcosim.model.resonances`): f_Z1, f_Z2, f_Z3, f_Z5 of the
   link system with all motors braked, f_P1 (f_P2) of the system with motor 1 (2) free. In the
   NLP each is an eigenpair ``(r, v)`` of decision variables, ``r = (f/f_paper)²``, with
   ``(K/λ_paper − r M) v = 0`` and ``vᵀ M v = 1``, started from the numerical eigenpairs; the
   independent numpy analysis (:func:`~ejcosim.model.resonances.paper_frequencies`) then
   confirms that the tracked modes are the ones the paper reads off its FRFs.
4. **Fit** (CasADi + IPOPT, two passes: base parameters only, then with the frequencies).
   Cost: squared deviations of the 21 named base parameters from Table 3 "after opt.",
   relative to their size ``max(|after|, |before|)`` (floor 0.005); first moments (the
   gravity torques, the best identified numbers) weighted 10, the six ZZ terms the paper's
   optimisation moved freely and the unattainable XXR5 weighted 0.1; the 15 products of
   inertia weakly pulled to the paper's 0; ``100 Σ (f/f_paper − 1)²``; ``log(k_G/k_G,T3)²``
   and ``log(m_M/m_M,T3)²``; a weak log-det divergence to a prior body per link (it only
   decides what the dynamics cannot see, e.g. link 1's mass). Constraints: frequencies within
   ±2.5 %, k_G and m_M within ±30 % of Table 3 "after opt.", mass, COM and size bounds.
   d_M, d_L, d_G, f_M are Table 3 "after opt.", n_G and e Table 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import scipy.linalg as sla

from .geometry import FLANGE_TCP, JOINT_LIMITS, NJ
from .parameters import (
    ALL_BASE_NAMES,
    BASE_NAMES,
    NPI,
    PRODUCT_NAMES,
    base_to_standard,
    standard_slot,
)
from .paramsets import (
    PlantParameters,
    load_paper_tables,
    read_ssv,
    table1_rigid,
    table3,
    write_ssv,
)
from .pinocchio_reference import build_model
from .resonances import (
    ID_POSTURE,
    PAPER_FREQUENCIES,
    joint_frf,
    link_matrices,
    paper_frequencies,
    system_matrices,
)

ROOT: Path = Path(__file__).resolve().parents[3]
PARAMS_JSON: Path = ROOT / "docs" / "reference" / "tv800_params.json"
SSV_DIR: Path = ROOT / "ssp" / "parameters"
NOMINAL_SSV: Path = SSV_DIR / "TV800_nominal.ssv"
REPORT_MD: Path = SSV_DIR / "TV800_nominal.md"
HEADER: Path = ROOT / "fmu_src" / "robot_model" / "nominal_parameters.h"

#: Payload (Table 2): mass (kg) and radius (m) of the uniform sphere that represents it.
PAYLOAD_MASS: float = 2.5
PAYLOAD_RADIUS: float = 0.042
#: Bounds of the payload centre along z6 (m): the sphere beyond the flange, at most 15 cm out.
PAYLOAD_Z: tuple[float, float] = (FLANGE_TCP[2] + PAYLOAD_RADIUS, FLANGE_TCP[2] + 0.15)


@dataclass(frozen=True)
class LinkSpec:
    """Plausibility bounds and regularisation prior of one link body (its own frame, SI).

    ``mass`` (kg) and ``com_lo``/``com_hi`` (m) bound the body; ``r_min`` (m) is the smallest
    standard deviation of its mass distribution in any direction (a uniform box of side
    ``√12 r_min``), ``rms_max`` (m) the largest RMS distance of its mass from its COM,
    ``sqrt(tr C)`` (a uniform rod of length L has L/√12); the prior body (mass
    ``prior_mass``, COM ``prior_com``, isotropic standard deviation ``prior_sigma``) only
    decides what the dynamics cannot see.
    """

    name: str
    mass: tuple[float, float]
    com_lo: tuple[float, float, float]
    com_hi: tuple[float, float, float]
    r_min: float
    rms_max: float
    prior_mass: float
    prior_com: tuple[float, float, float]
    prior_sigma: float


#: The six link bodies (link 6 without the payload). Frames at the identification posture:
#: link 2's arm runs from its origin (joint 2) to (0, -0.38, 0) (joint 3), its COM may lie up to
#: 10 cm behind joint 2 (motors behind the shoulder, a counterweighted upper arm); link 3's origin is
#: the elbow axis, the wrist centre at (0.415, -0.1, 0); link 4 (the forearm, turning about its
#: own axis z4) runs from the elbow, z4 = -0.415, to the wrist centre at its origin; links 5, 6
#: sit at the wrist centre, the flange at z6 = 0.085.
LINKS: tuple[LinkSpec, ...] = (
    LinkSpec("1 (column)", (8.0, 30.0), (-0.15, -0.15, -0.30), (0.15, 0.15, 0.05),
             0.04, 0.30, 15.0, (0.0, 0.0, -0.1), 0.12),
    LinkSpec("2 (upper arm)", (5.0, 20.0), (-0.10, -0.38, -0.20), (0.10, 0.10, 0.20),
             0.03, 0.22, 10.0, (0.0, -0.15, 0.0), 0.12),
    LinkSpec("3 (elbow)", (3.0, 15.0), (-0.15, -0.20, -0.15), (0.30, 0.10, 0.15),
             0.03, 0.18, 7.0, (0.05, -0.05, 0.0), 0.10),
    LinkSpec("4 (forearm)", (1.0, 8.0), (-0.08, -0.08, -0.415), (0.08, 0.08, 0.05),
             0.02, 0.16, 3.0, (0.0, 0.0, -0.2), 0.08),
    LinkSpec("5 (wrist)", (0.3, 3.0), (-0.08, -0.08, -0.08), (0.08, 0.08, 0.08),
             0.01, 0.07, 1.0, (0.0, 0.0, 0.0), 0.04),
    LinkSpec("6 (flange)", (0.05, 0.6), (-0.03, -0.03, 0.0), (0.03, 0.03, 0.085),
             0.005, 0.04, 0.2, (0.0, 0.0, 0.04), 0.02),
)

#: k_G may move within this relative band around Table 3 "after opt.".
KG_BAND: float = 0.30
#: Motors (0-based) whose inertia m_M is fitted: the ones free in the targeted FRFs.
FITTED_MOTORS: tuple[int, ...] = (0, 1)
#: m_M1, m_M2 may move within this relative band around Table 3 "after opt.".
MM_BAND: float = 0.30
#: Frequencies must lie within this relative band around the paper's (hard constraint).
FREQ_BAND: float = 0.025

#: The six link ZZ terms the paper's nonlinear optimisation moved freely (Table 3 "after").
OPTIMISED_NAMES: tuple[str, ...] = ("ZZR1", "ZZR2", "ZZR3", "ZZR4", "ZZR5", "ZZ6")
#: Base parameters no plausible consistent arm can hold: XXR5 + ZZR5 = 2 YY6 + (XX5 + ZZ5 - YY5)
#: >= 2 YY6 >= 2 m_payload z_p^2 ~ 0.08 kg m^2 (triangle inequality of link 5), Table 3 has
#: -0.14. Weighted like OPTIMISED_NAMES so that it does not drag the payload onto the flange.
UNATTAINABLE_NAMES: tuple[str, ...] = ("XXR5",)


@dataclass(frozen=True)
class FitWeights:
    """Weights of the cost terms (all dimensionless)."""

    #: named base parameters: w ((pi - pi_after)/size)², size = max(|after|, |before|, floor)
    named: float = 1.0
    #: the same for the first moments (MX*, MY*: the gravity torques, best identified)
    first_moments: float = 10.0
    #: the same for the six ZZ terms the paper optimised (OPTIMISED_NAMES) and XXR5
    optimised: float = 0.1
    #: floor of the size (kg m² or kg m)
    floor: float = 0.005
    #: products of inertia: w (pi/scale)², scale per link 2..6 (kg m²)
    products: float = 0.1
    product_scale: tuple[float, ...] = (0.1, 0.1, 0.01, 0.01, 0.01)
    #: frequencies: w (f/f_paper - 1)²
    freq: float = 100.0
    #: k_G and m_M: w log(x/x_after)²
    k_G: float = 0.5
    m_M: float = 1.0
    #: log-det (entropic) divergence to the prior body, summed over the links
    prior: float = 0.01


@dataclass
class FitResult:
    """The fitted parameters and the figures the outputs are made of (SI units)."""

    std: np.ndarray  #: (6, 10) standard parameters per link, payload included in link 6
    bodies: np.ndarray  #: (6, 10) link bodies alone (link 6 without the payload)
    payload_z: float  #: payload centre along z6 (m)
    params: PlantParameters  #: the nominal set
    frequencies: dict[str, float]  #: the six paper frequencies, numpy analysis (Hz)
    nlp_frequencies: dict[str, float]  #: the same from the NLP's eigenpair variables (Hz)
    cost: float
    terms: dict[str, float] = field(default_factory=dict)  #: cost terms at the solution
    status: list[str] = field(default_factory=list)  #: IPOPT return status per pass
    iterations: list[int] = field(default_factory=list)  #: IPOPT iterations per pass


# --- 1. base-parameter map ---------------------------------------------------------------------


def base_map(n_states: int = 40, seed: int = 0) -> np.ndarray:
    """K (36×60) with ``Y_std = Y_base K`` for pinocchio's joint-torque regressor.

    ``Y_base`` are the regressor columns of the 36 base parameters in their standard slots.
    Derived by least squares on ``n_states`` random (q, qd, qdd); raises if the identity does
    not hold to 1e-10 on the fit states and on fresh ones.
    """
    model, _ = build_model()
    data = model.createData()
    rng = np.random.default_rng(seed)
    cols = [10 * standard_slot(n)[0] + standard_slot(n)[1] for n in ALL_BASE_NAMES]

    def stack(n: int) -> np.ndarray:
        rows = []
        for _ in range(n):
            q = rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1])
            rows.append(pin.computeJointTorqueRegressor(
                model, data, q, rng.normal(size=NJ), rng.normal(size=NJ)).copy())
        return np.vstack(rows)

    y = stack(n_states)
    yb = y[:, cols]
    if np.linalg.matrix_rank(yb) != NPI:
        raise RuntimeError("base-parameter columns are not independent")
    k, *_ = np.linalg.lstsq(yb, y, rcond=None)
    k[np.abs(k) < 1e-13] = 0.0
    y2 = stack(10)
    err = max(np.abs(yb @ k - y).max(), np.abs(y2[:, cols] @ k - y2).max())
    if err > 1e-10:
        raise RuntimeError(f"Y_std = Y_base K holds only to {err:.3g}")
    return k


def posture_tensors(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and ``B`` (6, 6, 60): ``M_L[:, j] = A[j] @ phi``, ``dg/dq[:, j] = B[j] @ phi``.

    ``phi``: the 60 standard parameters. A from the regressor with unit accelerations and
    gravity off; B by a 4-point central difference of the gravity regressor (h = 1e-3 rad).
    """
    model, _ = build_model()
    data = model.createData()
    z = np.zeros(NJ)
    g0 = model.gravity.linear.copy()
    model.gravity.linear = np.zeros(3)
    a = np.array([pin.computeJointTorqueRegressor(model, data, q, z, e).copy()
                  for e in np.eye(NJ)])
    model.gravity.linear = g0
    h = 1e-3
    b = []
    for e in np.eye(NJ):
        y = [pin.computeJointTorqueRegressor(model, data, q + s * h * e, z, z).copy()
             for s in (-2, -1, 1, 2)]
        b.append((y[0] - 8 * y[1] + 8 * y[2] - y[3]) / (12 * h))
    return a, np.array(b)


# --- 2. physically consistent parameterisation -------------------------------------------------


def log_cholesky_body(theta: ca.SX, r_min: float) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(m, c, C, Σ) of one body from its 10 log-Cholesky parameters.

    ``theta = [α, d1, d2, d3, s12, s23, s13, t1, t2, t3]``: m = e^{2α} (kg), c = t (m), the
    mass covariance ``C = R Rᵀ + r_min² 1`` (m², R upper triangular with diagonal e^{d_i}, so
    ``C ⪰ r_min² 1`` by construction) and ``Σ = m (C + c cᵀ)`` (kg m², second moment about the
    frame origin). The pseudo-inertia ``[[Σ, m c], [m cᵀ, m]]`` is then positive definite.
    """
    alpha = theta[0]
    r = ca.SX.zeros(3, 3)
    r[0, 0] = ca.exp(theta[1])
    r[1, 1] = ca.exp(theta[2])
    r[2, 2] = ca.exp(theta[3])
    r[0, 1] = theta[4]
    r[1, 2] = theta[5]
    r[0, 2] = theta[6]
    c = theta[7:10]
    m = ca.exp(2 * alpha)
    cov = r @ r.T + r_min**2 * ca.SX.eye(3)
    sigma = m * (cov + c @ c.T)
    return m, c, cov, sigma


def standard_from_moments(m: ca.SX, c: ca.SX, sigma: ca.SX) -> ca.SX:
    """Pinocchio-ordered standard parameters (10) from mass, COM and second moment Σ.

    Inertia about the origin ``I = tr(Σ) 1 − Σ``: [M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ].
    """
    inertia = ca.trace(sigma) * ca.SX.eye(3) - sigma
    return ca.vertcat(m, m * c[0], m * c[1], m * c[2], inertia[0, 0], inertia[0, 1],
                      inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2])


def payload_standard(z_p: ca.SX) -> ca.SX:
    """Standard parameters (10) of the payload sphere centred at (0, 0, z_p) in frame 6."""
    c = ca.vertcat(0, 0, z_p)
    sigma = PAYLOAD_MASS * ((PAYLOAD_RADIUS**2 / 5) * ca.SX.eye(3) + c @ c.T)
    return standard_from_moments(ca.SX(PAYLOAD_MASS), c, sigma)


def theta_from_body(m: float, c: np.ndarray, cov: np.ndarray, r_min: float) -> np.ndarray:
    """Log-Cholesky parameters (10) of a body with mass m, COM c and mass covariance cov (m²).

    ``cov − r_min² 1`` must be positive definite.
    """
    # cov - r_min² 1 = R Rᵀ with R upper triangular: Cholesky of the flipped matrix.
    p = np.eye(3)[::-1]
    lo = np.linalg.cholesky(p @ (cov - r_min**2 * np.eye(3)) @ p)
    r = p @ lo @ p
    return np.array([0.5 * math.log(m), math.log(r[0, 0]), math.log(r[1, 1]),
                     math.log(r[2, 2]), r[0, 1], r[1, 2], r[0, 2], *c])


def spatial_check(std_link: np.ndarray) -> dict[str, float]:
    """Consistency figures of one link's standard parameters (10, pinocchio order).

    Returns mass (kg), COM (m), the principal central inertias (kg m², ascending), the
    smallest triangle-inequality margin ``min(I_a + I_b − I_c)`` (kg m²) and the smallest
    eigenvalue of the 4×4 pseudo-inertia (kg m²).
    """
    m = std_link[0]
    c = std_link[1:4] / m
    xx, xy, yy, xz, yz, zz = std_link[4:10]
    i_o = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    i_c = i_o - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    w = np.linalg.eigvalsh(i_c)
    sigma = 0.5 * np.trace(i_o) * np.eye(3) - i_o
    jp = np.block([[sigma, (m * c)[:, None]], [(m * c)[None, :], np.array([[m]])]])
    return {"mass": float(m), "cx": float(c[0]), "cy": float(c[1]), "cz": float(c[2]),
            "I1": float(w[0]), "I2": float(w[1]), "I3": float(w[2]),
            "triangle": float(min(w[0] + w[1] - w[2], w[0] + w[2] - w[1], w[1] + w[2] - w[0])),
            "pseudo_min_eig": float(np.linalg.eigvalsh(jp)[0])}


# --- 3./4. the fit -----------------------------------------------------------------------------


def _targets() -> list[tuple[str, str, int]]:
    """(key, system, joint) of the six targets: system "locked" or "free" (motor ``joint``)."""
    return [("f_Z1", "locked", 0), ("f_P1", "free", 1), ("f_Z2", "locked", 0),
            ("f_P2", "free", 2), ("f_Z3", "locked", 0), ("f_Z5", "locked", 0)]


def _plant(tables: dict, pi: np.ndarray, k_g: np.ndarray, m_m: np.ndarray,
           description: str = "", notes: dict[str, str] | None = None) -> PlantParameters:
    """The nominal set: fitted pi, k_G, m_M; the rest Table 3 "after opt." and Table 2."""
    after = table3(tables, "after")
    return PlantParameters(
        name="TV800_nominal",
        pi={n: float(v) for n, v in zip(ALL_BASE_NAMES, pi)},
        n_G=after.n_G, e=after.e, m_M=tuple(float(x) for x in m_m),
        k_G=tuple(float(x) for x in k_g),
        d_M=after.d_M, d_L=after.d_L, d_G=after.d_G, f_M=after.f_M,
        description=description,
        author="ejcosim (python -m ejcosim.model.nominal_fit)",
        fileversion="1.0",
        notes=notes or {},
    )


def _eigenpair(params: PlantParameters, key: str) -> tuple[float, np.ndarray]:
    """Numerical eigenpair (ω² in 1/s², M-normalised v) of target ``key``, to start the NLP."""
    f = paper_frequencies(params)[key]
    system, joint = next((s, j) for k, s, j in _targets() if k == key)
    free = () if system == "locked" else (joint - 1,)
    mm, kk = system_matrices(params, ID_POSTURE, free)
    lam, v = sla.eigh(kk, mm)
    i = int(np.argmin(np.abs(np.sqrt(np.abs(lam)) / (2 * math.pi) - f)))
    return float(lam[i]), v[:, i]


def fit(weights: FitWeights = FitWeights(), tables: dict | None = None,
        verbose: bool = False) -> FitResult:
    """Fit the nominal standard parameters, k_G and m_M (see the module docstring)."""
    tables = tables if tables is not None else load_paper_tables(PARAMS_JSON)
    after = table3(tables, "after")
    pi_ref = after.pi_vector()
    pi_before = table3(tables, "before").pi_vector()
    k_ref = after.array("k_G")
    mm_ref = after.array("m_M")
    n_g = after.array("n_G")
    kmap = base_map()
    a_t, b_t = posture_tensors(ID_POSTURE)

    # decision variables: bodies, payload position, log-scales of k_G and m_M
    theta = ca.SX.sym("theta", 10, NJ)
    z_p = ca.SX.sym("z_p")
    lk = ca.SX.sym("log_k_scale", NJ)
    # only m_M1, m_M2 enter the targets (the other motors are braked in every FRF)
    lm = ca.SX.sym("log_m_scale", len(FITTED_MOTORS))
    x_base = ca.vertcat(ca.vec(theta), z_p, lk, lm)
    bodies, spread, e_prior = [], [], 0
    for j, spec in enumerate(LINKS):
        m, c, cov, sigma = log_cholesky_body(theta[:, j], spec.r_min)
        bodies.append(standard_from_moments(m, c, sigma))
        spread.append(ca.trace(cov) / spec.rms_max**2)
        m0, c0, s0 = spec.prior_mass, np.array(spec.prior_com), spec.prior_sigma
        j0 = np.block([[m0 * (s0**2 * np.eye(3) + np.outer(c0, c0)), m0 * c0[:, None]],
                       [m0 * c0[None, :], np.array([[m0]])]])
        jp = ca.vertcat(ca.horzcat(sigma, m * c), ca.horzcat((m * c).T, m))
        logdet_j = 8 * theta[0, j] + ca.log(ca.det(cov))
        e_prior += (ca.trace(ca.mtimes(ca.DM(np.linalg.inv(j0)), jp)) - logdet_j
                    + math.log(np.linalg.det(j0)) - 4)
    phi = ca.vertcat(*bodies[:-1], bodies[-1] + payload_standard(z_p))
    pi = ca.mtimes(ca.DM(kmap), phi)
    k_g = ca.DM(k_ref) * ca.exp(lk)
    m_mot = ca.vertcat(*[mm_ref[j] * (ca.exp(lm[FITTED_MOTORS.index(j)])
                                      if j in FITTED_MOTORS else 1) for j in range(NJ)])

    # linearisation at the identification posture
    m_l = ca.horzcat(*[ca.mtimes(ca.DM(a_t[j]), phi) for j in range(NJ)])
    m_l = 0.5 * (m_l + m_l.T)
    dg = ca.horzcat(*[ca.mtimes(ca.DM(b_t[j]), phi) for j in range(NJ)])
    k_link = ca.diag(k_g) + 0.5 * (dg + dg.T)

    def system(kind: str, joint: int) -> tuple[ca.SX, ca.SX]:
        if kind == "locked":
            return m_l, k_link
        jj = joint - 1
        mm = ca.SX.zeros(NJ + 1, NJ + 1)
        kk = ca.SX.zeros(NJ + 1, NJ + 1)
        mm[1:, 1:] = m_l
        kk[1:, 1:] = k_link
        mm[0, 0] = m_mot[jj] / n_g[jj] ** 2
        kk[0, 0] = k_g[jj]
        kk[0, 1 + jj] = -k_g[jj]
        kk[1 + jj, 0] = -k_g[jj]
        return mm, kk

    # cost
    e_named = 0
    for name in BASE_NAMES:
        i = ALL_BASE_NAMES.index(name)
        weak = name in OPTIMISED_NAMES or name in UNATTAINABLE_NAMES
        w = weights.optimised if weak else weights.named
        if name.startswith("M"):
            w = weights.first_moments
        size = max(abs(pi_ref[i]), abs(pi_before[i]), weights.floor)
        e_named += w * ((pi[i] - pi_ref[i]) / size) ** 2
    e_prod = 0
    for name in PRODUCT_NAMES:
        i = ALL_BASE_NAMES.index(name)
        e_prod += (pi[i] / weights.product_scale[int(name[-1]) - 2]) ** 2
    terms = {"named": e_named, "products": weights.products * e_prod,
             "prior": weights.prior * e_prior, "k_G": weights.k_G * ca.sumsqr(lk),
             "m_M": weights.m_M * ca.sumsqr(lm)}
    cost1 = sum(terms.values())

    # bounds
    lo_t, hi_t = np.zeros((NJ, 10)), np.zeros((NJ, 10))
    for j, spec in enumerate(LINKS):
        lo_t[j, 0], hi_t[j, 0] = (0.5 * math.log(b) for b in spec.mass)
        lo_t[j, 1:4], hi_t[j, 1:4] = math.log(1e-4), math.log(0.6)
        lo_t[j, 4:7], hi_t[j, 4:7] = -0.6, 0.6
        lo_t[j, 7:10], hi_t[j, 7:10] = spec.com_lo, spec.com_hi
    band_k = (math.log(1 - KG_BAND), math.log(1 + KG_BAND))
    band_m = (math.log(1 - MM_BAND), math.log(1 + MM_BAND))
    nm = len(FITTED_MOTORS)
    lbx = np.concatenate([lo_t.reshape(-1), [PAYLOAD_Z[0]], [band_k[0]] * NJ, [band_m[0]] * nm])
    ubx = np.concatenate([hi_t.reshape(-1), [PAYLOAD_Z[1]], [band_k[1]] * NJ, [band_m[1]] * nm])
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False,
            "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-7, "ipopt.acceptable_iter": 10,
            "ipopt.max_iter": 3000, "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive"}
    status, iters = [], []

    # pass 1: base parameters only, k_G and m_M at Table 3
    x0 = [theta_from_body(s.prior_mass, np.array(s.prior_com), s.prior_sigma**2 * np.eye(3),
                          s.r_min) for s in LINKS]
    x0 = np.concatenate([*x0, [0.5 * sum(PAYLOAD_Z)], np.zeros(NJ + nm)])
    lb1, ub1 = lbx.copy(), ubx.copy()
    lb1[-NJ - nm:] = ub1[-NJ - nm:] = 0.0
    g_spread = ca.vertcat(*spread)
    solver1 = ca.nlpsol("pass1", "ipopt", {"x": x_base, "f": cost1, "g": g_spread}, opts)
    x1 = np.array(solver1(x0=x0, lbx=lb1, ubx=ub1, lbg=0.0, ubg=1.0)["x"]).reshape(-1)
    status.append(solver1.stats()["return_status"])
    iters.append(int(solver1.stats()["iter_count"]))
    evaluate = ca.Function("evaluate", [x_base], [pi, phi, k_g, m_mot, ca.horzcat(*bodies)])

    def plant(x: np.ndarray) -> PlantParameters:
        pi_x, _, k_x, m_x, _ = (np.array(v) for v in evaluate(x[: x_base.shape[0]]))
        return _plant(tables, pi_x.reshape(-1), k_x.reshape(-1), m_x.reshape(-1))

    start = plant(x1)

    # pass 2: with the six frequencies as eigenpair variables
    x_eig, g_eig, x0_eig, lb_eig, ub_eig, e_freq, f_vars = [], [], [], [], [], 0, {}
    for key, kind, joint in _targets():
        mm, kk = system(kind, joint)
        # r = (f/f_ref)² is the variable: the eigen-equation is then bilinear in (r, v)
        f_ref = PAPER_FREQUENCIES[key]
        lam_ref = (2 * math.pi * f_ref) ** 2
        r = ca.SX.sym(key)
        v = ca.SX.sym(f"v_{key}", mm.shape[0])
        x_eig += [r, v]
        g_eig += [ca.mtimes(kk / lam_ref - r * mm, v), ca.mtimes([v.T, mm, v]) - 1]
        lam0, v0 = _eigenpair(start, key)
        x0_eig += [lam0 / lam_ref, *v0]
        lb_eig += [(1 - FREQ_BAND) ** 2] + [-np.inf] * mm.shape[0]
        ub_eig += [(1 + FREQ_BAND) ** 2] + [np.inf] * mm.shape[0]
        e_freq += (ca.sqrt(r) - 1) ** 2
        f_vars[key] = f_ref * ca.sqrt(r)
    x2 = ca.vertcat(x_base, *x_eig)
    g2 = ca.vertcat(g_spread, *g_eig)
    lbg2 = np.concatenate([np.zeros(NJ), np.zeros(g2.shape[0] - NJ)])
    ubg2 = np.concatenate([np.ones(NJ), np.zeros(g2.shape[0] - NJ)])
    solver2 = ca.nlpsol("pass2", "ipopt",
                        {"x": x2, "f": cost1 + weights.freq * e_freq, "g": g2}, opts)
    sol = solver2(x0=np.concatenate([x1, x0_eig]), lbx=np.concatenate([lbx, lb_eig]),
                  ubx=np.concatenate([ubx, ub_eig]), lbg=lbg2, ubg=ubg2)
    status.append(solver2.stats()["return_status"])
    iters.append(int(solver2.stats()["iter_count"]))
    if not solver2.stats()["success"]:
        raise RuntimeError(f"IPOPT (pass 2) did not converge: {status[-1]}")
    xs = np.array(sol["x"]).reshape(-1)
    f_nlp = dict(zip(f_vars, np.array(ca.Function("f", [x2], [ca.vertcat(*f_vars.values())])(
        xs)).reshape(-1).tolist()))
    _, phi_s, _, _, bodies_s = (np.array(v) for v in evaluate(xs[: x_base.shape[0]]))
    params = plant(xs)
    freqs = paper_frequencies(params)
    for key, f in freqs.items():
        if abs(f - f_nlp[key]) > 1e-6 * f:
            raise RuntimeError(f"{key}: the NLP tracked another mode ({f_nlp[key]:.4f} Hz, "
                               f"the FRF analysis reads {f:.4f} Hz)")
    terms["frequencies"] = weights.freq * e_freq
    eval_terms = ca.Function("terms", [x2], list(terms.values()))
    values = {k: float(v) for k, v in zip(terms, eval_terms(xs))}
    return FitResult(std=phi_s.reshape(NJ, 10), bodies=bodies_s.T, payload_z=float(xs[10 * NJ]),
                     params=params, frequencies=freqs, nlp_frequencies=f_nlp,
                     cost=float(sol["f"]), terms=values, status=status, iterations=iters)


# --- workspace checks --------------------------------------------------------------------------


def standard_model(std: np.ndarray) -> pin.Model:
    """The pinocchio arm with link inertias from standard parameters ``std`` (6×10)."""
    model, _ = build_model()
    for j in range(NJ):
        model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(np.asarray(std[j], float))
    return model


def random_postures(n: int = 20000, seed: int = 1) -> np.ndarray:
    """``n`` postures (n×6, rad), uniform within the joint limits, reproducible by ``seed``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1], size=(n, NJ))


def mass_matrix_eigs(pis: np.ndarray, postures: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of M_L (kg m²) per posture and base-parameter set.

    ``pis``: (n_sets, 36) base parameters; ``postures``: (n, 6) rad. M_L from pinocchio's
    joint-torque regressor (base parameters in their standard slots), so any set works,
    physically consistent or not. Returns (n, n_sets).
    """
    model, _ = build_model()
    data = model.createData()
    model.gravity.linear = np.zeros(3)
    phi = np.stack([base_to_standard(p).reshape(-1) for p in np.atleast_2d(pis)], axis=1)
    z = np.zeros(NJ)
    eye = np.eye(NJ)
    out = np.empty((len(postures), phi.shape[1]))
    for i, q in enumerate(postures):
        cols = np.stack([pin.computeJointTorqueRegressor(model, data, q, z, eye[j]) @ phi
                         for j in range(NJ)], axis=1)  # (6 rows, 6 cols, n_sets)
        m = np.moveaxis(cols, 2, 0)
        out[i] = np.linalg.eigvalsh(0.5 * (m + np.swapaxes(m, 1, 2)))[:, 0]
    return out


def workspace_modes(params: PlantParameters, std: np.ndarray, postures: np.ndarray
                    ) -> dict[str, object]:
    """Fastest mode of the elastic model over ``postures``, all motors free, no servo.

    Linearisation of eqs. 1–2 at rest (Coulomb friction off) with M_L, dg/dq from the
    standard-parameter model ``std`` (6×10). Returns the largest undamped eigen-frequency
    ``f_max_Hz`` (Hz), the largest eigenvalue magnitude ``lambda_max`` (1/s) of the damped
    first-order system, and the postures (deg) where they occur.
    """
    model = standard_model(std)
    data = model.createData()
    n = params.array("n_G")
    k = params.array("k_G")
    mmot = params.array("m_M") / n**2  # motor inertia referred to the link side
    dmot = params.array("d_M") / n**2
    d_l = params.array("d_L")
    d_g = params.array("d_G")
    kk = np.block([[np.diag(k), -np.diag(k)], [-np.diag(k), np.diag(k)]])
    dd = np.block([[np.diag(dmot + d_g), -np.diag(d_g)], [-np.diag(d_g), np.diag(d_l + d_g)]])
    mm = np.zeros((2 * NJ, 2 * NJ))
    mm[:NJ, :NJ] = np.diag(mmot)
    best = {"f_max_Hz": 0.0, "q_f_deg": None, "lambda_max": 0.0, "q_lambda_deg": None}
    zero, one = np.zeros((2 * NJ, 2 * NJ)), np.eye(2 * NJ)
    for q in postures:
        m = pin.crba(model, data, q)
        mm[NJ:, NJ:] = np.triu(m) + np.triu(m, 1).T
        dg = np.asarray(pin.computeGeneralizedGravityDerivatives(model, data, q))
        kq = kk.copy()
        kq[NJ:, NJ:] += 0.5 * (dg + dg.T)
        w = sla.eigh(kq, mm, eigvals_only=True)
        f = math.sqrt(max(w[-1], 0.0)) / (2 * math.pi)
        if f > best["f_max_Hz"]:
            best["f_max_Hz"], best["q_f_deg"] = f, np.degrees(q)
        minv = np.linalg.inv(mm)
        a = np.block([[zero, one], [-minv @ kq, -minv @ dd]])
        lam = float(np.abs(np.linalg.eigvals(a)).max())
        if lam > best["lambda_max"]:
            best["lambda_max"], best["q_lambda_deg"] = lam, np.degrees(q)
    return best


# --- outputs -----------------------------------------------------------------------------------

#: Per-joint fields of the header, with their units.
HEADER_FIELDS: tuple[tuple[str, str], ...] = (
    ("m_M", "kg m^2"), ("k_G", "N m/rad"), ("d_M", "N m s/rad"), ("d_L", "N m s/rad"),
    ("d_G", "N m s/rad"), ("f_M", "N m"), ("n_G", "1"), ("e", "N m/V"),
)


def header_text(params: PlantParameters, source: str = "ssp/parameters/TV800_nominal.ssv") -> str:
    """The C header with the nominal defaults (values printed with %.17g: bit-exact)."""

    def init(values: np.ndarray) -> str:
        return "{ " + ", ".join(f"{float(v):.17g}" for v in values) + " }"

    names = list(ALL_BASE_NAMES)
    lines = [
        "/* nominal_parameters.h -- GENERATED, DO NOT EDIT.",
        " *",
        " * Generated by `python -m ejcosim.model.nominal_fit` (or `--header-only`) from",
        f" * {source}: the physically consistent nominal TV800 set (SPEC 3.2).",
        " *",
        " * NOMINAL_PI: the 36 link-side base parameters in this order:",
        " *   " + ", ".join(names[:11]) + ",",
        " *   " + ", ".join(names[11:21]) + ",",
        " *   " + ", ".join(names[21:]) + ";",
        " *   second moments and products in kg m^2, first moments MX*, MY* in kg m.",
        " * The per-joint arrays are indexed by joint 1..6.",
        " */",
        "#ifndef NOMINAL_PARAMETERS_H",
        "#define NOMINAL_PARAMETERS_H",
        "",
        f"#define NOMINAL_PI {init(params.pi_vector())}",
    ]
    for f, unit in HEADER_FIELDS:
        lines.append(f"/* {f}[1..6] ({unit}) */")
        lines.append(f"#define NOMINAL_{f.upper()} {init(params.array(f))}")
    lines += ["", "#endif /* NOMINAL_PARAMETERS_H */", ""]
    return "\n".join(lines)


def header_from_ssv(ssv: str | Path = NOMINAL_SSV) -> str:
    """The header text generated from the ``.ssv`` file alone."""
    return header_text(read_ssv(ssv))


def write_header(ssv: str | Path = NOMINAL_SSV, path: str | Path = HEADER) -> Path:
    """(Re)generate ``nominal_parameters.h`` from the ``.ssv``; returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header_from_ssv(ssv), encoding="utf-8")
    return path


def _dev(a: float, b: float) -> str:
    return "—" if b == 0 else f"{100 * (a - b) / abs(b):+.1f} %"


def _g(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def active_bounds(res: FitResult, tables: dict | None = None, rtol: float = 1e-4) -> list[str]:
    """The plausibility bounds the solution sits on (mass, COM box, size, payload, bands)."""
    tables = tables if tables is not None else load_paper_tables(PARAMS_JSON)
    after = table3(tables, "after")
    out = []

    def at(x: float, lo: float, hi: float) -> str | None:
        tol = rtol * max(abs(lo), abs(hi), 1e-3)
        return "lower" if abs(x - lo) <= tol else "upper" if abs(x - hi) <= tol else None

    for j, spec in enumerate(LINKS):
        c = spatial_check(res.bodies[j])
        if side := at(c["mass"], *spec.mass):
            out.append(f"link {j + 1} mass ({side}, {c['mass']:.3g} kg)")
        for a, axis in enumerate("xyz"):
            x = c["c" + axis]
            if side := at(x, spec.com_lo[a], spec.com_hi[a]):
                out.append(f"link {j + 1} COM {axis} ({side}, {x:.3g} m)")
        m = res.bodies[j][0]
        i_o = res.bodies[j][4:10]
        tr_sigma = 0.5 * (i_o[0] + i_o[2] + i_o[5])  # tr Σ = (XX + YY + ZZ)/2
        rms = math.sqrt(max(tr_sigma / m - float(np.dot(res.bodies[j][1:4], res.bodies[j][1:4]))
                            / m**2, 0.0))
        if at(rms, 0.0, spec.rms_max) == "upper":
            out.append(f"link {j + 1} size (rms {rms:.3g} m)")
    if side := at(res.payload_z, *PAYLOAD_Z):
        out.append(f"payload position ({side}, z6 = {res.payload_z:.3g} m)")
    for f, band, joints in (("k_G", KG_BAND, range(NJ)), ("m_M", MM_BAND, FITTED_MOTORS)):
        for i in joints:
            r = res.params.array(f)[i] / after.array(f)[i]
            if side := at(r, 1 - band, 1 + band):
                out.append(f"{f}[{i + 1}] ({side} band, {r - 1:+.0%})")
    for k, f in res.frequencies.items():
        ref = PAPER_FREQUENCIES[k]
        if side := at(f / ref, 1 - FREQ_BAND, 1 + FREQ_BAND):
            out.append(f"{k} ({side} band)")
    return out


def nominal_set(res: FitResult, tables: dict) -> PlantParameters:
    """The nominal set with its description and per-parameter provenance notes for the SSV."""
    after, before = table3(tables, "after"), table3(tables, "before")
    p = res.params
    notes: dict[str, str] = {}
    for n in ALL_BASE_NAMES:
        notes[n] = (f"base parameter; Table 3 after {after.pi[n]:g}, before {before.pi[n]:g}"
                    if n in BASE_NAMES else "base product of inertia (paper: 0)")
    for f in ("m_M", "k_G"):
        for i, (x, y) in enumerate(zip(p.array(f), after.array(f)), start=1):
            notes[f"{f}[{i}]"] = f"fitted; Table 3 after {y:g} ({_dev(x, y)})"
    for f in ("d_M", "d_L", "d_G", "f_M"):
        for i in range(1, NJ + 1):
            notes[f"{f}[{i}]"] = "Table 3 after opt."
    for f in ("n_G", "e"):
        for i in range(1, NJ + 1):
            notes[f"{f}[{i}]"] = "Table 2"
    fr = ", ".join(f"{k} {v:.2f} Hz" for k, v in res.frequencies.items())
    desc = (
        "Physically consistent nominal TV800 set (SPEC 3.2), derived by "
        "python -m ejcosim.model.nominal_fit: link bodies with positive definite pseudo-inertia "
        "(2.5 kg payload on link 6), base parameters as close as the physics allows to Table 3 "
        "'after opt.', small-signal resonances at q = [0, 90, 0, 0, 0, 0] deg: " + fr + " (paper "
        "14, 22, 11, 19, 32, 55 Hz). k_G and m_M fitted within +-30 % of Table 3 'after opt.'; "
        "d_M, d_L, d_G, f_M Table 3 'after opt.'; n_G, e Table 2. See TV800_nominal.md."
    )
    return PlantParameters(
        name="TV800_nominal", pi=p.pi, n_G=p.n_G, e=p.e, m_M=p.m_M, k_G=p.k_G, d_M=p.d_M,
        d_L=p.d_L, d_G=p.d_G, f_M=p.f_M, description=desc, author=p.author,
        fileversion="1.0", notes=notes,
    )


def report(res: FitResult, tables: dict, checks: dict[str, object]) -> str:
    """The Markdown report ``TV800_nominal.md`` (every number computed here)."""
    after, before = table3(tables, "after"), table3(tables, "before")
    t1 = table1_rigid(tables)
    p = res.params
    out: list[str] = []
    w = out.append
    w("# TV800 nominal parameter set — derivation report")
    w("")
    w("Generated by `python -m ejcosim.model.nominal_fit` (do not edit; rerun the script). "
      "The set itself is `TV800_nominal.ssv`; the plant FMU's compiled defaults "
      "`fmu_src/robot_model/nominal_parameters.h` are generated from that file. "
      "Method: see the docstring of `python/ejcosim/model/nominal_fit.py` (pinocchio regressor "
      "for the base-parameter map, log-Cholesky physically consistent bodies, CasADi + IPOPT).")
    w("")
    w(f"IPOPT: {', '.join(res.status)} ({' + '.join(map(str, res.iterations))} iterations), "
      f"cost {res.cost:.4f} = " + " + ".join(f"{v:.4f} ({k})" for k, v in res.terms.items())
      + ".")
    w("")
    w("## 1. Resonances at the identification posture q = [0, 90, 0, 0, 0, 0]°")
    w("")
    w("FRF u_i → dθ_Mi with the other motors braked, undamped linearisation (links at the "
      "undeflected posture; the static sag, ~1e-3 rad, is ignored). f_Z = anti-resonance, "
      "f_P = resonance (`ejcosim.model.resonances.paper_frequencies`).")
    w("")
    f_b = paper_frequencies(before)
    f_a = paper_frequencies(after, allow_indefinite=True)
    w("| | paper (measured) | nominal | deviation | Table 3 before | Table 3 after ¹ |")
    w("|---|---:|---:|---:|---:|---:|")
    for k, ref in PAPER_FREQUENCIES.items():
        fa = "—" if math.isnan(f_a[k]) else f"{f_a[k]:.2f}"
        w(f"| {k} | {ref:g} Hz | {res.frequencies[k]:.2f} Hz | {_dev(res.frequencies[k], ref)} "
          f"| {f_b[k]:.2f} | {fa} |")
    w("")
    f_unstable = min(joint_frf(after, ID_POSTURE, 1, allow_indefinite=True).zeros)
    w("¹ Table 3 after is not physically consistent: M_L is indefinite at this posture, "
      f"the linearisation has an unstable real mode (reported as {f_unstable:.1f} Hz, i.e. "
      f"λ ≈ +{-2 * math.pi * f_unstable:.0f} 1/s), and its third in-plane locked mode is that "
      "unstable one (f_Z5 missing).")
    w("")
    w("All visible anti-resonances and resonances of the nominal set per joint (Hz; "
      "pole–zero dipoles closer than 1 % dropped, the quasi-rigid pole p_0 in brackets):")
    w("")
    w("| joint | f_Z | f_P | p_0 |")
    w("|---|---|---|---:|")
    for j in range(1, NJ + 1):
        frf = joint_frf(p, ID_POSTURE, j)
        w(f"| {j} | {', '.join(f'{x:.2f}' for x in frf.f_Z)} | "
          f"{', '.join(f'{x:.2f}' for x in frf.f_P)} | ({frf.rigid:.3f}) |")
    w("")
    w("As in the paper's Fig. 4, the FRFs of joints 3 and 5 show f_Z2 again, joint 5's also "
      "f_Z3: the anti-resonances are the modes of the link system with every motor braked, "
      "common to all joints.")
    w("")
    w("## 2. Base parameters (M_L, link side) vs the paper")
    w("")
    w("| name | nominal | Table 3 after | dev. | Table 3 before | dev. | weight |")
    w("|---|---:|---:|---:|---:|---:|---|")
    wts = FitWeights()
    for n in ALL_BASE_NAMES:
        if n in PRODUCT_NAMES:
            kind = "product (weak pull to 0)"
        elif n in OPTIMISED_NAMES:
            kind = f"{wts.optimised:g} (optimised ZZ)"
        elif n in UNATTAINABLE_NAMES:
            kind = f"{wts.optimised:g} (unattainable)"
        elif n.startswith("M"):
            kind = f"{wts.first_moments:g} (first moment)"
        else:
            kind = f"{wts.named:g}"
        unit = "kg m" if n.startswith("M") else "kg m²"
        w(f"| {n} ({unit}) | {p.pi[n]:.5g} | {after.pi[n]:.5g} | {_dev(p.pi[n], after.pi[n])} "
          f"| {before.pi[n]:.5g} | {_dev(p.pi[n], before.pi[n])} | {kind} |")
    w("")
    w("Table 1 (rigid model) differs from Table 3 'before' only in ZZR1, ZZR2, which include "
      f"IA1, IA2: nominal ZZR1 + m_M1/n_G1² = "
      f"{p.pi['ZZR1'] + p.array('m_M')[0] / p.array('n_G')[0] ** 2:.3f} (Table 1 "
      f"{t1.pi['ZZR1']:g}), ZZR2 + m_M2/n_G2² = "
      f"{p.pi['ZZR2'] + p.array('m_M')[1] / p.array('n_G')[1] ** 2:.3f} (Table 1 "
      f"{t1.pi['ZZR2']:g}).")
    w("")
    w("## 3. Joint parameters")
    w("")
    w("| joint | k_G (N m/rad) | Table 3 after | dev. | Table 3 before | m_M (kg m²) "
      "| Table 3 after | dev. |")
    w("|---|---:|---:|---:|---:|---:|---:|---:|")
    for i in range(NJ):
        k, ka, kb = p.array("k_G")[i], after.array("k_G")[i], before.array("k_G")[i]
        m, ma = p.array("m_M")[i], after.array("m_M")[i]
        w(f"| {i + 1} | {k:.5g} | {ka:g} | {_dev(k, ka)} | {kb:g} | {m:.4g} | {ma:g} "
          f"| {_dev(m, ma)} |")
    w("")
    w("d_M, d_L, d_G, f_M: Table 3 'after opt.' unchanged (they do not enter the undamped "
      "frequencies); n_G, e: Table 2. Transcription caveats kept as transcribed: d_M2 = "
      "7.261e-4 (4 digits), d_L6 = 1.21 (10× 'before'; possibly 0.121, unverifiable).")
    w("")
    w("## 4. Link bodies (standard parameters, link frames of the KK table)")
    w("")
    w(f"Payload: 2.5 kg uniform sphere, radius {PAYLOAD_RADIUS * 1000:g} mm, centre on the z6 "
      f"axis at z6 = {res.payload_z:.4f} m (flange at {FLANGE_TCP[2]:g} m). Link 6 below is "
      "flange body + payload.")
    w("")
    w("| link | mass (kg) | COM (m) | central principal inertias (kg m²) | triangle margin "
      "(kg m²) | min eig pseudo-inertia (kg m²) |")
    w("|---|---:|---|---|---:|---:|")
    total = 0.0
    for j, spec in enumerate(LINKS):
        for label, stdl in ((spec.name, res.bodies[j]),) + (
                (("6 incl. payload", res.std[j]),) if j == NJ - 1 else ()):
            c = spatial_check(stdl)
            total += c["mass"] if label != "6 incl. payload" else PAYLOAD_MASS
            w(f"| {label} | {c['mass']:.3f} | ({c['cx']:.4f}, {c['cy']:.4f}, {c['cz']:.4f}) | "
              f"{c['I1']:.4g}, {c['I2']:.4g}, {c['I3']:.4g} | {c['triangle']:.3g} | "
              f"{c['pseudo_min_eig']:.3g} |")
    w("")
    w(f"Moving mass (links 1–6 + payload): {total:.1f} kg. Link 1's mass and most of its "
      "inertia are invisible to the dynamics (only ZZR1 is); its values come from the prior.")
    w("")
    w("Bounds active at the solution: " + (", ".join(active_bounds(res)) or "none") + ".")
    w("")
    w("Standard parameters per link about the link-frame origin, pinocchio order "
      "[M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ] (kg, kg m, kg m²), link 6 with payload:")
    w("")
    w("```")
    for j in range(NJ):
        w(f"link {j + 1}: " + ", ".join(f"{x:.10g}" for x in res.std[j]))
    w("```")
    w("")
    w("## 5. Workspace checks (20 000 random postures within the joint limits)")
    w("")
    ws = checks
    w(f"- Smallest eigenvalue of M_L, nominal set: **{ws['min_eig_nominal']:.5f} kg m²** "
      f"(at q = {np.round(ws['q_min_eig_deg'], 1).tolist()}°); it is essentially the spin "
      "inertia of flange and payload about z6 (ZZ6 = "
      f"{p.pi['ZZ6']:.4f} kg m²).")
    w(f"- Table 3 'before': indefinite at {100 * ws['indef_before']:.1f} % of the postures; "
      f"'after': at {100 * ws['indef_after']:.1f} % (smallest eigenvalue at the identification "
      f"posture {ws['id_min_eig_after']:.4f} kg m²).")
    w(f"- Fastest undamped mode of the elastic model (all motors free): "
      f"**{ws['f_max_Hz']:.1f} Hz** (at q = {np.round(ws['q_f_deg'], 1).tolist()}°); largest "
      f"|λ| of the damped open loop {ws['lambda_max']:.0f} 1/s (RK4 at 62.5 µs: |λ|h = "
      f"{ws['lambda_max'] * 62.5e-6:.3f}).")
    w("")
    w("## 6. Why the set deviates from the paper")
    w("")
    w("- **The six ZZ terms** of Table 3 'after opt.' came out of an unconstrained nonlinear "
      "fit and break the triangle inequalities on their own (ZZR2 < XXR2, ZZR4 + XXR5 < 0); "
      "here they are fixed by physical consistency and by the measured resonances, so they "
      "move far from 'after' (and stay nearer 'before').")
    w("- **XXR5** = −0.152 is unattainable: XXR5 + ZZR5 = 2 YY6 + (XX5 + ZZ5 − YY5) ≥ 2 YY6 "
      f"≥ 2 · 2.5 kg · z_p² ≈ {2 * PAYLOAD_MASS * res.payload_z**2:.3f} kg m² with the payload "
      "beyond the flange (triangle inequality of link 5), while Table 3 has "
      f"{after.pi['XXR5'] + after.pi['ZZR5']:.3f}.")
    w("- **ZZR5, ZZ6**: a 2.5 kg payload on the z6 axis beyond the flange gives ZZR5 ≥ "
      "2.5 z_p² ≈ 0.04–0.06 kg m² and a small ZZ6 (a compact payload spins easily), against "
      "the paper's ZZR5 = 0.0094 and ZZ6 = 0.0131. The small ZZ6 sets the smallest eigenvalue of "
      "M_L and the fastest (joint 6) mode.")
    w("- **f_Z2 = 11 Hz, f_Z3 = 32 Hz** need more link inertia about joints 2 and 3 than "
      "Table 3 has (Table 3 'after' gives 12.5 and 56 Hz): ZZR1, ZZR2, ZZR3 grow, links 2–3 "
      "get heavier, k_G3 and k_G5 soften. The ratios f_P/f_Z fix the link/motor inertia "
      "ratios, hence m_M1 up, m_M2 down.")
    w("- **Active bounds**: links 2–5 are as large as their size bounds allow and link 2's COM "
      "sits 10 cm behind joint 2 (a counterweighted upper arm): the resonances want all the "
      "inertia plausible bodies can carry; smaller bodies push k_G3 and k_G5 to the −30 % "
      "band edge and f_Z3 and MYR2 out of their targets. The masses are not identifiable "
      "from the base parameters themselves (link 1's not at all); the prior bodies and "
      "these bounds decide them.")
    w("- The first moments (gravity torques) stay within about 2 % of Table 3, the other "
      "second moments within about 10 % (XXR6 is tiny in absolute terms); the products of "
      "inertia, zero in the paper, stay small except XYR3, which the elbow offset d4 = 0.1 m "
      "and r4 = 0.415 m regroup the distal masses into.")
    w("")
    return "\n".join(out)


def run(write: bool = True, n_postures: int = 20000) -> tuple[FitResult, dict[str, object]]:
    """Fit, check over the workspace and (``write``) write every output file."""
    tables = load_paper_tables(PARAMS_JSON)
    res = fit(tables=tables)
    after, before = table3(tables, "after"), table3(tables, "before")
    postures = random_postures(n_postures)
    eigs = mass_matrix_eigs(np.stack([res.params.pi_vector(), before.pi_vector(),
                                      after.pi_vector()]), postures)
    i_min = int(np.argmin(eigs[:, 0]))
    m_id, _ = link_matrices(after.pi_vector(), ID_POSTURE)
    checks: dict[str, object] = {
        "min_eig_nominal": float(eigs[i_min, 0]), "q_min_eig_deg": np.degrees(postures[i_min]),
        "indef_before": float(np.mean(eigs[:, 1] <= 0)),
        "indef_after": float(np.mean(eigs[:, 2] <= 0)),
        "id_min_eig_after": float(np.linalg.eigvalsh(m_id)[0]),
    }
    checks.update(workspace_modes(res.params, res.std, postures))
    if write:
        SSV_DIR.mkdir(parents=True, exist_ok=True)
        write_ssv(table1_rigid(tables), SSV_DIR / "Table1_rigid.ssv")
        write_ssv(before, SSV_DIR / "Table3_before.ssv")
        write_ssv(after, SSV_DIR / "Table3_after.ssv")
        write_ssv(nominal_set(res, tables), NOMINAL_SSV)
        write_header(NOMINAL_SSV, HEADER)
        REPORT_MD.write_text(report(res, tables, checks), encoding="utf-8")
    return res, checks


def main(argv: list[str] | None = None) -> int:
    """Command line: fit and write every output, or (``--header-only``) only the header."""
    ap = argparse.ArgumentParser(prog="python -m ejcosim.model.nominal_fit",
                                 description="Derive the nominal TV800 parameter set.")
    ap.add_argument("--header-only", action="store_true",
                    help="regenerate fmu_src/robot_model/nominal_parameters.h from "
                         "ssp/parameters/TV800_nominal.ssv and stop")
    args = ap.parse_args(argv)
    if args.header_only:
        print(write_header())
        return 0
    res, checks = run()
    for key, f in res.frequencies.items():
        ref = PAPER_FREQUENCIES[key]
        print(f"{key}: {f:7.2f} Hz  (paper {ref:g} Hz, {100 * (f / ref - 1):+.2f} %)")
    print(f"min eig M_L over the workspace: {checks['min_eig_nominal']:.5f} kg m^2; "
          f"fastest mode {checks['f_max_Hz']:.1f} Hz")
    for path in (NOMINAL_SSV, REPORT_MD, HEADER):
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
