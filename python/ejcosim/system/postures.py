"""Start states of the paper's system: the posture of a trajectory's start point, read from the
TrajectoryGenerator FMU, and the motor-side posture that holds a sagging arm at rest (SPEC 4.6)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ejcosim import paths
from ejcosim.constants import GRAVITY
from ejcosim.names import TG


def deflected_start(q: np.ndarray, model: Any = None, gravity: float = GRAVITY) -> np.ndarray:
    """Motor-side start posture n_G θ_M (rad) at which a servo compensating the static deflection
    holds the arm at rest on the link posture q (rad): q + K_G⁻¹ g_L(q) of ``model`` (a
    :class:`~ejcosim.model.paramsets.PlantParameters`; default the nominal set), SPEC 4.6."""
    from ejcosim.model import symbolic
    from ejcosim.model.paramsets import read_ssv

    p = read_ssv(paths.parameter_set("TV800_nominal")) if model is None else model
    q = np.asarray(q, dtype=float)
    g = np.asarray(symbolic.functions()["gravity"](q, p.pi_vector(), gravity)).ravel()
    return q + g / p.array("k_G")


def initial_posture(tg_parameters: Mapping[str, Any]) -> np.ndarray:
    """q_ref at t0 of a trajectory set-up (rad), read from the TrajectoryGenerator in
    initialization mode: the plant's and controller's q0 for a run that starts on the path."""
    from ejcosim.master.fmu import FMU

    with FMU(paths.fmu_path(TG)) as f:
        f._call("fmi2SetupExperiment", f.slave.setupExperiment, None, 0.0)
        if tg_parameters:
            f.set(dict(tg_parameters))
        f._call("fmi2EnterInitializationMode", f.slave.enterInitializationMode)
        return np.asarray(f.get("q_ref"))
