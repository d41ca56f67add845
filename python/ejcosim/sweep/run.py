"""Run a sweep on Dask distributed, incrementally and resumably.

:func:`run_sweep` resolves the spec's system, enumerates the variants, skips those already in the
output folder's journal (same sweep hash: spec, FMUs and base parameters), submits the rest to a
Dask cluster — a ``LocalCluster`` with one single-threaded worker process per core by default, or
an existing scheduler — and records each result as it arrives (:mod:`ejcosim.sweep.table`).

Nothing is lost: a worker that dies has its running and queued variants re-run by the Dask
scheduler on the other (or restarted) workers; the journal keeps one line per variant, and a
variant already recorded is never recorded again. A sweep interrupted in any way (Ctrl-C, a
killed client, a lost cluster) resumes from its folder: run the same command again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ejcosim.errors import EjcosimError
from ejcosim.sweep.figures import COLUMNS
from ejcosim.sweep.spec import SpecError, SweepSpec, Variant, canonical_hash
from ejcosim.sweep.system import System, columns_of, ptp_timing_of, resolve, variant_parameters
from ejcosim.sweep.table import JOURNAL, Journal, write_tables
from ejcosim.sweep.worker import FMUFiles, run_variant

__all__ = ["SweepError", "SweepResult", "cluster", "plan", "run_local", "run_sweep"]

META = "sweep.json"
#: Minimum interval (s) between rewrites of the Parquet/CSV tables while a sweep runs.
TABLE_INTERVAL = 3.0


class SweepError(EjcosimError, RuntimeError):
    """A sweep could not finish; what was recorded stays, and running it again resumes."""


@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    out: Path  #: the output folder
    hash: str  #: the sweep's hash (spec, FMUs, base parameters)
    total: int  #: number of variants
    reused: int  #: variants found finished in the journal (not recomputed)
    computed: int  #: variants computed by this call
    wall_s: float  #: wall time of the computing phase (s)
    columns: list[str] = field(default_factory=list)  #: table columns
    rows: list[dict[str, Any]] = field(default_factory=list)  #: one per variant, by variant number


@dataclass
class Plan:
    """A resolved sweep: the system, the variants and what each task gets."""

    spec: SweepSpec
    system: System
    hash: str
    variants: list[Variant]
    tasks: dict[int, tuple[dict[str, dict[str, Any]], Any]]  #: variant → (overrides, timing)
    params: dict[int, dict[str, Any]]  #: variant → its table columns (variables)
    refused: dict[int, str]  #: variant → why its parameters were refused (not run)
    columns: list[str]


def plan(spec: SweepSpec, fmu_dir: str | Path | None = None) -> Plan:
    """Resolve the system, enumerate and check the variants, compute the sweep hash."""
    spec, system = resolve(spec, fmu_dir)
    variants = spec.variants()
    tasks, params, refused = {}, {}, {}
    for v in variants:
        try:
            over, cols = variant_parameters(system, spec, v)
        except SpecError as e:
            over, cols = {}, {}
            refused[v.index] = str(e)
        params[v.index] = cols
        timing = ptp_timing_of(system, over) if spec.experiment == "ptp" else None
        tasks[v.index] = (over, timing)
    var_cols = [c for v in spec.variables for c in columns_of(system, v)]
    fig_cols = [c for f in spec.figures for c in COLUMNS[f]]
    columns = ["variant", "grid_point", "sample", "seed", *var_cols, *fig_cols, "status", "error", "worker",
               "wall_s"]
    h = canonical_hash({"spec": spec.to_dict(), "system": system.identity()})
    return Plan(spec, system, h, variants, tasks, params, refused, columns)


@contextlib.contextmanager
def cluster(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A Dask client: on ``scheduler`` (``tcp://host:8786``), else on a new ``LocalCluster`` with
    ``workers`` single-threaded worker processes (default: one per core)."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout=30)
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as lc, Client(lc) as client:
        yield client


class Progress:
    """A one-line progress bar on stderr: done/total, rate, estimated time left."""

    def __init__(self, total: int, done: int, enabled: bool = True) -> None:
        self.total, self.done, self.start_done = total, done, done
        self.t0 = time.perf_counter()
        self.enabled = enabled
        self.show()

    def update(self, n: int = 1) -> None:
        """n more variants finished."""
        self.done += n
        self.show()

    def show(self) -> None:
        """Redraw the bar."""
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 and new else 0.0
        left = (self.total - self.done) / rate if rate else float("nan")
        width = 30
        fill = int(width * self.done / max(self.total, 1))
        eta = f"{left:5.0f} s left" if rate else "  ... s left"
        sys.stderr.write(f"\r  [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} variants  "
                         f"{rate:5.2f}/s  {eta}")
        sys.stderr.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            sys.stderr.write("\n")


def _prepare_out(out: Path, p: Plan, fresh: bool) -> Journal:
    """Create the output folder; refuse one written by a different sweep (unless ``fresh``)."""
    out.mkdir(parents=True, exist_ok=True)
    meta = out / META
    journal = out / JOURNAL
    if fresh:
        for f in (meta, journal, out / "results.parquet", out / "results.csv"):
            f.unlink(missing_ok=True)
        shutil.rmtree(out / "plots", ignore_errors=True)
    if meta.is_file():
        old = json.loads(meta.read_text())
        if old.get("hash") != p.hash:
            raise SpecError(f"{out}: holds the results of a different sweep "
                            f"(hash {old.get('hash', '?')[:12]}…, this one {p.hash[:12]}…: spec, FMUs "
                            "or parameters changed); use another output "
                            "folder or --fresh to discard them")
    elif journal.is_file() and journal.stat().st_size:
        raise SpecError(f"{out}: has a {JOURNAL} but no {META}; use another output folder or --fresh")
    tmp = out / f".{META}.tmp"
    tmp.write_text(json.dumps({"hash": p.hash, "spec": p.spec.to_dict(), "system": p.system.identity(),
                               "columns": p.columns}, indent=1, default=str))
    os.replace(tmp, meta)
    return Journal(journal, p.hash)


def _row(p: Plan, v: Variant, result: dict[str, Any]) -> dict[str, Any]:
    """A table row: the variant's identity and parameters, then its result."""
    row: dict[str, Any] = {"variant": v.index, "grid_point": v.grid_point, "sample": v.sample, "seed": v.seed}
    row.update(p.params[v.index])
    row.update({k: val for k, val in result.items() if k != "variant"})
    return row


def run_sweep(spec: SweepSpec, out: str | Path, *, client: Any = None, scheduler: str | None = None,
              workers: int | None = None, fmu_dir: str | Path | None = None, transfer: str = "bytes",
              fresh: bool = False, progress: bool = True,
              on_result: Callable[[dict[str, Any], Any], None] | None = None) -> SweepResult:
    """Run (or resume) a sweep into the folder ``out`` (module docstring); returns what it did.

    ``client``: an existing ``distributed.Client`` (else ``scheduler`` or a LocalCluster of
    ``workers`` processes); ``transfer``: how workers get the FMUs, ``"bytes"`` (shipped by a
    worker plugin) or ``"path"`` (the client's paths on a shared file system; closed loop only);
    ``fresh``: discard earlier results in ``out``; ``on_result(row, client)``: called after each
    result is recorded. Raises :class:`SweepError` if variants could not be run (what finished
    is kept: run again to resume)."""
    if transfer not in ("bytes", "path"):
        raise ValueError(f"transfer must be 'bytes' or 'path', not {transfer!r}")
    p = plan(spec, fmu_dir)
    if transfer == "path" and not p.system.fmu_paths:
        raise SpecError(f"{spec.source}: transfer 'path' needs FMU files (the closed loop); an SSP's FMUs "
                        "are inside the archive: use 'bytes'")
    out = Path(out)
    journal = _prepare_out(out, p, fresh)
    reused = sum(1 for v in p.variants if v.index in journal.rows)
    for v in p.variants:  # refused parameters: a result, recorded without running
        if v.index in p.refused and v.index not in journal.rows:
            journal.append(_row(p, v, {"status": "refused", "error": p.refused[v.index], "worker": "",
                                       "wall_s": 0.0}))
    todo = [v for v in p.variants if v.index not in journal.rows]
    bar = Progress(len(p.variants), len(p.variants) - len(todo), progress)
    computed = 0
    failures: list[str] = []
    w0 = time.perf_counter()
    try:
        if todo:
            ctx = contextlib.nullcontext(client) if client is not None else cluster(scheduler, workers)
            with ctx as c:
                computed, failures = _compute(c, p, todo, journal, transfer, bar, out, on_result)
    finally:
        bar.close()
        wall = time.perf_counter() - w0
        write_tables(journal.rows.values(), p.columns, out)
    if failures:
        raise SweepError(f"{len(failures)} variant(s) could not be run (the other results are in {out}; "
                         "run again to resume):\n" + "\n".join(failures[:10]))
    rows = [journal.rows[v.index] for v in p.variants]
    return SweepResult(out, p.hash, len(p.variants), reused, computed, wall, p.columns, rows)


def _compute(client: Any, p: Plan, todo: list[Variant], journal: Journal, transfer: str, bar: Progress,
             out: Path, on_result: Callable[[dict[str, Any], Any], None] | None) -> tuple[int, list[str]]:
    """Submit the variants, record each result as it arrives; returns (computed, failures)."""
    from distributed import as_completed

    system = p.system.without_blobs()
    if transfer == "bytes":  # the FMUs go to every worker (also later ones) once, by the plugin
        client.register_plugin(FMUFiles(p.system.blobs), name=f"ejcosim-fmus-{p.hash[:16]}")
        system = replace(system, fmu_paths={})
    by_key = {}
    futures = []
    for v in todo:
        over, timing = p.tasks[v.index]
        f = client.submit(run_variant, system, v.index, over, p.spec.figures, timing,
                          key=f"ejcosim-sweep-{p.hash[:16]}-{v.index}", retries=0)
        by_key[f.key] = v
        futures.append(f)
    computed = 0
    failures: list[str] = []
    last_table = time.perf_counter()
    for f in as_completed(futures):
        v = by_key[f.key]
        try:
            result = f.result()
        except Exception as e:  # noqa: BLE001 - KilledWorker, a missing FMU …: not recorded, re-run on resume
            failures.append(f"variant {v.index}: {type(e).__name__}: {e}")
            continue
        finally:
            f.release()
        if v.index in journal.rows:  # never record a variant twice
            continue
        row = _row(p, v, result)
        journal.append(row)
        computed += 1
        bar.update()
        if on_result is not None:
            on_result(row, client)
        if time.perf_counter() - last_table > TABLE_INTERVAL:
            write_tables(journal.rows.values(), p.columns, out)
            last_table = time.perf_counter()
    return computed, failures


def run_local(spec: SweepSpec, variant: int, fmu_dir: str | Path | None = None) -> dict[str, Any]:
    """Run one variant in this process (no Dask): its table row. For checks and debugging."""
    p = plan(spec, fmu_dir)
    v = p.variants[variant]
    over, timing = p.tasks[variant]
    return _row(p, v, run_variant(p.system.without_blobs(), variant, over, p.spec.figures, timing,
                                  local=p.system.blobs))
