"""``python -m ejcosim sweep SPEC``: the command line over :func:`ejcosim.sweep.run_sweep`."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "parameter sweep (grid or Monte Carlo) on Dask: results table (Parquet, CSV) and plots"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``sweep`` sub-command's options."""
    p.add_argument("spec", type=Path, help="sweep spec (.toml or .json; see python/ejcosim/sweep/spec.py)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: out/sweep/<spec name>); a second run resumes from it")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--transfer", choices=["bytes", "path"], default="bytes",
                   help="how workers get the FMUs: shipped as bytes by a worker plugin (default), or the "
                        "client's paths on a shared file system")
    p.add_argument("--samples", type=int, default=None, help="Monte-Carlo samples (overrides the spec)")
    p.add_argument("--seed", type=int, default=None, help="seed (overrides the spec)")
    p.add_argument("--stop-time", type=float, default=None,
                   help="simulated time per run (s, overrides the spec)")
    p.add_argument("--set", action="append", metavar="COMP.VAR=VALUE",
                   help="base parameter on top of the spec's, e.g. MotionController.enable_FF=false")
    p.add_argument("--fmu-dir", type=Path, default=None, help="folder of the .fmu files (closed loop)")
    p.add_argument("--fresh", action="store_true", help="discard earlier results in the output folder")
    p.add_argument("--no-plots", action="store_true", help="write the table only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(a: argparse.Namespace) -> int:
    """Run the sweep; print where the results are. Exit 1 if variants could not be run, 2 for a
    bad spec."""
    from dataclasses import replace

    from ejcosim.formats.assignments import parse_assignment
    from ejcosim.sweep import plots
    from ejcosim.sweep.run import run_sweep
    from ejcosim.sweep.spec import load_spec, override

    spec = load_spec(a.spec)
    spec = override(spec, samples=a.samples, seed=a.seed, stop_time=a.stop_time)
    if a.set:
        params = {c: dict(v) for c, v in spec.parameters.items()}
        for text in a.set:
            comp, var, value = parse_assignment(text)
            params.setdefault(comp, {})[var] = value
        spec = replace(spec, parameters=params)
    out = a.out or Path("out") / "sweep" / a.spec.stem
    res = run_sweep(spec, out, scheduler=a.scheduler, workers=a.workers, fmu_dir=a.fmu_dir,
                    transfer=a.transfer, fresh=a.fresh, progress=not a.quiet)
    print(f"{res.total} variants: {res.reused} from earlier runs, {res.computed} computed "
          f"in {res.wall_s:.1f} s")
    print(f"wrote {res.out / 'results.parquet'} and {res.out / 'results.csv'}")
    if not a.no_plots:
        files = plots.plot_all(res.out, spec)
        print(f"wrote {len(files)} plots to {res.out / 'plots'}")
    bad = [r for r in res.rows if r.get("status") != "ok"]
    if bad:
        print(f"note: {len(bad)} variant(s) not ok (status/error columns), e.g. variant {bad[0]['variant']}: "
              f"{bad[0]['error'][:200]}")
    return 0
