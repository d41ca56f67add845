"""``ejcosim simulate``: the closed loop in one command, with the project's master or another tool.

- ``simulate [--stop-time T] [--set COMP.VAR=VALUE] …`` — the built-in closed loop (the built FMUs,
  :func:`ejcosim.system.paper.default_system`), CSV of the chosen outputs;
- ``simulate SSP_PATH [--ssv [COMP=]FILE.ssv] [--set …] [--clock …] [--tool …]`` — an ``.ssp``
  archive, an unpacked folder or an ``.ssd``; bindings first, then each ``--ssv`` (a supplier's set)
  in order, then each ``--set``; with the fmpy master, libcosim or Ecos. ``--fmu-dir fmus``
  supplies ``resources/*.fmu`` to a folder that has none (``ssp/CP.ssd``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from ejcosim.errors import UsageError
from ejcosim.formats.assignments import set_options
from ejcosim.names import EJR, MC

__all__ = ["add_arguments", "run"]

HELP = "run the closed loop (trajectory, controller, plant), fmpy master, libcosim or Ecos"


def add_arguments(s: argparse.ArgumentParser) -> None:
    """The options of ``simulate`` on its sub-parser ``s``."""
    from ejcosim.master import ALGORITHMS, CLOCKS, LOOPS

    s.add_argument("ssp", nargs="?", type=Path, default=None, metavar="SSP_PATH",
                   help="an .ssp archive, unpacked SSP folder or .ssd file to run (default: the built-in "
                        "closed loop)")
    s.add_argument("--stop-time", type=float, default=None,
                   help="simulated time (s, default 4, or the SSP's DefaultExperiment stopTime)")
    s.add_argument("--algorithm", choices=list(ALGORITHMS), default=ALGORITHMS[0])
    s.add_argument("--set", action="append", metavar="COMP.VAR=VALUE",
                   help="parameter before initialisation, e.g. MotionController.enable_TVFB=false")
    s.add_argument("--output", action="append", metavar="COMP.VAR", help="variable to record (repeatable)")
    s.add_argument("--csv", type=Path, default=Path("out/simulation.csv"), help="result file")
    s.add_argument("--fmu-dir", type=Path, default=None, help="folder of the .fmu files (default: fmus/)")
    s.add_argument("--fmi", choices=["2", "3"], default="2",
                   help="FMI version of the FMUs: 2 (FMU_DIR/*.fmu) or 3 (FMU_DIR/fmi3/*.fmu); the results "
                   "are bit-identical")
    s.add_argument("--progress", action="store_true", help="show a progress bar")
    s.add_argument("--monitor", action="store_true",
                   help="add the fourth component, TipMonitor (the measured tip: TipMonitor.p_tip_est ...)")
    s.add_argument("--loop", choices=list(LOOPS), default="auto",
                   help="the master's stepping loop: compiled C (built at first use), the Python loop, "
                   "or auto (compiled if a C compiler is found; the results are bit-identical)")
    s.add_argument("--ssv", action="append", metavar="[COMP=]FILE.ssv",
                   help="parameter set applied after the SSP's bindings, e.g. a supplier's "
                        "ElasticJointRobot=gear.ssv (repeatable; COMP may be a comma-separated list)")
    s.add_argument("--clock", choices=list(CLOCKS), default=CLOCKS[0],
                   help="master clock: t0 + k h (float), libcosim's integer nanoseconds (ns), or t += h "
                        "(accumulated, as Ecos)")
    s.add_argument("--tool", choices=["fmpy", "libcosim", "ecos"], default="fmpy",
                   help="run the SSP with the fmpy master (default), in libcosim (libcosimpy) or in Ecos "
                        "(ecospy; with --ssv/--set they run a temporary archive that binds the effective "
                        "values, one set per component)")


def run(a: argparse.Namespace) -> int:
    """Run ``simulate``: an SSP when a path or an SSP-only option (``--ssv``, ``--clock``,
    ``--tool``) is given, else the built-in closed loop."""
    if a.stop_time is not None and not a.stop_time > 0:
        raise UsageError(f"--stop-time {a.stop_time}: must be > 0 s")
    if a.ssp is not None or a.ssv or a.clock != "float" or a.tool != "fmpy":
        if a.fmi != "2":
            raise UsageError("--fmi applies to the built FMUs; an archive binds its own "
                             "(ssp/fmi3/*.ssp: the FMI 3.0 FMUs)")
        return _run_ssp(a)
    return _run_builtin(a)


def _run_builtin(a: argparse.Namespace) -> int:
    """Run the closed loop with the fmpy master and write the chosen outputs as CSV."""
    from ejcosim.master.execution import write_csv
    from ejcosim.system.paper import default_system

    params = set_options(a.set)
    outputs = a.output or [f"{EJR}.p_tip", f"{EJR}.theta_M", f"{MC}.u"]
    stop = a.stop_time if a.stop_time is not None else 4.0
    a.csv.parent.mkdir(parents=True, exist_ok=True)
    result = default_system(a.fmu_dir, a.algorithm, loop=a.loop, monitor=a.monitor, fmi=a.fmi).run(
        stop, params, outputs, progress=a.progress)
    path = write_csv(result, a.csv)
    print(f"wrote {path} ({len(result)} rows, {len(result.dtype.names) - 1} outputs)")
    return 0




def _sets_for(spec: str, components: list[str], models: dict) -> list[tuple[str, Path]]:
    from ejcosim.formats.ssv import SSPError, read_ssv

    comp, sep, file = spec.rpartition("=")
    path = Path(file)
    if sep:
        names = [c.strip() for c in comp.split(",") if c.strip()]
        for c in names:
            if c not in components:
                raise SSPError(f"--ssv {spec!r}: no component {c!r} (components: {', '.join(components)})")
        return [(c, path) for c in names]
    ps = read_ssv(path)
    fits = [c for c in components if all(p.name in models[c].variables for p in ps.parameters)]
    if len(fits) != 1:
        raise SSPError(f"--ssv {spec!r}: its names fit {' and '.join(fits) or 'no component'}; say which: "
                       f"--ssv COMP={file} (COMP may be a comma-separated list)")
    return [(fits[0], path)]


def _run_ssp(a: argparse.Namespace) -> int:
    """``simulate SSP_PATH``."""
    from ejcosim.formats.assignments import set_options
    from ejcosim.formats.ssp import read_ssp
    from ejcosim.formats.ssv import SSPError
    from ejcosim.master.check import check_ssp
    from ejcosim.master.execution import write_csv
    from ejcosim.master.loader import DEFAULT_OUTPUTS, run_ssp

    if a.ssp is None:
        raise UsageError("--ssv, --clock and --tool apply to an SSP run: give SSP_PATH (e.g. ssp/PTP.ssp)")
    # --fmu-dir: where resources/<id>.fmu are found when the SSP folder has none (e.g. ssp/CP.ssd
    # with the FMUs of `make fmus`); an archive always uses its own
    a.csv.parent.mkdir(parents=True, exist_ok=True)  # before the run: a folder that cannot be made fails now
    ssp = read_ssp(a.ssp, resource_dir=a.fmu_dir)
    models = check_ssp(ssp)
    comps = [c.name for c in ssp.ssd.components]
    ssv = [x for spec in (a.ssv or []) for x in _sets_for(spec, comps, models)]
    params = set_options(a.set)
    outputs = a.output or DEFAULT_OUTPUTS
    if a.tool in ("libcosim", "ecos"):
        from ejcosim.formats.ssp import write_ssp
        from ejcosim.formats.ssv import read_ssv
        from ejcosim.master.ecos import run_ecos
        from ejcosim.master.libcosim import run_libcosim
        from ejcosim.master.loader import with_parameters

        if a.algorithm != "gauss-seidel" or a.clock != "float" or a.loop != "auto":
            raise SSPError(f"--tool {a.tool} runs the SSP with its own Jacobi fixed-step algorithm and "
                           "clock: no --algorithm, --clock or --loop")
        tool = run_libcosim if a.tool == "libcosim" else run_ecos
        if ssv or params:  # the tool reads the archive itself: a temporary one with the values bound
            extra = [(c, str(p), read_ssv(p)) for c, p in ssv]
            with tempfile.TemporaryDirectory(prefix="ejcosim_run_") as tmp:
                path = write_ssp(with_parameters(ssp, extra, params), Path(tmp) / "run.ssp")
                result = tool(path, a.stop_time, outputs)
        else:
            result = tool(a.ssp, a.stop_time, outputs)
        a.algorithm = a.tool
    else:
        result = run_ssp(ssp, a.stop_time, ssv=ssv, parameters=params, outputs=outputs,
                         algorithm=a.algorithm, clock=a.clock, progress=a.progress, loop=a.loop)
    path = write_csv(result, a.csv)
    applied = "".join(f", {c} <- {p}" for c, p in ssv)
    print(f"ran {a.ssp} ({a.algorithm}{applied}) to t = {result['time'][-1]:g} s; wrote {path} "
          f"({len(result)} rows, {len(result.dtype.names) - 1} outputs)")
    return 0
