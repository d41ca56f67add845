"""Consistency of an SSP with its FMUs, and validation of a parameter set against an FMU.

:func:`check_ssp` compares the system structure with the model descriptions of the FMUs it
references and raises one :class:`~ejcosim.formats.ssv.SSPError` listing every problem, each line
naming the file, the element and the name:

- components: the source is an FMI 2.0 co-simulation FMU;
- connectors: an FMU variable of that name, kind = causality, same type and unit (a connector
  may give the unit of an FMU variable that has none); SSD unit definitions equal to the FMU's
  definitions of the same name;
- connections: both ends declared connectors of existing components, output → input, same type,
  units that :func:`~ejcosim.master.units.match_units` passes or converts (SSP 1.0; one
  :class:`~ejcosim.master.units.UnitWarning` per connection between a unit and none), each input
  driven once;
- parameter bindings: every parameter is a settable variable of the FMU (causality parameter or
  input, not constant) of the same type and unit, with a finite value inside the FMU's
  [min, max]; SSP 1.0 would let a tool ignore a name it does not find — this package never does;
- the default experiment: a positive step that divides the simulated interval.

:func:`validate_parameter_set` is the supplier check of one ``.ssv`` against one FMU: the same
static checks, then the FMU itself — instantiated, the values set, initialised — so its own
physical refusals (stiffness ≤ 0, an inertia matrix that is not positive definite on the
workspace, …) are reported; plus warnings where a value is more than ``factor`` times away from
the reference (the FMU default, or the set it replaces).
"""

from __future__ import annotations

import copy
import difflib
import io
import math
import warnings
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from ejcosim.formats import limits as archives
from ejcosim.formats.ssd import FMU_TYPE
from ejcosim.formats.ssp import SSP
from ejcosim.formats.ssv import Parameter, ParameterSet, SSPError, Unit, same_dimension
from ejcosim.master.units import UnitMismatch, UnitWarning, match_units, unit_definitions

__all__ = ["ModelInfo", "Report", "check_parameters", "check_ssp", "model_info", "same_unit", "suggest",
           "validate_parameter_set"]

#: FMI 2.0 causality each SSP connector kind stands for.
KIND_CAUSALITY = {"input": "input", "output": "output", "parameter": "parameter",
                  "calculatedParameter": "calculatedParameter"}


@dataclass
class ModelInfo:
    """What the checks need from a model description."""

    source: str  #: where the FMU came from (for messages)
    identifier: str  #: co-simulation model identifier
    variables: dict[str, Any]  #: name → fmpy ScalarVariable
    units: dict[str, Unit]  #: unit definitions by name
    guid: str = ""

    def unit_of(self, name: str) -> str | None:
        v = self.variables[name]
        return v.declaredType.unit if v.unit is None and v.declaredType is not None else v.unit

    def parameter(self, name: str, value: Any, description: str | None = None) -> Parameter:
        """An SSV parameter of this model's variable ``name`` with ``value``: its type, and for a
        Real its unit ("1" where the FMU declares none: dimensionless)."""
        kind = self.variables[name].type
        unit = (self.unit_of(name) or "1") if kind == "Real" else None
        return Parameter(name, kind, value, unit, description)

    def units_for(self, params: Iterable[Parameter]) -> list[Unit]:
        """The unit definitions a set of these parameters needs, by name (the FMU's; a bare unit such
        as "1" where the FMU defines none)."""
        used = sorted({p.unit for p in params if p.unit})
        return [self.units[u] if u in self.units else Unit(u, {}) for u in used]

    def default(self, name: str) -> float | int | bool | str | None:
        """The start value of a variable, typed (None if it has none)."""
        v = self.variables[name]
        if v.start is None:
            return None
        return _typed(v.type, v.start)


def _typed(kind: str, text: str) -> float | int | bool | str:
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text in ("true", "1")
    return text


#: FMI 3.0 variable types by their FMI 2.0 names (the package's FMUs use these three).
_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer"}


def _fmi2_typed(v: Any) -> Any:
    """An fmpy model variable of an FMI 3.0 description with its FMI 2.0 type name (Float64 ->
    Real, Int32 -> Integer): the checks and masters compare types by those names."""
    if v.type not in _FMI3_TYPES:
        return v
    v = copy.copy(v)
    v.type = _FMI3_TYPES[v.type]
    return v


def model_info(fmu: bytes | str | Path, source: str = "") -> ModelInfo:
    """The model description of an FMU (bytes of the ``.fmu`` or its path); :class:`SSPError`
    if it is neither an FMI 2.0 nor an FMI 3.0 co-simulation FMU (FMI 3.0's Float64 and Int32
    variables are given the FMI 2.0 type names Real and Integer),
    :class:`~ejcosim.formats.limits.ArchiveError` if the archive is beyond the size limits (checked from
    its directory; modelDescription.xml is stream-read with its cap, and fmpy parses only that)."""
    label = source or str(fmu)
    with archives.open_zip(fmu, label, fmu=True) as zf:
        xml = archives.read_member(zf, "modelDescription.xml", label)
    if xml is None:
        raise SSPError(f"{label}: not a valid FMU: it has no modelDescription.xml")
    only = io.BytesIO()
    with zipfile.ZipFile(only, "w") as z:  # fmpy reads the model description from an archive
        z.writestr("modelDescription.xml", xml)
    try:
        md = read_model_description(only)
    except Exception as e:  # noqa: BLE001 - fmpy raises plain exceptions for bad archives and XML
        raise SSPError(f"{label}: not a valid FMU: {e}") from None
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        raise SSPError(f"{label}: not an FMI 2.0 or 3.0 co-simulation FMU (fmiVersion {md.fmiVersion})")
    units = unit_definitions(md)
    variables = {v.name: _fmi2_typed(v) for v in md.modelVariables}
    return ModelInfo(label, md.coSimulation.modelIdentifier, variables, units, md.guid)


def same_unit(a: str | None, b: str | None) -> bool:
    """Unit names equal, with no unit, ``""`` and ``"1"`` all meaning dimensionless."""
    return (a or "1") == (b or "1")


def suggest(name: str, names: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest names (or array base names), or ``""``."""
    pool = set(names)
    pool |= {n.split("[")[0] for n in pool}  # array base names too
    close = difflib.get_close_matches(name, sorted(pool), n=3, cutoff=0.75)
    return f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""


def _limits(v: Any) -> tuple[float, float]:
    lo = float(v.min) if v.min not in (None, "") else -math.inf
    hi = float(v.max) if v.max not in (None, "") else math.inf
    return lo, hi


def check_parameter(p: Parameter, model: ModelInfo, label: str, component: str,
                    units: Mapping[str, Unit] | None = None) -> list[str]:
    """Problems of one parameter value for one FMU (empty: none). ``units``: the unit
    definitions in scope for the parameter (its file's)."""
    where = f"{label}: Parameter {p.name!r}"
    v = model.variables.get(p.name)
    if v is None:
        return [f"{where}: {component} ({model.source}) has no variable of that name"
                f"{suggest(p.name, model.variables)}"]
    out = []
    if v.causality not in ("parameter", "input") or v.variability == "constant" or (
            v.causality == "parameter" and v.initial not in (None, "exact", "approx")):
        out.append(f"{where}: {component}.{p.name} cannot be set (causality {v.causality}, "
                   f"variability {v.variability})")
    if p.type != v.type:
        out.append(f"{where}: type mismatch: ssv:{p.type} for the {v.type} variable {component}.{p.name}")
        return out
    if p.type == "Real":
        fmu_unit = model.unit_of(p.name)
        if not same_unit(p.unit, fmu_unit):
            out.append(f"{where}: unit mismatch: {p.unit or 'none'!r} for {component}.{p.name}, whose unit "
                       f"is {fmu_unit or 'none'!r}")
        elif p.unit and units and p.unit in units and fmu_unit in model.units and \
                not same_dimension(units[p.unit], model.units[fmu_unit]):
            out.append(f"{where}: unit {p.unit!r} is defined as {units[p.unit].base} in the file but as "
                       f"{model.units[fmu_unit].base} by {component}")
    if p.type in ("Real", "Integer"):
        x = float(p.value)
        lo, hi = _limits(v)
        if not math.isfinite(x):
            out.append(f"{where}: value {p.value} is not finite")
        elif not lo <= x <= hi:
            out.append(f"{where}: value {p.value!r} is outside {component}.{p.name}'s range "
                       f"[{lo:g}, {hi:g}]")
    return out


def check_parameters(ps: ParameterSet, model: ModelInfo, label: str, component: str) -> list[str]:
    """Problems of a parameter set for one FMU (empty: none)."""
    units = {u.name: u for u in ps.units}
    return [m for p in ps.parameters for m in check_parameter(p, model, label, component, units)]


def experiment_steps(ssp: SSP, stop_time: float | None, tool: str) -> tuple[float, float, float, int]:
    """The fixed-step run of ``ssp`` by ``tool`` (its name, for messages): ``(t0, stop, h, n)`` —
    the DefaultExperiment's start time t0 (s, default 0), ``stop_time`` or else its stopTime (s),
    its ``osp:FixedStepAlgorithm`` base step h (s), and the number of steps n, (stop - t0)/h as a
    whole number in integer nanoseconds. :class:`SSPError` naming the file if one is missing or
    the run is no whole number of steps."""
    de = ssp.ssd.default_experiment
    if de is None or de.step_size is None:
        raise SSPError(f"{ssp.ssd_file}: DefaultExperiment: {tool} needs the osp:FixedStepAlgorithm "
                       "baseStepSize annotation")
    t0 = de.start_time or 0.0
    stop = stop_time if stop_time is not None else de.stop_time
    if stop is None:
        raise SSPError(f"{ssp.ssd_file}: no stop time (give one, or a DefaultExperiment stopTime)")
    h_ns, t0_ns, stop_ns = round(de.step_size * 1e9), round(t0 * 1e9), round(stop * 1e9)
    n = (stop_ns - t0_ns) // h_ns if h_ns > 0 else 0
    if n < 1 or t0_ns + n * h_ns != stop_ns:
        raise SSPError(f"{ssp.ssd_file}: stop time {stop} s is not a whole number of steps of "
                       f"{de.step_size} s after {t0} s")
    return t0, stop, de.step_size, n


def _check_experiment(ssp: SSP) -> list[str]:
    de = ssp.ssd.default_experiment
    if de is None:
        return []
    out = []
    file = ssp.ssd_file
    if de.step_size is not None and not de.step_size > 0:
        out.append(f"{file}: osp:FixedStepAlgorithm: baseStepSize {de.step_size} must be > 0")
    t0 = de.start_time or 0.0
    if de.stop_time is not None:
        if not de.stop_time > t0:
            out.append(f"{file}: DefaultExperiment: stopTime {de.stop_time} must be after startTime {t0}")
        elif de.step_size and de.step_size > 0:
            n = (de.stop_time - t0) / de.step_size
            if abs(n - round(n)) > 1e-6:
                out.append(f"{file}: DefaultExperiment: stopTime - startTime = {de.stop_time - t0} s is not "
                           f"a whole number of steps of {de.step_size} s")
    return out


def check_ssp(ssp: SSP) -> dict[str, ModelInfo]:
    """Check an SSP against its FMUs (module docstring); returns the model descriptions by
    component name, raises :class:`SSPError` listing every problem."""
    file = ssp.ssd_file
    errors: list[str] = []
    models: dict[str, ModelInfo] = {}
    for comp in ssp.ssd.components:
        where = f"{file}: Component {comp.name!r}"
        if comp.type != FMU_TYPE:
            errors.append(f"{where}: type {comp.type!r} is not supported (only {FMU_TYPE})")
            continue
        if comp.implementation not in (None, "any", "CoSimulation"):
            errors.append(f"{where}: implementation {comp.implementation!r}: the FMUs are co-simulation only")
        try:
            models[comp.name] = m = model_info(ssp.resource(comp.source), f"{ssp.origin}/{comp.source}")
        except SSPError as e:
            errors.append(f"{where}: source {comp.source!r}: {e}")
            continue
        for k in comp.connectors:
            cw = f"{file}: Connector {k.name!r} of Component {comp.name!r}"
            v = m.variables.get(k.name)
            if v is None:
                errors.append(f"{cw}: the FMU has no variable of that name{suggest(k.name, m.variables)}")
                continue
            if KIND_CAUSALITY.get(k.kind) != v.causality:
                errors.append(f"{cw}: kind {k.kind!r} but the FMU variable's causality is {v.causality!r}")
            if k.type is not None and k.type != v.type:
                errors.append(f"{cw}: type mismatch: ssc:{k.type} for the FMU's {v.type} variable")
            if k.type == "Real" and k.unit is not None:
                if m.unit_of(k.name) and not same_unit(k.unit, m.unit_of(k.name)):
                    errors.append(f"{cw}: unit mismatch: {k.unit!r}, the FMU variable's unit is "
                                  f"{m.unit_of(k.name) or 'none'!r}")
                if k.unit != "1" and ssp.ssd.unit(k.unit) is None:
                    errors.append(f"{cw}: unit {k.unit!r} is not defined in the SSD's Units")
        for u in ssp.ssd.units:
            if u.name in m.units and not same_dimension(u, m.units[u.name]):
                errors.append(f"{file}: Unit {u.name!r} is defined as {u.base} but as {m.units[u.name].base} "
                              f"by Component {comp.name!r}")
        for label, ps in ssp.binding_sets(comp.name):
            errors += check_parameters(ps, m, label, comp.name)
    driven: dict[tuple[str, str], str] = {}
    for c in ssp.ssd.connections:
        cw = f"{file}: Connection {str(c)!r}"
        ends = []
        for elem, conn, role in ((c.start_element, c.start_connector, "start"),
                                 (c.end_element, c.end_connector, "end")):
            comp = ssp.ssd.component(elem)
            if comp is None:
                errors.append(f"{cw}: {role}Element {elem!r} is not a component of the system")
                break
            k = comp.connector(conn)
            if k is None:
                errors.append(f"{cw}: {role}Connector {conn!r} is not a declared connector of Component "
                              f"{elem!r}{suggest(conn, [x.name for x in comp.connectors])}")
                break
            m = models.get(elem)
            v = m.variables.get(conn) if m else None
            if v is None:
                break  # reported with the connector
            ends.append((k, v, m))
        if len(ends) != 2:
            continue
        (k1, v1, m1), (k2, v2, m2) = ends
        if v1.causality != "output" or v2.causality != "input":
            errors.append(f"{cw}: must go from an output to an input ({v1.causality} -> {v2.causality})")
        if v1.type != v2.type:
            errors.append(f"{cw}: type mismatch: {v1.type} -> {v2.type}")
        elif v1.type == "Real":
            u1, u2 = k1.unit or m1.unit_of(v1.name), k2.unit or m2.unit_of(v2.name)
            ssd_units = {u.name: u for u in ssp.ssd.units}
            defs1 = {**m1.units, **ssd_units} if k1.unit else {**ssd_units, **m1.units}
            defs2 = {**m2.units, **ssd_units} if k2.unit else {**ssd_units, **m2.units}
            try:
                note = match_units(u1, defs1, u2, defs2).note
            except UnitMismatch as e:
                errors.append(f"{cw}: unit mismatch: {u1 or 'none'!r} -> {u2 or 'none'!r}: {e}")
            else:
                if note:
                    warnings.warn(f"{cw}: {note}", UnitWarning, stacklevel=2)
        key = (c.end_element, c.end_connector)
        if key in driven:
            errors.append(f"{cw}: input {c.end_element}.{c.end_connector} is already driven by {driven[key]}")
        driven[key] = f"{c.start_element}.{c.start_connector}"
    errors += _check_experiment(ssp)
    if errors:
        head = f"{file}: {len(errors)} problems:\n  " if len(errors) > 1 else ""
        raise SSPError(head + "\n  ".join(errors))
    return models


# --------------------------------------------------------------------- supplier validation


@dataclass
class Report:
    """Outcome of :func:`validate_parameter_set`: ``errors`` refuse the set, ``warnings`` do not."""

    label: str
    component: str
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    checked: int = 0  #: number of parameters checked

    @property
    def ok(self) -> bool:
        return not self.errors

    def text(self) -> str:
        """A human-readable summary (one line per problem)."""
        status = "OK" if self.ok else "REFUSED"
        lines = [f"{self.label}: {status} for {self.component} ({self.checked} parameters, "
                 f"{len(self.errors)} errors, {len(self.warnings)} warnings)"]
        lines += [f"  error: {e}" for e in self.errors] + [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def validate_parameter_set(ps: ParameterSet, fmu: str | Path, label: str, component: str | None = None,
                           base: Mapping[str, Any] | None = None, initialize: bool = True,
                           factor: float = 3.0) -> Report:
    """Validate a parameter set (e.g. a supplier's) against an FMU (module docstring).

    ``base``: parameter values applied before the set (e.g. those the SSP already binds); the
    reference for the plausibility warnings is ``base`` where it defines the name, else the FMU
    default; ``initialize``: also instantiate and initialise the FMU with ``base`` and the set
    applied, reporting its refusals.
    """
    m = model_info(Path(fmu))
    comp = component or m.identifier
    rep = Report(label, comp, checked=len(ps.parameters))
    rep.errors = check_parameters(ps, m, label, comp)
    for p in ps.parameters:
        if p.type != "Real" or p.name not in m.variables or m.variables[p.name].type != "Real":
            continue
        ref = base.get(p.name) if base and p.name in base else m.default(p.name)
        if not isinstance(ref, float) or ref == 0.0:
            continue
        x = float(p.value)
        if x * ref < 0:
            rep.warnings.append(f"{label}: Parameter {p.name!r}: sign differs from the reference "
                                f"{ref:.6g} ({x:.6g})")
        elif x != 0.0 and max(abs(x / ref), abs(ref / x)) > factor:
            rep.warnings.append(f"{label}: Parameter {p.name!r}: {x:.6g} is {abs(x / ref):.3g} times the "
                                f"reference {ref:.6g}")
    if initialize and rep.ok:
        from ejcosim.master.fmu import FMU, FMUError

        values = dict(base or {})
        values.update(ps.values())
        try:
            with FMU(fmu, comp) as f:
                for name, value in values.items():
                    f.set({name: value})
                f.initialize()
        except (FMUError, ValueError) as e:
            rep.errors.append(f"{label}: refused by {comp} at initialisation: {e}")
    return rep
