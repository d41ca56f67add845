"""Workspace checks of a parameter set (SPEC 3.2): M_L's smallest eigenvalue over random
postures within the joint limits (any set, consistent or not, through pinocchio's regressor),
and the fastest mode of the elastic model (eqs. 1–2 linearised, all motors free, no servo).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import scipy.linalg as sla

from ejcosim.model.geometry import JOINT_LIMITS, NJ
from ejcosim.model.parameters import base_to_standard
from ejcosim.model.paramsets import PlantParameters
from ejcosim.model.pinocchio_reference import build_model
from ejcosim.model.resonances import ID_POSTURE, link_matrices

__all__ = ["mass_matrix_eigs", "random_postures", "standard_model", "workspace_checks",
           "workspace_modes"]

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


def workspace_checks(nominal: PlantParameters, std: np.ndarray, before: PlantParameters,
                     after: PlantParameters, n_postures: int = 20000) -> dict[str, object]:
    """The figures of the report's workspace section, over ``n_postures`` random postures.

    ``nominal`` with its standard parameters ``std`` (6×10), the paper's Table 3 sets ``before``
    and ``after``. Returns the smallest eigenvalue of the nominal M_L (kg m²) and its posture
    (deg), the fraction of postures where each Table 3 set is indefinite, the smallest
    eigenvalue of "after" at the identification posture (kg m²), and
    :func:`workspace_modes`' fastest mode.
    """
    postures = random_postures(n_postures)
    eigs = mass_matrix_eigs(np.stack([nominal.pi_vector(), before.pi_vector(), after.pi_vector()]),
                            postures)
    i_min = int(np.argmin(eigs[:, 0]))
    m_id, _ = link_matrices(after.pi_vector(), ID_POSTURE)
    checks: dict[str, object] = {
        "min_eig_nominal": float(eigs[i_min, 0]), "q_min_eig_deg": np.degrees(postures[i_min]),
        "indef_before": float(np.mean(eigs[:, 1] <= 0)),
        "indef_after": float(np.mean(eigs[:, 2] <= 0)),
        "id_min_eig_after": float(np.linalg.eigvalsh(m_id)[0]),
    }
    checks.update(workspace_modes(nominal, std, postures))
    return checks
