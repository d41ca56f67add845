"""The identification pipeline: the paper's four steps on the FMU "real robot" or on logged data.

:func:`run` acquires (or reads) the logs, runs

1. step 1 — :mod:`.frf` on every PRBS log;
2. step 2 — :mod:`.excitation` (design, FMU only) and :mod:`.rigid` (pass a: as the paper);
3. step 3 — :mod:`.initial` (the paper's two-inertia formulas) and its frequency refinement;
   then step 2 again with the gear-deflection correction from step 3's k_G (pass b) and step 3
   once more on it;
4. step 4 — :mod:`.elastic` on the velocity-step logs;

and returns a :class:`Result` with every intermediate product and the wall time of each step
(acquisition — the simulated robot's run time — and identification separately). The simulator's
C code for step 4 is compiled in a background thread while steps 1–3 run (once per machine: it is
cached). :mod:`.report` turns a Result into files.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.identification import acquire, elastic, excitation, frf, initial, rigid
from ejcosim.identification import simulator as sm
from ejcosim.identification.blas import one_blas_thread
from ejcosim.identification.data import IdentificationError, Log, read_logs, write_logs
from ejcosim.model.consistency import Consistency
from ejcosim.model.resonances import ID_POSTURE


@dataclass
class Config:
    """Settings of a run (defaults: the full pipeline of the report)."""

    fmu_dir: Path | None = None  #: folder of the built FMUs (default: ejcosim.paths.fmu_dir)
    data: Path | None = None  #: a folder of logs (CSV) to identify from instead of the FMU
    #: the robot the plant FMU plays: its parameter values (e.g. of a .ssv); None: the FMU's own
    robot: dict[str, Any] | None = None
    robot_label: str = ""  #: how the report names that robot (e.g. its .ssv)
    #: the drive's data sheet (n_G, e); None: the logs' own, else the paper's Table 2
    drive: acquire.Drive | None = None
    cache_design: bool = True  #: keep the excitation design (deterministic per settings) in the cache
    sensor: acquire.Sensor = field(default_factory=acquire.Sensor)
    seed: int = 1
    # step 1
    step1_joints: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    prbs_duration: float = 4.0
    prbs_segments: int = 4
    arx_order: int = 60
    arx_decimate: int = 4
    # step 2
    exc_f0: float = 0.25
    exc_periods: int = 6
    exc_ramp: float = 2.0
    exc_starts: int = 1
    exc_maxiter: int = 100
    rigid_cutoff: float = 5.0
    #: step 2 leaves out joint i's equation where |q̇_i| < v_min max|q̇_i| (stiction at the reversals);
    #: 0.25 rather than 0.1: friction 0.4-1.3 % instead of 1.5-4.6 % on nominal and seeds 1, 3, 5
    v_min: float = 0.25
    deflection: bool = True  #: step 2 pass b (gear-deflection correction)
    # step 3
    refine: bool = True  #: frequency refinement of step 3 (start of step 4)
    # step 4
    step_joints: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    step_velocity: float = 50.0
    step_duration: float = 0.3
    step_after: float = 0.25
    workers: int = 2
    compiled: bool = True
    max_iter: int = 30
    decimate: int = 4
    prior: float = 1.0  #: σ of the weak prior on log(p / p_start) in step 4


@dataclass
class Result:
    """Everything a run produced (see the module docstring)."""

    config: Config
    logs: dict[str, Log]
    frfs: dict[int, frf.FRFResult]
    design: excitation.Design | None
    rigid_a: rigid.RigidResult  #: step 2 as the paper (no deflection correction), 52 parameters
    rigid_a37: rigid.RigidResult  #: the same with the paper's 37 (no products of inertia)
    rigid: rigid.RigidResult  #: step 2's final (pass b if enabled), 52 parameters
    rigid37: rigid.RigidResult  #: pass b with the paper's 37
    initial_paper: initial.InitialResult  #: step 3, the paper's formulas, on the final step 2
    refinement: initial.Refinement | None  #: step 3's frequency refinement
    start: Any  #: the set step 4 starts from (PlantParameters)
    elastic: elastic.ElasticResult
    timings: dict[str, float]
    q_step1: np.ndarray


def _say(progress: Callable[[str], None] | None) -> Callable[[str], None]:
    return progress or (lambda s: None)


def _design(cfg: Config) -> excitation.Design:
    return excitation.design_excitation(
        ID_POSTURE, cfg.exc_f0, cfg.exc_ramp, starts=cfg.exc_starts, maxiter=cfg.exc_maxiter, seed=cfg.seed
    )


def design_cached(cfg: Config) -> excitation.Design:
    """The excitation design of these settings: deterministic per settings and seed, so it is
    computed once and kept in :func:`ejcosim.paths.cache_dir` (keyed by the settings and the
    source of the design and of the robot model)."""
    import hashlib
    import json

    from ejcosim import paths
    from ejcosim.model import symbolic

    h = hashlib.sha256()
    for f in (Path(excitation.__file__), Path(symbolic.__file__)):
        h.update(f.read_bytes())
    h.update(json.dumps([cfg.exc_f0, cfg.exc_ramp, cfg.exc_starts, cfg.exc_maxiter, cfg.seed,
                         ID_POSTURE.tolist(), np.__version__]).encode())
    path = paths.cache_dir() / f"excitation_{h.hexdigest()[:16]}.json"
    if path.is_file():
        d = json.loads(path.read_text())
        return excitation.Design(np.array(d["a"]), np.array(d["b"]), d["f0"], d["ramp"], np.array(d["q0"]),
                                 d["cond"], d["cond_start"], d["seconds"], d["iterations"])
    des = _design(cfg)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"a": des.a.tolist(), "b": des.b.tolist(), "f0": des.f0, "ramp": des.ramp,
                               "q0": np.asarray(des.q0).tolist(), "cond": des.cond,
                               "cond_start": des.cond_start, "seconds": des.seconds,
                               "iterations": des.iterations}))
    tmp.replace(path)
    return des


@one_blas_thread
def acquire_logs(
    cfg: Config, progress: Callable[[str], None] | None = None, timings: dict[str, float] | None = None
) -> tuple[dict[str, Log], excitation.Design]:
    """Run every experiment on the FMU (the excitation design included), on one BLAS thread;
    returns the logs."""
    say = _say(progress)
    tm = timings if timings is not None else {}
    drive = cfg.drive or acquire.Drive.paper()
    logs: dict[str, Log] = {}
    t = time.perf_counter()
    for j in cfg.step1_joints:
        say(f"step 1: PRBS on joint {j} ({cfg.prbs_segments} x {cfg.prbs_duration:g} s, other motors braked)")
        logs[f"prbs_joint{j}"] = acquire.prbs_experiment(
            j, cfg.prbs_duration, cfg.prbs_segments, sensor=cfg.sensor, seed=cfg.seed, fmu_dir=cfg.fmu_dir,
            plant=cfg.robot, drive=drive,
        )
    tm["step1_acquire"] = time.perf_counter() - t
    t = time.perf_counter()
    say("step 2: designing the excitation (Fourier coefficients, condition number)")
    design = design_cached(cfg) if cfg.cache_design else _design(cfg)
    tm["step2_design"] = time.perf_counter() - t
    say(
        f"  cond {design.cond_start:.1f} -> {design.cond:.1f} in {design.iterations} iterations, "
        f"{design.seconds:.1f} s"
    )
    t = time.perf_counter()
    say(
        f"step 2: excitation run ({cfg.exc_ramp:g} s fade-in + {cfg.exc_periods} x "
        f"{1 / cfg.exc_f0:g} s, servos)"
    )
    logs["excitation"] = acquire.excitation_experiment(
        design.a,
        design.b,
        design.f0,
        cfg.exc_periods,
        design.q0,
        design.ramp,
        cfg.sensor,
        fmu_dir=cfg.fmu_dir,
        plant=cfg.robot,
        drive=drive,
    )
    tm["step2_acquire"] = time.perf_counter() - t
    t = time.perf_counter()
    for j in cfg.step_joints:
        say(
            f"step 4: motor-velocity step on joint {j} ({cfg.step_velocity:g} rad/s for "
            f"{cfg.step_duration:g} s)"
        )
        logs[f"step_joint{j}"] = acquire.step_experiment(
            j,
            cfg.step_velocity,
            cfg.step_duration,
            after=cfg.step_after,
            sensor=cfg.sensor,
            fmu_dir=cfg.fmu_dir,
            plant=cfg.robot,
            drive=drive,
        )
    tm["step4_acquire"] = time.perf_counter() - t
    return logs, design


def _consistent(init: initial.InitialResult, qs: list[np.ndarray], say: Callable[[str], None],
                margin: float = 2e-4) -> initial.InitialResult:
    """Step 3's set with M_L positive definite at every step-1 posture ``qs`` (rad), which the
    frequency refinement's linearisation needs: if step 2's link model is indefinite there (a poorly
    excited ZZ term, e.g. ZZR4 beside IA4), the ZZ terms it needs are raised, each by the least
    amount (:func:`.elastic.raise_zz`, over the workspace postures)."""
    from dataclasses import replace as dc_replace

    from ejcosim.model.linear import link_matrices

    p = init.params
    if all(np.linalg.eigvalsh(link_matrices(p.pi_vector(), q)[0])[0] > 0 for q in qs):
        return init
    cons = Consistency()
    pv, lam = elastic.raise_zz(p.pi_vector(), elastic.p_vector(p), cons, margin)
    say(f"step 3: M_L of step 2's link model not positive definite at a step-1 posture: ZZ terms raised "
        f"where M_L needs it (smallest eigenvalue over the workspace {lam:.3g} kg m²)")
    return dc_replace(init, params=elastic.with_p(p, pv, p.name, p.description))


#: Step 2's pass b is kept only if its relative torque residual is at most this times pass a's
#: (the correction needs step 3's first k_G, m_M; a wrong one makes the fit worse, not better).
PASS_B_MAX_RESIDUAL = 1.5


def _relative_residual(rr: rigid.RigidResult) -> float:
    """RMS over the joints of each joint's residual RMS over its torque RMS (1)."""
    return float(np.sqrt(np.mean((rr.residual_rms / rr.tau_rms) ** 2)))


def _steps_2_3(cfg: Config, exc: Log, frfs: dict, drive: acquire.Drive, q1: np.ndarray,
               say: Callable[[str], None], tm: dict[str, float]) -> tuple:
    """Step 2 pass a, step 3, step 2 pass b (gear-deflection correction), step 3 again; returns
    (rigid_a, rigid_a37, rigid_b, rigid_b37, init_b, ref_b, start)."""
    n_g, e = np.asarray(drive.n_G, float), np.asarray(drive.e, float)
    t = time.perf_counter()
    samples_a = rigid.process(exc, cutoff=cfg.rigid_cutoff)
    rigid_a = rigid.identify_rigid(samples_a, rigid.RIGID_NAMES, v_min=cfg.v_min)
    rigid_a37 = rigid.identify_rigid(samples_a, rigid.PAPER_NAMES, v_min=cfg.v_min, crosscheck=False)
    tm["step2"] = time.perf_counter() - t
    say(
        f"step 2: {rigid_a.n_samples} samples at 25 ms, cond {rigid_a.cond:.1f} (52 parameters), "
        f"{rigid_a37.cond:.1f} (37); CasADi vs pinocchio regressor {rigid_a.crosscheck:.1e}"
    )
    t = time.perf_counter()
    k_drive = np.asarray(drive.k_G)
    qs = [q1] + [r.q for r in frfs.values() if r.q is not None]  # every joint's test posture
    init_a = _consistent(initial.initial_parameters(frfs, rigid_a, n_g, e, q1, k_drive), qs, say)
    ref_a = initial.refine_frequencies(init_a, frfs, q1) if cfg.refine else None
    tm["step3"] = time.perf_counter() - t
    rigid_b, rigid_b37 = rigid_a, rigid_a37
    if cfg.deflection:
        t = time.perf_counter()
        src = ref_a.params if ref_a else init_a.params
        d = rigid.Deflection(
            src.array("k_G"), src.array("m_M") / n_g**2, src.array("d_M") / n_g**2, src.array("f_M") / n_g
        )
        samples_b = rigid.process(exc, cutoff=cfg.rigid_cutoff, deflection=d)
        rigid_b = rigid.identify_rigid(samples_b, rigid.RIGID_NAMES, v_min=cfg.v_min)
        fit_a, fit_b = _relative_residual(rigid_a), _relative_residual(rigid_b)
        if fit_b <= PASS_B_MAX_RESIDUAL * fit_a:
            rigid_b37 = rigid.identify_rigid(samples_b, rigid.PAPER_NAMES, v_min=cfg.v_min, crosscheck=False)
            say("step 2: pass b with the gear-deflection correction from step 3's k_G")
        else:  # step 3's first k_G, m_M made the correction worse than none: keep pass a
            say(f"step 2: pass b (gear-deflection correction) fits worse than pass a (relative torque "
                f"residual {fit_b:.3g} against {fit_a:.3g}): pass a kept")
            rigid_b = rigid_a
        tm["step2"] += time.perf_counter() - t
    t = time.perf_counter()
    k_drive = np.asarray(drive.k_G)
    init_b = _consistent(initial.initial_parameters(frfs, rigid_b, n_g, e, q1, k_drive), qs, say)
    ref_b = initial.refine_frequencies(init_b, frfs, q1) if cfg.refine else None
    tm["step3"] += time.perf_counter() - t
    start = ref_b.params if ref_b else init_b.params

    return rigid_a, rigid_a37, rigid_b, rigid_b37, init_b, ref_b, start


@one_blas_thread
def run(
    cfg: Config | None = None,
    progress: Callable[[str], None] | None = None,
    logs: dict[str, Log] | None = None,
) -> Result:
    """The whole pipeline (see the module docstring), on one BLAS thread (so that the figures do
    not depend on the machine's thread count; step 4 has its own worker processes)."""
    cfg = cfg or Config()
    say = _say(progress)
    tm: dict[str, float] = {}
    t_all = time.perf_counter()
    lib: dict[str, Any] = {}
    thread = None
    if cfg.compiled:

        def build() -> None:
            try:
                lib["path"] = sm.compiled_library(progress=say)
            except Exception as e:  # noqa: BLE001 - reported, step 4 falls back to the VM
                lib["error"] = e

        thread = threading.Thread(target=build, daemon=True)
        thread.start()
    design = None
    if logs is None:
        if cfg.data is not None:
            say(f"reading the logs in {cfg.data}")
            logs = read_logs(cfg.data)
        else:
            logs, design = acquire_logs(cfg, progress, tm)
    prbs = {int(lg.meta["joint"]): lg for lg in logs.values() if lg.kind == "prbs"}
    exc = [lg for lg in logs.values() if lg.kind == "excitation"]
    steps = {k: lg for k, lg in logs.items() if lg.kind == "step"}
    if not prbs or not exc or not steps:
        raise IdentificationError(
            "the logs must include PRBS (step 1), excitation (step 2) and velocity-step (step 4) "
            f"experiments; got kinds {sorted({lg.kind for lg in logs.values()})}"
        )
    any_log = prbs[min(prbs)]  # the lowest tested joint: the paper's posture
    drive = cfg.drive or acquire.Drive.from_values(any_log.meta, "step-1 log")
    q1 = np.asarray(any_log.meta.get("q0", ID_POSTURE), float)

    # ---- step 1
    t = time.perf_counter()
    frfs = {
        j: frf.identify_frf(lg, order=cfg.arx_order, decimate=cfg.arx_decimate)
        for j, lg in sorted(prbs.items())
    }
    tm["step1"] = time.perf_counter() - t
    for j, r in frfs.items():
        say(
            f"step 1: joint {j}: f_Z = {[round(f, 2) for f in r.f_Z]} Hz, f_P = "
            f"{[round(f, 2) for f in r.f_P]} Hz"
        )

    # ---- step 2 pass a, step 3, step 2 pass b, step 3
    rigid_a, rigid_a37, rigid_b, rigid_b37, init_b, ref_b, start = _steps_2_3(
        cfg, exc[0], frfs, drive, q1, say, tm
    )

    # ---- step 4
    t = time.perf_counter()
    compiled: bool | Path = False
    if thread is not None:
        if thread.is_alive():
            say("step 4: waiting for the simulator's compilation")
        thread.join()
        if "path" in lib:
            compiled = lib["path"]
        else:
            say(f"step 4: compilation failed ({lib.get('error')}); using CasADi's virtual machine")
    tm["step4_compile_wait"] = time.perf_counter() - t
    exps = elastic.experiments_from_logs(steps)
    setup = elastic.setup_from(start, next(iter(steps.values())))
    say(
        f"step 4: nonlinear least squares of the 42 parameters on {len(exps)} step responses "
        f"({sum(len(x.th_mr) for x in exps)} samples), {cfg.workers} worker(s)"
    )
    t = time.perf_counter()
    res4 = elastic.fit(
        exps,
        start,
        setup,
        compiled=compiled,
        workers=cfg.workers,
        decimate=cfg.decimate,
        max_iter=cfg.max_iter,
        prior=cfg.prior,
        progress=say,
        name="TV800_identified",
    )
    tm["step4"] = time.perf_counter() - t
    tm["total"] = time.perf_counter() - t_all
    return Result(
        cfg, logs, frfs, design, rigid_a, rigid_a37, rigid_b, rigid_b37, init_b, ref_b, start, res4, tm, q1
    )


def save_logs(logs: dict[str, Log], folder: Path) -> list[Path]:
    """Write the logs as CSV (the input format of ``identify --data``)."""
    return write_logs(logs, folder)
