"""``python -m ejcosim identify …``: the identification pipeline from the command line.

Wiring (in ``ejcosim/cli.py``)::

    from .identification import cli as identify_cli
    identify_cli.add_arguments(sub.add_parser("identify", help=identify_cli.HELP))
    ...
    if a.command == "identify":
        return identify_cli.run(a)

Examples::

    python -m ejcosim identify                        # the FMU as the robot, full pipeline + report
    python -m ejcosim identify --acquire-only --out out/id_logs   # only log the experiments (CSV)
    python -m ejcosim identify --data out/id_logs/logs --truth ssp/parameters/TV800_nominal.ssv
    python -m ejcosim identify --quick                # smaller experiments (a minute)
    python -m ejcosim perturb-robot --seed 3 --out out/robot3.ssv
    python -m ejcosim identify --robot out/robot3.ssv # the plant FMU plays that robot

:func:`bench` runs the full pipeline once and returns (and prints) the wall time of each step.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from ejcosim import paths
from ejcosim.errors import UsageError
from ejcosim.identification.blas import one_blas_thread

HELP = "identify the robot's parameters from motor-side data (the paper's four steps)"


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``identify`` options to a (sub)parser; returns it."""
    p.description = (
        HELP + ": step 1 resonances (PRBS, ARX), step 2 rigid model (excitation, LS), "
        "step 3 initial elastic parameters, step 4 nonlinear least squares on velocity steps."
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("out/identification"),
        help="output folder: identified .ssv, report.md, figures (default: out/identification)",
    )
    p.add_argument(
        "--data",
        type=Path,
        default=None,
        help="identify from logged CSV files in this folder instead of running the FMU",
    )
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the built FMUs (default: $EJCOSIM_FMU_DIR, else the checkout's fmus/)")
    p.add_argument(
        "--robot",
        type=Path,
        default=None,
        help="parameter set (.ssv) of the robot the plant FMU plays (a supplier's variant, a perturbed "
        "robot); the controller FMU stays as it is. Default truth of the report",
    )
    p.add_argument(
        "--drive",
        type=Path,
        default=None,
        help="parameter set (.ssv) whose n_G and e are the drive's data sheet (default: the logs' own, else "
        "the paper's Table 2)",
    )
    p.add_argument(
        "--acquire-only",
        action="store_true",
        help="run the experiments on the FMU and write their logs (CSV) to OUT/logs, nothing else",
    )
    p.add_argument("--save-logs", action="store_true", help="also write the experiment logs to OUT/logs")
    p.add_argument(
        "--truth",
        type=Path,
        default=None,
        help="reference parameter set (.ssv) for the report's error columns (default with the FMU: "
        "its own nominal set; with --data: none)",
    )
    p.add_argument(
        "--no-validate",
        action="store_true",
        help="skip the FMU validation runs (step responses, TVFB with the identified set)",
    )
    p.add_argument(
        "--encoder-counts", type=int, default=None, help="encoder counts per motor revolution (0: ideal)"
    )
    p.add_argument(
        "--noise-std", type=float, default=None, help="white noise on the logged motor angles (rad)"
    )
    p.add_argument(
        "--seed", type=int, default=1, help="seed of the PRBS, the noise and the excitation design"
    )
    p.add_argument("--workers", type=int, default=2, help="processes for step 4 (default 2)")
    p.add_argument(
        "--no-compile",
        action="store_true",
        help="step 4 in CasADi's virtual machine instead of compiled C (slower, no compiler needed)",
    )
    p.add_argument("--max-iter", type=int, default=30, help="step 4 iterations at most (default 30)")
    p.add_argument(
        "--prior",
        type=float,
        default=1.0,
        help="step 4: sigma of the weak prior on log(p / p_start) (default 1: a factor e)",
    )
    p.add_argument(
        "--quick", action="store_true", help="smaller experiments (for a quick look; not the acceptance runs)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    return p


def quick_config(cfg):
    """Smaller experiments: four joints in step 1, fewer records and periods, three steps (the
    excitation design as the full settings: on one BLAS thread it takes seconds)."""
    return replace(
        cfg,
        step1_joints=(1, 2, 3, 5),
        prbs_segments=2,
        exc_periods=3,
        step_joints=(1, 2, 3),
        step_after=0.15,
        max_iter=10,
    )


def config_from(a: argparse.Namespace):
    from ejcosim.identification.acquire import Sensor
    from ejcosim.identification.pipeline import Config

    if a.encoder_counts is not None and a.encoder_counts < 0:
        raise UsageError(f"--encoder-counts {a.encoder_counts}: expected >= 0 (0: no quantisation)")
    if a.noise_std is not None and not a.noise_std >= 0:
        raise UsageError(f"--noise-std {a.noise_std}: expected >= 0 rad")
    s = Sensor()
    sensor = Sensor(
        s.encoder_counts if a.encoder_counts is None else a.encoder_counts,
        s.noise_std if a.noise_std is None else a.noise_std,
        a.seed,
    )
    from ejcosim.identification.acquire import Drive
    from ejcosim.model.paramsets import fmu_values, read_ssv

    robot = getattr(a, "robot", None)
    drive = getattr(a, "drive", None)
    cfg = Config(
        fmu_dir=a.fmu_dir,
        data=a.data,
        robot=fmu_values(read_ssv(robot)) if robot else None,
        robot_label=f"`{robot}`" if robot else "",
        drive=Drive.from_ssv(drive) if drive else None,
        sensor=sensor,
        seed=a.seed,
        workers=a.workers,
        compiled=not a.no_compile,
        max_iter=a.max_iter,
        prior=a.prior,
    )
    return quick_config(cfg) if a.quick else cfg


def _progress(quiet: bool):
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        if not quiet:
            print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)

    return say


@one_blas_thread
def run(a: argparse.Namespace) -> int:
    """Run the command; returns the exit status. On one BLAS thread: the figures must not depend
    on the machine's thread count, and on a shared 2-core machine the threads only contend (step 4
    has its own worker processes)."""
    say = _progress(a.quiet)
    from ejcosim.identification import pipeline, report
    from ejcosim.model.paramsets import read_ssv

    cfg = config_from(a)
    a.out.mkdir(parents=True, exist_ok=True)  # before the run: a folder that cannot be made fails now
    if a.acquire_only:
        if a.data is not None:
            raise UsageError("--acquire-only runs the FMU; it takes no --data")
        logs, _ = pipeline.acquire_logs(cfg, say)
        written = pipeline.save_logs(logs, a.out / "logs")
        print(f"wrote {len(written)} logs to {a.out / 'logs'}")
        return 0
    res = pipeline.run(cfg, say)
    if a.save_logs:
        pipeline.save_logs(res.logs, a.out / "logs")
    truth_path = a.truth or a.robot or (
        paths.parameter_set("TV800_nominal") if a.data is None else None
    )
    truth = read_ssv(truth_path) if truth_path else None
    chk = report.write_report(res, a.out, truth=truth, run_validation=not a.no_validate, progress=say)
    tm = res.timings
    print(f"\nidentified set: {a.out / 'TV800_identified.ssv'}; report: {a.out / 'report.md'}")
    print(
        f"wall time: step 1 {tm['step1']:.2f} s, step 2 {tm['step2']:.2f} s, step 3 {tm['step3']:.2f} s, "
        f"step 4 {tm['step4']:.2f} s; total {tm['total']:.1f} s (experiments included)"
    )
    if truth is not None:
        lines = []
        if chk.step1_max_dev is not None:
            lines.append(f"step 1: largest resonance deviation {chk.step1_max_dev:.2f} % (<= 3 %)")
        if chk.step2_well_max_err is not None:
            lines.append(
                f"step 2: well-excited base parameters {chk.step2_well_max_err:.2f} %, friction "
                f"{chk.step2_friction_max_err:.2f} % (<= 5 %)"
            )
        if chk.step4_identifiable_max_err is not None:
            lines.append(
                f"step 4: identifiable parameters {chk.step4_identifiable_max_err:.2f} % (<= 10 %), "
                f"smallest eig of M_L {chk.step4_min_eig:.3g} kg m^2 (> 0)"
            )
        if chk.step4_fit_rms is not None:
            lines.append(
                f"step 4: step responses {100 * chk.step4_fit_rms:.3f} % (fit), "
                f"{100 * chk.step4_cross_rms:.3f} % (validation) RMS of theta_M' (<= 2 %)"
            )
        if chk.tvfb_true_db is not None:
            lines.append(
                f"TVFB: {chk.tvfb_identified_db:+.2f} dB with the identified set, {chk.tvfb_true_db:+.2f} dB "
                f"with the true one (within 1 dB)"
            )
        print("\n".join(lines))
    return 0




def main(argv: list[str] | None = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="python -m ejcosim.cli.identification"))
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
