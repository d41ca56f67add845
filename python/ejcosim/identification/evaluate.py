"""The measurements behind the identification report: every comparison with a reference set and
every acceptance figure, computed here so that :mod:`.report` only formats.

:func:`evaluate` takes a pipeline :class:`~.pipeline.Result` and, optionally, the true set (the
plant FMU's parameters when the FMU played the robot) and returns an :class:`Evaluation`:

* step 1: the true resonances of the plant's linearisation at the sagged posture of each joint's
  own test (the posture its PRBS log records) and each identified frequency's deviation from them;
  the paper's six frequencies (at the paper's posture);
* step 2: the well-excited classification (standard deviation and torque share) and the errors;
* step 4: the identifiable parameters and their errors, the step-4 simulator's responses with the
  step-3 and the identified set (:func:`simulate_steps`);
* validation on the FMUs (:mod:`.validate`): closed-loop steps with the identified set, and the
  TVFB reduction with the identified set as the controller's model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.identification import elastic, rigid, validate
from ejcosim.identification import simulator as sm
from ejcosim.identification.frf import nearest
from ejcosim.identification.pipeline import Result
from ejcosim.model.geometry import NJ
from ejcosim.model.linear import linear_plant
from ejcosim.model.paramsets import PlantParameters, fmu_values
from ejcosim.model.resonances import JointFRF, joint_frf, paper_frequencies

#: Step 2: a parameter is well excited if its relative standard deviation is at most this …
WELL_EXCITED_STD = 0.01
#: … and its torque contribution at least this share of the RMS torque of the joint it acts on most.
WELL_EXCITED_CONTRIBUTION = 0.01
#: Step 4: a parameter is identifiable if its relative standard deviation is at most this.
IDENTIFIABLE_STD = 0.02
#: Step 1: an identified frequency counts as the true one it is nearest to if within this (%).
STEP1_MATCH_PCT = 15.0
#: Step 1: true resonances above this (Hz) are beyond the PRBS/ARX band and not compared.
STEP1_BAND_HZ = 250.0
#: A second posture for validation steps not used in the fit (rad).
CROSS_POSTURE = np.radians([20.0, 60.0, -30.0, 30.0, 45.0, 30.0])


def pct(a: float, b: float) -> float:
    """Relative deviation of a from b (%), NaN if b is 0."""
    return 100.0 * (a / b - 1.0) if b != 0 else float("nan")


@dataclass
class Checks:
    """Acceptance figures (None where not evaluated): % except the eigenvalue (kg m²), the RMS
    (fractions) and the TVFB reductions (dB)."""

    step1_max_dev: float | None = None
    step2_well_max_err: float | None = None
    step2_friction_max_err: float | None = None
    step4_fit_rms: float | None = None
    step4_cross_rms: float | None = None
    step4_min_eig: float | None = None
    step4_identifiable_max_err: float | None = None
    tvfb_true_db: float | None = None
    tvfb_identified_db: float | None = None


@dataclass
class Step1Match:
    """One true frequency of step 1 and the identified one nearest to it."""

    joint: int
    kind: str  #: "f_Z" or "f_P"
    true: float  #: Hz
    found: float  #: Hz, NaN if not seen within STEP1_MATCH_PCT
    deviation: float  #: %, NaN if not seen


@dataclass
class UnseenJoint:
    """Evidence for a tested joint whose gear mode step 1 did not find (no own anti-resonance)."""

    joint: int
    arx_prominence_db: float  #: largest notch or peak prominence of its ARX FRF in the band (dB)
    arx_at_hz: float  #: where (Hz)
    true_f_Z: float | None = None  #: the true gear anti-resonance (undamped, Hz), with a truth
    true_f_P: float | None = None  #: the true gear resonance (undamped, Hz)
    true_zeta: float | None = None  #: damping ratio of that mode in the damped linearisation
    true_prominence_db: float | None = None  #: largest prominence of the true damped FRF (dB)


@dataclass
class Evaluation:
    """Everything :mod:`.report` prints beyond the Result itself (see the module docstring)."""

    checks: Checks
    truth: PlantParameters | None
    q_true: np.ndarray  #: posture of the true linearisation of step 1 (rad), the paper's (joint 1's test)
    #: per tested joint: the sagged link posture of its own test (rad), where its truth is computed
    q_true_joint: dict[int, np.ndarray] = field(default_factory=dict)
    true_frfs: dict[int, JointFRF] = field(default_factory=dict)
    step1: list[Step1Match] = field(default_factory=list)
    paper_identified: dict[str, float] = field(default_factory=dict)
    paper_true: dict[str, float] | None = None
    contribution: dict[str, tuple[float, int]] = field(default_factory=dict)
    well: dict[str, bool] = field(default_factory=dict)
    rigid_truth: dict[str, float] | None = None
    p_true: np.ndarray | None = None
    identifiable: np.ndarray | None = None  #: bool per step-4 parameter
    sims: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    fit: dict[int, dict[str, Any]] | None = None
    cross: dict[int, dict[str, Any]] | None = None
    tvfb_true: dict[str, float] | None = None
    tvfb_identified: dict[str, float] | None = None
    unseen: list[UnseenJoint] = field(default_factory=list)


def plant_posture(fmu_dir: str | Path | None, q0: np.ndarray,
                  robot: dict[str, Any] | None = None) -> np.ndarray:
    """The plant's sagged link posture with all motors braked at q0 (for its linearisation)."""
    from ejcosim.identification.acquire import fmu_path
    from ejcosim.master.fmu import FMU

    with FMU(fmu_path(fmu_dir=fmu_dir)) as f:
        f.initialize(q0=list(q0), brake=[True] * 6, **(robot or {}))
        return np.asarray(f.get("theta_L"))


def true_frf(truth: PlantParameters, q: np.ndarray, joint: int, freq: np.ndarray) -> np.ndarray:
    """FRF u_j → θ̇_Mj of the damped, friction-free linearisation of the true plant (others braked)."""
    a, b = _reduced(truth, q, joint)
    c = np.zeros(len(a))
    c[1] = 1.0
    eye = np.eye(len(a))
    return np.array([c @ np.linalg.solve(2j * np.pi * f * eye - a, b) for f in freq])


def _reduced(truth: PlantParameters, q: np.ndarray, joint: int) -> tuple[np.ndarray, np.ndarray]:
    """The damped linearisation with only motor ``joint`` free: states [θ_Mj, θ̇_Mj, θ_L, θ̇_L]."""
    a, b = linear_plant(truth, q)
    keep = [joint - 1, 6 + joint - 1] + list(range(12, 24))
    return a[np.ix_(keep, keep)], b[keep, joint - 1]


def gear_mode(truth: PlantParameters, q: np.ndarray, joint: int) -> tuple[float, float, float]:
    """Joint ``joint``'s own gear mode with the other motors braked: the undamped mode holding the
    largest share of its strain energy in that gear (f_P, Hz), the anti-resonance nearest below it
    (f_Z, Hz), and the damping ratio of the damped linearisation's mode nearest f_P."""
    import scipy.linalg as sla

    from ejcosim.model.resonances import system_matrices

    j = joint - 1
    mm, kk = system_matrices(truth, q, (j,))
    w2, v = sla.eigh(kk, mm)
    share = truth.array("k_G")[j] * (v[0] - v[1 + j]) ** 2 / np.maximum(w2, 1e-12)
    share[0] = -1.0  # the quasi-rigid mode
    f_p = float(np.sqrt(w2[int(np.argmax(share))]) / (2 * np.pi))
    zeros = joint_frf(truth, q, joint).zeros
    f_z = max((z for z in zeros if z <= f_p), default=math.nan)
    a, _ = _reduced(truth, q, joint)
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    k = int(np.argmin(np.abs(np.abs(lam) - 2 * np.pi * f_p)))
    return float(f_z), f_p, float(-lam[k].real / abs(lam[k]))


def _unseen(res: Result, ev: Evaluation) -> None:
    """Evidence for every tested joint without an own anti-resonance (step 3's 'k_G given')."""
    from ejcosim.identification.frf import read_extrema
    from ejcosim.identification.initial import joint_frequencies

    jf = joint_frequencies(res.frfs, coupled=res.initial_paper.coupled)
    for j in sorted(res.frfs):
        if math.isfinite(jf.f_Z[j - 1]):
            continue
        r = res.frfs[j]
        sel = (r.freq >= 3.0) & (r.freq <= STEP1_BAND_HZ)
        f = r.freq[sel]
        fz, fp, dz, hp = read_extrema(f, r.frf[sel], prominence_db=0.0, f_min=3.0, f_max=STEP1_BAND_HZ)
        cands = list(zip(dz, fz)) + list(zip(hp, fp))
        prom, at = max(cands) if cands else (0.0, math.nan)
        u = UnseenJoint(j, float(prom), float(at))
        if ev.truth is not None:
            qj = ev.q_true_joint.get(j, ev.q_true)
            u.true_f_Z, u.true_f_P, u.true_zeta = gear_mode(ev.truth, qj, j)
            _, _, tdz, thp = read_extrema(f, true_frf(ev.truth, qj, j, f), prominence_db=0.0,
                                          f_min=3.0, f_max=STEP1_BAND_HZ)
            u.true_prominence_db = float(max(tdz + thp, default=0.0))
        ev.unseen.append(u)


def contribution(rr: rigid.RigidResult) -> dict[str, tuple[float, int]]:
    """Per rigid parameter: its largest torque share (RMS of column × value over the joint's RMS
    torque) and the joint (1-based) where it is largest."""
    s = rr.samples
    assert s is not None
    n = len(s.t)
    w = s.w.reshape(n, NJ, -1)
    tau_rms = np.sqrt(np.mean(s.tau**2, axis=0))
    out = {}
    for nm in rr.names:
        col = w[:, :, rigid.RIGID_NAMES.index(nm)] * rr.value[nm]
        c = np.sqrt(np.mean(col**2, axis=0)) / tau_rms
        out[nm] = (float(c.max()), int(np.argmax(c)) + 1)
    return out


def well_excited(rr: rigid.RigidResult) -> dict[str, bool]:
    """Step 2's classification (see :data:`WELL_EXCITED_STD`, :data:`WELL_EXCITED_CONTRIBUTION`)."""
    con = contribution(rr)
    return {
        nm: rr.rel_std(nm) <= WELL_EXCITED_STD and con[nm][0] >= WELL_EXCITED_CONTRIBUTION for nm in rr.names
    }


def simulate_steps(res: Result, params: PlantParameters,
                   compiled: bool | Path = True) -> dict[str, np.ndarray]:
    """The step-4 simulator's outputs (N × 12) for every step log with the set ``params``."""
    steps = {k: lg for k, lg in res.logs.items() if lg.kind == "step"}
    exps = elastic.experiments_from_logs(steps)
    setup = elastic.setup_from(params, next(iter(steps.values())))
    sim = sm.Simulator(compiled=compiled)
    c = setup.vector()
    p = elastic.p_vector(params)
    return {x.name: sim.run(x.th_m0, x.u[0], x.th_mr, p, c) for x in exps}


def _step1(res: Result, ev: Evaluation) -> None:
    from ejcosim.identification.initial import joint_frequencies

    if ev.truth is not None:
        for j, r in sorted(res.frfs.items()):
            tf = joint_frf(ev.truth, ev.q_true_joint.get(j, ev.q_true), j)
            ev.true_frfs[j] = tf
            for kind, found, tl in (("f_Z", r.f_Z, tf.f_Z), ("f_P", r.f_P, tf.f_P)):
                for t in (x for x in tl if x < STEP1_BAND_HZ):
                    f = nearest(found, t)
                    ok = math.isfinite(f) and abs(pct(f, t)) < STEP1_MATCH_PCT
                    dev = pct(f, t) if ok else math.nan
                    ev.step1.append(Step1Match(j, kind, t, f if ok else math.nan, dev))
        devs = [abs(m.deviation) for m in ev.step1 if math.isfinite(m.deviation)]
        ev.checks.step1_max_dev = max(devs) if devs else None
        ev.paper_true = paper_frequencies(ev.truth, ev.q_true)
    _unseen(res, ev)
    jf = joint_frequencies(res.frfs, coupled=res.initial_paper.coupled)
    ev.paper_identified = {"f_Z1": jf.f_Z[0], "f_P1": jf.f_P[0], "f_Z2": jf.f_Z[1], "f_P2": jf.f_P[1],
                           "f_Z3": jf.f_Z[2], "f_Z5": jf.f_Z[4]}


def _step2(res: Result, ev: Evaluation) -> None:
    rr = res.rigid
    ev.contribution = contribution(rr)
    ev.well = well_excited(rr)
    if ev.truth is None:
        return
    ev.rigid_truth = rigid.truth(ev.truth)
    inertial = [abs(pct(rr.value[nm], ev.rigid_truth[nm])) for nm in rigid.RIGID_NAMES
                if ev.well[nm] and not nm.startswith(("FV", "FS"))]
    friction = [abs(pct(rr.value[nm], ev.rigid_truth[nm])) for nm in rigid.RIGID_NAMES
                if nm.startswith(("FV", "FS"))]
    ev.checks.step2_well_max_err = max(inertial) if inertial else None
    ev.checks.step2_friction_max_err = max(friction) if friction else None


def _step4(res: Result, ev: Evaluation) -> None:
    r4 = res.elastic
    ev.identifiable = r4.rel_std <= IDENTIFIABLE_STD
    ev.checks.step4_min_eig = r4.min_eig
    if ev.truth is not None:
        ev.p_true = elastic.p_vector(ev.truth)
        errs = [abs(pct(r4.p[k], ev.p_true[k])) for k in range(sm.NP) if ev.identifiable[k]]
        ev.checks.step4_identifiable_max_err = max(errs) if errs else None
    ev.sims = {"step 3 (paper) start": simulate_steps(res, res.initial_paper.params),
               "identified": simulate_steps(res, r4.params)}


def _validation(res: Result, ev: Evaluation, say) -> None:
    cfg = res.config
    final = res.elastic.params
    say("evaluation: step responses on the FMUs")
    ev.fit = validate.step_match(final, fmu_dir=cfg.fmu_dir, robot=cfg.robot)
    ev.cross = validate.step_match(final, velocity=-cfg.step_velocity, q0=CROSS_POSTURE, fmu_dir=cfg.fmu_dir,
                                   robot=cfg.robot)
    ev.checks.step4_fit_rms = max(v["rel_rms"] for v in ev.fit.values())
    ev.checks.step4_cross_rms = max(v["rel_rms"] for v in ev.cross.values())
    say("evaluation: TVFB with the identified set")
    # the controller's model set to the true robot (the FMU's own defaults if it plays itself)
    true_model = fmu_values(ev.truth) if (cfg.robot and ev.truth is not None) else None
    ev.tvfb_true = validate.tvfb_reduction(true_model, fmu_dir=cfg.fmu_dir, robot=cfg.robot)
    ev.tvfb_identified = validate.tvfb_reduction(fmu_values(final), fmu_dir=cfg.fmu_dir,
                                                 robot=cfg.robot)
    ev.checks.tvfb_true_db = ev.tvfb_true["db_1"]
    ev.checks.tvfb_identified_db = ev.tvfb_identified["db_1"]


def evaluate(res: Result, truth: PlantParameters | None = None, run_validation: bool = True,
             progress=None) -> Evaluation:
    """Every comparison and acceptance figure of a run (see the module docstring). The FMU
    validation runs only with ``run_validation`` and when the FMU played the robot."""
    say = progress or (lambda s: None)
    cfg = res.config
    on_fmu = truth is not None and cfg.data is None
    sagged: dict[tuple[float, ...], np.ndarray] = {}

    def true_posture(q: np.ndarray) -> np.ndarray:
        """The plant's sagged posture at motor posture q (the motor posture itself with logged data)."""
        key = tuple(np.round(np.asarray(q, float), 9).tolist())
        if key not in sagged:
            sagged[key] = plant_posture(cfg.fmu_dir, q, cfg.robot) if on_fmu else np.asarray(q, float)
        return sagged[key]

    ev = Evaluation(Checks(), truth, true_posture(res.q_step1))
    ev.q_true_joint = {j: true_posture(res.q_step1 if r.q is None else r.q) for j, r in res.frfs.items()}
    say("evaluation: steps 1 and 2")
    _step1(res, ev)
    _step2(res, ev)
    say("evaluation: step 4 simulations")
    _step4(res, ev)
    if run_validation and cfg.data is None:
        _validation(res, ev, say)
    return ev
