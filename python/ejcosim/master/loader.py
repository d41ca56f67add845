"""Run an SSP with the fmpy master: the loader from the SSP's data classes to a running system.

The components become the master's components in SSD element order (the tie-break of the
Gauss–Seidel order, which comes from the connections: :mod:`ejcosim.master.algorithm`; for the
package's closed loop trajectory, controller, plant); the connections its scalar connections,
with the units their connectors declare (:mod:`ejcosim.master.units`: passed on, converted or
refused as :func:`~ejcosim.master.check.check_ssp` says); the default experiment its step, start
and stop time. The parameters each
FMU gets before initialisation are, in increasing priority (SSP 1.0: a later binding overrides
an earlier one):

1. the component's parameter bindings in SSD order (``.ssv`` files and inline sets);
2. extra parameter sets given at run time (a supplier's ``.ssv``), in the order given;
3. single values (``{"ElasticJointRobot": {"k_G[2]": 4.0e4}}`` or arrays by base name).

Every value is checked against the FMU (names, types, units, limits) before anything runs.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.formats.ssp import SSP, read_ssp
from ejcosim.formats.ssv import Parameter, ParameterSet, SSPError, read_ssv
from ejcosim.master.check import ModelInfo, check_parameters, check_ssp, suggest
from ejcosim.master.clock import STEP
from ejcosim.master.execution import Master
from ejcosim.master.fmu import scalar_names
from ejcosim.master.wiring import Connection

__all__ = ["DEFAULT_OUTPUTS", "expand_values", "master_for", "run_ssp", "ssp_parameters", "with_parameters"]

#: What ``run_ssp`` records unless told otherwise.
DEFAULT_OUTPUTS = ("ElasticJointRobot.theta_M", "MotionController.u", "ElasticJointRobot.p_tip")


def expand_values(model: ModelInfo, values: Mapping[str, Any], label: str, component: str) -> ParameterSet:
    """Single values as a parameter set of scalars: an array base name (``k_G``) with a
    sequence of values expands to ``k_G[1]`` … (units taken from the FMU: values are in its
    units). Unknown names and wrong lengths are refused."""
    params: list[Parameter] = []
    for name, value in values.items():
        if name in model.variables:
            names, vals = [name], [value]
        else:
            names = scalar_names(model.variables, name)
            if not names:
                raise SSPError(f"{label}: Parameter {name!r}: {component} has no variable of that name"
                               f"{suggest(name, model.variables)}")
            vals = list(np.atleast_1d(np.asarray(value, dtype=object)).ravel())
            if len(vals) != len(names):
                raise SSPError(f"{label}: Parameter {name!r}: {len(names)} values expected, got {len(vals)}")
        for n, v in zip(names, vals):
            kind = model.variables[n].type
            if kind == "Real":
                if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                    raise SSPError(f"{label}: Parameter {n!r}: {v!r} is not a Real value")
                v = float(v)
            elif kind == "Integer":
                if isinstance(v, bool) or not float(v).is_integer():
                    raise SSPError(f"{label}: Parameter {n!r}: {v!r} is not an Integer value")
                v = int(v)
            elif kind == "Boolean":
                if v not in (True, False, 0, 1):
                    raise SSPError(f"{label}: Parameter {n!r}: {v!r} is not a Boolean value")
                v = bool(v)
            params.append(Parameter(n, kind, v, model.unit_of(n) if kind == "Real" else None))
    return ParameterSet(name=label, parameters=params)


def ssp_parameters(ssp: SSP, models: Mapping[str, ModelInfo],
                   extra: Iterable[tuple[str, str, ParameterSet]] = (),
                   overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """component → {scalar variable: value}, in priority order (module docstring).

    ``extra``: (component, label, set) applied after the bindings; ``overrides``: component →
    {name: value}. Everything is checked; the first problems found are raised together."""
    out: dict[str, dict[str, Any]] = {c.name: {} for c in ssp.ssd.components}
    for comp in ssp.ssd.components:
        for _, ps in ssp.binding_sets(comp.name):
            out[comp.name].update(ps.values())
    errors: list[str] = []
    sets = list(extra)
    for comp, values in (overrides or {}).items():
        if comp not in models:
            raise SSPError(f"parameters for unknown component {comp!r} (components: {', '.join(models)})")
        sets.append((comp, "--set", expand_values(models[comp], values, "--set", comp)))
    for comp, label, ps in sets:
        if comp not in models:
            raise SSPError(f"{label}: unknown component {comp!r} (components: {', '.join(models)})")
        errors += check_parameters(ps, models[comp], label, comp)
        out[comp].update(ps.values())
    if errors:
        raise SSPError("\n".join(errors))
    return out


def with_parameters(ssp: SSP, extra: Iterable[tuple[str, str, ParameterSet]] = (),
                    overrides: Mapping[str, Mapping[str, Any]] | None = None) -> SSP:
    """The SSP with ``extra`` sets and ``overrides`` applied (as :func:`ssp_parameters` does), for a
    tool that reads the archive itself: every component gets exactly one binding,
    ``parameters/<component>_run.ssv``, holding its effective values, all sets named after the
    archive's one set name (``run`` if it binds none) — libcosim applies only a component's first
    binding and Ecos the sets of one name, so anything else would be dropped there."""
    import dataclasses

    from ejcosim.formats.ssd import ParameterBinding

    models = check_ssp(ssp)
    values = ssp_parameters(ssp, models, extra, overrides)
    names = {ps.name for c in ssp.ssd.components for _, ps in ssp.binding_sets(c.name)}
    set_name = names.pop() if len(names) == 1 else "run"
    sets: dict[str, ParameterSet] = {}
    comps = []
    for comp in ssp.ssd.components:
        m = models[comp.name]
        params = [m.parameter(n, v) for n, v in values[comp.name].items()]
        key = f"parameters/{comp.name}_run.ssv"
        if params:
            sets[key] = ParameterSet(name=set_name, parameters=params, units=m.units_for(params),
                                     description=f"effective parameters of {comp.name} for this run")
        comps.append(dataclasses.replace(comp, bindings=[ParameterBinding(source=key)] if params else []))
    return dataclasses.replace(ssp, ssd=dataclasses.replace(ssp.ssd, components=comps), parameter_sets=sets)


def master_for(ssp: SSP, fmu_paths: Mapping[str, Path], algorithm: str = "gauss-seidel",
               clock: str = "float", step: float | None = None, loop: str = "auto",
               warn_units: bool = True) -> Master:
    """A :class:`~ejcosim.master.Master` for the SSP's system (FMUs at ``fmu_paths`` by component);
    ``loop``: :data:`~ejcosim.master.LOOPS`; ``warn_units``: the master's unit warnings (off
    where :func:`~ejcosim.master.check.check_ssp` has given them)."""
    de = ssp.ssd.default_experiment
    h = step or (de.step_size if de and de.step_size else None)
    if h is None:
        h = STEP

    def unit(element: str, connector: str) -> str | None:
        comp = ssp.ssd.component(element)
        k = comp.connector(connector) if comp is not None else None
        return k.unit if k is not None else None

    conns = [Connection(c.start_element, c.start_connector, c.end_element, c.end_connector,
                        unit(c.start_element, c.start_connector), unit(c.end_element, c.end_connector))
             for c in ssp.ssd.connections]
    names = [c.name for c in ssp.ssd.components]
    return Master({n: fmu_paths[n] for n in names}, conns, step=h, algorithm=algorithm, clock=clock,
                  loop=loop, units=ssp.ssd.units, warn_units=warn_units)


def run_ssp(source: SSP | str | os.PathLike, stop_time: float | None = None, *,
            ssv: Sequence[tuple[str, ParameterSet | str | os.PathLike]] = (),
            parameters: Mapping[str, Mapping[str, Any]] | None = None,
            outputs: Iterable[str] = DEFAULT_OUTPUTS, algorithm: str = "gauss-seidel",
            clock: str = "float", progress: bool = False, timing: dict | None = None,
            loop: str = "auto") -> np.ndarray:
    """Run an SSP (an :class:`SSP`, or the path of an archive, folder or ``.ssd``) with the fmpy
    master and return its result array (:meth:`Master.run`: field ``time`` and one per recorded
    scalar).

    ``stop_time``: default the SSD's DefaultExperiment stopTime; ``ssv``: (component, set or
    ``.ssv`` path) applied after the bindings; ``parameters``: single overrides, last;
    ``algorithm``, ``clock``, ``loop``: see :class:`~ejcosim.master.Master`; ``timing``: a dict that receives
    the master's wall times (set-up, stepping).
    """
    ssp = source if isinstance(source, SSP) else read_ssp(source)
    models = check_ssp(ssp)
    extra = []
    for comp, s in ssv:
        ps = s if isinstance(s, ParameterSet) else read_ssv(s)
        extra.append((comp, str(s) if not isinstance(s, ParameterSet) else f"parameter set {s.name!r}", ps))
    params = ssp_parameters(ssp, models, extra, parameters)
    de = ssp.ssd.default_experiment
    t0 = de.start_time if de and de.start_time is not None else 0.0
    stop = stop_time if stop_time is not None else (de.stop_time if de else None)
    if stop is None:
        raise SSPError(f"{ssp.ssd_file}: no stop time (give one, or a DefaultExperiment stopTime)")
    with tempfile.TemporaryDirectory(prefix="ejcosim_ssp_") as tmp:
        paths = {}
        for comp in ssp.ssd.components:
            p = Path(tmp) / f"{comp.name}.fmu"
            p.write_bytes(ssp.resource(comp.source))
            paths[comp.name] = p
        master = master_for(ssp, paths, algorithm, clock, loop=loop, warn_units=False)  # check_ssp warned
        result = master.run(stop, params, outputs, start_time=t0, progress=progress)
        if timing is not None:
            timing.update(master.timing)
    return result
