"""Benchmarks (``make bench``): prints the measured figures, asserts nothing.

- the plant FMU's cost per 0.25 ms communication step, by direct ctypes calls of fmi2DoStep
  (the ctypes call overhead, measured on fmi2GetRealStatus, is printed and subtracted);
- the wall time and real-time factor of a 10 s open-loop run through fmpy (our wrapper's loop
  with one input set and one output read per step, as a master does).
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
    """µs per fmi2DoStep of the plant (default sub-steps), net of the ctypes call overhead."""
    with FMU(path) as f:
        f.initialize()
        hold = f.get("n_G") * f.get("tau_G") / f.get("e")
        f.set(u=hold + 0.2)
        lib = f.slave.dll
        comp = f.slave.component
        do_step = lib.fmi2DoStep
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        status = lib.fmi2GetRealStatus
        status.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
        out = ctypes.c_double()
        k0 = [0]

        def steps() -> None:
            k = k0[0]
            for i in range(n):
                if do_step(comp, (k + i) * H, H, 1) != 0:
                    raise RuntimeError(f"fmi2DoStep failed: {f.messages[-1:]}")
            k0[0] = k + n

        def calls() -> None:
            for _ in range(n):
                status(comp, 2, ctypes.byref(out))

        t_step = _best(steps, 3) / n
        t_call = _best(calls, 3) / n
        return {"gross_us": t_step * 1e6, "overhead_us": t_call * 1e6,
                "net_us": (t_step - t_call) * 1e6, "n_substeps": f.get("n_substeps")}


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
    plant = ROOT / "fmus" / "ElasticJointRobot.fmu"
    c = plant_step_cost(plant)
    print(f"ElasticJointRobot: {c['net_us']:.2f} µs per 0.25 ms step at n_substeps = {c['n_substeps']} "
          f"(gross {c['gross_us']:.2f} µs incl. {c['overhead_us']:.2f} µs ctypes call overhead); "
          f"target <= 10 µs")
    r = open_loop_run(plant)
    print(f"ElasticJointRobot: 10 s open-loop run through fmpy: {r['wall_s']:.2f} s wall, "
          f"real-time factor {r['rtf']:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
