"""The elastic-joint model (SPEC 3, eqs. 1–2) linearised at rest at a posture, written once.

:func:`link_matrices` gives the link inertia M_L(q) and the gravity stiffness ∂g_L/∂q from the
CasADi functions the FMUs' C code is generated from (:func:`ejcosim.model.symbolic.functions`;
the Jacobian is exact, by algorithmic differentiation). :func:`linear_plant` is the state-space
form the closed-loop linearisation (:mod:`ejcosim.model.closed_loop`) and the identification's true
FRFs use; :mod:`ejcosim.model.resonances` builds its undamped mass/stiffness matrices from
:func:`link_matrices`.
"""

from __future__ import annotations

import numpy as np

from ejcosim.constants import GRAVITY
from ejcosim.model import symbolic
from ejcosim.model.geometry import NJ
from ejcosim.model.paramsets import PlantParameters


def link_matrices(pi: np.ndarray, q: np.ndarray, gravity: float = GRAVITY) -> tuple[np.ndarray, np.ndarray]:
    """Link inertia ``M_L(q)`` (6×6, kg m²) and gravity stiffness ``∂g_L/∂q`` (6×6, N m/rad) for
    the 36 base parameters ``pi`` (ALL_BASE_NAMES order) at posture ``q`` (rad); both symmetrised
    (the gravity stiffness is the Hessian of the potential energy). ``q`` may be a batch
    (N × 6): then both are N × 6 × 6 (one mapped CasADi call)."""
    f = symbolic.functions()
    q = np.asarray(q, dtype=float)
    pi = np.asarray(pi, dtype=float)
    if q.ndim == 1:
        m = np.asarray(f["mass"](q, pi))
        dg = np.asarray(f["gravity_jacobian"](q, pi, gravity))
    else:
        n = len(q)
        m = np.asarray(f["mass"].map(n)(q.T, pi)).reshape(NJ, n, NJ).transpose(1, 0, 2)
        dg = np.asarray(f["gravity_jacobian"].map(n)(q.T, pi, gravity)).reshape(NJ, n, NJ).transpose(1, 0, 2)
    return 0.5 * (m + np.swapaxes(m, -1, -2)), 0.5 * (dg + np.swapaxes(dg, -1, -2))


def linear_plant(p: PlantParameters, q: np.ndarray,
                 gravity: float = GRAVITY) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A 24×24, B 24×6) of eqs. (1)-(2) linearised at rest at link posture q (rad);
    for a batch of postures (N × 6) A is N × 24 × 24 (B is the same for all).

    State [θ_M, θ̇_M, θ_L, θ̇_L]; input u (V). Coulomb friction is left out; c_L vanishes to first
    order at rest; the gravity stiffness ∂g_L/∂θ_L is kept.
    """
    ml, dg = link_matrices(p.pi_vector(), q, gravity)
    m_m, k, n = p.array("m_M"), p.array("k_G"), p.array("n_G")
    d_m, d_l, d_g, e = p.array("d_M"), p.array("d_L"), p.array("d_G"), p.array("e")
    K, Dg = np.diag(k), np.diag(d_g)
    # tau_G = K (n th_M - th_L) + D_G (n w_M - w_L)
    tg = np.hstack([K @ np.diag(n), Dg @ np.diag(n), -K, -Dg])  # 6 × 24
    a = np.zeros((*ml.shape[:-2], 24, 24))
    a[..., 0:6, 6:12] = np.eye(NJ)
    a[..., 12:18, 18:24] = np.eye(NJ)
    a[..., 6:12, :] = -np.diag(n / m_m) @ tg
    a[..., 6:12, 6:12] -= np.diag(d_m / m_m)
    mi = np.linalg.inv(ml)
    a[..., 18:24, :] = mi @ tg
    a[..., 18:24, 12:18] -= mi @ dg
    a[..., 18:24, 18:24] -= mi @ np.diag(d_l)
    b = np.zeros((24, NJ))
    b[6:12] = np.diag(e / m_m)
    return a, b
