"""Step 3: initial elastic-joint parameters from steps 1 and 2 (paper §3.4, SPEC 6).

Each joint is taken as a two-inertia system at its step-1 posture (the posture of its PRBS test,
:attr:`.frf.FRFResult.q`: the paper's for joints 1–3 and 5, the wrist posture θ5 = 90° for joints
4 and 6, see :func:`.acquire.step1_posture`): motor inertia J_M = m_M/n_G² and link inertia J_L on
a gear spring k_G (link side), J_M + J_L = M_ii(θ) the diagonal element of the rigid model's
inertia (4) at that posture (which the paper chose to make joint 1's the largest), so that::

    ω_Z² = k_G / J_L,   ω_P² = k_G (1/J_L + 1/J_M)   ⇒   J_M = M_ii (f_Z/f_P)²,  k_G = ω_Z² J_L

* joints 1 and 2 (IA1, IA2 are inside ZZR1, ZZR2 in step 2): J_M and k_G from f_Z, f_P;
  ZZR1, ZZR2 of the link model = step 2's minus J_M;
* joints 3–6 (IA known from step 2): J_M = IA, J_L = M_ii − IA and k_G = ω_Z² J_L with the
  joint's own anti-resonance f_Z (the lowest one in its FRF that an earlier joint tested at the
  same posture does not already show, as f_Z3 = 32 Hz and f_Z5 = 55 Hz in the paper); a joint
  whose FRF shows none (a gear mode damped too much to show, as joint 6's) has no measured f_Z:
  its k_G is the one given with the drive data (``k_G_given``, the gear's data sheet) and is
  flagged as given, not measured.

Damping: d_M/n_G² = d_L = d_G = 0.5 FV (the paper's tentative split); f_M = n_G FS. All other
link base parameters (products included) are step 2's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ejcosim.constants import GRAVITY
from ejcosim.identification.data import IdentificationError
from ejcosim.identification.frf import FRFResult
from ejcosim.identification.rigid import RigidResult, link_parameters
from ejcosim.model import symbolic
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.paramsets import PlantParameters

#: ZZ base parameter of each joint's own link (the 6 link terms step 4 adjusts).
ZZ_NAMES: tuple[str, ...] = ("ZZR1", "ZZR2", "ZZR3", "ZZR4", "ZZR5", "ZZ6")


def test_posture(frfs: dict[int, FRFResult], joint: int, q: np.ndarray) -> np.ndarray:
    """The posture (rad) of joint ``joint``'s step-1 test: its FRF's, else ``q``."""
    r = frfs.get(joint)
    return np.asarray(q if r is None or r.q is None else r.q, float)


def _key(q: np.ndarray) -> tuple[float, ...]:
    return tuple(np.round(np.asarray(q, float), 9).tolist())


def posture_groups(frfs: dict[int, FRFResult], q: np.ndarray) -> list[tuple[np.ndarray, list[int]]]:
    """The tested joints grouped by their test posture (:func:`test_posture`): (posture, joints)
    in order of the first joint of each group. The anti-resonances (all motors braked) are the
    link system's modes at a posture, common to the FRFs of one group only."""
    groups: dict[tuple[float, ...], tuple[np.ndarray, list[int]]] = {}
    for j in sorted(frfs):
        qj = test_posture(frfs, j, q)
        groups.setdefault(_key(qj), (qj, []))[1].append(j)
    return list(groups.values())


@dataclass
class JointFrequencies:
    """The frequencies step 3 uses per joint (Hz; NaN where not available) and their origin."""

    f_Z: np.ndarray
    f_P: np.ndarray
    source: list[str] = field(default_factory=list)


#: Two joints are coupled at the step-1 posture where |M_ij| / sqrt(M_ii M_jj) of the rigid
#: model's inertia (link and motors) reaches this (nominal and variants: ≥ 0.26 within the
#: in-plane joints 2, 3, 5, ≤ 0.03 elsewhere).
COUPLING = 0.1


def coupled_joints(m: np.ndarray, threshold: float = COUPLING) -> np.ndarray:
    """Which joints share modes (6 × 6 booleans, transitively closed) for the inertia ``m`` (kg m²,
    at the step-1 posture): the modes of uncoupled groups (joint 1 about the vertical; the wrist's
    roll joints) never show in each other's FRFs, so a zero of one is not the other's."""
    d = np.sqrt(np.abs(np.diag(m)))
    c = np.abs(m) / np.outer(d, d) >= threshold
    for k in range(NJ):  # transitive closure (Warshall)
        c = c | (c[:, [k]] & c[[k], :])
    return c


def _is_known(z: float, j: int, known: list[tuple[float, int]], tol: float,
              coupled: np.ndarray | None) -> bool:
    """Whether the zero z in joint j's FRF is within ``tol`` of one already listed from a joint
    coupled to j (any joint if ``coupled`` is None)."""
    return any(abs(z / k - 1) <= tol and (coupled is None or coupled[j - 1, i - 1]) for k, i in known)


def joint_frequencies(frfs: dict[int, FRFResult], tol: float = 0.05,
                      coupled: np.ndarray | None = None) -> JointFrequencies:
    """Each joint's own f_Z (and f_P for joints 1, 2) from the step-1 results (1-based keys).

    Joints are taken in order; an anti-resonance within ``tol`` (relative) of one already
    attributed to an earlier joint tested at the same posture and coupled to it there
    (``coupled``, :func:`coupled_joints`; None: all) is that joint's (the zeros are the braked
    link system's modes at a posture, common to the FRFs of the joints that move in them), so
    joint i's own is the lowest remaining one; NaN where there is none. Without the coupling,
    seed 5's joint 2 took its own 12.7 Hz for joint 1's 13.1 Hz."""
    f_z = np.full(NJ, np.nan)
    f_p = np.full(NJ, np.nan)
    src: list[str] = []
    known: dict[tuple[float, ...], list[tuple[float, int]]] = {}
    for j in range(1, NJ + 1):
        r = frfs.get(j)
        kn = known.setdefault(_key(r.q) if r is not None and r.q is not None else (), [])
        zs = [] if r is None else [z for z in r.f_Z if not _is_known(z, j, kn, tol, coupled)]
        if zs:
            f_z[j - 1] = zs[0]
            kn.append((zs[0], j))
            # the resonance above it: the lowest peak above the anti-resonance
            ps = [p for p in (r.f_P if r else []) if p > zs[0]]
            if ps:
                f_p[j - 1] = ps[0]
            src.append("step 1")
        else:
            src.append("no anti-resonance found: k_G given (drive data)" if r is not None
                       else "not tested: k_G given (drive data)")
    return JointFrequencies(f_z, f_p, src)


@dataclass
class InitialResult:
    """Step 3's set and the two-inertia quantities behind it (link side, per joint)."""

    params: PlantParameters
    M_ii: np.ndarray  #: diagonal element i of the rigid inertia M(θ) at joint i's step-1 posture (kg m²)
    J_M: np.ndarray  #: motor inertia m_M/n_G² (kg m²)
    J_L: np.ndarray  #: link inertia M_ii − J_M (kg m²)
    freqs: JointFrequencies
    #: :func:`coupled_joints` of the rigid model, each pair at the posture where both were tested
    #: (False for joints tested at different postures)
    coupled: np.ndarray | None = None


def initial_parameters(
    frfs: dict[int, FRFResult],
    rigid: RigidResult,
    n_G: np.ndarray,
    e: np.ndarray,
    q: np.ndarray,
    k_G_given: np.ndarray | None = None,
    name: str = "identified_initial",
) -> InitialResult:
    """Step 3 (see the module docstring); ``q``: the step-1 posture (rad) of a joint whose FRF does
    not record its own; ``k_G_given`` (N m/rad, 6): the drive's gear stiffnesses, used only for
    joints whose anti-resonance step 1 did not see."""
    n_G = np.asarray(n_G, float)
    pi = link_parameters(rigid)
    ia = np.array([0.0, 0.0] + [rigid.value[f"IA{i}"] for i in range(3, 7)])
    pv = np.array([pi[k] for k in ALL_BASE_NAMES])
    mass = symbolic.functions()["mass"]
    m_ii = np.array([np.asarray(mass(test_posture(frfs, j + 1, q), pv))[j, j] for j in range(NJ)]) + ia
    # the coupling of each posture group at its posture; none between joints tested apart
    coupled = np.zeros((NJ, NJ), bool)
    for qg, js in posture_groups(frfs, q):
        cg = coupled_joints(np.asarray(mass(qg, pv)) + np.diag(ia))
        ix = np.array(js) - 1
        coupled[np.ix_(ix, ix)] = cg[np.ix_(ix, ix)]
    fr = joint_frequencies(frfs, coupled=coupled)
    wz = 2 * np.pi * fr.f_Z
    j_m = ia.copy()
    pi_link = dict(pi)
    # joints 3-6: J_M = IA from step 2, unless step 2 split IA_i and the link's ZZ_i non-physically
    # (ZZ_i <= 0: the two act almost alike in the excitation, only their sum is well determined);
    # then the sum is split by the measured f_Z, f_P as for joints 1 and 2
    for i in range(2, NJ):
        zz = ZZ_NAMES[i]
        if pi_link[zz] <= 0 and np.isfinite(fr.f_P[i]) and np.isfinite(fr.f_Z[i]):
            j_m[i] = m_ii[i] * (fr.f_Z[i] / fr.f_P[i]) ** 2
            pi_link[zz] += ia[i] - j_m[i]
            fr.source[i] += f"; J_M from f_Z/f_P (step 2's {zz} <= 0)"
    for i in (0, 1):
        if np.isfinite(fr.f_P[i]):
            j_m[i] = m_ii[i] * (fr.f_Z[i] / fr.f_P[i]) ** 2
        else:
            raise IdentificationError(
                f"joint {i + 1}: step 1 found no resonance f_P; IA{i + 1} cannot be separated")
    j_l = m_ii - j_m
    k_g = wz**2 * j_l
    unseen = ~np.isfinite(fr.f_Z)
    if unseen.any():
        if k_G_given is None:
            joints = (np.flatnonzero(unseen) + 1).tolist()
            raise IdentificationError(f"joint(s) {joints}: step 1 found no anti-resonance "
                             "and the drive data give no k_G")
        k_g = np.where(unseen, np.asarray(k_G_given, float), k_g)
    pi_link["ZZR1"] -= j_m[0]
    pi_link["ZZR2"] -= j_m[1]
    fv = np.array([rigid.value[f"FV{i}"] for i in range(1, 7)])
    fs = np.array([rigid.value[f"FS{i}"] for i in range(1, 7)])
    p = PlantParameters(
        name=name,
        pi=pi_link,
        n_G=tuple(n_G),
        e=tuple(e),
        m_M=tuple(j_m * n_G**2),
        k_G=tuple(k_g),
        d_M=tuple(0.5 * fv * n_G**2),
        d_L=tuple(0.5 * fv),
        d_G=tuple(0.5 * fv),
        f_M=tuple(fs * n_G),
        description="ejcosim identification, step 3: initial elastic-joint parameters from the "
        "resonances (step 1) and the rigid model (step 2)",
        author="ejcosim.identification",
    )
    return InitialResult(p, m_ii, j_m, j_l, fr, coupled)


def gravity_check(p: PlantParameters, q: np.ndarray) -> np.ndarray:
    """g_L at posture q (N m) for a set: a quick sanity value for reports."""
    return np.asarray(symbolic.functions()["gravity"](q, p.pi_vector(), GRAVITY)).ravel()


# ----------------------------------------------------------------------------- refinement


def measured_frequencies(
    frfs: dict[int, FRFResult], tol: float = 0.03, coupled: np.ndarray | None = None
) -> tuple[list[float], dict[int, list[float]]]:
    """All distinct anti-resonances of the step-1 FRFs (the braked link system's modes, shared by
    the joints tested at one posture that move in them; within ``tol`` of one in a coupled joint's
    FRF they are one, see :func:`joint_frequencies`) and each joint's resonances (Hz). Pass the
    FRFs of one posture group (:func:`posture_groups`)."""
    known: list[tuple[float, int]] = []
    for j in sorted(frfs):
        for z in frfs[j].f_Z:
            if not _is_known(z, j, known, tol, coupled):
                known.append((z, j))
    return sorted(z for z, _ in known), {j: list(frfs[j].f_P) for j in sorted(frfs)}


def _model_frequencies(
    p: PlantParameters, q: np.ndarray, joints: list[int]
) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    import scipy.linalg as sla

    from ejcosim.model.resonances import _signed_hz, system_matrices  # the package's linearisation

    mm, kk = system_matrices(p, q, ())
    zeros = _signed_hz(sla.eigh(kk, mm, eigvals_only=True))
    poles = {}
    for j in joints:
        mm, kk = system_matrices(p, q, (j - 1,))
        poles[j] = _signed_hz(sla.eigh(kk, mm, eigvals_only=True))[1:]  # p_0 is quasi-rigid
    return zeros, poles


#: The refinement tries the softer starts only while a frequency is off by more than this (log).
SOFTER_STARTS_ABOVE = 0.03


@dataclass
class Refinement:
    """The frequency refinement of step 3: the set, the frequencies it matches, the residuals."""

    params: PlantParameters
    pairs: list[tuple[str, float, float, float]]  #: (what, measured Hz, model before, model after)
    iterations: int


def refine_frequencies(
    init: InitialResult, frfs: dict[int, FRFResult], q: np.ndarray, name: str = "identified_initial_refined",
    prior: float = 0.0,
) -> Refinement:
    """An extension of step 3 (not in the paper): k_G (6) and the motor inertias m_M1, m_M2 fitted
    so that the undamped linearisation of the full 6-DOF elastic model at each step-1 posture
    (:func:`ejcosim.model.resonances.system_matrices`, with step 2's link inertia) has every
    anti-resonance and resonance step 1 found there, each paired one to one with a model frequency
    (``q``: the posture of a joint whose FRF does not record its own).
    The two-inertia formulas treat each joint alone; the anti-resonances f_Z3 and f_Z5 are in fact
    coupled modes of several links, which puts their k_G far off (×2–3) — a poor start for step 4.
    Joints whose gear mode step 1 did not see keep their value. Damping is left as step 3 set it."""
    import scipy.optimize as so

    p0 = init.params
    # with the coupling known, the readings of one mode in several FRFs (up to 4 % apart: seed
    # 3's 8.98, 9.16 and 9.33 Hz) are one mode, and joint 1's 13.1 Hz beside the in-plane 12.7 Hz
    # (seed 5) stays two
    # per posture group: its posture, distinct anti-resonances, the joints with resonances
    groups = []
    for qg, js in posture_groups(frfs, q):
        sub = {j: frfs[j] for j in js}
        zs, ps = (measured_frequencies(sub) if init.coupled is None
                  else measured_frequencies(sub, 0.05, init.coupled))
        groups.append((qg, zs, {j: ps[j] for j in js if ps[j]}))
    # every joint whose FRF shows a mode takes part (the zeros are coupled modes of several
    # joints: a joint whose own anti-resonance lies within 5 % of another joint's, as joint 5's
    # lowest beside joint 1's, is "unseen" by the two-inertia formulas, yet its k_G shapes them)
    seen = [j for j in range(1, NJ + 1)
            if init.freqs.source[j - 1].startswith("step 1") or (j in frfs and (frfs[j].f_Z or frfs[j].f_P))]
    free_k = [j - 1 for j in seen]

    def unpack(x: np.ndarray) -> PlantParameters:
        k = p0.array("k_G").copy()
        k[free_k] *= np.exp(x[: len(free_k)])
        m = p0.array("m_M").copy()
        m[:2] *= np.exp(x[len(free_k) :])
        pi = dict(p0.pi)
        n = p0.array("n_G")
        # ZZR1, ZZR2 of the link keep the rigid model's total (ZZR + IA) fixed
        for i, zz in ((0, "ZZR1"), (1, "ZZR2")):
            pi[zz] = p0.pi[zz] - (m[i] - p0.array("m_M")[i]) / n[i] ** 2
        return PlantParameters(
            name=name,
            pi=pi,
            n_G=p0.n_G,
            e=p0.e,
            m_M=tuple(m),
            k_G=tuple(k),
            d_M=p0.d_M,
            d_L=p0.d_L,
            d_G=p0.d_G,
            f_M=p0.f_M,
            description=p0.description + "; k_G and m_M1, m_M2 refined on all step-1 "
            "frequencies with the 6-DOF linearisation",
            author=p0.author,
        )

    def paired(found: list[float], modes: np.ndarray) -> np.ndarray:
        """The model frequency (of ``modes``) paired with each one ``found``: one to one (no two
        found frequencies on the same model mode), least total |log| mismatch."""
        cost = np.abs(np.log(np.abs(modes)[None, :] / np.asarray(found)[:, None]))
        rows, cols = so.linear_sum_assignment(cost)
        out = np.empty(len(found))
        out[rows] = modes[cols]
        return out

    # the measured frequencies in one order: per group its anti-resonances, then each joint's
    # resonances; model() pairs the model's in the same order
    labels = []
    for qg, zeros, poles in groups:
        at = "" if len(groups) == 1 else f" at {np.degrees(qg).round(1).tolist()}°"
        labels += [(f"f_Z{at}", f) for f in zeros]
        labels += [(f"f_P joint {j}{at}", f) for j in sorted(poles) for f in poles[j]]
    measured = np.array([f for _, f in labels])
    n_res = len(measured)

    def model(x: np.ndarray) -> np.ndarray:
        """The model frequency paired with each measured one (Hz, in the order of ``measured``);
        raises LinAlgError where M_L is indefinite."""
        out = []
        for qg, zeros, poles in groups:
            mz, mp = _model_frequencies(unpack(x), qg, sorted(poles))
            if zeros:
                out.append(paired(zeros, mz))
            out += [paired(poles[j], mp[j]) for j in sorted(poles)]
        return np.concatenate(out) if out else np.empty(0)

    def residual(x: np.ndarray) -> np.ndarray:
        try:
            m = model(x)
        except np.linalg.LinAlgError:  # M_L indefinite (ZZR1/ZZR2 less the motor): not a candidate
            return np.full(n_res + len(x), 10.0)
        return np.concatenate([np.log(np.abs(m) / measured), prior * x])

    def table(x: np.ndarray) -> list[float]:
        return [float(v) for v in model(x)]

    x0 = np.zeros(len(free_k) + 2)
    before = table(x0)
    # starts: step 3's values, and the coupled joints (3-6) softer by 2, 4, 8: their two-inertia
    # k_G are 2-7x too stiff, from where the pairing of modes can lock onto the wrong ones
    soft = np.array([float(j >= 3) for j in seen] + [0.0, 0.0])
    sol = None
    for f in (1.0, 0.5, 0.25, 0.125):
        s = so.least_squares(residual, x0 + np.log(f) * soft, method="lm", x_scale=1.0, diff_step=1e-4,
                             max_nfev=400)
        if sol is None or s.cost < sol.cost - 1e-12:
            sol = s
        if np.max(np.abs(sol.fun[:n_res])) <= SOFTER_STARTS_ABOVE:  # every frequency matched
            break
    assert sol is not None
    after = table(sol.x)
    pairs = [(w, f, b, a) for (w, f), b, a in zip(labels, before, after)]
    return Refinement(unpack(sol.x), pairs, int(sol.nfev))
