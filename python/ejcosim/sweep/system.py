"""The base system of a sweep, resolved on the client into plain, picklable data.

:func:`resolve_system` turns the spec's base (the built-in closed loop from the FMU folder, or an
``.ssp``/``.ssd``) into a :class:`System`: each component's FMU by SHA-256 (the bytes are kept
apart, in :attr:`System.blobs`, and shipped to the workers once), the connections, step order,
step size, start and stop time, and the base parameters as scalars. :func:`variant_parameters`
gives one variant's parameter overrides as scalars, checked against the FMUs' types and ranges.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ejcosim import paths
from ejcosim.experiments.runs import EJR, MC, TG
from ejcosim.formats.ssv import SSPError
from ejcosim.master.check import ModelInfo, check_parameters, model_info
from ejcosim.master.execution import STEP, Connection
from ejcosim.master.loader import expand_values
from ejcosim.metrics import PTPTiming
from ejcosim.sweep.spec import SpecError, SweepSpec, Variable, Variant
from ejcosim.system.paper import CLOSED_LOOP_CONNECTIONS

__all__ = ["System", "resolve", "resolve_system", "variant_parameters"]

CLOSED_LOOP = "closed-loop"


@dataclass(frozen=True)
class System:
    """A co-simulation system as data: what a worker needs to run one variant."""

    label: str  #: "closed-loop" or the SSP it came from
    fmus: dict[str, str]  #: component → SHA-256 of its .fmu
    fmu_paths: dict[str, str]  #: component → absolute path of the .fmu on the client (shared-path mode)
    connections: tuple[Connection, ...]
    order: tuple[str, ...]  #: step order
    step: float  #: communication step (s)
    start_time: float  #: s
    stop_time: float  #: s
    algorithm: str  #: "gauss-seidel" or "jacobi"
    parameters: dict[str, dict[str, Any]]  #: base parameters, component → {scalar name: value}
    blobs: dict[str, bytes] = field(default_factory=dict, repr=False, compare=False)
    #: SHA-256 → .fmu bytes (client side; shipped to the workers once, not with each task)
    models: dict[str, ModelInfo] = field(default_factory=dict, repr=False, compare=False)
    #: component → model description (client side)

    def without_blobs(self) -> System:
        """The same system without the client-side bytes and model descriptions (what a task
        carries)."""
        return System(self.label, self.fmus, self.fmu_paths, self.connections, self.order, self.step,
                      self.start_time, self.stop_time, self.algorithm, self.parameters)

    def identity(self) -> dict[str, Any]:
        """What the results depend on (for the sweep's hash): FMUs, wiring, times, parameters."""
        return {"fmus": self.fmus, "connections": [list(c.__dict__.values()) for c in self.connections],
                "order": list(self.order), "step": self.step, "start_time": self.start_time,
                "stop_time": self.stop_time, "algorithm": self.algorithm, "parameters": self.parameters}

    def nominal(self, component: str, scalar: str) -> Any:
        """The value a scalar has in the base system: base parameter, else the FMU's start value."""
        if scalar in self.parameters.get(component, {}):
            return self.parameters[component][scalar]
        return self.models[component].default(scalar)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def resolve_system(spec: SweepSpec, fmu_dir: str | Path | None = None) -> System:
    """The spec's base system (module docstring); raises :class:`SpecError` naming the spec
    field for unknown components or variables, SSPError for a bad SSP."""
    if spec.system == CLOSED_LOOP:
        order = (TG, MC, EJR)
        files = {n: paths.fmu_path(n, fmu_dir) for n in order}
        blobs_by_comp = {n: p.read_bytes() for n, p in files.items()}
        models = {n: model_info(b, str(files[n])) for n, b in blobs_by_comp.items()}
        conns, step, t0, base, default_stop = CLOSED_LOOP_CONNECTIONS, STEP, 0.0, {}, None
        fmu_paths = {n: str(p.resolve()) for n, p in files.items()}
        label = CLOSED_LOOP
    else:
        from ejcosim.formats.ssp import read_ssp
        from ejcosim.master.check import check_ssp
        from ejcosim.master.loader import master_for, ssp_parameters

        src = Path(spec.system)
        if not src.exists():
            raise SpecError(f"{spec.source}: base.system: {src}: no such file (an .ssp, a folder or an .ssd, "
                            "or \"closed-loop\")")
        ssp = read_ssp(src)
        models = check_ssp(ssp)
        base = ssp_parameters(ssp, models)
        m = master_for(ssp, {c.name: Path(c.name) for c in ssp.ssd.components})
        conns, order, step = tuple(m.connections), tuple(m.order), m.step
        de = ssp.ssd.default_experiment
        t0 = de.start_time if de and de.start_time is not None else 0.0
        default_stop = de.stop_time if de else None
        blobs_by_comp = {c.name: ssp.resource(c.source) for c in ssp.ssd.components}
        fmu_paths = {}
        label = str(src)
    # the spec's base overrides, expanded to scalars and checked against the FMUs
    for comp, values in spec.parameters.items():
        if comp not in models:
            raise SpecError(f"{spec.source}: base.parameters.{comp}: no such component "
                            f"(components: {', '.join(models)})")
        try:
            ps = expand_values(models[comp], values, f"{spec.source}: base.parameters", comp)
        except SSPError as e:
            raise SpecError(str(e)) from None
        errors = check_parameters(ps, models[comp], f"{spec.source}: base.parameters", comp)
        if errors:
            raise SpecError("\n".join(errors))
        base.setdefault(comp, {}).update(ps.values())
    base = {c: dict(v) for c, v in base.items() if v}
    shas = {n: _sha(b) for n, b in blobs_by_comp.items()}
    system = System(label, shas, fmu_paths, tuple(conns), tuple(order), step, t0, 0.0, spec.algorithm,
                    base, {shas[n]: b for n, b in blobs_by_comp.items()}, models)
    for v in spec.variables:
        _check_variable(system, v, spec.source)
    if spec.experiment == "cp" and TG in models and system.nominal(TG, "mode") != 2:
        raise SpecError(f"{spec.source}: base.experiment 'cp' needs the {TG} in CP mode (mode = 2) and the "
                        "plant at the path's start posture: use system = \"ssp/CP.ssp\" (make ssp)")
    stop = spec.stop_time
    if stop is None:
        if spec.experiment == "ptp":
            tm = ptp_timing_of(system, {})
            stop = t0 + tm.t_start + 2 * (tm.T_move + tm.T_dwell)
        else:
            stop = default_stop if default_stop is not None else 3.0
    return System(label, shas, fmu_paths, tuple(conns), tuple(order), step, t0, float(stop), spec.algorithm,
                  base, system.blobs, models)


def element_names(system: System, v: Variable, component: str) -> list[str]:
    """The scalar names a variable sets on one component."""
    from ejcosim.master.fmu import scalar_names

    names = scalar_names(system.models[component].variables, v.name)
    if v.elements is None:
        return names
    return [names[e - 1] for e in v.elements]


def _check_variable(system: System, v: Variable, source: str) -> None:
    where = f"{source}: variable {v.label!r}"
    for comp in v.components:
        if comp not in system.models:
            raise SpecError(f"{where}: components: no component {comp!r} "
                            f"(components: {', '.join(system.models)})")
        from ejcosim.master.fmu import scalar_names

        names = scalar_names(system.models[comp].variables, v.name)
        if not names:
            raise SpecError(f"{where}: {comp} has no variable {v.name!r}")
        var = system.models[comp].variables[names[0]]
        if var.causality != "parameter":
            raise SpecError(f"{where}: {comp}.{names[0]} is not a parameter (causality {var.causality})")
        scalar = len(names) == 1 and names[0] == v.name
        if v.elements is not None and (scalar or max(v.elements) > len(names)):
            raise SpecError(f"{where}: elements {list(v.elements)}: {comp}.{v.name} has "
                            f"{len(names)} element(s)")
        if (v.random or v.factors is not None) and var.type != "Real":
            raise SpecError(f"{where}: {comp}.{names[0]} is {var.type}: only Real variables take "
                            "distributions or factors (use values)")
        if v.random and v.elements is None and len(names) > 1:
            pass  # all elements: handled by element_names


def columns_of(system: System, v: Variable) -> list[str]:
    """The results-table columns of a variable: ``label[i]`` per element of an array variable,
    ``label`` for a scalar or a grid variable set as a whole."""
    if not v.random:
        return [v.label]
    names = element_names(system, v, v.components[0])
    idx = v.elements or tuple(range(1, len(names) + 1))
    return [v.label] if len(names) == 1 and names[0] == v.name else [f"{v.label}[{i}]" for i in idx]


def resolve(spec: SweepSpec, fmu_dir: str | Path | None = None) -> tuple[SweepSpec, System]:
    """The system and the spec with every array variable's elements made explicit (so that the
    draws, the columns and the hash do not depend on defaults)."""
    from dataclasses import replace

    system = resolve_system(spec, fmu_dir)
    variables = []
    for v in spec.variables:
        names = element_names(system, v, v.components[0])
        if v.elements is None and not (len(names) == 1 and names[0] == v.name):
            v = replace(v, elements=tuple(range(1, len(names) + 1)))
        variables.append(v)
    return replace(spec, variables=tuple(variables)), system


def variant_parameters(system: System, spec: SweepSpec, variant: Variant) -> tuple[dict[str, dict[str, Any]],
                                                                                  dict[str, Any]]:
    """(component → {scalar: value} overrides of this variant, table columns → value).

    Relative values are factors on each component's nominal value; the table records the value
    on the variable's first component. Raises SpecError if a value is outside the FMU's range
    or of the wrong type (the message names the variant and the variable)."""
    over: dict[str, dict[str, Any]] = {}
    cols: dict[str, Any] = {}
    for v in spec.variables:
        x = variant.values[v.label]
        for ci, comp in enumerate(v.components):
            names = element_names(system, v, comp)
            if v.random:
                xs = list(x) if len(x) == len(names) else list(x) * len(names)
                if len(xs) != len(names):
                    raise SpecError(f"{spec.source}: variable {v.label!r}: {len(names)} elements on {comp}, "
                                    f"{len(x)} drawn")
                vals = [system.nominal(comp, n) * f if v.is_relative else f for n, f in zip(names, xs)]
            elif v.factors is not None:
                vals = [system.nominal(comp, n) * x for n in names]
            elif isinstance(x, tuple):
                if len(x) != len(names):
                    raise SpecError(f"{spec.source}: variable {v.label!r}: value {list(x)} has {len(x)} "
                                    f"elements, {comp}.{v.name} {len(names)}")
                vals = list(x)
            else:
                vals = [x] * len(names)
            over.setdefault(comp, {}).update(zip(names, vals))
            if ci == 0:
                if v.random:
                    for c, val in zip(columns_of(system, v), vals):
                        cols[c] = val
                else:
                    cols[v.label] = list(x) if isinstance(x, tuple) else x
    for comp, values in over.items():
        label = f"{spec.source}: variant {variant.index}"
        try:
            ps = expand_values(system.models[comp], values, label, comp)
        except SSPError as e:
            raise SpecError(str(e)) from None
        errors = check_parameters(ps, system.models[comp], label, comp)
        if errors:
            raise SpecError("\n".join(errors))
        over[comp] = ps.values()
    return over, cols


def ptp_timing_of(system: System, overrides: Mapping[str, Mapping[str, Any]]) -> PTPTiming:
    """PTP timing (s) from the trajectory's effective parameters: variant overrides, base, FMU
    defaults."""
    def get(name: str) -> float:
        if name in overrides.get(TG, {}):
            return float(overrides[TG][name])
        return float(system.nominal(TG, name))

    if TG not in system.models:
        raise SpecError(f"{system.label}: experiment 'ptp' needs a component named {TG}")
    return PTPTiming(get("t_start"), get("T_move"), get("T_dwell"))
