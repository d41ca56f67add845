"""The wiring of the master (SPEC 7): its components' FMI calls and input buffers, the connections
expanded into one fmi2GetReal per connected source and one fmi2SetReal per destination, and the
checks of every connection (output → input, Real, units: :mod:`ejcosim.master.units`).

Each component holds raw ctypes functions of its FMI version (:attr:`FMU.calls
<ejcosim.master.fmu.FMU.calls>`: fmi2GetReal, fmi2SetReal, fmi2DoStep or fmi3GetFloat64,
fmi3SetFloat64, fmi3DoStep), called with ready-made ctypes arguments, so that one system may mix
FMI 2.0 and FMI 3.0 components. A connection whose units differ is converted on the input buffer
after the gets and before the set (:class:`~ejcosim.master.units.UnitConversion`).
"""

from __future__ import annotations

import ctypes
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ejcosim.errors import EjcosimError
from ejcosim.formats.ssv import Unit
from ejcosim.master.fmu import FMU
from ejcosim.master.units import UnitConversion, UnitMismatch, UnitWarning, match_units, unit_definitions

__all__ = ["Component", "Connection", "MasterError", "SourceGroup", "Stimulus", "call_error", "n_tail",
           "stimuli_events", "transfer", "wire"]


class MasterError(EjcosimError, RuntimeError):
    """A co-simulation failed: the message names the component, the FMI call and the time."""


@dataclass(frozen=True)
class Connection:
    """``src.src_var`` (an output) feeds ``dst.dst_var`` (an input); array names expand by index.

    ``src_unit``, ``dst_unit``: the unit of each end where the system declares one (an SSD
    connector's), else None: the FMU variable's own."""

    src: str  #: source component name
    src_var: str  #: output variable (scalar name or array base name)
    dst: str  #: destination component name
    dst_var: str  #: input variable
    src_unit: str | None = None  #: declared unit of the output (None: the FMU's)
    dst_unit: str | None = None  #: declared unit of the input (None: the FMU's)


class SourceGroup(NamedTuple):
    """The inputs of one destination from one source: one fmi2GetReal of ``n`` outputs."""

    src: Component  #: the source component
    vr: Any  #: ctypes uint array of the source's output value references
    n: Any  #: their number, as c_size_t
    ptr: Any  #: POINTER(c_double) to the group's first value in the destination's input buffer
    dst_vr: tuple[int, ...]  #: the destination's input value references, one per output
    #: (index in the group, conversion) of each converted value
    conversions: tuple[tuple[int, UnitConversion], ...]


@dataclass
class Component:
    """Run-time data of one component: the FMU, its raw FMI calls and its input buffer."""

    name: str  #: component (instance) name
    fmu: FMU  #: the instance
    get: Any = None  #: raw fmi2GetReal / fmi3GetFloat64 (no argtypes: called with ready ctypes objects)
    set: Any = None  #: raw fmi2SetReal / fmi3SetFloat64
    step: Any = None  #: raw fmi2DoStep / fmi3DoStep
    handle: Any = None  #: the fmi2Component / fmi3Instance as a ctypes c_void_p
    fast_handle: Any = None  #: the same pointer as POINTER(c_char), cheaper for ctypes to pass
    v3: bool = False  #: an FMI 3.0 FMU: gets/sets take nValues, fmi3DoStep four result pointers
    step_tail: tuple[Any, ...] = ()  #: fmi3DoStep's result pointers (FMI 3.0), else ()
    step_results: Any = None  #: the ctypes values step_tail points to (kept alive with it)
    in_vr: Any = None  #: ctypes uint array of all connected Real input value references
    in_val: Any = None  #: ctypes double array of their values
    groups: list[SourceGroup] = field(default_factory=list)  #: one per connected source, in wiring order

    def prepare(self) -> None:
        """Look up the raw FMI calls and the handle (after instantiation)."""
        # Raw function objects without argtypes, called with ready-made ctypes arguments: a
        # third of the cost of a call that converts its arguments (measured 0.43 vs 1.4 µs).
        get, set_, step = self.fmu.calls
        self.get, self.set, self.step = self.fmu.raw(get), self.fmu.raw(set_), self.fmu.raw(step)
        self.v3 = self.fmu.fmi == "3.0"
        if self.v3:  # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            self.step_results = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
            self.step_tail = tuple(ctypes.byref(x) for x in self.step_results)
        self.handle = self.fmu.handle
        self.fast_handle = ctypes.cast(self.handle, ctypes.POINTER(ctypes.c_char))


def n_tail(comp: Component, n: int) -> tuple[int, ...]:
    """The arguments after a get's / set's value array: FMI 3.0's nValues (= n, every variable a
    scalar), nothing for FMI 2.0."""
    return (n,) if comp.v3 else ()


def call_error(comp: Component, call: str, t: float) -> MasterError:
    """The error of a failed FMI call ``call`` of ``comp`` at t (s), with its last messages."""
    msgs = [m for _, m in comp.fmu.messages[-3:]]
    return MasterError(f"{comp.name}: {call} at t = {t:.6f} s failed: {'; '.join(msgs) or 'no message'}")


def wire(comps: Mapping[str, Component], connections: Sequence[Connection],
         units: Mapping[str, Unit] | None = None, warn: bool = True) -> list[tuple[str, str, str, str]]:
    """Check the connections and expand them into per-destination input buffers and per-source
    groups (:attr:`Component.groups`). ``units``: unit definitions of the system (an SSD's) for
    the declared units of :class:`Connection`; ``warn``: one :class:`UnitWarning` per connection
    between a unit and none. Returns the scalar connections (source, output, destination, input)."""
    units = units or {}
    defs = {n: unit_definitions(c.fmu.md) for n, c in comps.items()}
    per_dst: dict[str, list[tuple[str, list[int], list[int], list[tuple[int, UnitConversion]]]]] = \
        {n: [] for n in comps}
    scalars = []
    for c in connections:
        src, dst = comps[c.src].fmu, comps[c.dst].fmu
        label = f"connection {c.src}.{c.src_var} -> {c.dst}.{c.dst_var}"
        try:
            s_names, d_names = src.names(c.src_var), dst.names(c.dst_var)
        except KeyError as e:
            raise MasterError(f"{label}: {e}") from None
        if len(s_names) != len(d_names):
            raise MasterError(f"{label}: {len(s_names)} vs {len(d_names)} elements")
        convs: list[UnitConversion | None] = []
        note = None
        for s, d in zip(s_names, d_names):
            sv, dv = src.variables[s], dst.variables[d]
            where = f"connection {c.src}.{s} -> {c.dst}.{d}"
            if sv.causality != "output" or dv.causality != "input":
                raise MasterError(f"{where}: must be output -> input")
            if sv.type != "Real" or dv.type != "Real":
                raise MasterError(f"{where}: only Real connections")
            su, du = (c.src_unit or sv.unit), (c.dst_unit or dv.unit)
            s_defs = {**defs[c.src], **units} if c.src_unit else {**units, **defs[c.src]}
            d_defs = {**defs[c.dst], **units} if c.dst_unit else {**units, **defs[c.dst]}
            try:
                m = match_units(su, s_defs, du, d_defs)
            except UnitMismatch as e:
                raise MasterError(f"{where}: unit {su or 'none'} vs {du or 'none'}: {e}") from None
            convs.append(m.conversion)
            note = note or m.note
            scalars.append((c.src, s, c.dst, d))
        if note and warn:
            warnings.warn(f"{label}: {note}", UnitWarning, stacklevel=4)
        s_vrs = [src.variables[s].vr for s in s_names]
        d_vrs = [dst.variables[d].vr for d in d_names]
        for grp in per_dst[c.dst]:  # one fmi2GetReal per source component
            if grp[0] == c.src:
                break
        else:
            grp = (c.src, [], [], [])
            per_dst[c.dst].append(grp)
        grp[3].extend((len(grp[1]) + j, x) for j, x in enumerate(convs) if x is not None)
        grp[1].extend(s_vrs)
        grp[2].extend(d_vrs)
    for name, groups in per_dst.items():
        comp = comps[name]
        n = sum(len(g[2]) for g in groups)
        comp.in_vr = (ctypes.c_uint * n)(*[vr for g in groups for vr in g[2]])
        comp.in_val = (ctypes.c_double * n)()
        off = 0
        base = ctypes.addressof(comp.in_val)
        for src, s_vrs, d_vrs, convs in groups:
            k = len(s_vrs)
            ptr = ctypes.cast(base + 8 * off, ctypes.POINTER(ctypes.c_double))
            comp.groups.append(SourceGroup(comps[src], (ctypes.c_uint * k)(*s_vrs), ctypes.c_size_t(k), ptr,
                                           tuple(d_vrs), tuple(convs)))
            off += k
    return scalars


def transfer(comp: Component, t: float, initial: bool = False) -> None:
    """Inputs of ``comp`` from the current outputs of its sources (one get per source group,
    converted where the units differ, one set), at t (s): the propagation of initial values."""
    off = 0
    for g in comp.groups:
        k = g.n.value
        if g.src.get(g.src.handle, g.vr, g.n, g.ptr, *n_tail(g.src, k)) > 1:
            raise call_error(g.src, g.src.fmu.calls[0], t)
        for j, conv in g.conversions:
            comp.in_val[off + j] = conv.apply(comp.in_val[off + j])
        off += k
    n = len(comp.in_vr)
    if n and comp.set(comp.handle, comp.in_vr, ctypes.c_size_t(n), comp.in_val, *n_tail(comp, n)) > 1:
        raise call_error(comp, comp.fmu.calls[1] + (" (initial values)" if initial else ""), t)


class Stimulus(NamedTuple):
    """A change of an unconnected Real input at a communication point."""

    step: int  #: step index k at which it is applied (before the transfers of step k)
    comp: Component  #: the component
    vr: Any  #: ctypes uint array of the one value reference
    value: Any  #: ctypes double array of the one value (the input's unit)


def stimuli_events(comps: Mapping[str, Component], stimuli: Iterable[tuple[float, str, float]],
                   t0: float, h: float) -> list[Stimulus]:
    """Stimuli (time s, ``"Component.scalar"``, value) as :class:`Stimulus`, sorted by step: each
    at the first communication point at or after its time (t0 + k·h, s)."""
    events = []
    for t, spec, value in stimuli:
        name, _, var = spec.partition(".")
        if name not in comps or var not in comps[name].fmu.variables:
            raise MasterError(f"stimulus {spec!r}: expected Component.scalar of {', '.join(comps)}")
        v = comps[name].fmu.variables[var]
        if v.causality != "input" or v.type != "Real":
            raise MasterError(f"stimulus {spec!r}: must be a Real input")
        k = int(np.ceil((t - t0) / h - 1e-9))
        events.append(Stimulus(max(k, 0), comps[name], (ctypes.c_uint * 1)(v.vr),
                               (ctypes.c_double * 1)(value)))
    events.sort(key=lambda e: e.step)
    return events
