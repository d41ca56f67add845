"""Sweep throughput (``make bench``): 40 variants of the 2.1 s PTP run on 1 and on 2 Dask workers.

Each measurement starts a fresh cluster of single-threaded worker processes, imports the package
on every worker (one-off imports are not counted), then times :func:`~ejcosim.sweep.run_sweep`
from the first submission to the last recorded result (a fresh output folder: nothing is
reused). Two kinds of cluster:

- ``local``: the default ``LocalCluster`` (worker processes are children of this process);
- ``sessions``: the scheduler in this process and each worker a separate ``dask worker`` process
  in its own session, as on a real cluster.

The difference matters on a shared Linux machine with ``sched_autogroup`` on: the kernel shares the
CPU fairly between sessions, not processes, so the workers of a ``LocalCluster`` share one
session's share however many they are, while separate worker sessions each get a share.

Printed per run: wall time, variants per second, the cores the worker processes actually got
(their CPU seconds / wall seconds), the CPU seconds per variant (the work itself; equal for 1 and
2 workers if the parallel run adds no overhead), the workers' occupancy (sum of the variants' own
wall times / (wall × workers): 1 = never idle), and the load average.

    python -m ejcosim.sweep.bench [--variants 40] [--repeat 1] [--workers 1,2] [--mode local,sessions]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ejcosim.sweep.run import run_sweep
from ejcosim.sweep.spec import SweepSpec, parse_spec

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


@contextlib.contextmanager
def _cluster(mode: str, workers: int, tmp: Path) -> Iterator[Any]:
    """A client on a fresh cluster of ``workers`` single-threaded workers (module docstring)."""
    from distributed import Client, LocalCluster

    if mode == "local":
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as lc, Client(lc) as client:
            client.wait_for_workers(workers)
            yield client
        return
    procs = []
    with LocalCluster(n_workers=0, dashboard_address=":0") as lc, Client(lc) as client:
        try:
            for k in range(workers):
                d = tmp / f"worker{k}"
                d.mkdir()
                cmd = [str(Path(sys.executable).parent / "dask"), "worker", lc.scheduler_address,
                       "--nworkers", "1", "--nthreads", "1", "--local-directory", str(d), "--no-dashboard"]
                procs.append(subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                                              stderr=subprocess.DEVNULL))
            client.wait_for_workers(workers, timeout=120)
            yield client
        finally:
            for p in procs:  # the worker sessions started above
                os.killpg(p.pid, signal.SIGTERM)
            for p in procs:
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()


def throughput(workers: int, variants: int = 40, mode: str = "local") -> dict[str, float]:
    """One timed sweep: variants/s, wall s, cores the workers got, CPU s per variant, occupancy."""
    spec = bench_spec(variants)
    with tempfile.TemporaryDirectory(prefix="ejcosim_bench_") as tmp, \
            _cluster(mode, workers, Path(tmp)) as client:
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
    busy = sum(r["wall_s"] for r in res.rows)
    return {"rate": variants / wall, "wall": wall, "cores": cpu / wall, "cpu_per_variant": cpu / variants,
            "occupancy": busy / (wall * workers)}


def main(argv: list[str] | None = None) -> int:
    """Measure and print the throughput per cluster kind and worker count, and the ratios."""
    p = argparse.ArgumentParser(prog="python -m ejcosim.sweep.bench", description=__doc__)
    p.add_argument("--variants", type=int, default=40)
    p.add_argument("--repeat", type=int, default=1, help="best of this many measurements per worker count")
    p.add_argument("--workers", default="1,2", help="worker counts, comma-separated (default 1,2)")
    p.add_argument("--mode", default="local,sessions",
                   help="cluster kinds: local, sessions (module docstring)")
    a = p.parse_args(argv)
    counts = [int(x) for x in a.workers.split(",")]
    try:
        autogroup = Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        autogroup = False
    print(f"sweep throughput: {a.variants} variants of the 2.1 s PTP run (k_G ±15 %), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} before, "
          f"sched_autogroup {'on' if autogroup else 'off'}")
    for mode in a.mode.split(","):
        best: dict[int, float] = {}
        for _ in range(a.repeat):
            for n in counts:
                m = throughput(n, a.variants, mode)
                best[n] = max(best.get(n, 0.0), m["rate"])
                print(f"  {mode:8s} {n} worker(s): {m['wall']:6.1f} s, {m['rate']:5.2f} variants/s; "
                      f"workers got {m['cores']:4.2f} cores, {m['cpu_per_variant']:4.2f} CPU s per variant, "
                      f"occupancy {m['occupancy']:4.2f} (load average {os.getloadavg()[0]:.2f})", flush=True)
        if len(counts) > 1:
            ratio = best[counts[-1]] / best[counts[0]]
            print(f"  {mode:8s} {counts[-1]} vs {counts[0]} worker(s): {ratio:.2f}x "
                  "(acceptance >= 1.7x for 2 vs 1 on an otherwise idle machine)")
    print("  (a load average above the core count means other processes share the cores; with "
          "sched_autogroup the workers of a LocalCluster share this session's CPU share)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
