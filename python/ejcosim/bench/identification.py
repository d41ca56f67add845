"""The identification pipeline's timings for ``make bench``: the four steps on the plant FMU as
the robot (no validation, no report), each step's wall time printed as a table."""

from __future__ import annotations

import time


def bench(progress: bool = True) -> dict[str, float]:
    """Run the full pipeline on the FMU (no validation, no report) and return the wall time of each
    step (s): ``step1`` … ``step4`` (identification), ``step1_acquire`` … (the simulated robot's
    experiments), ``step2_design``, ``step4_compile_wait``, ``total``; printed as a table too."""
    from ejcosim.identification import pipeline
    from ejcosim.identification import simulator as sm

    cached = sm.library_path().is_file()
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)

    res = pipeline.run(pipeline.Config(), say if progress else None)
    tm = dict(res.timings)
    tm["step4_iterations"] = float(res.elastic.iterations)
    tm["compiled_cached"] = float(bool(cached))
    print("identification (full pipeline, the plant FMU as the robot):")
    print(
        f"  step 1 resonances        {tm['step1']:7.2f} s   (PRBS experiments on the FMU "
        f"{tm['step1_acquire']:.2f} s)"
    )
    print(
        f"  step 2 rigid model       {tm['step2']:7.2f} s   (excitation design {tm['step2_design']:.2f} s, "
        f"run {tm['step2_acquire']:.2f} s)"
    )
    print(f"  step 3 initial elastic   {tm['step3']:7.2f} s")
    print(
        f"  step 4 nonlinear LS      {tm['step4']:7.2f} s   ({int(tm['step4_iterations'])} iterations; step "
        f"experiments {tm['step4_acquire']:.2f} s; simulator "
        f"{'cached' if cached else 'compiled in the background'}, waited {tm['step4_compile_wait']:.2f} s) "
        "target <= 60 s"
    )
    print(f"  total                    {tm['total']:7.2f} s")
    return tm
