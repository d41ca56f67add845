"""Sweep throughput (``make bench``): 40 variants of the 2.1 s PTP run on 1 and on 2 Dask workers.

Each measurement starts a fresh ``LocalCluster`` of single-threaded worker processes, imports the
package on every worker (so that one-off imports are not counted), then times
:func:`~ejcosim.sweep.run_sweep` from the first submission to the last recorded result (a fresh
output folder: nothing is reused). Prints variants per second for each worker count and their
ratio, with the load average and the CPU time the worker processes actually got (cores used =
their CPU seconds / wall seconds; CPU seconds per variant show the work itself): on a shared
machine other processes take cores and the ratio falls below what the hardware gives.

    python -m ejcosim.sweep.bench [--variants 40] [--repeat 1] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from .run import run_sweep
from .spec import SweepSpec, parse_spec

__all__ = ["bench_spec", "main", "throughput"]


def bench_spec(variants: int = 40) -> SweepSpec:
    """``variants`` Monte-Carlo variants (k_G ±15 % on the plant) of the 2.1 s PTP run."""
    return parse_spec({"figures": ["residual_vibration", "tip_error", "peak_command"],
                       "base": {"stop_time": 2.1}, "sampling": {"samples": variants, "seed": 13},
                       "variable": [{"name": "k_G", "components": ["ElasticJointRobot"],
                                     "distribution": "uniform", "relative": 0.15}]}, "bench")


def _warm() -> None:
    """Import what a variant needs (run on every worker before timing)."""
    import ejcosim.sweep.worker  # noqa: F401


def _cpu(pids: list[int]) -> float:
    """CPU time (user + system, s) used so far by the processes ``pids``."""
    import psutil

    return sum(sum(psutil.Process(p).cpu_times()[:2]) for p in pids)


def throughput(workers: int, variants: int = 40) -> tuple[float, float, float]:
    """(variants per second, seconds, worker CPU seconds) of one sweep on a fresh LocalCluster
    of ``workers``."""
    from distributed import Client, LocalCluster

    spec = bench_spec(variants)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as lc, Client(lc) as client, \
            tempfile.TemporaryDirectory(prefix="ejcosim_bench_") as tmp:
        client.wait_for_workers(workers)
        client.run(_warm)
        pids = list(client.run(os.getpid).values())
        cpu0 = _cpu(pids)
        t = time.perf_counter()
        res = run_sweep(spec, Path(tmp) / "out", client=client, progress=False)
        wall = time.perf_counter() - t
        cpu = _cpu(pids) - cpu0
        bad = [r for r in res.rows if r["status"] != "ok"]
        if bad:
            raise RuntimeError(f"bench variant {bad[0]['variant']} failed: {bad[0]['error']}")
    return variants / wall, wall, cpu


def main(argv: list[str] | None = None) -> int:
    """Measure and print the throughput for each worker count and the ratio of the last to the
    first."""
    p = argparse.ArgumentParser(prog="python -m ejcosim.sweep.bench", description=__doc__)
    p.add_argument("--variants", type=int, default=40)
    p.add_argument("--repeat", type=int, default=1, help="best of this many measurements per worker count")
    p.add_argument("--workers", default="1,2", help="worker counts, comma-separated (default 1,2)")
    a = p.parse_args(argv)
    counts = [int(x) for x in a.workers.split(",")]
    print(f"sweep throughput: {a.variants} variants of the 2.1 s PTP run (k_G ±15 %), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} before")
    best: dict[int, float] = {}
    for _ in range(a.repeat):
        for n in counts:
            rate, wall, cpu = throughput(n, a.variants)
            best[n] = max(best.get(n, 0.0), rate)
            print(f"  {n} worker(s): {wall:6.1f} s, {rate:5.2f} variants/s; the workers got "
                  f"{cpu / wall:4.2f} cores of {n} ({cpu / a.variants:4.2f} CPU s per variant; load average "
                  f"{os.getloadavg()[0]:.2f})", flush=True)
    if len(counts) > 1:
        print(f"  {counts[-1]} vs {counts[0]} worker(s): {best[counts[-1]] / best[counts[0]]:.2f}x "
              "(acceptance >= 1.7x for 2 vs 1; a load average above the core count means other "
              "processes share the cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
