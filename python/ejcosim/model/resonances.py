"""Small-signal resonances of the elastic-joint model (SPEC 3, eqs. 1–2) at a posture.

Linearised about a posture ``q`` with the motors at rest (undamped, friction off), the model is

    m_M th''_M = -n_G tau_G (+ e u)            (motor side, per joint)
    M_L(q) th''_L + G(q) th_L = tau_G          (link side; G = dg_L/dq, the gravity stiffness)
    tau_G = K_G (n_G th_M - th_L)

The motor angle is used referred to the link side, ``x_M = n_G th_M``: its inertia is
``m_M / n_G²`` and the gear a spring ``k_G`` between ``x_M`` and ``th_L`` (same eigenvalues,
better conditioned). For the identification experiment of SPEC 6 step 1 one motor is driven,
the other five are braked (their ``th_M`` fixed). The FRF from ``u_i`` to ``dth_Mi`` is then a
SISO mechanical driving-point FRF:

* its **poles** (resonances f_P) are the eigen-frequencies of the 7-DOF system (motor i + six
  links, the other links held by their gears against braked motors);
* its **zeros** (anti-resonances f_Z) are the eigen-frequencies with motor i clamped too, i.e.
  of the 6-DOF link system ``(M_L, K_G + G)`` with all motors braked — the same for every joint
  (which is why the paper sees f_Z2 in the FRFs of joints 2, 3 and 5).

Poles and zeros interlace (p_0 <= z_1 <= p_1 <= z_2 ...); p_0 is the quasi-rigid mode (motor and
link turning together, 0 Hz for joint 1) and is not a resonance. A mode that motor i hardly moves
shows as a pole–zero *dipole* that an FRF does not resolve; such pairs closer than
``min_separation`` (relative) are removed. Frequencies are in Hz; an unstable (negative) ω² is
returned as a negative frequency ``-sqrt(-ω²)/(2π)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ejcosim.constants import Q_A
from ejcosim.model.geometry import NJ
from ejcosim.model.linear import link_matrices
from ejcosim.model.paramsets import PlantParameters

#: Identification posture of the paper (rad): joint 2 at 90°, the others at 0°.
ID_POSTURE: np.ndarray = np.array(Q_A)

#: The paper's measured FRF frequencies at :data:`ID_POSTURE` (Hz), SPEC section 6 step 1.
PAPER_FREQUENCIES: dict[str, float] = {
    "f_Z1": 14.0, "f_P1": 22.0, "f_Z2": 11.0, "f_P2": 19.0, "f_Z3": 32.0, "f_Z5": 55.0,
}

def _signed_hz(lam: np.ndarray) -> np.ndarray:
    lam = np.asarray(lam, dtype=float)
    return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * math.pi)


def _check_pd(m_l: np.ndarray, q: np.ndarray) -> None:
    w = np.linalg.eigvalsh(m_l)
    if w[0] <= 0:
        raise ValueError(
            f"M_L is not positive definite at q = {np.degrees(q).round(3).tolist()} deg "
            f"(smallest eigenvalue {w[0]:.6g} kg m^2)"
        )


def system_matrices(
    params: PlantParameters, q: np.ndarray, free: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of the undamped linearisation with motors ``free`` unbraked.

    ``free``: 0-based joint indices whose motors are free (the others braked). Coordinates:
    ``[n_G th_M for the free motors, th_L(1..6)]`` (rad). Returns (M, K) in kg m² and N m/rad.
    """
    m_l, dg = link_matrices(params.pi_vector(), q)
    k = params.array("k_G")
    n = params.array("n_G")
    m_m = params.array("m_M")
    nf = len(free)
    mm = np.zeros((nf + NJ, nf + NJ))
    kk = np.zeros_like(mm)
    mm[nf:, nf:] = m_l
    kk[nf:, nf:] = np.diag(k) + dg
    for a, j in enumerate(free):
        mm[a, a] = m_m[j] / n[j] ** 2
        kk[a, a] = k[j]
        kk[a, nf + j] = kk[nf + j, a] = -k[j]
    return mm, kk


def _eig(mm: np.ndarray, kk: np.ndarray, allow_indefinite: bool) -> tuple[np.ndarray, np.ndarray]:
    """Generalised eigenvalues ω² (ascending) and M-normalised eigenvectors of (K, M)."""
    if np.linalg.eigvalsh(mm)[0] > 0:
        return sla.eigh(kk, mm)
    if not allow_indefinite:
        raise ValueError("mass matrix not positive definite")
    lam, v = np.linalg.eig(np.linalg.solve(mm, kk))
    order = np.argsort(lam.real)
    return lam.real[order], v.real[:, order]


@dataclass(frozen=True)
class JointFRF:
    """Poles and zeros of the FRF u_i → dth_Mi at a posture (all in Hz, ascending).

    ``poles``/``zeros`` are every eigen-frequency of the free / clamped system; ``rigid`` the
    quasi-rigid pole p_0; ``residues`` the normalised modal residues of ``poles`` (share of
    ``1/m_M`` each, they sum to 1); ``f_Z``/``f_P`` the visible anti-resonances/resonances after
    removing dipoles and p_0.
    """

    joint: int
    poles: tuple[float, ...]
    zeros: tuple[float, ...]
    residues: tuple[float, ...]
    rigid: float
    f_Z: tuple[float, ...]
    f_P: tuple[float, ...]


def joint_frf(
    params: PlantParameters,
    q: np.ndarray,
    joint: int,
    min_separation: float = 0.01,
    allow_indefinite: bool = False,
) -> JointFRF:
    """Poles and zeros of joint ``joint`` (1-based) with the other five motors braked.

    Pole–zero pairs whose frequencies differ by less than ``min_separation`` (relative) are a
    dipole the FRF does not show and are dropped from ``f_Z``/``f_P``. Raises ``ValueError`` if
    M_L(q) is not positive definite unless ``allow_indefinite`` (then the signed real parts of
    the eigenvalues of M⁻¹K are used; such a set has no meaningful FRF).
    """
    if not 1 <= joint <= NJ:
        raise ValueError(f"joint must be 1..{NJ}, got {joint}")
    q = np.asarray(q, dtype=float)
    j = joint - 1
    mm, kk = system_matrices(params, q, (j,))
    if not allow_indefinite:
        _check_pd(mm[1:, 1:], q)
    lam_p, vp = _eig(mm, kk, allow_indefinite)
    lam_z, _ = _eig(mm[1:, 1:], kk[1:, 1:], allow_indefinite)
    res = mm[0, 0] * vp[0, :] ** 2 if np.linalg.eigvalsh(mm)[0] > 0 else np.full(NJ + 1, np.nan)
    fp = _signed_hz(lam_p)
    fz = _signed_hz(lam_z)
    # p_0 (the lowest pole) is the quasi-rigid mode; pair the remaining poles with zeros.
    poles = list(range(1, len(fp)))
    zeros = list(range(len(fz)))
    pairs = sorted(
        (abs(fp[a] - fz[b]) / max(abs(fz[b]), 1e-12), a, b) for a in poles for b in zeros
    )
    gone_p: set[int] = set()
    gone_z: set[int] = set()
    for sep, a, b in pairs:
        if sep >= min_separation:
            break
        if a in gone_p or b in gone_z:
            continue
        gone_p.add(a)
        gone_z.add(b)
    return JointFRF(
        joint=joint,
        poles=tuple(float(x) for x in fp),
        zeros=tuple(float(x) for x in fz),
        residues=tuple(float(x) for x in res),
        rigid=float(fp[0]),
        f_Z=tuple(float(fz[b]) for b in zeros if b not in gone_z),
        f_P=tuple(float(fp[a]) for a in poles if a not in gone_p),
    )


def joint_frequencies(
    params: PlantParameters,
    q: np.ndarray,
    joint: int,
    min_separation: float = 0.01,
    allow_indefinite: bool = False,
) -> tuple[list[float], list[float]]:
    """Visible anti-resonances f_Z and resonances f_P (Hz, ascending) of joint ``joint``.

    FRF from ``u_joint`` to ``dth_M,joint`` (1-based joint) at posture ``q`` (rad) with the
    other motors braked; see :func:`joint_frf` for the dipole rule and the quasi-rigid mode.
    """
    frf = joint_frf(params, q, joint, min_separation, allow_indefinite)
    return list(frf.f_Z), list(frf.f_P)


def paper_frequencies(
    params: PlantParameters,
    q: np.ndarray = ID_POSTURE,
    min_separation: float = 0.01,
    allow_indefinite: bool = False,
) -> dict[str, float]:
    """The six frequencies the paper reads off its FRFs (Hz), keys as :data:`PAPER_FREQUENCIES`.

    f_Z1, f_P1: lowest anti-resonance/resonance of joint 1; f_Z2, f_P2: the same for joint 2.
    The paper's Fig. 4 shows f_Z2 again in the FRFs of joints 3 and 5 (the zeros are common
    to all joints), so f_Z3 is joint 3's lowest anti-resonance other than f_Z1, f_Z2, and f_Z5
    joint 5's lowest other than f_Z1, f_Z2, f_Z3. Unstable (negative) or rigid (< 1 mHz) modes of an
    indefinite set are skipped (with ``allow_indefinite``; a missing one is then NaN).
    """
    z1, p1, z2, p2, z3, _, z5, _ = (
        x for j in (1, 2, 3, 5)
        for x in joint_frequencies(params, q, j, min_separation, allow_indefinite)
    )
    z1, p1, z2, p2 = ([f for f in fs if f > 1e-3] for fs in (z1, p1, z2, p2))

    def new(zs: list[float], known: list[float]) -> float:
        rest = [z for z in zs if z > 1e-3 and all(abs(z - k) > 1e-6 * abs(k) for k in known)]
        if not rest:
            if allow_indefinite:
                return math.nan
            raise ValueError("no further anti-resonance")
        return rest[0]

    f_z3 = new(z3, [z1[0], z2[0]])
    f_z5 = new(z5, [z1[0], z2[0], f_z3])
    return {"f_Z1": z1[0], "f_P1": p1[0], "f_Z2": z2[0], "f_P2": p2[0], "f_Z3": f_z3,
            "f_Z5": f_z5}


def free_modes(params: PlantParameters, q: np.ndarray) -> np.ndarray:
    """Undamped eigen-frequencies (Hz, ascending, 12) with all motors free (no brakes, no servo)."""
    mm, kk = system_matrices(params, q, tuple(range(NJ)))
    _check_pd(mm[NJ:, NJ:], np.asarray(q, dtype=float))
    return _signed_hz(sla.eigh(kk, mm, eigvals_only=True))
