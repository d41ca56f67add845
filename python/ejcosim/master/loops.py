"""The master's stepping loops (SPEC 7): the same FMI calls, in Python through ctypes or in C.

Per step k: the stimuli of step k (one set each); then, Gauss–Seidel, per component in step
order its source groups' gets into its input row, the unit conversions of that row, its set and
its doStep(t_k, h_k); or, Jacobi, every component's gets first (every output at t_k is read
before any input is set), then per component its conversions, its set and its doStep(t_k, h_k);
finally the recorders' gets (at t_{k+1}). ``"compiled"``
runs that loop in C (:mod:`ejcosim.master._loop`, compiled at first use and cached), one call
per chunk of steps, on the FMI function pointers of the binaries fmpy loaded; ``"python"`` makes
the same calls through ctypes, one per FMI call; ``"auto"`` is compiled when a C compiler is
available, else Python, with one warning naming why. Both give bit-identical results and the
same :class:`~ejcosim.master.wiring.MasterError` on a failed call.
"""

from __future__ import annotations

import ctypes
import warnings
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from ejcosim.master import _loop as _cloop
from ejcosim.master.recording import LoopPlan, flush
from ejcosim.master.wiring import Component, MasterError, Stimulus, call_error, n_tail

__all__ = ["LOOPS", "LoopRun", "compiled_loop", "library", "python_loop"]

#: The stepping loops (module docstring): compiled if available, compiled, Python.
LOOPS = ("auto", "compiled", "python")
#: Reasons the compiled loop was unavailable that have been warned about (one warning each).
_WARNED: set[str] = set()


class LoopRun(NamedTuple):
    """One run of a loop: its plan, stimuli, result and clock."""

    ordered: Sequence[Component]  #: the components in step order
    plan: LoopPlan  #: the ready-made calls (:func:`ejcosim.master.recording.plan`)
    events: list[Stimulus]  #: the stimuli, sorted by step
    data: np.ndarray  #: the result rows (n_steps + 1 × columns), filled by the flushes
    times: np.ndarray  #: communication points t_0 … t_n (s)
    steps: np.ndarray  #: step sizes h_0 … h_{n-1} (s)
    constant_step: bool  #: every h_k is steps[0] (the float clock): not set per step
    jacobi: bool  #: the Jacobi algorithm, else Gauss–Seidel
    chunk: int  #: steps per history buffer
    n_steps: int  #: number of steps
    tick: int  #: the observers are told every ``tick`` steps
    ticked: Callable[[int], None]  #: called with k (steps done) at each tick


def library(loop: str) -> Any:
    """The compiled loop's library for ``loop`` (:data:`LOOPS`), or None for the Python loop
    (``"auto"`` without a usable compiler: one warning per reason and process)."""
    if loop == "python":
        return None
    try:
        return _cloop.library()
    except _cloop.LoopUnavailable as e:
        if loop == "compiled":
            raise MasterError(f"loop='compiled': {e}") from None
        if str(e) not in _WARNED:
            _WARNED.add(str(e))
            warnings.warn(f"ejcosim master: the compiled loop is unavailable, the Python loop runs "
                          f"(about twice the stepping time): {e}", RuntimeWarning, stacklevel=4)
        return None


def python_loop(run: LoopRun) -> None:
    """The stepping loop in Python: the calls of the module docstring through ctypes, on the
    ready arguments of the plan only."""
    events, jacobi, tick, ticked = run.events, run.jacobi, run.tick, run.ticked
    # The records as plain tuples: CPython unpacks an exact tuple on a fast path (a NamedTuple, a
    # subclass, through its iterator); the conversions with their buffer, or None.
    plan = [(p.comp, p.handle, p.step, p.set, p.in_vr, p.n_in, p.p_in, p.base, p.row_bytes,
             tuple(tuple(g) for g in p.groups), p.set_tail, (p.buf, p.conversions) if p.conversions else None)
            for p in run.plan.comps]
    recorders = [tuple(r) for r in run.plan.recorders]
    t_list = run.times.tolist()
    h_list = None if run.constant_step else run.steps.tolist()
    c_h, c_t, one = ctypes.c_double(run.steps[0]), ctypes.c_double(t_list[0]), 1  # one: fmi2True / fmi3True

    def fetch(entry: tuple, r: int, t: float) -> None:
        """A component's gets of this step into its input row r: one per source group."""
        _, _, _, _, _, _, p_in, base, rb, groups, _, _ = entry
        if rb:  # history buffer: this step's row
            p_in.value = base + r * rb
        for sget, shandle, svr, sn, ptr, off, src, g_tail in groups:
            if ptr is not p_in and rb:
                ptr.value = base + r * rb + off
            if sget(shandle, svr, sn, ptr, *g_tail) > 1:
                raise call_error(src, src.fmu.calls[0], t)

    def put_and_step(entry: tuple, r: int, t: float) -> None:
        """A component's unit conversions of row r, its set and its doStep(t_k, h_k)."""
        c, handle, step, setr, in_vr, n_in, p_in, _, rb, _, s_tail, conv = entry
        if conv is not None:
            row = conv[0][r if rb else 0]
            for j, x in conv[1]:
                row[j] = x.apply(float(row[j]))
        if n_in is not None and setr(handle, in_vr, n_in, p_in, *s_tail) > 1:
            raise call_error(c, c.fmu.calls[1], t)
        if step(handle, c_t, c_h, one, *c.step_tail) > 1:
            raise call_error(c, c.fmu.calls[2], t)

    ev = 0
    next_event = events[0].step if events else -1
    for k0 in range(0, run.n_steps, run.chunk):
        k1 = min(run.n_steps, k0 + run.chunk)
        for k in range(k0, k1):
            r = k - k0
            t = t_list[k]
            c_t.value = t
            if h_list is not None:
                c_h.value = h_list[k]
            while k == next_event:
                _, c, vr, val = events[ev]
                if c.set(c.handle, vr, ctypes.c_size_t(1), val, *n_tail(c, 1)) > 1:
                    raise call_error(c, c.fmu.calls[1] + " (stimulus)", t)
                ev += 1
                next_event = events[ev].step if ev < len(events) else -1
            if jacobi:  # every output at t_k before any input is set
                for entry in plan:
                    fetch(entry, r, t)
                for entry in plan:
                    put_and_step(entry, r, t)
            else:  # Gauss-Seidel: each takes the latest outputs just before its own step
                for entry in plan:
                    fetch(entry, r, t)
                    put_and_step(entry, r, t)
            for c, get, handle, vr, n, ptr, base, rb, r_tail, _ in recorders:
                ptr.value = base + r * rb
                if get(handle, vr, n, ptr, *r_tail) > 1:
                    raise call_error(c, c.fmu.calls[0], t_list[k + 1])
            if (k + 1) % tick == 0:
                ticked(k + 1)
        flush(run.plan.flush, run.data, k0, k1)


def compiled_loop(lib: Any, run: LoopRun) -> None:
    """The stepping loop in C (:mod:`ejcosim.master._loop`): the plan as the C structures (the
    same value-reference arrays and buffers), one ``ejl_run`` per chunk of steps (cut at the
    observers' ticks); a failed call raises the Python loop's error."""
    addr = ctypes.addressof
    pos = {c.name: i for i, c in enumerate(run.ordered)}
    comps, recorders, events = run.plan.comps, run.plan.recorders, run.events
    keep: list[Any] = []  # every structure array the C plan points into
    cc = (_cloop.Comp * len(comps))()
    for i, p in enumerate(comps):
        c = p.comp
        gg = (_cloop.Group * max(len(p.groups), 1))()
        for j, g in enumerate(p.groups):
            src = g.src
            gg[j] = _cloop.Group(src.handle.value, src.fmu.address(src.fmu.calls[0]), addr(g.vr), g.n,
                                 g.off // 8, pos[src.name], int(src.v3))
        ss = (_cloop.Scale * max(len(p.conversions), 1))()
        for j, (index, x) in enumerate(p.conversions):
            ss[j] = _cloop.Scale(index, *x)
        cc[i] = _cloop.Comp(c.handle.value, c.fmu.address(c.fmu.calls[1]), c.fmu.address(c.fmu.calls[2]),
                            addr(p.in_vr), p.n_in or 0, p.base, p.row_bytes // 8, addr(gg), len(p.groups),
                            int(c.v3), addr(ss), len(p.conversions))
        keep += [gg, ss]
    rr = (_cloop.Recorder * max(len(recorders), 1))()
    for j, r in enumerate(recorders):
        c = r.comp
        rr[j] = _cloop.Recorder(c.handle.value, c.fmu.address(c.fmu.calls[0]), addr(r.vr), r.n, r.base,
                                pos[c.name], int(c.v3))
    ee = (_cloop.Event * max(len(events), 1))()
    for j, e in enumerate(events):
        c = e.comp
        ee[j] = _cloop.Event(e.step, c.handle.value, c.fmu.address(c.fmu.calls[1]), e.vr[0],
                             e.value[0], pos[c.name], int(c.v3))
    t_arr = np.ascontiguousarray(run.times, dtype=np.float64)
    h_arr = np.ascontiguousarray(run.steps, dtype=np.float64)
    cplan = _cloop.Plan(addr(cc), len(comps), int(run.jacobi), addr(rr), len(recorders), addr(ee),
                        len(events),
                        t_arr.ctypes.data, h_arr.ctypes.data)
    state = _cloop.State(0, 0, 0, 0)
    p_plan, p_state, ejl_run = ctypes.byref(cplan), ctypes.byref(state), lib.ejl_run
    tick = run.tick
    for k0 in range(0, run.n_steps, run.chunk):
        k1 = min(run.n_steps, k0 + run.chunk)
        k = k0
        while k < k1:
            ke = min(k1, (k // tick + 1) * tick)
            if ejl_run(p_plan, k0, k, ke, p_state):
                kf = state.k + (state.call == _cloop.RECORD)  # a recorder reads the outputs at t_{k+1}
                failed = run.ordered[state.comp]
                call = _cloop.call_name(state.call, failed.fmu.calls)
                raise call_error(failed, call, float(run.times[kf]))
            k = ke
            if k % tick == 0:
                run.ticked(k)
        flush(run.plan.flush, run.data, k0, k1)
    del keep, cc, rr, ee, t_arr, h_arr
