"""Benchmarks (``make bench``): prints the measured figures, asserts nothing.

- each FMU's cost per 0.25 ms communication step, by direct ctypes calls of fmi2DoStep (and,
  where outputs are computed on demand, fmi2GetReal of them); the ctypes call overhead, measured
  on fmi2GetRealStatus, is printed and subtracted; best of 3;
- the wall time and real-time factor of a 10 s open-loop plant run through fmpy;
- the closed-loop PTP run under the fmpy master (its compiled loop) against the C harness
  tests/c/closed_loop_harness.c (same FMUs, same calls), interleaved with the master's Python loop
  for reference: wall times, real-time factor, ratios, and callgrind counts;
- the FMI 3.0 variants next to the FMI 2.0 FMUs: each FMU's gross cost per step (fmi2DoStep /
  fmi3DoStep by direct ctypes calls, interleaved), and the closed loop under the master's compiled
  loop (wall time interleaved, and callgrind instructions per step).
"""

from __future__ import annotations

import ctypes
import sys
import time
from pathlib import Path

import numpy as np

from ejcosim import paths
from ejcosim.constants import STEP
from ejcosim.master.fmu import FMU
from ejcosim.names import EJR, MC, TG, TM

#: The C closed-loop master, the floor of the fmpy master's cost.
HARNESS = paths.source_path("tests", "c", "closed_loop_harness.c")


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
        comp = f.handle
        step, setr, status = f.raw("fmi2DoStep"), f.raw("fmi2SetReal"), f.raw("fmi2GetRealStatus")
        vr = (ctypes.c_uint * 6)(*f.vrs("u"))
        u = (ctypes.c_double * 6)(*hold)
        six = ctypes.c_size_t(6)
        ct, ch, one, out = ctypes.c_double(0.0), ctypes.c_double(STEP), ctypes.c_int(1), ctypes.c_double()
        k0 = [0]

        def steps() -> None:
            k = k0[0]
            for i in range(n):
                t = (k + i) * STEP
                u[0] = hold[0] + 0.3 * np.sin(2 * np.pi * 2 * t)
                setr(comp, vr, six, u)
                ct.value = t
                if step(comp, ct, ch, one) != 0:
                    raise RuntimeError(f"fmi2DoStep failed: {f.messages[-1:]}")
            k0[0] = k + n

        def calls() -> None:
            for i in range(n):
                u[0] = hold[0] + 0.3 * np.sin(2 * np.pi * 2 * i * STEP)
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
        comp = f.handle
        step, get, status = f.raw("fmi2DoStep"), f.raw("fmi2GetReal"), f.raw("fmi2GetRealStatus")
        outs = [v.vr for v in f.variables.values() if v.causality == "output" and v.type == "Real"]
        vr = (ctypes.c_uint * len(outs))(*outs)
        val = (ctypes.c_double * len(outs))()
        nout = ctypes.c_size_t(len(outs))
        ct, ch, one, out = ctypes.c_double(0.0), ctypes.c_double(STEP), ctypes.c_int(1), ctypes.c_double()
        k0 = [0]

        def steps() -> None:
            k = k0[0]
            for i in range(n):
                ct.value = (k + i) * STEP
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


def instructions_per_step(model: str, parameters: tuple[str, ...] = ()) -> dict[str, float] | None:
    """Machine instructions per 0.25 ms step of an FMU (valgrind callgrind: deterministic, unlike
    wall time on a shared machine), from tests/c/bench_step.c linked with the FMU's sources and
    the Makefile's flags; ``parameters``: scalar "NAME=VALUE" settings before initialisation;
    None if gcc or valgrind is missing.

    Keys: ``batched`` — the FMU's own instructions (callgrind ``--toggle-collect`` of
    fmi2SetReal, fmi2DoStep and fmi2GetReal, inclusive) with one fmi2SetReal of all Real inputs
    and one fmi2GetReal of all Real outputs per step, as the masters call; ``scalar`` — the same
    with one call per scalar variable; ``program`` — the whole program's count per step in the
    scalar mode (harness loop included, the figure of the issue's baseline).
    """
    import shutil
    import tempfile

    if not (shutil.which("gcc") and shutil.which("valgrind")):
        return None
    with tempfile.TemporaryDirectory() as d:
        exe = build_c_program(Path(d), "bench_step", [paths.source_path("tests", "c", "bench_step.c")], model)
        fmu_only = [f"--toggle-collect={f}" for f in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")]
        out = {"batched": _callgrind_per_step(exe, ["batched", *parameters], fmu_only, Path(d)),
               "scalar": _callgrind_per_step(exe, ["scalar", *parameters], fmu_only, Path(d)),
               "program": _callgrind_per_step(exe, ["scalar", *parameters], [], Path(d))}
    return out


def build_c_program(d: Path, name: str, sources: list[Path], model: str | None = None) -> Path:
    """Compile C ``sources`` with the Makefile's code-generation flags into ``d/name``: linked with
    the sources of FMU ``model`` (framework, robot model, the model's own files) if given, else
    with ``-ldl`` (a program that loads the built FMUs itself)."""
    import re
    import subprocess

    import fmpy

    src = paths.source_path("fmu_src")
    flags = re.search(r"^CFLAGS_CODE := (.*)$", paths.source_path("Makefile").read_text(), re.M)
    opts = flags.group(1).split() if flags else ["-std=c99", "-O2"]
    inc = [f"-I{Path(fmpy.__file__).parent / 'c-code'}", f"-I{src / 'common'}", f"-I{src / 'robot_model'}",
           f"-I{src / 'tv800_fmu'}"]
    files: list[Path] = []
    libs = ["-lm"]
    if model:
        files = [*sorted((src / "common").glob("*.c")), *sorted((src / "robot_model").glob("*.c")),
                 *sorted((src / "tv800_fmu").glob("*.c")),
                 *sorted((src / model).glob("*.c"))]
        files = [f for f in files if f.name not in ("gen_model_description.c", "fmi3_cs.c")]
        inc += [f"-I{src / model}", f"-I{paths.source_path('build', model)}"]
    else:
        libs.append("-ldl")
    exe = d / name
    subprocess.run(["gcc", *opts, "-Wall", "-Wextra", "-Wpedantic", "-Werror", *inc, "-o", str(exe),
                    *map(str, sources), *map(str, files), *libs], check=True)
    return exe


def _callgrind_per_step(exe: Path, args: list[str], options: list[str], d: Path) -> float:
    """Instructions per step: callgrind counts of ``exe 2000 args`` and ``exe 4000 args``, their
    difference over 2000 (set-up and tear-down cancel)."""
    import re
    import subprocess

    counts = []
    for n in (2000, 4000):
        out = d / f"cg.{n}"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *options, str(exe),
                        str(n), *args], check=True, capture_output=True)
        total = re.search(r"^summary: (\d+)", out.read_text(), re.M)
        counts.append(int(total.group(1)) if total else 0)
    return (counts[1] - counts[0]) / 2000


#: What the closed-loop benchmarks record (as the experiments do): the tool tip and the command.
CLOSED_LOOP_OUTPUTS = ("ElasticJointRobot.p_tip", "MotionController.u")


def closed_loop_vs_harness(stop: float = 10.0, repeat: int = 5) -> dict[str, float] | None:
    """The fmpy master (compiled loop, and Python loop for reference) against
    tests/c/closed_loop_harness.c on the same FMUs and plan, runs interleaved (harness, master,
    master's Python loop, harness, …) so that all see the same machine load; best of ``repeat``
    each. Keys: ``master_loop_s``, ``master_setup_s`` (compiled loop), ``python_loop_s``,
    ``python_setup_s``, ``harness_loop_s``, ``harness_setup_s`` (s), ``ratio`` (master stepping /
    harness stepping), ``python_ratio``, ``identical`` (the harness's recorded outputs equal both
    loops' bit for bit). None without gcc."""
    import shutil
    import subprocess
    import tempfile

    from ejcosim.system.paper import default_system

    if not shutil.which("gcc"):
        return None
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        exe = build_c_program(Path(d), "closed_loop_harness", [HARNESS])
        columns = default_system().write_plan(Path(d) / "plan.txt", Path(d) / "fmus", stop, {},
                                              list(CLOSED_LOOP_OUTPUTS))
        identical = True
        for _ in range(repeat):
            r = subprocess.run([str(exe), str(Path(d) / "plan.txt"), str(Path(d) / "out.bin")], check=True,
                               capture_output=True, text=True)
            h = dict((k, float(v)) for k, v in (line.split() for line in r.stdout.splitlines()))
            c = np.fromfile(Path(d) / "out.bin").reshape(-1, len(columns))
            times = [("harness_loop_s", h["loop_s"]), ("harness_setup_s", h["setup_s"])]
            for loop, key in (("compiled", "master"), ("python", "python")):
                m = default_system(loop=loop)
                res = m.run(stop, {}, list(CLOSED_LOOP_OUTPUTS))
                if m.timing["loop"] != loop:
                    raise RuntimeError(f"the master ran its {m.timing['loop']} loop, not the {loop} one")
                identical &= all(np.array_equal(res[n], c[:, j]) for j, n in enumerate(columns))
                times += [(f"{key}_loop_s", m.timing["loop_s"]), (f"{key}_setup_s", m.timing["setup_s"])]
            for key, v in times:
                best[key] = min(best.get(key, v), v)
    best["ratio"] = best["master_loop_s"] / best["harness_loop_s"]
    best["python_ratio"] = best["python_loop_s"] / best["harness_loop_s"]
    best["identical"] = identical
    return best


def closed_loop_instructions() -> dict[str, float] | None:
    """Machine instructions per closed-loop step (callgrind, deterministic): the fmpy master's
    compiled and Python loops (python -m ejcosim.bench.main --master-run STOP LOOP) and the C harness
    on the same plan, each as the difference of a 2.5 s and a 0.5 s PTP run over 8000 steps
    (start-up cancels; the Python process's start-up varies by a few million instructions between
    runs, under 1k per step over this difference). Keys ``master`` (compiled loop), ``python``,
    ``harness``, ``ratio`` (master / harness), ``python_ratio``. None without gcc or valgrind."""
    import os
    import re
    import shutil
    import subprocess
    import sys as _sys
    import tempfile

    from ejcosim.system.paper import default_system

    if not (shutil.which("gcc") and shutil.which("valgrind")):
        return None

    def count(cmd: list[str], out: Path) -> int:
        env = dict(os.environ, PYTHONHASHSEED="0")  # str hashing (dict layout) fixed: deterministic
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd], check=True,
                       capture_output=True, env=env)
        total = re.search(r"^summary: (\d+)", out.read_text(), re.M)
        return int(total.group(1)) if total else 0

    default_system(loop="compiled").run(0.01)  # the compiled loop built before it is counted
    with tempfile.TemporaryDirectory() as d:
        exe = build_c_program(Path(d), "closed_loop_harness", [HARNESS])
        res = {}
        for who in ("harness", "master", "python"):
            n = []
            for stop in (0.5, 2.5):
                plan = Path(d) / f"plan{stop}.txt"
                default_system().write_plan(plan, Path(d) / "fmus", stop, {}, list(CLOSED_LOOP_OUTPUTS))
                cmd = ([str(exe), str(plan), str(Path(d) / "out.bin")] if who == "harness" else
                       [_sys.executable, "-m", "ejcosim.bench.main", "--master-run", str(stop),
                        "compiled" if who == "master" else "python"])
                n.append(count(cmd, Path(d) / f"cg.{who}.{stop}"))
            res[who] = (n[1] - n[0]) / 8000
    res["ratio"] = res["master"] / res["harness"]
    res["python_ratio"] = res["python"] / res["harness"]
    return res


def gross_step_us(path: Path, values: dict, n: int = 20000) -> float:
    """Gross µs per step of one FMU of either FMI version: its raw fmi2DoStep / fmi3DoStep through
    ctypes, the call included (the same loop for both versions, so that they compare)."""
    with FMU(path) as f:
        f.initialize(**values)
        comp, step = f.handle, f.raw(f.calls[2])
        ct, ch, one = ctypes.c_double(0.0), ctypes.c_double(STEP), ctypes.c_int(1)
        tail = ()
        if f.fmi == "3.0":  # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            res = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
            tail = tuple(ctypes.byref(x) for x in res)
        k0 = [0]

        def steps() -> None:
            k = k0[0]
            for i in range(n):
                ct.value = (k + i) * STEP
                if step(comp, ct, ch, one, *tail) != 0:
                    raise RuntimeError(f"{path.name}: {f.calls[2]} failed: {f.messages[-1:]}")
            k0[0] = k + n

        return _best(steps, 5) / n * 1e6


def fmi_versions(stop: float = 10.0, repeat: int = 5) -> dict[str, float]:
    """The FMI 3.0 variants' cost next to the FMI 2.0 FMUs, measured interleaved (2.0, 3.0, 2.0, …)
    so that both see the same machine load: ``<model>_2`` / ``<model>_3`` gross µs per step
    (:func:`gross_step_us`; the controller with the elastic-joint feedforward too, ``MC_elastic``),
    ``loop_2`` / ``loop_3`` the stepping time (s, best of ``repeat``) of the ``stop`` s PTP closed
    loop under the master's compiled loop, ``identical``: the two runs' results bit for bit."""
    from ejcosim.system.paper import default_system

    cases = {EJR: (EJR, {}), MC: (MC, {}), "MC_elastic": (MC, {"ff_model": 1}), TG: (TG, {"mode": 2})}
    out: dict[str, float] = {}
    for key, (model, values) in cases.items():
        for _ in range(2):
            for v in ("2", "3"):
                us = gross_step_us(paths.fmu_path(model, fmi=v), values)
                out[f"{key}_{v}"] = min(out.get(f"{key}_{v}", us), us)
    results = {}
    for _ in range(repeat):
        for v in ("2", "3"):
            m = default_system(loop="compiled", fmi=v)
            results[v] = m.run(stop, {}, list(CLOSED_LOOP_OUTPUTS))
            out[f"loop_{v}"] = min(out.get(f"loop_{v}", m.timing["loop_s"]), m.timing["loop_s"])
    out["identical"] = all(np.array_equal(results["2"][n], results["3"][n]) for n in results["2"].dtype.names)
    return out


def fmi_versions_instructions() -> dict[str, float] | None:
    """Machine instructions per closed-loop step (callgrind, as :func:`closed_loop_instructions`:
    a 2.5 s minus a 0.5 s PTP run over 8000 steps) of the master's compiled loop on the FMI 2.0
    and the FMI 3.0 FMUs: keys ``"2"``, ``"3"``; None without valgrind."""
    import os
    import re
    import shutil
    import subprocess
    import sys as _sys
    import tempfile

    from ejcosim.system.paper import default_system

    if not shutil.which("valgrind"):
        return None
    default_system(loop="compiled").run(0.01)  # the compiled loop built before it is counted
    res: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        for v in ("2", "3"):
            n = []
            for stop in (0.5, 2.5):
                out = Path(d) / f"cg.{v}.{stop}"
                env = dict(os.environ, PYTHONHASHSEED="0")
                cmd = [_sys.executable, "-m", "ejcosim.bench.main", "--master-run", str(stop), "compiled", v]
                subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd],
                               check=True, capture_output=True, env=env)
                total = re.search(r"^summary: (\d+)", out.read_text(), re.M)
                n.append(int(total.group(1)) if total else 0)
            res[v] = (n[1] - n[0]) / 8000
    return res


def open_loop_run(path: Path, stop: float = 10.0) -> dict[str, float]:
    """Wall time (s) and real-time factor of a ``stop`` s open-loop run through fmpy."""
    n = int(round(stop / STEP))
    with FMU(path) as f:
        f.initialize()
        hold = f.get("n_G") * f.get("tau_G") / f.get("e")
        vr_u = f.vrs("u")
        vr_y = f.vrs("theta_M")
        slave = f.slave
        u = list(hold)
        t = time.perf_counter()
        for k in range(n):
            u[0] = hold[0] + 0.3 * np.sin(2 * np.pi * 2 * k * STEP)
            slave.setReal(vr_u, u)
            slave.doStep(k * STEP, STEP)
            slave.getReal(vr_y)
        wall = time.perf_counter() - t
    return {"wall_s": wall, "rtf": stop / wall}


def main() -> int:
    """Run the benchmarks and print their figures (``--master-run STOP LOOP``: only one
    closed-loop run of STOP s under the fmpy master's LOOP, for :func:`closed_loop_instructions`;
    ``--no-identification``: all but the identification pipeline's timing at the end)."""
    if len(sys.argv) in (4, 5) and sys.argv[1] == "--master-run":  # STOP LOOP [FMI version]
        from ejcosim.system.paper import default_system

        fmi = sys.argv[4] if len(sys.argv) == 5 else "2"
        default_system(loop=sys.argv[3], fmi=fmi).run(float(sys.argv[2]), {}, list(CLOSED_LOOP_OUTPUTS))
        return 0
    plant = paths.fmu_path(EJR)
    c = plant_step_cost(plant)
    print(f"ElasticJointRobot: {c['net_us']:.2f} µs per 0.25 ms step at n_substeps = {c['n_substeps']} "
          f"(gross {c['gross_us']:.2f} µs incl. {c['overhead_us']:.2f} µs for the two calls); "
          f"target <= 10 µs")
    r = open_loop_run(plant)
    print(f"ElasticJointRobot: 10 s open-loop run through fmpy: {r['wall_s']:.2f} s wall, "
          f"real-time factor {r['rtf']:.1f}x")
    ctrl = _step_cost(paths.fmu_path(MC), {}, outputs=False)
    print(f"MotionController: {ctrl:.2f} µs per 0.25 ms step (one sample; outputs written by the sample); "
          f"target <= 10 µs")
    ctrl_el = _step_cost(paths.fmu_path(MC), {"ff_model": 1}, outputs=False)
    print(f"MotionController, elastic-joint feedforward (ff_model = 1): {ctrl_el:.2f} µs per 0.25 ms step; "
          f"target <= 10 µs")
    ptp = _step_cost(paths.fmu_path(TG), {}, outputs=True)
    cp = _step_cost(paths.fmu_path(TG), {"mode": 2}, outputs=True)
    print(f"TrajectoryGenerator: {ptp:.2f} µs per step (PTP), {cp:.2f} µs (CP with inverse kinematics), "
          f"outputs included")
    for model, target in ((EJR, "<= 40k"), (MC, "<= 30k"), (TG, "<= 9.7k")):
        ins = instructions_per_step(model)
        if ins is not None:
            print(f"{model}: {ins['scalar']:,.0f} instructions per step in the FMU (callgrind; set every "
                  f"input, step, get every output, one call per scalar; target {target}); batched calls "
                  f"{ins['batched']:,.0f}; whole bench_step program {ins['program']:,.0f}")
    ins = instructions_per_step(TM)
    if ins is not None:  # its target counts the calls as the project's masters make them
        print(f"{TM}: {ins['batched']:,.0f} instructions per step in the FMU (callgrind; one fmi2SetReal "
              f"of all inputs, fmi2DoStep, one fmi2GetReal of all outputs, as the project's masters call; "
              f"target <= 3k, deflection model on); one call per scalar {ins['scalar']:,.0f}; whole "
              f"bench_step program {ins['program']:,.0f}")
    ins = instructions_per_step(MC, ("ff_model=1",))
    if ins is not None:
        print(f"MotionController, elastic-joint feedforward: {ins['scalar']:,.0f} instructions per step "
              f"in the FMU (callgrind, as above); batched calls {ins['batched']:,.0f}")
    cl = closed_loop_vs_harness()
    if cl is not None:
        wall = cl["master_loop_s"] + cl["master_setup_s"]
        print(f"closed loop (10 s PTP, Gauss-Seidel), best of 5, interleaved in one run: fmpy master "
              f"(compiled loop) stepping {cl['master_loop_s']:.3f} s + set-up {cl['master_setup_s']:.3f} s "
              f"= {wall:.3f} s: real-time factor {10 / wall:.1f}x ({10 / cl['master_loop_s']:.1f}x stepping "
              f"only; target >= 25x); C harness (tests/c/closed_loop_harness.c, same FMUs and calls) "
              f"stepping {cl['harness_loop_s']:.3f} s ({10 / cl['harness_loop_s']:.1f}x); master / harness "
              f"{cl['ratio']:.2f} (target <= 1.25); for reference the master's Python loop stepping "
              f"{cl['python_loop_s']:.3f} s ({10 / cl['python_loop_s']:.1f}x, / harness "
              f"{cl['python_ratio']:.2f}); results bit-identical: {cl['identical']}")
    ins = closed_loop_instructions()
    if ins is not None:
        print(f"closed loop, instructions per step (callgrind, PTP): fmpy master (compiled loop) "
              f"{ins['master']:,.0f}, C harness {ins['harness']:,.0f}: master / harness {ins['ratio']:.2f} "
              f"(target <= 1.25); the master's Python loop {ins['python']:,.0f} "
              f"({ins['python_ratio']:.2f})")
    fv = fmi_versions()
    names = {EJR: EJR, MC: MC, "MC_elastic": "MotionController (ff_model = 1)",
             TG: "TrajectoryGenerator (CP)"}

    def pair(k: str) -> str:
        a, b = fv[k + "_2"], fv[k + "_3"]
        return f"{names[k]} {a:.2f} / {b:.2f} ({100 * (b / a - 1):+.1f} %)"

    print("FMI 3.0 variants next to FMI 2.0, gross µs per step, FMI 2.0 / 3.0 (direct ctypes calls, "
          "interleaved, best of 10): " + "; ".join(pair(k) for k in names))
    print(f"FMI 3.0 variants, closed loop (10 s PTP, Gauss-Seidel, compiled loop, interleaved, best of 5): "
          f"stepping FMI 2.0 {fv['loop_2']:.3f} s, FMI 3.0 {fv['loop_3']:.3f} s "
          f"({100 * (fv['loop_3'] / fv['loop_2'] - 1):+.1f} %; target within 5 %); results bit-identical: "
          f"{fv['identical']}")
    fi = fmi_versions_instructions()
    if fi is not None:
        print(f"FMI 3.0 variants, closed loop instructions per step (callgrind, PTP, compiled loop): FMI 2.0 "
              f"{fi['2']:,.0f}, FMI 3.0 {fi['3']:,.0f} ({100 * (fi['3'] / fi['2'] - 1):+.1f} %)")
    if "--no-identification" in sys.argv[1:]:
        return 0
    from ejcosim.bench.identification import bench as identification_bench

    identification_bench()
    return 0


if __name__ == "__main__":
    sys.exit(main())
