"""The package's SSP sources under ``ssp/`` and the ``.ssp`` archives packed from them.

Usage::

    python -m ejcosim.system.archives generate [--check]   # (re)write ssp/*.ssd and the experiment .ssv
    python -m ejcosim.system.archives pack [--out ssp]     # ssp/PTP.ssp, ssp/CP.ssp (make ssp)

Sources (committed; ``generate`` derives them from the built FMUs and the paper's tables, a test
checks that regenerating changes nothing):

- ``ssp/SystemStructure.ssd`` — the closed loop (SPEC 7) with the **PTP** experiment's bindings;
  ``ssp/CP.ssd`` — the same system with the **CP** experiment's bindings. Four components from
  ``resources/<id>.fmu`` in step order (trajectory, controller, tip monitor, plant), every input
  and output of each FMU as a connector (its name, type and unit), the 55 scalar connections (42
  signals, the 4 timing stamps of SPEC 7.1, and the plant's encoders and accelerometer into the
  tip monitor), the units,
  and the DefaultExperiment with the 0.25 ms step as ``osp:FixedStepAlgorithm``.
- ``ssp/parameters/``: ``TV800_nominal.ssv`` (plant; and the Table 1 / Table 3 sets of the paper,
  written by :mod:`ejcosim.model.nominal_fit`), ``Table2_controller.ssv`` (the paper's Table 2
  gains and control period, TVFB and feedforward on), ``PTP.ssv`` and ``CP.ssv`` (the
  trajectory of each experiment), ``CP_start_posture.ssv`` (the plant's q0 for the CP run:
  q_ref(t0) of ``CP.ssv``, read from the TrajectoryGenerator FMU).

Each component has exactly one parameter binding: libcosim applies only the first binding of a
component (``ssp_loader.cpp``), so a second one would be silently lost there. The plant's and the
controller's model parameters that a set does not bind are the FMU defaults, which are the
nominal set (``fmu_src/robot_model/nominal_parameters_gen.h`` is generated from
``TV800_nominal.ssv``).

``pack`` writes one archive per experiment (its SSD as ``SystemStructure.ssd``, the FMUs under
``resources/``, the bound ``.ssv`` files under ``parameters/``), checks it against the SSP 1.0
schema and the FMUs, and reads it back (the read must equal what was packed).

In an archive every bound set carries one name, the experiment's (``PTP``, ``CP``;
:func:`archive_set_names`): Ecos applies parameter sets by name, collecting the sets of that
name over all components (``ssp.cpp`` ``parse_elements``), and applies only the one named with
``--parameterSet`` (none without it). With one name per archive ``--parameterSet PTP`` applies
every binding; libcosim (the first binding of each component) and the fmpy master (all
bindings) do not look at the name. The library files under ``ssp/parameters/`` keep their own
names.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from ejcosim import paths
from ejcosim.formats.schema import validate_ssd, validate_ssv
from ejcosim.formats.ssd import (
    Component,
    Connection,
    Connector,
    DefaultExperiment,
    ParameterBinding,
    SystemStructure,
    ssd_string,
)
from ejcosim.formats.ssp import SSP, read_ssp, write_ssp
from ejcosim.formats.ssv import Parameter, ParameterSet, Unit, read_ssv, ssv_string
from ejcosim.master.check import ModelInfo, check_ssp, model_info
from ejcosim.master.execution import STEP
from ejcosim.master.fmu import scalar_names
from ejcosim.names import EJR, MC, MONITORED_COMPONENTS, TG
from ejcosim.system.paper import CLOSED_LOOP_CONNECTIONS, TIP_MONITOR_CONNECTIONS

__all__ = ["EXPERIMENTS", "Experiment", "archive_set_names", "generate", "pack", "sources"]

PARAMS = "parameters"
TOOL = "ejcosim.system.archives"
AUTHOR = "ejcosim"
#: Dwell after the CP square before the run ends (s), as in ``experiments.cp_runs``.
CP_DWELL_AFTER = 0.6


@dataclass(frozen=True)
class Experiment:
    """One experiment: its SSD under ``ssp/``, a description and one ``.ssv`` per component."""

    name: str
    ssd: str
    description: str
    bindings: tuple[tuple[str, str], ...]  #: (component, parameters/<file>.ssv)


EXPERIMENTS = (
    Experiment("PTP", "SystemStructure.ssd",
               "TV800 closed loop (SPEC 7), PTP reciprocal move of Fig. 8 between [0, 90, 0, 0, 0, 0] and "
               "[5, 95, 5, 5, 5, 5] deg, two moves and their dwells; Table 2 controller with TVFB and "
               "feedforward; nominal plant.",
               ((TG, f"{PARAMS}/PTP.ssv"), (MC, f"{PARAMS}/Table2_controller.ssv"),
                (EJR, f"{PARAMS}/TV800_nominal.ssv"))),
    Experiment("CP", "CP.ssd",
               "TV800 closed loop (SPEC 7), CP square of Fig. 11 with the tool vertical and a dwell at P1; "
               "Table 2 controller with TVFB and feedforward; nominal plant (the FMU defaults) started "
               "at the square's first posture.",
               ((TG, f"{PARAMS}/CP.ssv"), (MC, f"{PARAMS}/Table2_controller.ssv"),
                (EJR, f"{PARAMS}/CP_start_posture.ssv"))),
    Experiment("PTP_elastic", "PTP_elastic.ssd",
               "TV800 closed loop (SPEC 7), the PTP reciprocal move of Fig. 8 on the 9th-order profile with "
               "the elastic-joint feedforward (SPEC 4.6); Table 2 gains with TVFB; nominal plant (the FMU "
               "defaults) at rest where the servo holds it on q_A: its links exactly on the start posture.",
               ((TG, f"{PARAMS}/PTP_elastic.ssv"), (MC, f"{PARAMS}/Table2_controller_elastic.ssv"),
                (EJR, f"{PARAMS}/PTP_elastic_start_posture.ssv"))),
    Experiment("CP_elastic", "CP_elastic.ssd",
               "TV800 closed loop (SPEC 7), the CP square of Fig. 11 with the elastic-joint feedforward "
               "(SPEC 4.6); Table 2 gains with TVFB; nominal plant (the FMU defaults) at rest where the "
               "servo holds it on the square's first posture: its links exactly there.",
               ((TG, f"{PARAMS}/CP.ssv"), (MC, f"{PARAMS}/Table2_controller_elastic.ssv"),
                (EJR, f"{PARAMS}/CP_elastic_start_posture.ssv"))),
)

#: The trajectory parameters of each experiment (FMU defaults except ``mode``).
PTP_PARAMETERS = ("mode", "q_A", "q_B", "t_start", "T_move", "T_dwell", "ptp_order", "n_cycles")
CP_PARAMETERS = ("mode", "t_start", "square_side", "square_centre", "square_angle", "tool_yaw", "v_path",
                 "T_acc", "T_corner", "n_laps", "ik_back", "ik_elbow_down", "ik_wrist_flip",
                 "singularity_margin")


def _scalars(model: ModelInfo, names: tuple[str, ...]) -> list[str]:
    out = []
    for n in names:
        found = scalar_names(model.variables, n)
        if not found:
            raise KeyError(f"{model.source}: no variable {n!r}")
        out += found
    return out


def _units_of(models: list[ModelInfo], names: set[str]) -> list[Unit]:
    out: dict[str, Unit] = {"1": Unit("1", {})} if "1" in names else {}
    for m in models:
        for n in sorted(names):
            if n in m.units and n not in out:
                out[n] = m.units[n]
    return [out[n] for n in sorted(out)]


def _parameter(model: ModelInfo, name: str, value: object | None = None,
               description: str | None = None) -> Parameter:
    v = model.variables[name]
    val = model.default(name) if value is None else value
    unit = (model.unit_of(name) or "1") if v.type == "Real" else None  # "1": dimensionless
    return Parameter(name, v.type, val, unit, description if description is not None else v.description)  # type: ignore[arg-type]


def _set(name: str, description: str, model: ModelInfo, params: list[Parameter],
         author: str = AUTHOR) -> ParameterSet:
    units = _units_of([model], {p.unit for p in params if p.unit})
    return ParameterSet(name=name, parameters=params, units=units, description=description, author=author,
                        fileversion="1.0", generation_tool=TOOL)


def table2_controller(mc: ModelInfo, tables: dict) -> ParameterSet:
    """The paper's Table 2 controller: gains, control period and the joint-5 filter (from the
    transcribed tables), TVFB and feedforward on."""
    t2 = tables["table2_system_control"]
    rows: list[tuple[str, object]] = [("Ts", t2["control_period_s"])]
    for var, key in (("k_PP", "k_PP_per_s"), ("k_FV", "k_FV"), ("t_IV", "t_IV_s"), ("k_PV", "k_PV"),
                     ("k_TV", "k_TV")):
        rows += [(f"{var}[{i}]", float(x)) for i, x in enumerate(t2[key], start=1)]
    rows += [("lpf5_fc", t2["joint5_current_lowpass_cutoff_Hz"]), ("enable_TVFB", True), ("enable_FF", True),
             ("ff_model", 0)]
    params = [_parameter(mc, n, v if isinstance(v, (bool, int)) else float(v)) for n, v in rows]
    return _set("Table2_controller",
                "Oaki (IFAC 2020) Table 2: the motion controller of the experiments - control period Ts, "
                "P position loop k_PP, FF-I-P velocity loop k_FV, t_IV, k_PV, TVFB gains k_TV, 100 Hz "
                "low-pass filter on joint 5; TVFB and rigid-joint feedforward on (ff_model = 0; 1 selects "
                "the elastic-joint feedforward, see Table2_controller_elastic*.ssv). The controller's model "
                "parameters are not bound: the FMU defaults are the nominal plant set (TV800_nominal.ssv).",
                mc, params, author="J. Oaki (paper); transcribed by ejcosim")


def table2_controller_elastic(mc: ModelInfo, tables: dict, jacobi: bool = False) -> ParameterSet:
    """Table 2 with the elastic-joint feedforward (ff_model = 1) and the fall-back timing for a
    system whose timing stamps are not connected: the Gauss-Seidel order trajectory, controller,
    plant (ref_lead 1, u_delay 0) or Jacobi (``jacobi``: ref_lead 0, u_delay 1). With the stamps
    connected (the package's SSDs) the controller finds the timing itself and both are the same."""
    base = table2_controller(mc, tables)
    params = [p for p in base.parameters if p.name != "ff_model"]
    params += [_parameter(mc, "ff_model", 1), _parameter(mc, "ref_lead", 0.0 if jacobi else 1.0),
               _parameter(mc, "u_delay", 1.0 if jacobi else 0.0)]
    name = "Table2_controller_elastic" + ("_jacobi" if jacobi else "")
    master = ("a Jacobi master such as libcosim: the reference of the sample time, the command applied one "
              "step later" if jacobi else "the fmpy master's Gauss-Seidel order (trajectory, controller, "
              "plant): the reference one sample ahead, the command applied at once")
    return _set(name, "Table 2 gains with the elastic-joint feedforward (ff_model = 1). Where the timing "
                "stamps (t_ref, t_meas, u_stamp_applied) are connected, as in the package's SSDs, the "
                "controller finds the master's timing itself; otherwise ref_lead and u_delay are set for "
                f"{master}. Best with the 9th-order PTP profile (ptp_order = 9).", mc, params,
                author="J. Oaki (paper, gains); ejcosim")


def ptp_set(tg: ModelInfo) -> ParameterSet:
    """The PTP reciprocal move of Fig. 8 (the TrajectoryGenerator defaults, mode 1)."""
    params = [_parameter(tg, n, 1 if n == "mode" else None) for n in _scalars(tg, PTP_PARAMETERS)]
    return _set("PTP", "PTP reciprocal move of Fig. 8 (SPEC 5): q_A = [0, 90, 0, 0, 0, 0] deg <-> "
                "q_B = [5, 95, 5, 5, 5, 5] deg, 7th-order rest-to-rest polynomial, T_move = 0.3 s, "
                "T_dwell = 0.7 s, first move at t_start.", tg, params)


def ptp_elastic_set(tg: ModelInfo) -> ParameterSet:
    """The PTP move of Fig. 8 on the 9th-order profile (snap continuous: the elastic FF inverts it)."""
    params = [_parameter(tg, n, 1 if n == "mode" else 9 if n == "ptp_order" else None)
              for n in _scalars(tg, PTP_PARAMETERS)]
    return _set("PTP_elastic", "PTP reciprocal move of Fig. 8 (SPEC 5) for the elastic-joint feedforward: "
                "q_A = [0, 90, 0, 0, 0, 0] deg <-> q_B = [5, 95, 5, 5, 5, 5] deg on the 9th-order "
                "rest-to-rest polynomial (snap continuous), T_move = 0.3 s, T_dwell = 0.7 s.", tg, params)


def held_start_posture(ejr: ModelInfo, name: str, q: object, what: str) -> ParameterSet:
    """The plant's q0 at which the elastic FF's servo holds the links on the posture q (rad):
    q + K_G^-1 g_L(q) of the nominal model (``experiments.deflected_start``)."""
    from ejcosim.system.postures import deflected_start

    q0 = deflected_start(q)
    params = [_parameter(ejr, f"q0[{i}]", float(x), f"start posture of joint {i} as the motors see it: "
                         f"{what} plus the static gear deflection")
              for i, x in enumerate(q0, start=1)]
    return _set(name, f"Start posture of the plant for the elastic-joint feedforward: {what} plus the "
                "nominal static gear deflection K_G^-1 g_L, so that the links start at rest exactly on "
                "the reference (generated by python -m ejcosim.system.archives generate); all other plant "
                "parameters are the FMU defaults (nominal).", ejr, params)


def cp_set(tg: ModelInfo) -> ParameterSet:
    """The CP square of Fig. 11 (the TrajectoryGenerator defaults, mode 2)."""
    params = [_parameter(tg, n, 2 if n == "mode" else None) for n in _scalars(tg, CP_PARAMETERS)]
    return _set("CP", "CP square of Fig. 11 (SPEC 5): 0.2 m square parallel to the X0-Y0 plane, tool "
                "pointing down, corners P1..P4, straight edges with a smooth velocity profile, ending at "
                "P1; joint references by the analytic inverse kinematics of the TrajectoryGenerator.",
                tg, params)


def cp_start_posture(ejr: ModelInfo, cp: ParameterSet) -> ParameterSet:
    """The plant's q0 for the CP run: q_ref at t0 of the CP trajectory, as the TrajectoryGenerator
    FMU (``fmus/``) computes it in initialization mode (``experiments.initial_posture``)."""
    from ejcosim.system.postures import initial_posture

    q0 = initial_posture(cp.values())
    params = [_parameter(ejr, f"q0[{i}]", float(x), f"start posture of joint {i}: q_ref[{i}](t0) of CP.ssv")
              for i, x in enumerate(q0, start=1)]
    return _set("CP_start_posture",
                "Start posture of the plant for the CP experiment: the joint references at t0 of CP.ssv "
                "(the square's first corner P1, tool vertical), read from the TrajectoryGenerator FMU in "
                "initialization mode by python -m ejcosim.system.archives generate. The links start there at "
                "rest in static equilibrium; all other plant parameters are the FMU defaults (nominal).",
                ejr, params)


def cp_stop_time(cp: ParameterSet) -> float:
    """End of the CP run (s): t_start + 4 n_laps (square_side / v_path + T_acc + T_corner) (each
    edge: cruise plus one ramp duration, the ramps being symmetric), then the dwell."""
    v = cp.values()
    edge = float(v["square_side"]) / float(v["v_path"]) + float(v["T_acc"]) + float(v["T_corner"])
    t = float(v["t_start"]) + 4 * int(v["n_laps"]) * edge + CP_DWELL_AFTER
    return round(t / STEP) * STEP


def ptp_stop_time(ptp: ParameterSet) -> float:
    """End of the PTP run (s): t_start + 2 (T_move + T_dwell), the two moves of Fig. 8."""
    v = ptp.values()
    t = float(v["t_start"]) + 2 * (float(v["T_move"]) + float(v["T_dwell"]))
    return round(t / STEP) * STEP


def system_structure(models: dict[str, ModelInfo], exp: Experiment, stop_time: float) -> SystemStructure:
    """The closed loop with the experiment's bindings (module docstring)."""
    comps = []
    used_units: set[str] = set()
    for name in MONITORED_COMPONENTS:
        m = models[name]
        conns = []
        for v in m.variables.values():
            if v.causality in ("input", "output"):
                unit = m.unit_of(v.name) if v.type == "Real" else None
                conns.append(Connector(v.name, v.causality, v.type, unit))
                if unit:
                    used_units.add(unit)
        bindings = [ParameterBinding(source=src) for c, src in exp.bindings if c == name]
        comps.append(Component(name, f"resources/{m.identifier}.fmu", conns, bindings))
    connections = []
    for c in CLOSED_LOOP_CONNECTIONS + TIP_MONITOR_CONNECTIONS:
        src = _scalars(models[c.src], (c.src_var,))
        dst = _scalars(models[c.dst], (c.dst_var,))
        assert len(src) == len(dst)
        connections += [Connection(c.src, s, c.dst, d) for s, d in zip(src, dst)]
    return SystemStructure(
        name=f"TV800_{exp.name}", system="TV800_closed_loop", components=comps, connections=connections,
        units=_units_of([models[n] for n in MONITORED_COMPONENTS], used_units),
        default_experiment=DefaultExperiment(0.0, stop_time, STEP),
        system_description="TrajectoryGenerator -> MotionController -> ElasticJointRobot, theta_M fed back "
                           "(SPEC 7); theta_M and acc into TipMonitor (monitoring only); components in "
                           "Gauss-Seidel step order",
        description=exp.description, author=AUTHOR, fileversion="1.0", generation_tool=TOOL,
    )


def sources(tables: Path | None = None) -> dict[Path, str]:
    """The generated SSP sources (path → text): the SSDs and the experiment/controller .ssv files,
    derived from the built FMUs (:func:`ejcosim.paths.fmu_dir`) and the paper's tables
    (``tables``, default ``tv800_params.json`` in :func:`ejcosim.paths.reference_dir`)."""
    models = {n: model_info(paths.fmu_path(n)) for n in MONITORED_COMPONENTS}
    paper = json.loads(Path(tables or paths.reference_dir() / "tv800_params.json").read_text())
    ptp, cp = ptp_set(models[TG]), cp_set(models[TG])
    from ejcosim.system.postures import initial_posture

    q_a = [float(ptp.values()[f"q_A[{i}]"]) for i in range(1, 7)]
    sets = {"PTP": ptp, "CP": cp, "Table2_controller": table2_controller(models[MC], paper),
            "Table2_controller_elastic": table2_controller_elastic(models[MC], paper),
            "Table2_controller_elastic_jacobi": table2_controller_elastic(models[MC], paper, jacobi=True),
            "CP_start_posture": cp_start_posture(models[EJR], cp),
            "PTP_elastic": ptp_elastic_set(models[TG]),
            "PTP_elastic_start_posture": held_start_posture(models[EJR], "PTP_elastic_start_posture", q_a,
                                                            "q_A of PTP.ssv"),
            "CP_elastic_start_posture": held_start_posture(models[EJR], "CP_elastic_start_posture",
                                                           initial_posture(cp.values()),
                                                           "q_ref(t0) of CP.ssv")}
    ssp_dir = paths.ssp_dir()
    out = {ssp_dir / PARAMS / f"{k}.ssv": ssv_string(v) for k, v in sets.items()}
    stops = {"PTP": ptp_stop_time(ptp), "CP": cp_stop_time(cp), "PTP_elastic": ptp_stop_time(ptp),
             "CP_elastic": cp_stop_time(cp)}
    for exp in EXPERIMENTS:
        out[ssp_dir / exp.ssd] = ssd_string(system_structure(models, exp, stops[exp.name]))
    return out


def generate(check: bool = False) -> list[Path]:
    """Write the sources (or, with ``check``, return those whose committed text differs)."""
    changed = []
    for path, text in sources().items():
        old = path.read_text(encoding="utf-8") if path.is_file() else None
        if old != text:
            changed.append(path)
            if not check:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text, encoding="utf-8")
    return changed


def archive_set_names(ssp: SSP, name: str) -> SSP:
    """The SSP with every bound parameter set (files and inline sets) named ``name`` (module
    docstring: so that Ecos's ``--parameterSet name`` applies all of them)."""
    sets = {k: dataclasses.replace(ps, name=name) for k, ps in ssp.parameter_sets.items()}

    def rename(b: ParameterBinding) -> ParameterBinding:
        if b.values is None:
            return b
        return dataclasses.replace(b, values=dataclasses.replace(b.values, name=name))

    ssd = dataclasses.replace(ssp.ssd, components=[
        dataclasses.replace(c, bindings=[rename(b) for b in c.bindings]) for c in ssp.ssd.components])
    return dataclasses.replace(ssp, ssd=ssd, parameter_sets=sets)


def pack(out: Path | None = None, fmu_dir: Path | None = None, ssp_dir: Path | None = None,
         quiet: bool = False) -> list[Path]:
    """Pack one ``.ssp`` per experiment into ``out`` (default ``ssp/``), each checked against the
    SSP 1.0 schema and its FMUs and read back; returns the archive paths."""
    ssp_dir = paths.ssp_dir(ssp_dir)
    out = Path(out or ssp_dir)
    fmu_dir = paths.fmu_dir(fmu_dir)
    packed = []
    for exp in EXPERIMENTS:
        ssp = archive_set_names(read_ssp(ssp_dir / exp.ssd, resource_dir=fmu_dir), exp.name)
        check_ssp(ssp)
        path = write_ssp(ssp, out / f"{exp.name}.ssp")
        back = read_ssp(path)  # schema-checks the packed SSD and every packed .ssv again
        if back != ssp:
            raise RuntimeError(f"{path}: reading the packed archive does not give what was packed")
        packed.append(path)
        if not quiet:
            print(f"packed {path}: {len(ssp.ssd.components)} components, {len(ssp.ssd.connections)} "
                  f"connections, {sum(len(c.bindings) for c in ssp.ssd.components)} parameter bindings, "
                  f"stop time {ssp.ssd.default_experiment.stop_time} s; SSP 1.0 schema and FMUs checked")
    return packed


def validate_sources(ssp_dir: Path | None = None) -> None:
    """Schema-check every ``.ssd`` and ``.ssv`` under ``ssp/`` (the parameter library included)."""
    d = paths.ssp_dir(ssp_dir)
    for p in sorted(d.glob("*.ssd")):
        validate_ssd(p.read_bytes(), str(p))
    for p in sorted((d / PARAMS).glob("*.ssv")):
        validate_ssv(p.read_bytes(), str(p))
        read_ssv(p)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ejcosim.system.archives",
                                 description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="(re)write ssp/*.ssd and the generated .ssv files")
    g.add_argument("--check", action="store_true", help="only report files that would change (exit 1)")
    p = sub.add_parser("pack", help="pack one .ssp per experiment, schema-checked")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: the SSP folder, ssp/)")
    p.add_argument("--fmu-dir", type=Path, default=None, help="the built FMUs (default: fmus/)")
    a = ap.parse_args(argv)
    if a.cmd == "generate":
        changed = generate(check=a.check)
        for c in changed:
            print(f"{'would change' if a.check else 'wrote'} {c}")
        return 1 if a.check and changed else 0
    validate_sources()
    pack(a.out, a.fmu_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())

