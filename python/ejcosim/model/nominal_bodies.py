"""Physically consistent link bodies for the nominal TV800 set (SPEC 3.2).

The pieces the fit (:mod:`ejcosim.model.nominal_fit`) builds on and the report checks with:

* the base-parameter map ``K`` (``pi = K phi``) derived from pinocchio's joint-torque regressor,
  and the posture tensors of M_L and dg/dq at one posture;
* the log-Cholesky parameterisation of one body (Rucker & Wensing 2022), always a realisable
  body; the 2.5 kg payload sphere; the plausibility bounds and priors of the six links
  (:data:`LINKS`);
* :func:`spatial_check`: the consistency figures of one link's standard parameters;
* the fit's bands and weights (:class:`FitWeights`) and its result record (:class:`FitResult`),
  shared by the fit and the report.

Standard parameters are in pinocchio's order ``[M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ]``
(kg, kg m, kg m²), about the link-frame origins of the KK table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from ejcosim.constants import FLANGE_TCP
from ejcosim.model.geometry import JOINT_LIMITS, NJ
from ejcosim.model.parameters import ALL_BASE_NAMES, NPI, standard_slot
from ejcosim.model.paramsets import PlantParameters
from ejcosim.model.pinocchio_reference import build_model

__all__ = ["FITTED_MOTORS", "FREQ_BAND", "KG_BAND", "LINKS", "MM_BAND", "OPTIMISED_NAMES", "PAYLOAD_MASS",
           "PAYLOAD_RADIUS", "PAYLOAD_Z", "UNATTAINABLE_NAMES", "FitResult", "FitWeights", "LinkSpec",
           "base_map", "log_cholesky_body", "payload_standard", "posture_tensors", "spatial_check",
           "standard_from_moments", "theta_from_body"]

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
    LinkSpec("6 (flange)", (0.05, 0.6), (-0.03, -0.03, 0.0), (0.03, 0.03, FLANGE_TCP[2]),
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


# --- base-parameter map ------------------------------------------------------------------------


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


# --- physically consistent parameterisation ----------------------------------------------------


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
