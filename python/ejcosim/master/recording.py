"""The recording plan of the master (SPEC 7): which outputs go to which result columns, and the
hot loop's ready-made call arguments that carry them.

Per step and component the loops make one fmi2GetReal per source group, one fmi2SetReal and
one fmi2DoStep — and nothing else: the recorded outputs are taken from those transfers. A
destination whose groups carry recorded values writes them into the rows of a history buffer
(one row per step, flushed into the result every chunk of steps, :func:`flush`) instead of a
fixed input buffer; recorded outputs that no connection carries are appended to a group from the
same source when one exists (fetched with it, after the destination's inputs) and else read by
one extra fmi2GetReal per component and step (a :class:`RecorderCall`). A value that a unit
conversion changes on its way is not the source's output: it is never recorded from the buffer.
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from ejcosim.master.units import UnitConversion
from ejcosim.master.wiring import Component, MasterError, call_error, n_tail

__all__ = ["CHUNK", "CompCall", "Flush", "GroupCall", "LoopPlan", "Recorded", "RecorderCall", "columns_of",
           "flush", "plan", "record_row"]

#: Steps per history buffer of the hot loop (rows flushed into the result at once).
CHUNK = 4096
#: Pointer to double, the type of the hot loop's fixed value-buffer arguments.
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _double_p(address: int) -> Any:
    """A POINTER(c_double) to ``address``."""
    return ctypes.cast(address, _DOUBLE_P)


class Recorded(NamedTuple):
    """The recorded outputs of one component."""

    vr: Any  #: ctypes uint array of their value references
    n: int  #: their number
    col: int  #: the result column of the first


class GroupCall(NamedTuple):
    """One fmi2GetReal of a source group into a destination's row (the Python loop's arguments)."""

    get: Any  #: the source's raw get
    handle: Any  #: the source's handle (POINTER(c_char))
    vr: Any  #: ctypes uint array: the connected outputs, then recorded outputs fetched with them
    n: int  #: number of values fetched
    ptr: Any  #: pointer to the values' place in the row (c_void_p if it moves with the row)
    off: int  #: byte offset of the values in the row
    src: Component  #: the source
    tail: tuple[int, ...]  #: the get's arguments after the values (FMI 3.0's nValues)


class CompCall(NamedTuple):
    """One component's transfers and step in step order (the Python loop's arguments)."""

    comp: Component  #: the component
    handle: Any  #: its handle (POINTER(c_char))
    step: Any  #: its raw doStep
    set: Any  #: its raw set
    in_vr: Any  #: ctypes uint array of its connected inputs
    n_in: int | None  #: their number, None without inputs (no set)
    p_in: Any  #: pointer to its input row (c_void_p moved per step with a history)
    base: int  #: address of the buffer's row 0
    row_bytes: int  #: bytes per history row; 0: one fixed row for every step
    groups: tuple[GroupCall, ...]  #: its source groups
    set_tail: tuple[int, ...]  #: the set's arguments after the values (FMI 3.0's nValues)
    conversions: tuple[tuple[int, UnitConversion], ...]  #: (index in the row, conversion) before the set
    buf: np.ndarray  #: the buffer (rows × values), which the pointers point into


class RecorderCall(NamedTuple):
    """One extra fmi2GetReal per step of recorded outputs no transfer carries, at t_{k+1}."""

    comp: Component  #: the component
    get: Any  #: its raw get
    handle: Any  #: its handle (POINTER(c_char))
    vr: Any  #: ctypes uint array of the outputs
    n: int  #: their number
    ptr: Any  #: c_void_p to this step's row (moved per step)
    base: int  #: address of the buffer's row 0
    row_bytes: int  #: bytes per row
    tail: tuple[int, ...]  #: the get's arguments after the values
    buf: np.ndarray  #: the buffer (chunk × n)


class Flush(NamedTuple):
    """A buffered value's way into the result."""

    buf: np.ndarray  #: the history buffer
    column: int  #: its column in the buffer
    result_col: int  #: the result column
    shift: int  #: row shift: 1 if the value is the source's output at t_{k+1}, else 0 (at t_k)


class LoopPlan(NamedTuple):
    """Everything the loops call, in step order (:func:`plan`)."""

    comps: list[CompCall]  #: per component in step order
    flush: list[Flush]  #: buffered values into the result
    recorders: list[RecorderCall]  #: extra per-step gets


def columns_of(comps: Mapping[str, Component], order: Sequence[str],
               outputs: Iterable[str]) -> tuple[list[str], dict[str, Recorded]]:
    """The result columns ``Component.scalar`` of ``outputs`` (``"Component.var"``, arrays expand
    to their elements), by component in ``order``, and the recorded outputs of each component."""
    columns: list[str] = []
    wanted: dict[str, list[str]] = {n: [] for n in comps}
    for spec in outputs:
        name, _, var = spec.partition(".")
        if name not in comps or not var:
            raise MasterError(f"output {spec!r}: expected Component.variable with a component "
                              f"of {', '.join(comps)}")
        try:
            names = comps[name].fmu.names(var)
        except KeyError as e:
            raise MasterError(f"output {spec!r}: {e}") from None
        for n in names:
            if comps[name].fmu.variables[n].type != "Real":
                raise MasterError(f"output {spec!r}: only Real variables are recorded")
        wanted[name] += names
    recorded = {}
    for name in order:
        comp, names = comps[name], wanted[name]
        recorded[name] = Recorded((ctypes.c_uint * len(names))(*[comp.fmu.variables[n].vr for n in names]),
                                  len(names), len(columns))
        columns += [f"{name}.{n}" for n in names]
    return columns, recorded


def record_row(ordered: Sequence[Component], recorded: Mapping[str, Recorded], data: np.ndarray, k: int,
               t: float) -> None:
    """Every recorded output into row k of ``data`` by its own get, at t (s): the first and the
    last row of a run."""
    for c in ordered:
        r = recorded[c.name]
        if r.n:
            row = (ctypes.c_double * r.n)()
            if c.get(c.handle, r.vr, ctypes.c_size_t(r.n), row, *n_tail(c, r.n)) > 1:
                raise call_error(c, c.fmu.calls[0], t)
            data[k, r.col:r.col + r.n] = row


def flush(flushes: Iterable[Flush], data: np.ndarray, k0: int, k1: int) -> None:
    """The history rows of steps k0 … k1 − 1 into the result ``data`` (both loops)."""
    for buf, off, col, shift in flushes:
        data[k0 + shift:k1 + shift, col] = buf[:k1 - k0, off]


def plan(ordered: Sequence[Component], recorded: Mapping[str, Recorded], jacobi: bool,
         chunk: int) -> LoopPlan:
    """The hot loop's ready-made call arguments (module docstring) for the components in step
    order, their recorded outputs and the algorithm; ``chunk``: rows per history buffer."""
    pos = {c.name: i for i, c in enumerate(ordered)}
    wanted: dict[tuple[str, int], list[int]] = {}  # (component, vr) -> result columns
    for c in ordered:
        r = recorded[c.name]
        for j, vr in enumerate(r.vr):
            wanted.setdefault((c.name, vr), []).append(r.col + j)
    converted = [{j for j, _ in g.conversions} for c in ordered for g in c.groups]
    carried = {(g.src.name, vr) for g, conv in zip((g for c in ordered for g in c.groups), converted)
               for j, vr in enumerate(g.vr) if j not in conv}
    # recorded outputs no connection carries unchanged, by source: appended to one of its groups
    # (the last group of a destination, so that they follow the destination's inputs)
    extra: dict[str, list[int]] = {}
    for (name, vr) in wanted:
        if (name, vr) not in carried:
            extra.setdefault(name, []).append(vr)
    host: dict[int, str] = {}  # destination index -> source whose extras it fetches
    for name in list(extra):
        for i, c in enumerate(ordered):
            if i not in host and any(g.src.name == name for g in c.groups):
                host[i] = name
                break
    comps, flushes = [], []
    for i, c in enumerate(ordered):
        hosted = host.get(i)
        groups = sorted(c.groups, key=lambda g, h=hosted: g.src.name == h)
        layout = []  # (group, fetched vrs)
        for g in groups:
            layout.append((g, list(g.vr) + (extra.pop(g.src.name) if hosted == g.src.name else [])))
        n_in = sum(len(g.dst_vr) for g, _ in layout)
        width = sum(len(s) for _, s in layout)
        hist = any((g.src.name, vr) in wanted for g, s_vrs in layout for vr in s_vrs)
        rows = chunk if hist else 1
        buf = np.zeros((rows, max(width, 1)))
        base = buf.ctypes.data
        # Argument types chosen for the cost of ctypes' conversion (callgrind: ~5.2k instructions
        # per call with c_void_p handles and c_size_t counts, ~4.4k with pointer-typed handles,
        # Python ints as counts and pointers into fixed buffers): moving pointers (history
        # rows) are c_void_p, set per step.
        p_in = ctypes.c_void_p(base) if hist else _double_p(base)
        gl, conversions, off = [], [], 0
        for g, s_vrs in layout:
            ptr = p_in if off == 0 else (ctypes.c_void_p if hist else _double_p)(base + 8 * off)
            src = g.src
            gl.append(GroupCall(src.get, src.fast_handle, (ctypes.c_uint * len(s_vrs))(*s_vrs), len(s_vrs),
                                ptr, 8 * off, src, n_tail(src, len(s_vrs))))
            conv = {j for j, _ in g.conversions}  # a group's extras follow its inputs: j indexes both
            conversions += [(off + j, x) for j, x in g.conversions]
            if hist:
                at_tk = jacobi or pos[src.name] >= i  # fetched before the source's own step
                for j, vr in enumerate(s_vrs):
                    if j in conv:
                        continue  # the converted value, not the source's output
                    for col in wanted.get((src.name, vr), []):
                        flushes.append(Flush(buf, off + j, col, 0 if at_tk else 1))
            off += len(s_vrs)
        in_vr = (ctypes.c_uint * n_in)(*[vr for g, _ in layout for vr in g.dst_vr])
        comps.append(CompCall(c, c.fast_handle, c.step, c.set, in_vr, n_in if n_in else None, p_in, base,
                              8 * width if hist else 0, tuple(gl), n_tail(c, n_in), tuple(conversions), buf))
    recorders = []
    for c in ordered:
        vrs = extra.get(c.name, [])
        if vrs:
            buf = np.zeros((chunk, len(vrs)))
            recorders.append(RecorderCall(c, c.get, c.fast_handle, (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                                          ctypes.c_void_p(buf.ctypes.data), buf.ctypes.data, 8 * len(vrs),
                                          n_tail(c, len(vrs)), buf))
            flushes += [Flush(buf, j, col, 1)
                        for j, vr in enumerate(vrs) for col in wanted[(c.name, vr)]]
    return LoopPlan(comps, flushes, recorders)
