"""Linearisation of the closed loop (plant + MotionController) around a posture (SPEC 4, 10).

The sampled loop is linear about a static equilibrium with a constant reference once Coulomb
friction is left out (it only adds a constant torque while a motor moves): every control sample
maps the stacked state

    z = [plant x (24) | theta_M of the previous sample (6) | servo integral (6) |
         observer x_hat (24) | observer integral (6) | joint-5 filter states (2)]

linearly to the next one. The controller's part is the Jacobian of the one sample law
(:mod:`ejcosim.model.control_law`, tested sample by sample against the MotionController FMU):
backward-difference velocity, FF-I-P servo (6), TVFB (11) from the observer's estimate at t, the
joint-5 low-pass, the observer's input (10); the observer (8)-(9) is advanced by RK4 sub-steps of
the linear plant, and the plant integrated over [t, t + Ts] with the command held (Gauss-Seidel;
zero-order hold, exact matrix exponential). The feedforward is an exogenous input of the law; it
does not enter: with a constant reference it is constant.

Eigenvalues λ of the one-sample map give continuous-time equivalents s = ln(λ)/Ts: frequency
|s|/2π (Hz) and damping ratio −Re(s)/|s|. The model is the package's own: M_L and the gravity
stiffness from the CasADi functions the FMUs' C code is generated from (:mod:`ejcosim.model.linear`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ejcosim.constants import STEP, TABLE2
from ejcosim.model import control_law as cl
from ejcosim.model.linear import linear_plant
from ejcosim.model.paramsets import PlantParameters

NJ = 6
J5 = 4  #: index of joint 5 (its command is low-pass filtered)


@dataclass
class Gains:
    """Controller gains and options (Table 2 defaults; SI units)."""

    Ts: float = STEP  #: control period (s)
    k_PP: np.ndarray = field(default_factory=lambda: np.array(TABLE2["k_PP"]))  #: position gain (1/s)
    k_FV: np.ndarray = field(default_factory=lambda: np.array(TABLE2["k_FV"]))  #: velocity feedforward ratio
    t_IV: np.ndarray = field(default_factory=lambda: np.array(TABLE2["t_IV"]))  #: integral time (s)
    k_PV: np.ndarray = field(default_factory=lambda: np.array(TABLE2["k_PV"]))  #: V s/rad
    k_TV: np.ndarray = field(default_factory=lambda: np.array(TABLE2["k_TV"]))  #: TVFB (V s/rad)
    lpf5_fc: float = float(TABLE2["lpf5_fc"])  #: joint-5 low-pass cut-off (Hz), 0 = off  # type: ignore[arg-type]
    lpf5_in_observer: bool = True  #: filter the observer's joint-5 correction too
    observer_substeps: int = 1  #: RK4 sub-steps of the observer per sample
    tvfb: bool = True  #: TVFB on


def _rk4_map(a: np.ndarray, b: np.ndarray, h: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """One sample of n RK4 sub-steps of x' = A x + B u with u held: x+ = Φ x + Γ u (A, B may
    carry leading batch dimensions)."""
    ah = a * (h / n)
    eye = np.eye(a.shape[-1])
    ah2 = ah @ ah
    ah3 = ah2 @ ah
    phi1 = eye + ah + ah2 / 2 + ah3 / 6 + ah3 @ ah / 24
    gam1 = (eye + ah / 2 + ah2 / 6 + ah3 / 24) @ b * (h / n)
    phi, gam = np.broadcast_to(eye, a.shape), np.zeros_like(b)
    for _ in range(n):
        phi, gam = phi1 @ phi, phi1 @ gam + gam1
    return phi, gam


def expm_batch(m: np.ndarray, order: int = 18) -> np.ndarray:
    """exp(M) of a stack of matrices (..., n, n): scaling and squaring with a Taylor polynomial
    of ``order`` on M / 2^s, s chosen per stack so that ‖M / 2^s‖₁ ≤ 1/2 (truncation below
    0.5^19/19! ≈ 2e-23, relative). scipy's expm loops in Python over a stack; this is matmuls."""
    norm = np.max(np.sum(np.abs(m), axis=-2), axis=-1)
    s = int(max(0, np.ceil(np.log2(max(float(np.max(norm)), 1e-300) / 0.5))))
    x = m / 2.0**s
    eye = np.eye(m.shape[-1])
    e = eye + x / order
    for k in range(order - 1, 0, -1):  # Horner: I + x/1 (I + x/2 (I + ...))
        e = eye + (x @ e) / k
    for _ in range(s):
        e = e @ e
    return e


def zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation over h (A, B may carry leading batch dimensions:
    then by :func:`expm_batch`, else scipy's expm)."""
    n = a.shape[-1]
    m = np.zeros((*a.shape[:-2], n + b.shape[-1], n + b.shape[-1]))
    m[..., :n, :n] = a
    m[..., :n, n:] = b
    e = sla.expm(m * h) if m.ndim == 2 else expm_batch(m * h)
    return e[..., :n, :n], e[..., :n, n:]


#: Slices of the stacked closed-loop state.
XP, PREV, IV, XO, IO, L5, L5O = (slice(0, 24), slice(24, 30), slice(30, 36), slice(36, 60),
                                 slice(60, 66), 66, 67)
NZ = 68
#: The law's memory entries that are loop states, and where they sit in z.
_MEM = ((cl.M_PREV, PREV), (cl.M_IV, IV), (cl.M_IOBS, IO), (cl.M_L5, L5), (cl.M_L5O, L5O))


def gain_vector(g: Gains, n_G: np.ndarray) -> np.ndarray:
    """The sample law's gain vector of ``g`` (feedforward off) with the controller model's gear
    ratios ``n_G``."""
    return cl.gain_vector(g.Ts, g.k_PP, g.k_FV, g.t_IV, g.k_PV, g.k_TV, n_G, g.lpf5_fc,
                          g.lpf5_in_observer, tvfb=g.tvfb, ff1=False)


@dataclass(frozen=True)
class ControllerRows:
    """The controller's part of the loop, posture independent: the law's outputs as linear
    functions of z and of the reference deviation (rows u (6), memory (NM), τ_obs (6))."""

    law_z: np.ndarray  #: (6 + NM + 6) × NZ
    law_r: np.ndarray  #: (6 + NM + 6) × 6


def controller_rows(gv: np.ndarray) -> ControllerRows:
    """:class:`ControllerRows` of the sample law with gain vector ``gv`` (its Jacobians)."""
    jm, jx, jt, jr = cl.jacobians(gv)
    sel = np.zeros((cl.NM, NZ))  # memory = sel @ z (the reference-only entries are 0 here)
    for a, b in _MEM:
        sel[a, b] = np.eye(NJ) if isinstance(a, slice) else 1.0
    xo, th = np.zeros((24, NZ)), np.zeros((NJ, NZ))
    xo[:, XO] = np.eye(24)
    th[:, XP.start:XP.start + NJ] = np.eye(NJ)
    return ControllerRows(jm @ sel + jx @ xo + jt @ th, jr)


def assemble(phi_p: np.ndarray, gam_p: np.ndarray, phi_o: np.ndarray, gam_o: np.ndarray,
             c: ControllerRows) -> tuple[np.ndarray, np.ndarray]:
    """(A_cl, B_r) from the discretised plant (Φ_p, Γ_p), the discretised observer (Φ_o, Γ_o) and
    the controller's rows; the plant and observer matrices may carry leading batch dimensions."""
    u_z, m_z, tobs_z = c.law_z[:NJ], c.law_z[NJ:NJ + cl.NM], c.law_z[NJ + cl.NM:]
    u_r, m_r, tobs_r = c.law_r[:NJ], c.law_r[NJ:NJ + cl.NM], c.law_r[NJ + cl.NM:]
    batch = phi_p.shape[:-2]
    a_cl, b_r = np.zeros((*batch, NZ, NZ)), np.zeros((*batch, NZ, NJ))
    a_cl[..., XP, XP] = phi_p
    a_cl[..., XP, :] += gam_p @ u_z
    b_r[..., XP, :] = gam_p @ u_r
    a_cl[..., XO, XO] = phi_o
    a_cl[..., XO, :] += gam_o @ tobs_z
    b_r[..., XO, :] = gam_o @ tobs_r
    for a, b in _MEM:
        a_cl[..., b, :] = m_z[a]
        b_r[..., b, :] = m_r[a]
    return a_cl, b_r


def closed_loop_matrix(plant: PlantParameters, observer: PlantParameters, q: np.ndarray,
                       g: Gains) -> np.ndarray:
    """The one-sample map z+ = A_cl z (NZ × NZ) of the sampled closed loop at posture q."""
    return closed_loop_matrices(plant, observer, q, g)[0]


def closed_loop_matrices(plant: PlantParameters, observer: PlantParameters, q: np.ndarray,
                         g: Gains) -> tuple[np.ndarray, np.ndarray]:
    """(A_cl, B_r): z+ = A_cl z + B_r δθ_MR, with δθ_MR (6, rad) the deviation of the motor-angle
    reference used in the sample (feedforward off: the servo (6) alone sees the reference).

    The controller's part is the Jacobian of the one sample law (:mod:`ejcosim.model.control_law`);
    the plant and the observer are the discretised :func:`linear_plant`."""
    ap, bp = linear_plant(plant, q)
    ao, bo = linear_plant(observer, q)
    phi_p, gam_p = zoh(ap, bp, g.Ts)
    phi_o, gam_o = _rk4_map(ao, bo, g.Ts, g.observer_substeps)
    return assemble(phi_p, gam_p, phi_o, gam_o, controller_rows(gain_vector(g, observer.array("n_G"))))


@dataclass
class Mode:
    """A closed-loop mode: frequency (Hz), damping ratio, share of link motion in it."""

    freq: float
    zeta: float
    link_share: float
    lam: complex  #: discrete eigenvalue


def modes(a_cl: np.ndarray, Ts: float, n_G: np.ndarray) -> list[Mode]:
    """Oscillatory modes (one per conjugate pair) sorted by frequency; ``n_G`` refers the
    motor angles to the link side for the link share."""
    lam, vec = np.linalg.eig(a_cl)
    out = []
    for k, l in enumerate(lam):
        if l.imag <= 0:
            continue
        s = np.log(l) / Ts
        v = vec[XP, k]
        link = np.linalg.norm(v[12:18]) ** 2
        motor = np.linalg.norm(v[0:6] * n_G) ** 2
        out.append(Mode(abs(s) / (2 * np.pi), -s.real / abs(s), link / (link + motor + 1e-300), complex(l)))
    return sorted(out, key=lambda m: m.freq)


def dominant_link_mode(ms: list[Mode], band: tuple[float, float] = (2.0, 40.0)) -> Mode:
    """The least damped mode in ``band`` (Hz) whose motion is mostly in the links."""
    cands = [m for m in ms if band[0] <= m.freq <= band[1] and m.link_share > 0.5]
    if not cands:
        raise ValueError(f"no link mode between {band[0]} and {band[1]} Hz")
    return min(cands, key=lambda m: m.zeta)


def track_mode(plant: PlantParameters, observer: PlantParameters, q: np.ndarray, g: Gains,
               steps: int = 20) -> tuple[Mode, Mode]:
    """The dominant link mode without TVFB and the same mode (followed by continuation as the
    TVFB gains grow from 0 to g.k_TV) with TVFB: (without, with)."""
    n = plant.array("n_G")
    g0 = Gains(**{**g.__dict__, "tvfb": False})
    start = dominant_link_mode(modes(closed_loop_matrix(plant, observer, q, g0), g.Ts, n))
    lam = start.lam
    current = start
    for alpha in np.linspace(0, 1, steps + 1)[1:]:
        ga = Gains(**{**g.__dict__, "tvfb": True, "k_TV": g.k_TV * alpha})
        ms = modes(closed_loop_matrix(plant, observer, q, ga), g.Ts, n)
        current = min(ms, key=lambda m: abs(m.lam - lam))
        lam = current.lam
    return start, current


#: An eigenvalue this close to 1 is the observer's unobservable position drift (rigid shift of a
#: joint its velocity correction cannot see), not an instability.
MARGINAL = 1.0 + 1e-7


def spectral_radius(a_cl: np.ndarray) -> float:
    """max |λ| of the one-sample map (stable if below :data:`MARGINAL`)."""
    return float(np.max(np.abs(np.linalg.eigvals(a_cl))))


def tvfb_gain_margin(plant: PlantParameters, observer: PlantParameters, q: np.ndarray, g: Gains,
                     upper: float = 20.0) -> float:
    """Factor by which all k_TV can be multiplied before the loop goes unstable (bisection)."""
    def stable(alpha: float) -> bool:
        gg = Gains(**{**g.__dict__, "k_TV": g.k_TV * alpha})
        return spectral_radius(closed_loop_matrix(plant, observer, q, gg)) < MARGINAL

    if not stable(1.0):
        return 0.0
    if stable(upper):
        return float("inf")
    lo, hi = 1.0, upper
    while hi / lo > 1.005:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)


@dataclass
class Tuning:
    """Result of :func:`tune_tvfb`."""

    k_TV: np.ndarray  #: tuned TVFB gains (V s/rad)
    zeta_without: float  #: damping ratio of the dominant link mode without TVFB
    zeta_with: float  #: … with the tuned gains
    freq_with: float  #: its frequency with the tuned gains (Hz)
    gain_margin: float  #: TVFB gain margin of the tuned gains
    table: list[tuple[float, float, float, float]]  #: (k_TV1, k_TV2, zeta, gain margin) tried


def tune_tvfb(plant: PlantParameters, observer: PlantParameters, q: np.ndarray, g: Gains,
              k1: np.ndarray | None = None, k2: np.ndarray | None = None,
              min_margin: float = 2.0) -> Tuning:
    """Grid search of (k_TV1, k_TV2) (k_TV3..6 kept) maximising the damping of the dominant link
    mode with a TVFB gain margin of at least ``min_margin``."""
    k1 = np.linspace(0.0, 0.3, 7) if k1 is None else k1
    k2 = np.linspace(0.0, 0.3, 7) if k2 is None else k2
    table = []
    best: tuple[float, np.ndarray, float, float] | None = None
    without = None
    for a in k1:
        for b in k2:
            if a == 0 and b == 0:
                continue
            kt = g.k_TV.copy()
            kt[0], kt[1] = a, b
            gg = Gains(**{**g.__dict__, "k_TV": kt, "tvfb": True})
            if spectral_radius(closed_loop_matrix(plant, observer, q, gg)) >= MARGINAL:
                table.append((a, b, float("nan"), 0.0))
                continue
            m0, m1 = track_mode(plant, observer, q, gg, steps=10)
            without = m0
            gm = tvfb_gain_margin(plant, observer, q, gg)
            table.append((a, b, m1.zeta, gm))
            if gm >= min_margin and (best is None or m1.zeta > best[0]):
                best = (m1.zeta, kt, m1.freq, gm)
    if best is None or without is None:
        raise ValueError(f"no TVFB gains on the grid reach a gain margin of {min_margin}")
    return Tuning(best[1], without.zeta, best[0], best[2], best[3], table)
