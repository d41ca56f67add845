"""The plan of a master's run for the C harness tests/c/closed_loop_harness.c, the floor of the
master's cost that `make bench` times: the same components (extracted), parameters,
initialisation transfers, stimuli and per-step FMI calls on the same value references, so that
the harness calls exactly what the master calls (the file format is in the harness). The
harness runs FMI 2.0 components without unit conversions."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.formats.limits import extract
from ejcosim.master import recording
from ejcosim.master.clock import CLOCKS
from ejcosim.master.wiring import MasterError

__all__ = ["write_plan"]


def write_plan(master: Any, path: str | Path, unzip_dir: str | Path, stop_time: float,
               parameters: Mapping[str, Mapping[str, Any]] | None = None, outputs: Iterable[str] = (),
               start_time: float = 0.0, stimuli: Iterable[tuple[float, str, float]] = ()) -> list[str]:
    """Write the plan of ``master.run(stop_time, parameters, outputs, start_time, stimuli=stimuli)``
    (``master``: a :class:`~ejcosim.master.execution.Master`, which calls this) to ``path``, its
    FMUs extracted into ``unzip_dir``; returns the result's column names."""
    h = master.step
    n_steps = int(round((stop_time - start_time) / h))
    jacobi = master.algorithm == "jacobi"
    comps = master._load(parameters or {})
    try:
        s = master._setup(comps, outputs, stimuli, start_time)
        ordered = s.ordered
        pos = {c.name: i for i, c in enumerate(ordered)}
        plan = recording.plan(ordered, s.recorded, jacobi, min(n_steps, recording.CHUNK))
        lines = [f"{len(ordered)} {int(jacobi)} {CLOCKS.index(master.clock)} "
                 f"{start_time!r} {h!r} {n_steps} {len(s.columns)}"]
        for i, c in enumerate(ordered):
            md = c.fmu.md
            if c.v3:
                raise MasterError(f"{c.name}: the C harness (tests/c/closed_loop_harness.c) runs FMI 2.0 "
                                  "FMUs only")
            p = plan.comps[i]
            if p.conversions:
                raise MasterError(f"{c.name}: the C harness (tests/c/closed_loop_harness.c) converts no "
                                  "units")
            d = Path(extract(c.fmu.path, Path(unzip_dir) / c.name, str(c.fmu.path)))
            so = d / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
            lines.append(f"{c.name} {so} {md.guid} {(d / 'resources').as_uri()}")
            sets = []
            for var, value in (parameters or {}).get(c.name, {}).items():
                values = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
                for n, v in zip(c.fmu.names(var), values, strict=True):
                    kind = {"Real": 0, "Integer": 1, "Boolean": 2}[c.fmu.variables[n].type]
                    sets.append(f"{kind} {c.fmu.variables[n].vr} {float(v)!r}")
            lines.append(f"{len(sets)} " + " ".join(sets))
            g_txt = []
            for g in p.groups:
                n_conn = next(len(x.dst_vr) for x in c.groups if x.src is g.src)  # without the extras
                g_txt.append(f"{pos[g.src.name]} {n_conn} {len(g.vr)} " + " ".join(map(str, g.vr)))
            lines.append(f"{len(p.in_vr)} " + " ".join(map(str, p.in_vr)) + f" {int(p.row_bytes > 0)} "
                         f"{len(p.groups)} " + " ".join(g_txt))
            rec = [vr for r in plan.recorders if r.comp is c for vr in r.vr]
            lines.append(f"{len(rec)} " + " ".join(map(str, rec)))
            r = s.recorded[c.name]
            lines.append(f"{r.n} {r.col} " + " ".join(map(str, r.vr)))
        # flush: buffer (component index, 0 = its input history, 1 = its recorder), column, result
        # column, row shift
        where = {id(p.buf): (i, 0) for i, p in enumerate(plan.comps)}
        where.update({id(r.buf): (pos[r.comp.name], 1) for r in plan.recorders})
        lines.append(f"{len(plan.flush)} " + " ".join(
            f"{where[id(f.buf)][0]} {where[id(f.buf)][1]} {f.column} {f.result_col} {f.shift}"
            for f in plan.flush))
        # stimuli: step, component, vr, value
        lines.append(f"{len(s.events)} " + " ".join(
            f"{e.step} {pos[e.comp.name]} {e.vr[0]} {e.value[0]!r}" for e in s.events))
        del plan
    finally:
        for c in comps.values():
            c.fmu.free()
    Path(path).write_text("\n".join(lines) + "\n")
    return s.columns
