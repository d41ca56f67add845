"""The paper's system (SPEC 7): trajectory generator, motion controller and elastic-joint plant,
wired as the closed loop with its timing stamps, and optionally the tip monitor — the components
and connections the project's master, the SSP archives and the experiments all start from."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim import paths
from ejcosim.master.execution import Connection, Master
from ejcosim.names import COMPONENTS, EJR, MC, TG, TM

__all__ = ["CLOSED_LOOP_CONNECTIONS", "CLOSED_LOOP_SIGNALS", "TIMING_STAMPS", "TIP_MONITOR_CONNECTIONS",
           "default_system", "simulate"]


#: The closed loop of SPEC 7: trajectory → controller → plant, plant → controller.
CLOSED_LOOP_SIGNALS: tuple[Connection, ...] = tuple(
    [Connection(TG, v, MC, v) for v in ("q_ref", "qd_ref", "qdd_ref", "qddd_ref", "qdddd_ref")]
    + [Connection(MC, "u", EJR, "u"), Connection(EJR, "theta_M", MC, "theta_M")]
)
#: The time stamps by which the controller finds the master's data flow (SPEC 7.1): the time of the
#: references and of the measurement, and the stamp of the command the plant applied.
TIMING_STAMPS: tuple[Connection, ...] = (
    Connection(TG, "t_ref", MC, "t_ref"),
    Connection(EJR, "t_meas", MC, "t_meas"),
    Connection(EJR, "u_stamp_applied", MC, "u_stamp_applied"),
    Connection(MC, "u_stamp", EJR, "u_stamp"),
)
#: The paper's closed loop with its timing stamps.
CLOSED_LOOP_CONNECTIONS: tuple[Connection, ...] = CLOSED_LOOP_SIGNALS + TIMING_STAMPS


#: The tip monitor's wiring: the plant's encoders and accelerometer feed it (it feeds nothing).
TIP_MONITOR_CONNECTIONS: tuple[Connection, ...] = (
    Connection(EJR, "theta_M", TM, "theta_M"), Connection(EJR, "acc", TM, "acc"))


def default_system(fmu_dir: str | Path | None = None, algorithm: str = "gauss-seidel",
                   clock: str = "float", loop: str = "auto", order: Sequence[str] | None = None,
                   stamps: bool = True, monitor: bool = False, fmi: str | Mapping[str, str] = "2") -> Master:
    """The paper's closed loop from the built FMUs in :func:`ejcosim.paths.fmu_dir` (``fmu_dir``,
    else ``$EJCOSIM_FMU_DIR``, else the checkout's ``fmus/``); ``loop``: :data:`LOOPS`; ``order``:
    the Gauss-Seidel step order (default trajectory, controller, plant); ``stamps``: with the
    timing stamps connected (:data:`TIMING_STAMPS`; without, the controller falls back to its
    ``ref_lead`` and ``u_delay``). ``monitor``: with the fourth component, the tip monitor
    (:data:`TIP_MONITOR_CONNECTIONS`; it steps just before the plant, reads it and feeds nothing,
    so every other output is bit-identical without it). ``fmi``: the FMI version of the FMUs,
    ``"2"`` or ``"3"`` (:data:`ejcosim.paths.FMI_VERSIONS`), or one per component (e.g.
    ``{"ElasticJointRobot": "3"}``: a mixed system, the others FMI 2.0)."""
    names = list(COMPONENTS)
    if monitor:
        names.insert(names.index(EJR), TM)
        if order is not None:
            order = list(order)
            order.insert(order.index(EJR), TM)
    versions = {n: fmi if isinstance(fmi, str) else fmi.get(n, "2") for n in names}
    comps = {n: paths.fmu_path(n, fmu_dir, versions[n]) for n in names}
    conns = CLOSED_LOOP_CONNECTIONS if stamps else CLOSED_LOOP_SIGNALS
    conns = conns + (TIP_MONITOR_CONNECTIONS if monitor else ())
    return Master(comps, conns, order=order, algorithm=algorithm, clock=clock, loop=loop)


def simulate(stop_time: float, parameters: Mapping[str, Mapping[str, Any]] | None = None,
             outputs: Iterable[str] = (), algorithm: str = "gauss-seidel",
             fmu_dir: str | Path | None = None, progress: bool = False, monitor: bool = False) -> np.ndarray:
    """Run the paper's closed loop for ``stop_time`` s (``monitor``: with the tip monitor, see
    :func:`default_system`); see :meth:`Master.run`."""
    return default_system(fmu_dir, algorithm, monitor=monitor).run(stop_time, parameters, outputs,
                                                                   progress=progress)
