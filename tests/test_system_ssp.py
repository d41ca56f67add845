"""SSP 1.0: the sources under ssp/, the packed archives (schema, round trip), running them with the
fmpy master (bit-identical to the run built in Python), parameter bindings reaching the FMUs, the
supplier workflow and the refusal of malformed SSPs (SPEC 9)."""

from __future__ import annotations

import json
import math
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import FMUS, REFERENCE, ROOT
from ejcosim.cli.main import main as cli_main
from ejcosim.experiments import runs as ex
from ejcosim.formats.schema import validate_ssd, validate_ssv
from ejcosim.formats.ssd import ParameterBinding, parse_ssd
from ejcosim.formats.ssp import read_ssp, ssp_bytes, write_ssp
from ejcosim.formats.ssv import Parameter, ParameterSet, SSPError, parse_ssv, read_ssv, ssv_string, write_ssv
from ejcosim.master.check import check_ssp, model_info, validate_parameter_set
from ejcosim.master.loader import run_ssp, ssp_parameters
from ejcosim.system import postures
from ejcosim.system.archives import EXPERIMENTS, generate, validate_sources
from ejcosim.system.paper import CLOSED_LOOP_CONNECTIONS, TIP_MONITOR_CONNECTIONS, default_system
from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd

EJR, MC, TG, TM = "ElasticJointRobot", "MotionController", "TrajectoryGenerator", "TipMonitor"
OUTS = [f"{EJR}.theta_M", f"{MC}.u", f"{EJR}.p_tip", f"{EJR}.torsion", f"{TG}.q_ref"]


@pytest.fixture(scope="module")
def packed(packed_archives: dict[str, Path]) -> dict[str, Path]:
    """The archives of `make ssp`, packed once per test run (conftest.packed_archives)."""
    return packed_archives


def unpacked(archive: Path, dest: Path) -> Path:
    with zipfile.ZipFile(archive) as z:
        z.extractall(dest)
    return dest


# ------------------------------------------------------------------------------ sources


def test_sources_are_up_to_date() -> None:
    """ssp/*.ssd and the generated .ssv files are what `python -m ejcosim.system.archives generate`
    derives from the FMUs and the paper's tables."""
    assert generate(check=True) == [], "run: python -m ejcosim.system.archives generate"


def test_every_source_file_passes_the_schema_and_parses() -> None:
    validate_sources()  # every ssp/*.ssd and ssp/parameters/*.ssv (Table 1, Table 3 included)
    names = {p.stem for p in (ROOT / "ssp" / "parameters").glob("*.ssv")}
    assert {"TV800_nominal", "Table1_rigid", "Table3_before", "Table3_after", "Table2_controller",
            "PTP", "CP", "CP_start_posture"} <= names


def test_parameter_sets_carry_metadata_and_units() -> None:
    for p in sorted((ROOT / "ssp" / "parameters").glob("*.ssv")):
        ps = read_ssv(p)
        assert ps.version == "1.0" and ps.author and ps.fileversion and ps.description, p.name
        defined = {u.name for u in ps.units}
        for prm in ps.parameters:
            if prm.type == "Real":
                assert prm.unit in defined, f"{p.name}: {prm.name} has no defined unit"


def test_ssd_text_uses_prefixed_tags_and_the_osp_step() -> None:
    """Explicit ssd:/ssc:/ssv: prefixes (libcosim matches prefixed names literally), version 1.0,
    the 0.25 ms step as osp:FixedStepAlgorithm."""
    for exp in EXPERIMENTS:
        text = (ROOT / "ssp" / exp.ssd).read_text()
        assert re.search(r'<ssd:SystemStructureDescription [^>]*version="1.0"', text)
        for tag in ("<ssd:System ", "<ssd:Elements>", "<ssd:Component ", "<ssd:Connector ", "<ssc:Real ",
                    "<ssd:Connection ", "<ssd:ParameterBinding ", "<ssd:Units>", "<ssc:Unit ",
                    "<ssd:DefaultExperiment ", '<ssc:Annotation type="com.opensimulationplatform">',
                    '<osp:FixedStepAlgorithm baseStepSize="0.00025" />'):
            assert tag in text, f"{exp.ssd}: {tag}"
        assert "xmlns:ns0" not in text and "<Component" not in text


def test_connectors_and_connections_are_those_of_the_fmus() -> None:
    ssd = parse_ssd((ROOT / "ssp" / "SystemStructure.ssd").read_bytes())
    assert [c.name for c in ssd.components] == [TG, MC, TM, EJR]  # the Gauss-Seidel step order
    for comp in ssd.components:
        assert comp.source == f"resources/{comp.name}.fmu"
        m = model_info(FMUS / f"{comp.name}.fmu")
        io_vars = [v for v in m.variables.values() if v.causality in ("input", "output")]
        assert [k.name for k in comp.connectors] == [v.name for v in io_vars]
        for k, v in zip(comp.connectors, io_vars):
            assert (k.kind, k.type) == (v.causality, v.type)
            assert k.unit == (m.unit_of(v.name) if v.type == "Real" else None)
    expected = []
    for c in CLOSED_LOOP_CONNECTIONS + TIP_MONITOR_CONNECTIONS:  # the signals (arrays), the stamps (scalars)
        if c.src_var in ("t_ref", "t_meas", "u_stamp_applied", "u_stamp"):
            expected.append((c.src, c.src_var, c.dst, c.dst_var))
        else:
            n = 3 if c.src_var == "acc" else 6
            expected += [(c.src, f"{c.src_var}[{i}]", c.dst, f"{c.dst_var}[{i}]") for i in range(1, n + 1)]
    got = [(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in ssd.connections]
    assert got == expected and len(got) == 42 + 4 + 9  # signals, stamps; theta_M and acc into the monitor


def test_table2_set_is_the_paper_and_the_controller_defaults() -> None:
    t2 = json.loads((REFERENCE / "tv800_params.json").read_text())["table2_system_control"]
    ps = read_ssv(ROOT / "ssp" / "parameters" / "Table2_controller.ssv")
    v = ps.values()
    for var, key in (("k_PP", "k_PP_per_s"), ("k_FV", "k_FV"), ("t_IV", "t_IV_s"), ("k_PV", "k_PV"),
                     ("k_TV", "k_TV")):
        assert [v[f"{var}[{i}]"] for i in range(1, 7)] == [float(x) for x in t2[key]]
    assert v["Ts"] == t2["control_period_s"] and v["lpf5_fc"] == t2["joint5_current_lowpass_cutoff_Hz"]
    assert v["enable_TVFB"] is True and v["enable_FF"] is True
    d = ex.defaults(MC)
    assert all(d[k] == x for k, x in v.items())  # so binding it changes nothing in the FMU


def test_experiment_sets() -> None:
    ptp = read_ssv(ROOT / "ssp" / "parameters" / "PTP.ssv").values()
    assert ptp["mode"] == 1 and ptp["T_move"] == 0.3 and ptp["T_dwell"] == 0.7
    assert [ptp[f"q_A[{i}]"] for i in range(1, 7)] == [math.radians(x) for x in (0, 90, 0, 0, 0, 0)]
    assert [ptp[f"q_B[{i}]"] for i in range(1, 7)] == [math.radians(x) for x in (5, 95, 5, 5, 5, 5)]
    cp = read_ssv(ROOT / "ssp" / "parameters" / "CP.ssv").values()
    assert cp["mode"] == 2 and cp["square_side"] == 0.2
    q0 = read_ssv(ROOT / "ssp" / "parameters" / "CP_start_posture.ssv").values()
    q = [q0[f"q0[{i}]"] for i in range(1, 7)]
    assert q == list(postures.initial_posture(cp))  # q_ref(t0) of the CP trajectory, exactly
    assert np.allclose(q, [-0.1798535, 0.2993473, 2.04416114, 0.0, 0.79808421, -0.1798535], atol=1e-7)


# ------------------------------------------------------------------------------ archives


def test_packed_archives_pass_the_schema_and_round_trip(packed: dict[str, Path], tmp_path: Path) -> None:
    assert sorted(packed) == ["CP", "CP_elastic", "PTP", "PTP_elastic"]
    for name, path in packed.items():
        with zipfile.ZipFile(path) as z:
            members = z.namelist()
            assert members[0] == "SystemStructure.ssd"
            validate_ssd(z.read("SystemStructure.ssd"), f"{name}.ssp")  # SSP 1.0 schema (fmpy's XSD)
            for m in members:
                if m.endswith(".ssv"):
                    validate_ssv(z.read(m), f"{name}.ssp/{m}")
            assert {f"resources/{c}.fmu" for c in (TG, MC, EJR)} <= set(members)
        a = read_ssp(path)
        again = read_ssp(write_ssp(a, tmp_path / f"{name}.ssp"))
        assert again == a  # read -> write -> read is the identity
        assert (tmp_path / f"{name}.ssp").read_bytes() == path.read_bytes()  # and the bytes too
        folder = read_ssp(write_ssp(a, tmp_path / f"{name}_unpacked"))
        assert folder == a
        assert ssp_bytes(folder) == path.read_bytes()
        # another reader: fmpy's own SSP parser (schema-validating) sees the same system and values
        other = fmpy_read_ssd(str(path))
        assert [e.name for e in other.system.elements] == [TG, MC, TM, EJR]
        assert len(other.system.connections) == 42 + 4 + 9  # signals, timing stamps, the monitor's
        for e in other.system.elements:
            if e.name == TM:  # the tip monitor runs on its defaults (the plant's sensor, the filter's)
                assert not e.parameterBindings
                continue
            (b,) = e.parameterBindings
            values = {prm.name: prm.value for prm in b.parameterValues[0].parameters}
            ours = a.parameter_sets[b.source].values()
            assert set(values) == set(ours)
            assert all(float(values[k]) == float(v) for k, v in ours.items() if isinstance(v, float))


def test_inline_values_and_binding_order(packed: dict[str, Path], tmp_path: Path) -> None:
    """Several bindings per component: later ones override (SSP 1.0); inline sets round-trip."""
    ssp = read_ssp(packed["PTP"])
    comp = ssp.ssd.component(EJR)
    unit = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv").unit("N.m/rad")
    inline = ParameterSet("stiffer", [Parameter("k_G[2]", "Real", 5.0e4, "N.m/rad", "stiffer gear 2")],
                          units=[unit], description="inline test set")
    comp.bindings.append(ParameterBinding(values=inline))
    back = read_ssp(write_ssp(ssp, tmp_path / "inline.ssp"))
    assert back == ssp
    ssd_text = zipfile.ZipFile(tmp_path / "inline.ssp").read("SystemStructure.ssd").decode()
    assert "<ssv:ParameterSet" in ssd_text
    params = ssp_parameters(back, check_ssp(back))
    nominal = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv").values()
    assert params[EJR]["k_G[2]"] == 5.0e4 and params[EJR]["k_G[1]"] == nominal["k_G[1]"]


# ------------------------------------------------------------------------------ running


@pytest.mark.slow
def test_ssp_runs_equal_the_runs_built_in_python(packed: dict[str, Path]) -> None:
    """PTP (and CP) from the .ssp by the fmpy master == the same experiment built in Python
    (experiments.switches(), FMU defaults), bit for bit: the closed loop's signals of the archive
    (four components) equal those of the three-FMU loop, the tip monitor's those of the monitored
    loop."""
    monitored = [f"{TM}.p_tip_est", f"{TM}.acc_bias_est"]
    ssp_ptp = run_ssp(packed["PTP"], outputs=OUTS + monitored)
    timing = ex.ptp_timing({})
    stop = timing.t_start + 2 * (timing.T_move + timing.T_dwell)
    py_ptp = default_system().run(stop, ex.switches(), OUTS)
    py_mon = default_system(monitor=True).run(stop, ex.switches(), OUTS + monitored)
    assert len(ssp_ptp) == len(py_ptp) == 8401
    for n in py_ptp.dtype.names:
        assert np.array_equal(ssp_ptp[n], py_ptp[n]), n
    for n in py_mon.dtype.names:
        assert np.array_equal(ssp_ptp[n], py_mon[n]), n
    ssp_cp = run_ssp(packed["CP"], outputs=OUTS)
    p = ex.switches(q_start=postures.initial_posture({"mode": 2}))
    p[TG] = {"mode": 2}
    py_cp = default_system().run(2.9, p, OUTS)
    for n in py_cp.dtype.names:
        assert np.array_equal(ssp_cp[n], py_cp[n]), n


def test_ssv_values_reach_the_fmus(packed: dict[str, Path], tmp_path: Path) -> None:
    """Edit one value in the archive's .ssv files and see the predicted change: halving k_G[2]
    of the plant doubles its static gear torsion at the start (the gravity torque is the same to
    the first order); q_B[1] = 7 deg makes the first move end there."""
    folder = unpacked(packed["PTP"], tmp_path / "ptp")
    plant = folder / "parameters" / "TV800_nominal.ssv"
    ps = read_ssv(plant)
    k = ps.find("k_G[2]")
    k.value = k.value / 2
    write_ssv(ps, plant)
    tg = folder / "parameters" / "PTP.ssv"
    ts = read_ssv(tg)
    ts.find("q_B[1]").value = math.radians(7.0)
    write_ssv(ts, tg)
    base = run_ssp(packed["PTP"], 0.45, outputs=OUTS)
    mod = run_ssp(folder, 0.45, outputs=OUTS)
    ratio = mod[f"{EJR}.torsion[2]"][0] / base[f"{EJR}.torsion[2]"][0]
    print(f"\ntorsion[2](0) with k_G[2] / 2: {ratio:.6f} x (predicted 2)")
    assert ratio == pytest.approx(2.0, rel=2e-3)
    assert mod[f"{EJR}.torsion[3]"][0] == pytest.approx(base[f"{EJR}.torsion[3]"][0], rel=2e-3)
    t_end = 0.1 + 0.3  # t_start + T_move
    i = int(round(t_end / 0.00025))
    assert mod[f"{TG}.q_ref[1]"][i] == pytest.approx(math.radians(7.0), abs=1e-12)
    assert base[f"{TG}.q_ref[1]"][i] == pytest.approx(math.radians(5.0), abs=1e-12)


def test_cli_simulate_ssp(packed: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    csv = tmp_path / "out.csv"
    assert cli_main(["simulate", str(packed["PTP"]), "--stop-time", "0.05", "--csv", str(csv),
                     "--set", "MotionController.enable_TVFB=false",
                     "--output", "ElasticJointRobot.p_tip"]) == 0
    lines = csv.read_text().splitlines()
    assert lines[0] == "time,ElasticJointRobot.p_tip[1],ElasticJointRobot.p_tip[2],ElasticJointRobot.p_tip[3]"
    assert len(lines) == 202
    py = tmp_path / "python_loop.csv"
    assert cli_main(["simulate", str(packed["PTP"]), "--stop-time", "0.05", "--csv", str(py),
                     "--set", "MotionController.enable_TVFB=false", "--loop", "python",
                     "--output", "ElasticJointRobot.p_tip"]) == 0
    assert py.read_text().splitlines() == lines  # the Python loop, bit for bit the compiled one
    assert cli_main(["simulate", str(packed["PTP"]), "--stop-time", "0.05", "--csv", str(csv),
                     "--set", "ElasticJointRobot.k_GG=1"]) == 1
    err = capsys.readouterr().err
    assert "'k_GG': ElasticJointRobot has no variable of that name (did you mean 'k_G'?)" in err


# ------------------------------------------------------------------------------ suppliers


def test_supplier_workflow(packed: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Export the plant's set, receive a gear supplier's k_G/d_G set, validate it, run with it."""
    exported = tmp_path / "plant.ssv"
    assert cli_main(["export-ssv", "--ssp", str(packed["PTP"]), "--component", EJR,
                     "--out", str(exported)]) == 0
    validate_ssv(exported.read_bytes())
    plant = read_ssv(exported)
    nominal = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")
    assert all(plant.find(p.name).value == p.value for p in nominal.parameters)
    assert plant.find("k_G[1]").unit == "N.m/rad" and plant.find("n_substeps").value == 1
    # the supplier's answer: a harmonic drive 20 % stiffer on joints 2 and 3, more damping
    gear = ParameterSet("HD_gear_v2", author="gear supplier", fileversion="2.1", version="1.0",
                        description="measured k_G, d_G of the new gear units",
                        units=[u for u in plant.units if u.name in ("N.m/rad", "N.m.s/rad")])
    for i in (2, 3):
        k, d = plant.find(f"k_G[{i}]").value, plant.find(f"d_G[{i}]").value
        gear.parameters.append(Parameter(f"k_G[{i}]", "Real", k * 1.2, "N.m/rad"))
        gear.parameters.append(Parameter(f"d_G[{i}]", "Real", d * 1.5, "N.m.s/rad"))
    gear_file = write_ssv(gear, tmp_path / "gear.ssv")
    assert cli_main(["validate-ssv", str(gear_file), "--ssp", str(packed["PTP"])]) == 0
    assert "OK for ElasticJointRobot (4 parameters, 0 errors, 0 warnings)" in capsys.readouterr().out
    csv = tmp_path / "gear.csv"
    assert cli_main(["simulate", str(packed["PTP"]), "--stop-time", "0.01", "--ssv", f"{EJR}={gear_file}",
                     "--output", "ElasticJointRobot.torsion", "--csv", str(csv)]) == 0
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    base = run_ssp(packed["PTP"], 0.01, outputs=[f"{EJR}.torsion"])
    assert rows[0, 2] / base[f"{EJR}.torsion[2]"][0] == pytest.approx(1 / 1.2, rel=2e-3)
    assert rows[0, 5] == pytest.approx(base[f"{EJR}.torsion[5]"][0], rel=1e-3)  # joint 5 untouched


def _set(ps: ParameterSet, **kw: object) -> None:
    for k, v in kw.items():
        setattr(ps.parameters[0], k, v)


@pytest.mark.parametrize("change, message", [
    (dict(name="kG[2]"), r"Parameter 'kG\[2\]': ElasticJointRobot .* has no variable of that name "
                         r"\(did you mean 'k_G"),
    (dict(unit="N.m"), r"unit mismatch: 'N.m' for ElasticJointRobot.k_G\[2\], whose unit is 'N.m/rad'"),
    (dict(value=-4.0e4), r"value -40000.0 is outside ElasticJointRobot.k_G\[2\]'s range \[1e-09, 1e\+07\]"),
    (dict(value=0.0), r"value 0.0 is outside ElasticJointRobot.k_G\[2\]'s range \[1e-09, 1e\+07\]"),
    (dict(type="Integer", value=40000), r"type mismatch: ssv:Integer for the Real variable "
                                        r"ElasticJointRobot.k_G\[2\]"),
])
def test_supplier_set_refusals(change: dict, message: str) -> None:
    nominal = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")
    ps = ParameterSet("gear", [Parameter("k_G[2]", "Real", 5.0e4, "N.m/rad")],
                      units=[nominal.unit("N.m/rad"), nominal.unit("N.m")])
    _set(ps, **change)
    ps = parse_ssv(ssv_string(ps))
    rep = validate_parameter_set(ps, FMUS / f"{EJR}.fmu", "gear.ssv", EJR)
    assert not rep.ok and any(re.search(message, e) for e in rep.errors), rep.text()


def test_paper_table3_after_is_refused_by_the_plant_and_far_from_nominal() -> None:
    t3 = read_ssv(ROOT / "ssp" / "parameters" / "Table3_after.ssv")
    rep = validate_parameter_set(t3, FMUS / f"{EJR}.fmu", "Table3_after.ssv", EJR)
    print("\n" + rep.text())
    assert not rep.ok and "refused by ElasticJointRobot at initialisation" in rep.errors[-1]
    assert "positive definite" in rep.errors[-1]
    assert any("times the reference" in w or "sign differs" in w for w in rep.warnings)
    t1 = read_ssv(ROOT / "ssp" / "parameters" / "Table1_rigid.ssv")  # a rigid-joint set: FV, FS, IA
    rep = validate_parameter_set(t1, FMUS / f"{EJR}.fmu", "Table1_rigid.ssv", EJR)
    assert any("Parameter 'FV[1]': ElasticJointRobot" in e for e in rep.errors)


# ------------------------------------------------------------------------------ malformed SSPs


def _edit(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))


MC_CONN = 'endElement="MotionController" endConnector="q_ref[1]"'
THETA_M1 = '<ssd:Connector name="theta_M[1]" kind="output">\n            <ssc:Real unit="rad" />'
U2 = '<ssd:Connector name="u[2]" kind="input">\n            <ssc:Real unit="V" />'
PLANT_BINDING = ('<ssd:ParameterBinding source="parameters/TV800_nominal.ssv" />\n'
                 '        </ssd:ParameterBindings>')
HINT = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
        '<osp:StepSizeHint value="0.001" /></ssc:Annotation></ssd:Annotations>')
DEFECTS = {
    "missing FMU": (
        lambda d: (d / "resources" / "MotionController.fmu").unlink(),
        r"SystemStructure.ssd: Component 'MotionController': source 'resources/MotionController.fmu': "
        r"the FMU is missing"),
    "missing parameter file": (
        lambda d: (d / "parameters" / "PTP.ssv").unlink(),
        r"ParameterBinding 'parameters/PTP.ssv': of Component 'TrajectoryGenerator': the "
        r"parameter file is missing"),
    "connection to an undeclared connector": (
        lambda d: _edit(d / "SystemStructure.ssd", MC_CONN, MC_CONN.replace("q_ref[1]", "q_reff[1]")),
        r"Connection 'TrajectoryGenerator.q_ref\[1\] -> MotionController.q_reff\[1\]': endConnector "
        r"'q_reff\[1\]' is not a declared connector of Component 'MotionController' \(did you mean "
        r"'q_ref\[1\]'"),
    "connector that is no FMU variable": (
        lambda d: _edit(d / "SystemStructure.ssd", '<ssd:Connector name="tau_dist[1]"',
                        '<ssd:Connector name="tau_ext[1]"'),
        r"Connector 'tau_ext\[1\]' of Component 'ElasticJointRobot': the FMU has no variable of that name"),
    "connector type mismatch": (
        lambda d: _edit(d / "SystemStructure.ssd", THETA_M1, THETA_M1.replace('<ssc:Real unit="rad" />',
                                                                              "<ssc:Integer />")),
        r"Connector 'theta_M\[1\]' of Component 'ElasticJointRobot': type mismatch: ssc:Integer for the "
        r"FMU's Real variable"),
    "connector unit mismatch": (
        lambda d: _edit(d / "SystemStructure.ssd", U2, U2.replace('unit="V"', 'unit="N.m"')),
        r"Connector 'u\[2\]' of Component 'ElasticJointRobot': unit mismatch: 'N.m', the FMU variable's "
        r"unit is 'V'"),
    "parameter the FMU does not have": (
        lambda d: _edit(d / "parameters" / "TV800_nominal.ssv", 'name="k_G[3]"', 'name="k_GG[3]"'),
        r"parameters/TV800_nominal.ssv: Parameter 'k_GG\[3\]': ElasticJointRobot .* has no variable of "
        r"that name"),
    "parameter unit mismatch": (
        lambda d: _edit(d / "parameters" / "Table2_controller.ssv", '<ssv:Real value="20.0" unit="1/s" />',
                        '<ssv:Real value="20.0" unit="s" />'),
        r"Table2_controller.ssv: Parameter 'k_PP\[1\]': unit mismatch: 's' for MotionController.k_PP\[1\], "
        r"whose unit is '1/s'"),
    "parameter type mismatch": (
        lambda d: _edit(d / "parameters" / "PTP.ssv", '<ssv:Integer value="7" />',
                        '<ssv:Real value="7.0" />'),
        r"PTP.ssv: Parameter 'ptp_order': type mismatch: ssv:Real for the Integer variable "
        r"TrajectoryGenerator.ptp_order"),
    "parameter out of the FMU's range": (
        lambda d: _edit(d / "parameters" / "TV800_nominal.ssv", '<ssv:Real value="0.02" unit="1" />',
                        '<ssv:Real value="2.0" unit="1" />'),
        r"Parameter 'n_G\[6\]': value 2.0 is outside ElasticJointRobot.n_G\[6\]'s range \[0.0001, 1\]"),
    "connection from an input": (
        lambda d: _edit(d / "SystemStructure.ssd", 'startConnector="theta_M[1]"', 'startConnector="u[1]"'),
        r"Connection 'ElasticJointRobot.u\[1\] -> MotionController.theta_M\[1\]': must go from an output "
        r"to an input \(input -> input\)"),
    "input driven twice": (
        lambda d: _edit(d / "SystemStructure.ssd", 'startConnector="q_ref[2]" endElement="MotionController" '
                        'endConnector="q_ref[2]"', 'startConnector="q_ref[2]" endElement="MotionController" '
                        'endConnector="q_ref[1]"'),
        r"input MotionController.q_ref\[1\] is already driven by TrajectoryGenerator.q_ref\[1\]"),
    "step does not divide the experiment": (
        lambda d: _edit(d / "SystemStructure.ssd", 'stopTime="2.1"', 'stopTime="2.1001"'),
        r"DefaultExperiment: stopTime - startTime = 2.1001 s is not a whole number of steps of 0.00025 s"),
    "schema violation": (
        lambda d: _edit(d / "SystemStructure.ssd", '<ssd:Connector name="q_ref[1]" kind="output">',
                        '<ssd:Connector name="q_ref[1]" kind="sideways">'),
        r"SystemStructure.ssd: does not conform to the SSP 1.0 schema SystemStructureDescription.xsd:"
        r"\n  line \d+: .*kind.*sideways"),
    "not well-formed XML": (
        lambda d: _edit(d / "parameters" / "PTP.ssv", "</ssv:Parameters>", "</ssv:Parameter>"),
        r"parameters/PTP.ssv: XML: not well-formed"),
    "step size hint libcosim would apply": (
        lambda d: _edit(d / "SystemStructure.ssd", PLANT_BINDING, PLANT_BINDING + HINT),
        r"Component 'ElasticJointRobot': osp annotation 'StepSizeHint' \(e.g. a step size hint\) is not "
        r"supported"),
    "transformation on a connection": (
        lambda d: _edit(d / "SystemStructure.ssd", 'endConnector="u[3]" />',
                        'endConnector="u[3]"><ssc:LinearTransformation factor="2" /></ssd:Connection>'),
        r"Connection 'MotionController.u\[3\] -> ElasticJointRobot.u\[3\]': ssc:LinearTransformation is not "
        r"supported"),
}


@pytest.mark.parametrize("defect", list(DEFECTS))
def test_malformed_ssp_is_refused_naming_the_defect(defect: str, packed: dict[str, Path],
                                                    tmp_path: Path) -> None:
    break_it, message = DEFECTS[defect]
    folder = unpacked(packed["PTP"], tmp_path / "broken")
    break_it(folder)
    archive = tmp_path / "broken.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(folder).as_posix())
    shutil.rmtree(folder)
    with pytest.raises(SSPError) as e:
        check_ssp(read_ssp(archive))
    print(f"\n{defect}: {e.value}")
    assert str(archive) in str(e.value)
    assert re.search(message, str(e.value)), str(e.value)
