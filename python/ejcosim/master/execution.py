"""The fixed-step co-simulation master over fmpy (SPEC 7): :class:`Master`, the orchestration.

Loads FMUs, connects outputs to inputs by name, and steps them at a fixed communication step h
(0.25 ms by default) with time t = t0 + k·h. The parts, as libcosim keeps them apart:

- :mod:`~ejcosim.master.clock` — the step and the three clocks (:data:`CLOCKS`);
- :mod:`~ejcosim.master.algorithm` — Gauss–Seidel and Jacobi, and the step order from the
  connection graph (direct feedthrough from the FMUs' ``ModelStructure``);
- :mod:`~ejcosim.master.wiring` — the connections, their checks and units
  (:mod:`~ejcosim.master.units`), the components' FMI calls and input buffers;
- :mod:`~ejcosim.master.recording` — which outputs go to which result columns, and the plan of
  calls that carries them;
- :mod:`~ejcosim.master.loops` — the Python and the compiled stepping loop (:data:`LOOPS`);
- :mod:`~ejcosim.master.observers` — the progress line and the CSV writer;
- :mod:`~ejcosim.master.harness` — the plan for the C harness tests/c/closed_loop_harness.c.

Initial values are propagated in initialization mode (outputs → inputs, in step order, twice)
and again after it. FMI versions: each component is stepped through its own version's functions
(fmi3GetFloat64, fmi3SetFloat64 and fmi3DoStep for an FMI 3.0 FMU), with the same value
references, times and buffers, so that a system may mix FMI 2.0 and FMI 3.0 components; the
package's FMUs give bit-identical results in either version.
"""

from __future__ import annotations

import time as _time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ejcosim.errors import UsageError
from ejcosim.formats.ssv import Unit
from ejcosim.master import recording
from ejcosim.master.algorithm import ALGORITHMS, OrderWarning, contradictions, feedthrough, step_order
from ejcosim.master.clock import CLOCKS, STEP, check_clock, communication_points, n_steps_of
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.master.loops import LOOPS, LoopRun, compiled_loop, library, python_loop
from ejcosim.master.observers import Observer, Progress, write_csv
from ejcosim.master.wiring import (
    Component,
    Connection,
    MasterError,
    Stimulus,
    stimuli_events,
    transfer,
    wire,
)

__all__ = ["ALGORITHMS", "CLOCKS", "LOOPS", "STEP", "Connection", "Master", "MasterError",
           "communication_points", "write_csv"]


class _Setup(NamedTuple):
    """A system loaded, wired and planned for one run."""

    comps: dict[str, Component]  #: the components by name
    ordered: list[Component]  #: the components in step order
    columns: list[str]  #: the result columns
    recorded: dict[str, recording.Recorded]  #: the recorded outputs of each component
    events: list[Stimulus]  #: the stimuli, sorted by step


class Master:
    """A fixed-step master for FMUs wired by name.

    ``components``: name → ``.fmu`` path; ``connections``: the wiring; ``order``: the
    Gauss–Seidel step order, honoured as given (default: the order from the connection graph,
    ties in the order of ``components``: :mod:`~ejcosim.master.algorithm`); ``step``:
    communication step h (s); ``algorithm``: ``"gauss-seidel"`` or ``"jacobi"``; ``clock``: one of
    :data:`CLOCKS`; ``loop``: one of :data:`LOOPS`; ``units``: unit definitions of the system
    (an SSD's) for the units that connections declare; ``warn_units``: warn about connections
    between a unit and none (:mod:`~ejcosim.master.units`; off where a check has already warned).
    """

    def __init__(self, components: Mapping[str, str | Path], connections: Sequence[Connection],
                 order: Sequence[str] | None = None, step: float = STEP,
                 algorithm: str = "gauss-seidel", clock: str = "float", loop: str = "auto",
                 units: Iterable[Unit] = (), warn_units: bool = True) -> None:
        if loop not in LOOPS:
            raise UsageError(f"loop must be one of {', '.join(LOOPS)}, not {loop!r}")
        self.loop = loop
        if algorithm not in ALGORITHMS:
            raise UsageError(f"algorithm must be one of {', '.join(ALGORITHMS)}, not {algorithm!r}")
        check_clock(clock, step)
        self.clock = clock
        self.paths = {n: Path(p) for n, p in components.items()}
        self.connections = list(connections)
        #: the step order as given, or the components' order (the tie-break of the graph's order)
        self.order = list(order or components)
        #: True if ``order`` was given: it is then honoured as it is
        self.explicit_order = order is not None
        if sorted(self.order) != sorted(components):
            raise UsageError(f"order {self.order} must list each component once: {list(components)}")
        for c in self.connections:
            for comp in (c.src, c.dst):
                if comp not in components:
                    raise UsageError(f"connection {c}: unknown component {comp!r}")
        self.step = step
        self.algorithm = algorithm
        self.units = {u.name: u for u in units}
        self.warn_units = warn_units
        #: the order the last run stepped in (None before a run)
        self.step_order: list[str] | None = None

    # ------------------------------------------------------------------ set-up

    def _load(self, parameters: Mapping[str, Mapping[str, Any]]) -> dict[str, Component]:
        """Instantiate every component and set its parameters (freed again on an error)."""
        comps: dict[str, Component] = {}
        try:
            for name in self.order:
                comps[name] = Component(name, FMU(self.paths[name], name))
            for name, values in parameters.items():
                if name not in comps:
                    raise MasterError(f"parameters for unknown component {name!r} "
                                      f"(components: {', '.join(comps)})")
                for var, value in values.items():
                    try:
                        comps[name].fmu.set({var: value})
                    except KeyError:
                        raise MasterError(f"{name}: no variable named {var!r}") from None
                    except FMUError as e:
                        raise MasterError(str(e)) from None
        except BaseException:
            for c in comps.values():
                c.fmu.free()
            raise
        return comps

    def _setup(self, comps: dict[str, Component], outputs: Iterable[str],
               stimuli: Iterable[tuple[float, str, float]], t0: float) -> _Setup:
        """Wire the loaded components, resolve the step order, the result columns and the stimuli."""
        for c in comps.values():
            c.prepare()
        scalars = wire(comps, self.connections, self.units, self.warn_units)
        through = {n: feedthrough(c.fmu.md) for n, c in comps.items()}
        if self.explicit_order:
            order = list(self.order)
            if self.algorithm == "gauss-seidel":
                for label in contradictions(order, scalars, through):
                    warnings.warn(f"order {order}: {label} passes through a direct feedthrough but its "
                                  "destination steps first: the value arrives one step late",
                                  OrderWarning, stacklevel=4)
        else:
            order = step_order(self.order, scalars, through)
        self.step_order = order
        columns, recorded = recording.columns_of(comps, self.order, outputs)  # by component, as given
        events = stimuli_events(comps, stimuli, t0, self.step)
        return _Setup(comps, [comps[n] for n in order], columns, recorded, events)

    # ------------------------------------------------------------------ run

    def run(self, stop_time: float, parameters: Mapping[str, Mapping[str, Any]] | None = None,
            outputs: Iterable[str] = (), start_time: float = 0.0, progress: bool = False,
            stimuli: Iterable[tuple[float, str, float]] = (),
            observers: Iterable[Observer] = ()) -> np.ndarray:
        """Simulate from ``start_time`` to ``stop_time`` (s).

        ``parameters``: component → {variable: value} set before initialisation
        (e.g. ``{"MotionController": {"enable_TVFB": False}}``); ``outputs``: ``"Component.var"``
        names to record (arrays expand to their elements) at every communication point;
        ``stimuli``: (time s, ``"Component.scalar"``, value) changes of unconnected Real inputs,
        applied at the first communication point at or after that time (e.g. a disturbance step
        ``(0.5, "ElasticJointRobot.tau_dist[2]", 10.0)``); ``progress``: the progress line on
        stderr (:class:`~ejcosim.master.observers.Progress`); ``observers``: more observers of
        the run (:mod:`~ejcosim.master.observers`).
        Returns a structured array with field ``time`` (s) and one field per recorded scalar.
        """
        h = self.step
        n_steps = n_steps_of(start_time, stop_time, h)
        observers = [*([Progress()] if progress else []), *observers]
        w0 = _time.perf_counter()
        comps = self._load(parameters or {})
        try:
            s = self._setup(comps, outputs, stimuli, start_time)
            data = np.zeros((n_steps + 1, len(s.columns)))
            self._initialize(s.ordered, start_time)
            lib = library(self.loop)  # built at the first use in this environment (set-up time)
            w1 = _time.perf_counter()
            self._loop(s, data, start_time, n_steps, observers, lib)
            w2 = _time.perf_counter()
            #: wall times (s) of the last run: set-up (load, instantiate, initialise) and stepping,
            #: and the loop that stepped (``"compiled"`` or ``"python"``)
            self.timing = {"setup_s": w1 - w0, "loop_s": w2 - w1, "steps": n_steps,
                           "loop": "python" if lib is None else "compiled"}
        finally:
            for c in comps.values():
                c.fmu.free()
        times = self.time_sequence(start_time, n_steps)[0]
        out = np.zeros(n_steps + 1, dtype=[("time", float)] + [(c, float) for c in s.columns])
        out["time"] = times
        for j, c in enumerate(s.columns):
            out[c] = data[:, j]
        for o in observers:
            o.finished(out)
        return out

    def time_sequence(self, t0: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The clock: communication points t_0 … t_n (s) and the step sizes h_0 … h_{n-1} (s)
        passed to fmi2DoStep at them — the one place that defines the master's time
        (:func:`communication_points` of :attr:`clock`)."""
        return communication_points(self.clock, t0, self.step, n_steps)

    def _initialize(self, ordered: Sequence[Component], t0: float) -> None:
        """Set up and enter initialisation, propagate the initial values (outputs → inputs, in
        step order, twice), exit initialisation."""
        for c in ordered:
            try:
                c.fmu.setup_experiment(t0)
                c.fmu.enter_initialization_mode()
            except FMUError as e:
                raise MasterError(str(e)) from None
        for _ in range(2):
            for c in ordered:
                transfer(c, t0, initial=True)
        for c in ordered:
            try:
                c.fmu.exit_initialization_mode()
            except FMUError as e:
                raise MasterError(str(e)) from None

    def _loop(self, s: _Setup, data: np.ndarray, t0: float, n_steps: int, observers: Sequence[Observer],
              lib: Any) -> None:
        """Step all components n_steps times, recording into ``data``, in the compiled loop ``lib``
        or, if it is None, the Python loop (:mod:`~ejcosim.master.loops`)."""
        times, steps = self.time_sequence(t0, n_steps)
        chunk = min(n_steps, recording.CHUNK)
        plan = recording.plan(s.ordered, s.recorded, self.algorithm == "jacobi", chunk)
        recording.record_row(s.ordered, s.recorded, data, 0, float(times[0]))
        ticks = max((o.ticks for o in observers), default=0)
        tick = max(1, n_steps // ticks) if ticks else n_steps
        for o in observers:
            o.started(times, self.step)

        def ticked(k: int) -> None:  # k steps done
            for o in observers:
                if o.ticks and k % max(1, n_steps // o.ticks) == 0:
                    o.stepped(k)

        run = LoopRun(s.ordered, plan, s.events, data, times, steps, self.clock == "float",
                      self.algorithm == "jacobi", chunk, n_steps, tick, ticked)
        if lib is None:
            python_loop(run)
        else:
            compiled_loop(lib, run)
        recording.record_row(s.ordered, s.recorded, data, n_steps, float(times[n_steps]))
        del plan, run  # the buffers the raw pointers pointed into
        for c in s.ordered:
            c.fmu.set_clock(t0, n_steps, self.step)

    # ------------------------------------------------------------------ C harness plan

    def write_plan(self, path: str | Path, unzip_dir: str | Path, stop_time: float,
                   parameters: Mapping[str, Mapping[str, Any]] | None = None, outputs: Iterable[str] = (),
                   start_time: float = 0.0, stimuli: Iterable[tuple[float, str, float]] = ()) -> list[str]:
        """The plan of :meth:`run` for tests/c/closed_loop_harness.c
        (:func:`ejcosim.master.harness.write_plan`); returns the result's column names."""
        from ejcosim.master.harness import write_plan

        return write_plan(self, path, unzip_dir, stop_time, parameters, outputs, start_time, stimuli)
