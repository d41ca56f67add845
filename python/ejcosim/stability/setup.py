"""The loop to analyse from the FMUs' own parameters: their defaults (the start values in each
modelDescription.xml), then each ``--ssv COMP=FILE`` in order, then each ``--set COMP.VAR=VALUE``
(the same forms and checks as ``simulate``: :func:`ejcosim.formats.assignments.set_options`,
:func:`ejcosim.master.check.check_parameters`, :func:`ejcosim.master.loader.expand_values`).

The plant is the ElasticJointRobot's parameters; the controller's model (observer, TVFB's n_G)
and its gains are the MotionController's (the controller carries the plant's parameter names
for its model, so one identified .ssv binds to both)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim import paths
from ejcosim.formats.assignments import set_options
from ejcosim.formats.ssv import SSPError
from ejcosim.model.closed_loop import Gains
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.paramsets import PlantParameters
from ejcosim.names import EJR, MC
from ejcosim.stability.analysis import Loop

#: The per-joint fields of the model (plant and controller alike).
MODEL_FIELDS: tuple[str, ...] = ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e")


def _vec(values: Mapping[str, Any], name: str) -> np.ndarray:
    return np.array([float(values[f"{name}[{i}]"]) for i in range(1, NJ + 1)])


def plant_from_values(values: Mapping[str, Any], name: str) -> PlantParameters:
    """A :class:`PlantParameters` from FMU scalar values (``ZZR1`` …, ``k_G[1]`` …)."""
    kw = {f: tuple(_vec(values, f)) for f in MODEL_FIELDS}
    return PlantParameters(name=name, pi={n: float(values[n]) for n in ALL_BASE_NAMES}, **kw)


def gains_from_values(v: Mapping[str, Any]) -> tuple[Gains, bool]:
    """The linearisation's :class:`Gains` and the observer-gravity switch from the
    MotionController's scalar values. Options the linear loop about rest does not model are
    refused by name rather than ignored."""
    if v.get("use_omega_M"):
        raise SSPError("MotionController.use_omega_M = true: the linearisation models the encoder's "
                       "backward difference (the project's master gives no omega_M input)")
    g = Gains(Ts=float(v["Ts"]), k_PP=_vec(v, "k_PP"), k_FV=_vec(v, "k_FV"), t_IV=_vec(v, "t_IV"),
              k_PV=_vec(v, "k_PV"), k_TV=_vec(v, "k_TV"), lpf5_fc=float(v["lpf5_fc"]),
              lpf5_in_observer=bool(v["lpf5_in_observer"]), observer_substeps=int(v["observer_substeps"]),
              tvfb=bool(v["enable_TVFB"]))
    return g, bool(v["observer_gravity"])


def component_values(ssv: Sequence[str] = (), sets: Sequence[str] = (),
                     fmu_dir: Path | None = None) -> dict[str, dict[str, Any]]:
    """Scalar parameter values of the plant and the controller: FMU defaults ← ``--ssv`` ← ``--set``.
    :class:`SSPError` naming the file, component and parameter for anything wrong."""
    from ejcosim.formats.ssv import read_ssv
    from ejcosim.master.check import check_parameters, model_info
    from ejcosim.master.loader import expand_values

    models = {c: model_info(paths.fmu_path(c, fmu_dir)) for c in (EJR, MC)}
    values = {c: {n: m.default(n) for n, v in m.variables.items() if v.causality == "parameter"}
              for c, m in models.items()}
    for spec in ssv:
        comp, sep, file = spec.rpartition("=")
        if not sep or not comp:
            raise SSPError(f"--ssv {spec!r}: expected COMP=FILE.ssv (COMP: {EJR}, {MC} or both, "
                           "comma-separated)")
        ps = read_ssv(Path(file))
        for c in (x.strip() for x in comp.split(",")):
            if c not in models:
                raise SSPError(f"--ssv {spec!r}: no component {c!r} (components: {EJR}, {MC})")
            problems = check_parameters(ps, models[c], file, c)
            if problems:
                raise SSPError(problems[0])
            values[c].update(ps.values())
    for comp, vals in set_options(sets).items():
        if comp not in models:
            raise SSPError(f"--set {comp}.…: no component {comp!r} (components: {EJR}, {MC})")
        ps = expand_values(models[comp], vals, "--set", comp)
        problems = check_parameters(ps, models[comp], "--set", comp)
        if problems:
            raise SSPError(problems[0])
        values[comp].update(ps.values())
    return values


def loop_from_values(values: Mapping[str, Mapping[str, Any]]) -> Loop:
    """The :class:`Loop` of the components' scalar values (:func:`component_values`)."""
    gains, grav = gains_from_values(values[MC])
    mc = dict(values[MC])
    if int(mc.get("observer_friction", 0)) == 2:  # smooth friction: f_M/omega_c of viscosity at rest
        for i in range(1, NJ + 1):
            mc[f"d_M[{i}]"] = float(mc[f"d_M[{i}]"]) + float(mc[f"f_M[{i}]"]) / float(mc["observer_omega_c"])
    return Loop(plant_from_values(values[EJR], "plant"), plant_from_values(mc, "controller model"),
                gains, grav)


def build_loop(ssv: Sequence[str] = (), sets: Sequence[str] = (), fmu_dir: Path | None = None) -> Loop:
    """:func:`loop_from_values` of :func:`component_values`."""
    return loop_from_values(component_values(ssv, sets, fmu_dir))
