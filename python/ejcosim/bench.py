"""Benchmarks (``make bench``): prints the measured figures, asserts nothing.

- each FMU's cost per 0.25 ms communication step, by direct ctypes calls of fmi2DoStep (and,
  where outputs are computed on demand, fmi2GetReal of them); the ctypes call overhead, measured
  on fmi2GetRealStatus, is printed and subtracted; best of 3;
- the wall time and real-time factor of a 10 s open-loop plant run through fmpy;
- the wall time and real-time factor of the 10 s closed-loop PTP run under the fmpy master, and
  the share of it spent in the master itself (the loop's time less the FMUs' own costs).
"""

from __future__ import annotations

import ctypes
import sys
import time
from pathlib import Path

import numpy as np

from .fmu import FMU

ROOT = Path(__file__).resolve().parents[2]
H = 0.00025


def _best(fn, repeat: int = 5) -> float:
    """Best wall time of ``repeat`` calls of fn (s)."""
    return min(_timed(fn) for _ in range(repeat))


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def plant_step_cost(path: Path, n: int = 20000) -> dict[str, float]:
    """µs per fmi2DoStep of the plant (default sub-steps) with a moving arm: the gravity-hold
    current plus a 2 Hz sine on joint 1, set before each step; net of the two calls' overhead."""
    with FMU(path) as f:
        f.initialize()
        hold = f.get("n_G") * f.get("tau_G") / f.get("e")
        lib, comp = f.slave.dll, ctypes.c_void_p(f.slave.component)
        step = type(lib.fmi2DoStep)(("fmi2DoStep", lib))
        setr = type(lib.fmi2SetReal)(("fmi2SetReal", lib))
        status = type(lib.fmi2GetReal)(("fmi2GetRealStatus", lib))
        vr = (ctypes.c_uint * 6)(*f.vrs("u"))
        u = (ctypes.c_double * 6)(*hold)
        six = ctypes.c_size_t(6)
        ct, ch, one, out = ctypes.c_double(0.0), ctypes.c_double(H), ctypes.c_int(1), ctypes.c_double()
        k0 = [0]

        def steps() -> None:
            k = k0[0]
            for i in range(n):
                t = (k + i) * H
                u[0] = hold[0] + 0.3 * np.sin(2 * np.pi * 2 * t)
                setr(comp, vr, six, u)
                ct.value = t
                if step(comp, ct, ch, one) != 0:
                    raise RuntimeError(f"fmi2DoStep failed: {f.messages[-1:]}")
            k0[0] = k + n

        def calls() -> None:
            for i in range(n):
                u[0] = hold[0] + 0.3 * np.sin(2 * np.pi * 2 * i * H)
                status(comp, 2, ctypes.byref(out))
                status(comp, 2, ctypes.byref(out))

        t_step = _best(steps, 5) / n
        t_call = _best(calls, 5) / n
        return {"gross_us": t_step * 1e6, "overhead_us": t_call * 1e6,
                "net_us": (t_step - t_call) * 1e6, "n_substeps": f.get("n_substeps")}


def _step_cost(path: Path, values: dict, outputs: bool, n: int = 20000) -> float:
    """Net µs per fmi2DoStep (plus one fmi2GetReal of all Real outputs if ``outputs``)."""
    with FMU(path) as f:
        f.initialize(**values)
        lib, comp = f.slave.dll, ctypes.c_void_p(f.slave.component)
        step = type(lib.fmi2DoStep)(("fmi2DoStep", lib))
        get = type(lib.fmi2GetReal)(("fmi2GetReal", lib))
        status = type(lib.fmi2GetReal)(("fmi2GetRealStatus", lib))
        outs = [v.vr for v in f.variables.values() if v.causality == "output" and v.type == "Real"]
        vr = (ctypes.c_uint * len(outs))(*outs)
        val = (ctypes.c_double * len(outs))()
        nout = ctypes.c_size_t(len(outs))
        ct, ch, one, out = ctypes.c_double(0.0), ctypes.c_double(H), ctypes.c_int(1), ctypes.c_double()
        k0 = [0]

        def steps() -> None:
            k = k0[0]
            for i in range(n):
                ct.value = (k + i) * H
                if step(comp, ct, ch, one) != 0:
                    raise RuntimeError(f"{path.name}: fmi2DoStep failed: {f.messages[-1:]}")
                if outputs:
                    get(comp, vr, nout, val)
            k0[0] = k + n

        def calls() -> None:
            for _ in range(n):
                status(comp, 2, ctypes.byref(out))

        t_step, t_call = _best(steps, 5) / n, _best(calls, 5) / n
        return (t_step - t_call * (2 if outputs else 1)) * 1e6


def instructions_per_step(model: str, parameters: tuple[str, ...] = ()) -> float | None:
    """Machine instructions per 0.25 ms step of an FMU (valgrind callgrind: deterministic, unlike
    wall time on a shared machine), from tests/c/bench_step.c linked with the FMU's sources and
    the Makefile's flags; ``parameters``: scalar "NAME=VALUE" settings before initialisation;
    None if gcc or valgrind is missing."""
    import re
    import shutil
    import subprocess
    import tempfile

    import fmpy

    if not (shutil.which("gcc") and shutil.which("valgrind")):
        return None
    src = ROOT / "fmu_src"
    files = [*sorted((src / "common").glob("*.c")), *sorted((src / "robot_model").glob("*.c")),
             *sorted((src / model).glob("*.c"))]
    files = [f for f in files if f.name != "gen_model_description.c"]
    flags = re.search(r"^CFLAGS_FMU := (.*)$", (ROOT / "Makefile").read_text(), re.M)
    cflags = [f for f in (flags.group(1).split() if flags else ["-O2"]) if not f.startswith(("$", "-W"))]
    with tempfile.TemporaryDirectory() as d:
        exe = Path(d) / "bench_step"
        inc = [f"-I{Path(fmpy.__file__).parent / 'c-code'}", f"-I{src / 'common'}",
               f"-I{src / 'robot_model'}", f"-I{src / model}", f"-I{ROOT / 'build' / model}"]
        opts = [f for f in cflags if f not in ("-fPIC", "-fvisibility=hidden")]
        subprocess.run(["gcc", *opts, *inc, "-o", str(exe), str(ROOT / "tests" / "c" / "bench_step.c"),
                        *map(str, files), "-lm"], check=True)
        counts = []
        for n in (2000, 4000):
            out = Path(d) / f"cg.{n}"
            subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), str(n),
                            *parameters],
                           check=True, capture_output=True)
            total = re.search(r"^summary: (\d+)", out.read_text(), re.M)
            counts.append(int(total.group(1)) if total else 0)
    return (counts[1] - counts[0]) / 2000


def closed_loop_run(stop: float = 10.0) -> dict[str, float]:
    """Best of 3 of the closed-loop PTP run (default parameters) under the fmpy master."""
    from .master import default_system

    best = None
    for _ in range(3):
        m = default_system()
        m.run(stop, {}, ["ElasticJointRobot.p_tip", "MotionController.u"])
        if best is None or m.timing["loop_s"] < best["loop_s"]:
            best = dict(m.timing)
    assert best is not None
    return best


def open_loop_run(path: Path, stop: float = 10.0) -> dict[str, float]:
    """Wall time (s) and real-time factor of a ``stop`` s open-loop run through fmpy."""
    n = int(round(stop / H))
    with FMU(path) as f:
        f.initialize()
        hold = f.get("n_G") * f.get("tau_G") / f.get("e")
        vr_u = f.vrs("u")
        vr_y = f.vrs("theta_M")
        slave = f.slave
        u = list(hold)
        t = time.perf_counter()
        for k in range(n):
            u[0] = hold[0] + 0.3 * np.sin(2 * np.pi * 2 * k * H)
            slave.setReal(vr_u, u)
            slave.doStep(k * H, H)
            slave.getReal(vr_y)
        wall = time.perf_counter() - t
    return {"wall_s": wall, "rtf": stop / wall}


def main() -> int:
    """Run the benchmarks and print their figures."""
    fmus = ROOT / "fmus"
    plant = fmus / "ElasticJointRobot.fmu"
    c = plant_step_cost(plant)
    print(f"ElasticJointRobot: {c['net_us']:.2f} µs per 0.25 ms step at n_substeps = {c['n_substeps']} "
          f"(gross {c['gross_us']:.2f} µs incl. {c['overhead_us']:.2f} µs for the two calls); "
          f"target <= 10 µs")
    r = open_loop_run(plant)
    print(f"ElasticJointRobot: 10 s open-loop run through fmpy: {r['wall_s']:.2f} s wall, "
          f"real-time factor {r['rtf']:.1f}x")
    ctrl = _step_cost(fmus / "MotionController.fmu", {}, outputs=False)
    print(f"MotionController: {ctrl:.2f} µs per 0.25 ms step (one sample; outputs written by the sample); "
          f"target <= 10 µs")
    ctrl_el = _step_cost(fmus / "MotionController.fmu", {"ff_model": 1}, outputs=False)
    print(f"MotionController, elastic-joint feedforward (ff_model = 1): {ctrl_el:.2f} µs per 0.25 ms step; "
          f"target <= 10 µs")
    ptp = _step_cost(fmus / "TrajectoryGenerator.fmu", {}, outputs=True)
    cp = _step_cost(fmus / "TrajectoryGenerator.fmu", {"mode": 2}, outputs=True)
    print(f"TrajectoryGenerator: {ptp:.2f} µs per step (PTP), {cp:.2f} µs (CP with inverse kinematics), "
          f"outputs included")
    for model in ("ElasticJointRobot", "MotionController", "TrajectoryGenerator"):
        ins = instructions_per_step(model)
        if ins is not None:
            print(f"{model}: {ins:,.0f} instructions per step (callgrind, step + set inputs + get outputs)")
    ins = instructions_per_step("MotionController", ("ff_model=1",))
    if ins is not None:
        print(f"MotionController, elastic-joint feedforward: {ins:,.0f} instructions per step (callgrind)")
    cl = closed_loop_run()
    wall = cl["loop_s"] + cl["setup_s"]
    fmu_s = (c["net_us"] + ctrl + ptp) * 1e-6 * cl["steps"]
    print(f"closed loop (PTP, Gauss-Seidel, fmpy master): 10 s simulated in {wall:.2f} s wall "
          f"(set-up {cl['setup_s']:.2f} s, stepping {cl['loop_s']:.2f} s): real-time factor "
          f"{10 / wall:.1f}x ({10 / cl['loop_s']:.1f}x stepping only); the FMUs' own work "
          f"{fmu_s:.2f} s, the master {100 * (1 - fmu_s / cl['loop_s']):.0f} % of the stepping time "
          f"(target >= 10x, goal 20x)")
    from .identification.cli import bench as identification_bench

    identification_bench()
    return 0


if __name__ == "__main__":
    sys.exit(main())
