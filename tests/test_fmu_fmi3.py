"""The FMI 3.0 Co-Simulation variants (fmus/fmi3/*.fmu), built from the same model code and variable
tables as the FMI 2.0 FMUs: valid, described by the same table, bit-identical to FMI 2.0 alone and
in the closed loop (FMI 2.0, FMI 3.0 and a mixed system; both master loops, Gauss-Seidel and
Jacobi), the same state round trip and messages, rebuilt from sources/buildDescription.xml, win64
exports, and the fuzz campaign on the FMI 3.0 entry points."""

from __future__ import annotations

import ctypes
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import BUILD, FMUS, MODELS, ROOT, built_once, fmu_path, make_harness, require_tool, run_harness
from ejcosim.experiments import runs as ex
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.system import postures
from ejcosim.system.archives import EXPERIMENTS
from ejcosim.system.fmu_sources import (
    BUILD_DESCRIPTION,
    FMI3_FUNCTIONS,
    build_description,
    pe_exports,
    rebuild,
)
from ejcosim.system.paper import default_system

TS = 0.00025  #: the communication step (s)
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def fmu3_path(model: str, fmu_dir: Path = FMUS) -> Path:
    """A built FMI 3.0 FMU (fmus/fmi3/<model>.fmu); fails naming `make fmus` if it is missing."""
    p = fmu_dir / "fmi3" / f"{model}.fmu"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run `make fmus` first")
    return p


def _md(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


# ------------------------------------------------------------------------------ description


def test_fmpy_validate_is_clean(model: str) -> None:
    """fmpy's validation of the FMI 3.0 FMU (schema and rules) finds no problem."""
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu3_path(model))) == []


def test_description_is_the_fmi2_table(model: str) -> None:
    """Every FMI 2.0 scalar variable is an FMI 3.0 variable with the same name, value reference,
    causality, variability, initial, unit, range and start (Float64/Int32/Boolean); time is the
    independent variable; the capability flags say what the FMUs do; the instantiation token is the
    GUID rule's hash (a new one: the description differs) and the binary's guid.h."""
    md2, md3 = _md(fmu_path(model)), _md(fmu3_path(model))
    assert md3.get("fmiVersion") == "3.0" and md3.get("variableNamingConvention") == "structured"
    token = md3.get("instantiationToken")
    assert re.fullmatch(r"\{[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}\}", token)
    assert token != md2.get("guid")
    with zipfile.ZipFile(fmu3_path(model)) as z:
        assert f'#define MODEL_GUID "{token}"' in z.read("sources/guid.h").decode()
    v3 = {e.get("name"): e for e in md3.find("ModelVariables")}
    sv2 = md2.find("ModelVariables").findall("ScalarVariable")
    assert len(v3) == len(sv2) + 1
    for sv in sv2:
        typ = next(iter(sv))
        e = v3[sv.get("name")]
        assert e.tag == TYPES[typ.tag], sv.get("name")
        for a in ("valueReference", "causality", "variability", "initial", "description"):
            assert e.get(a) == sv.get(a), (sv.get("name"), a)
        for a in ("unit", "displayUnit", "min", "max", "start"):
            assert e.get(a) == typ.get(a), (sv.get("name"), a)
    time = v3["time"]
    assert (time.get("causality"), time.get("valueReference")) == ("independent", str(len(sv2)))
    cs = md3.find("CoSimulation")
    assert {a: cs.get(a) for a in ("hasEventMode", "canGetAndSetFMUState", "canSerializeFMUState",
                                   "providesIntermediateUpdate", "mightReturnEarlyFromDoStep")} == {
        "hasEventMode": "false", "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false"}
    # the fixed internal step: the controller's sampling period Ts; the others step with the master
    fixed = cs.get("fixedInternalStepSize")
    ts = float(v3["Ts"].get("start")) if model == "MotionController" else None
    assert (float(fixed) if fixed else None) == ts
    outputs = {e.get("valueReference") for e in md3.find("ModelStructure").findall("Output")}
    assert outputs == {sv.get("valueReference") for sv in sv2 if sv.get("causality") == "output"}


def test_sources_and_build_description(model: str) -> None:
    """sources/ holds every file buildDescription.xml lists, compiled with the Makefile's
    code-generation flags; the binaries are in the FMI 3.0 platform folders."""
    make = (ROOT / "Makefile").read_text()
    flags = re.search(r"^CFLAGS_CODE := (.*)$", make, re.M).group(1).split()
    with zipfile.ZipFile(fmu3_path(model)) as z:
        names = set(z.namelist())
        sources, options, includes = build_description(z.read(BUILD_DESCRIPTION))
        note = z.read("documentation/build.txt").decode()
    assert options == flags and includes == ["."]
    assert "fmi3_cs.c" in sources and "fmi2_cs.c" not in sources
    assert {f"sources/{s}" for s in sources} <= names
    assert f"binaries/x86_64-linux/{model}.so" in names
    assert f"-o binaries/x86_64-linux/{model}.so" in note


@pytest.mark.parametrize("model", MODELS)
def test_win64_dll_exports_exactly_fmi3(model: str) -> None:
    """binaries/x86_64-windows/<model>.dll exports exactly the FMI 3.0 functions (as the Linux
    binary does), and needs only KERNEL32 and msvcrt."""
    require_tool("x86_64-w64-mingw32-gcc", "apt-get install gcc-mingw-w64-x86-64")
    from ejcosim.system.fmu_sources import pe_imports

    with zipfile.ZipFile(fmu3_path(model)) as z:
        name = f"binaries/x86_64-windows/{model}.dll"
        if name not in z.namelist():
            pytest.fail(f"{model}.fmu has no {name} although mingw-w64 is installed: run `make fmus`")
        dll = z.read(name)
    machine, exports = pe_exports(dll)
    so = BUILD / "fmi3" / model / "fmu" / "binaries" / "x86_64-linux" / f"{model}.so"
    nm = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                        check=True).stdout
    assert machine == 0x8664
    assert sorted(exports) == FMI3_FUNCTIONS == sorted(ln.split()[-1] for ln in nm.splitlines() if ln.strip())
    assert {d.lower() for d in pe_imports(dll)} <= {"kernel32.dll", "msvcrt.dll"}


# ------------------------------------------------------------------------------ bit-identical


def _outputs(f: FMU) -> list[str]:
    return [n for n, v in f.variables.items() if v.causality == "output" and v.type == "Real"]


def _alone(path: Path, steps: int) -> np.ndarray:
    """Every Real output of one FMU, alone at its defaults, after each of ``steps`` steps."""
    with FMU(path) as f:
        f.initialize()
        names = _outputs(f)
        rows = []
        for _ in range(steps):
            f.step(TS)
            rows.append([f.get(n) for n in names])
    return np.array(rows)


def test_each_fmu_alone_is_bit_identical(model: str) -> None:
    """Each FMU alone at its defaults: every Real output after every step, FMI 2.0 == FMI 3.0."""
    a, b = _alone(fmu_path(model), 400), _alone(fmu3_path(model), 400)
    assert a.shape == b.shape and np.array_equal(a, b)


def _parameters(experiment: str, ff: str) -> dict[str, dict]:
    """PTP or CP (from the square's start posture), rigid or elastic-joint feedforward."""
    p = ex.switches() if experiment == "PTP" else ex.switches(q_start=postures.initial_posture({"mode": 2}))
    if experiment == "CP":
        p["TrajectoryGenerator"] = {"mode": 2}
    if ff == "elastic":
        p["MotionController"]["ff_model"] = 1
    return p


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("ff", ["rigid", "elastic"])
@pytest.mark.parametrize("experiment", ["PTP", "CP"])
def test_closed_loop_bit_identical_between_versions(experiment: str, ff: str, algorithm: str) -> None:
    """The closed loop in the project's master: FMI 2.0, FMI 3.0 and a mixed system (the plant in
    FMI 3.0, the others in 2.0) give bit-identical theta_M, u and p_tip; the FMI 3.0 system also in
    the Python loop."""
    params, stop = _parameters(experiment, ff), 0.75
    outs = list(ex.OUTPUTS)
    ref = default_system(algorithm=algorithm, loop="compiled").run(stop, params, outs)
    assert np.ptp(ref["ElasticJointRobot.theta_M[2]"]) > 0  # the robot moves
    runs = {"FMI 3.0": default_system(algorithm=algorithm, loop="compiled", fmi="3"),
            "mixed": default_system(algorithm=algorithm, loop="compiled", fmi={"ElasticJointRobot": "3"})}
    if ff == "rigid":
        runs["FMI 3.0, Python loop"] = default_system(algorithm=algorithm, loop="python", fmi="3")
    for what, m in runs.items():
        r = m.run(stop, params, outs)
        for n in ref.dtype.names:
            assert np.array_equal(ref[n], r[n]), (what, n)


@pytest.mark.parametrize("stimuli,match", [
    ([(0.05, "ElasticJointRobot.tau_dist[2]", 1e6)],
     r"ElasticJointRobot: fmi3DoStep at t = 0.050000 s failed: t = 0.050250 s: the state diverged"),
    ([(0.12, "MotionController.theta_M[1]", float("inf"))],
     r"MotionController: fmi3SetFloat64 \(stimulus\) at t = 0.120000 s failed: theta_M\[1\] = inf refused"),
])
def test_error_mid_run_names_the_fmi3_call(stimuli: list, match: str) -> None:
    """A call failing mid-run gives the same MasterError from both loops, naming the FMI 3.0 call."""
    from ejcosim.master.execution import MasterError

    errors = []
    for loop in ("compiled", "python"):
        with pytest.raises(MasterError, match=match) as e:
            default_system(loop=loop, fmi="3").run(0.2, {}, ["ElasticJointRobot.theta_M"], stimuli=stimuli)
        errors.append(str(e.value))
    assert errors[0] == errors[1]


def test_closed_loop_with_the_tip_monitor_bit_identical() -> None:
    """The four-component loop (the tip monitor beside the plant): FMI 3.0 == FMI 2.0, and a mixed
    system with only the monitor in FMI 3.0."""
    outs = [*ex.OUTPUTS, "TipMonitor.p_tip_est"]
    ref = default_system(loop="compiled", monitor=True).run(0.5, {}, outs)
    for fmi in ("3", {"TipMonitor": "3"}):
        r = default_system(loop="compiled", monitor=True, fmi=fmi).run(0.5, {}, outs)
        assert all(np.array_equal(ref[n], r[n]) for n in ref.dtype.names), fmi


def test_simulate_command_fmi3(tmp_path: Path) -> None:
    """`ejcosim simulate --fmi 3` writes the same CSV as the FMI 2.0 run."""
    from ejcosim.cli.main import main

    for v in ("2", "3"):
        assert main(["simulate", "--stop-time", "0.1", "--fmi", v, "--csv", str(tmp_path / f"{v}.csv")]) == 0
    assert (tmp_path / "2.csv").read_bytes() == (tmp_path / "3.csv").read_bytes()


def test_simulate_fmi3_with_an_archive_is_one_error_line(capsys: pytest.CaptureFixture[str]) -> None:
    """--fmi with an SSP (which binds its own FMUs) is refused with one error line."""
    from ejcosim.cli.main import main

    assert main(["simulate", str(ROOT / "ssp" / "SystemStructure.ssd"), "--fmi", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --fmi applies to the built FMUs")


# ------------------------------------------------------------------------------ states, messages


def test_state_round_trip_across_instances(model: str) -> None:
    """An FMI 3.0 state serialized mid-run, deserialized into a fresh instance and restored gives
    the same continuation; an FMI 2.0 state (another instantiation token) is refused, named."""
    with FMU(fmu3_path(model)) as f:
        f.initialize()
        f.step(TS, 40)
        blob = f.serialize(f.get_state())
        clock = (f.t0, f.k, f.h)
        f.step(TS, 40)
        expected = [f.get(n) for n in _outputs(f)]
    with FMU(fmu_path(model)) as f2:
        f2.initialize()
        blob2 = f2.serialize(f2.get_state())
    with FMU(fmu3_path(model)) as g:
        g.initialize()
        g.set_state(g.deserialize(blob, clock))
        g.step(TS, 40)
        assert [g.get(n) for n in _outputs(g)] == expected
        assert len(blob2) == len(blob)
        with pytest.raises(FMUError, match="fmi3DeserializeFMUState: not a state of this model"):
            g.deserialize(blob2, clock)


def _first_error(f: FMU, fn: object, *args: object) -> str:
    before = len(f.messages)
    with pytest.raises(FMUError):
        f._call("call", fn, *args)
    return f.messages[before][1]


def test_same_messages_with_fmi3_names() -> None:
    """A range violation, a wrong communication point and an illegal call give the FMI 2.0
    messages, with the FMI 3.0 function names."""
    msgs = {}
    for v, path in (("2", fmu_path("MotionController")), ("3", fmu3_path("MotionController"))):
        with FMU(path) as f:
            m = [_first_error(f, f.slave.doStep, 0.0, TS)]
        with FMU(path) as f:
            setter = f.slave.setReal if v == "2" else f.slave.setFloat64
            m.append(_first_error(f, setter, [f.variables["Ts"].vr], [10.0]))
        with FMU(path) as f:
            f.initialize()
            m.append(_first_error(f, f.slave.doStep, 1.0, TS))
        msgs[v] = m
    names = {"fmi2DoStep": "fmi3DoStep", "fmi2SetReal": "fmi3SetFloat64"}
    assert [re.sub("|".join(names), lambda k: names[k.group(0)], m) for m in msgs["2"]] == msgs["3"]
    assert msgs["3"][0] == "fmi3DoStep: illegal call in state Instantiated"
    assert msgs["3"][1] == "Ts = 10 refused: outside its legal range [1e-06, 1] s"


def test_fmi3_specific_calls() -> None:
    """What FMI 3.0 adds: time is readable (the communication point), nValues must match the
    number of value references, event mode and early return are refused or never used."""
    with FMU(fmu3_path("TrajectoryGenerator")) as f:
        f.initialize()
        f.step(TS, 3)
        n_time = int(f.variables["time"].vr)
        assert f.slave.getFloat64([n_time]) == [2 * TS + TS]  # the last step's t + h
        vr = (ctypes.c_uint * 1)(f.variables["q_ref[1]"].vr)
        val = (ctypes.c_double * 2)()
        get = f.raw("fmi3GetFloat64")
        assert get(f.handle, vr, ctypes.c_size_t(1), val, ctypes.c_size_t(2)) == 3  # fmi3Error
        assert "nValues = 2, but 1 value references" in f.messages[-1][1]
    with FMU(fmu3_path("TrajectoryGenerator")) as f:
        assert f.raw("fmi3EnterEventMode")(f.handle) == 3
        assert "no event mode (hasEventMode=false)" in f.messages[-1][1]
    from fmpy.fmi3 import FMU3Slave

    unpacked = FMU(fmu3_path("TrajectoryGenerator"))
    slave = FMU3Slave(guid=unpacked.md.guid, unzipDirectory=unpacked._dir,
                      modelIdentifier="TrajectoryGenerator", instanceName="ev")
    seen: list[str] = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(eventModeUsed=True, logMessage=lambda env, st, cat, msg: seen.append(msg.decode()))
    unpacked.free()
    assert seen == ["fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU has no event mode "
                    "(hasEventMode=false)"]


# ------------------------------------------------------------------------------ rebuild, fuzz


@pytest.mark.slow
def test_rebuild_from_build_description_is_bit_identical(tmp_path: Path) -> None:
    """The FMI 3.0 MotionController rebuilt from sources/buildDescription.xml alone (its files,
    compiler options, include directory; only cc and the FMI headers) runs the closed loop to
    exactly the shipped binary's numbers (the other FMUs' sources differ only in their model.c)."""
    rebuilt = rebuild(fmu3_path("MotionController"), tmp_path / "MotionController.fmu", tmp_path / "work")
    outs = list(ex.OUTPUTS)
    a = default_system(fmi="3").run(0.5, {}, outs)
    m = default_system(fmi="3")
    m.paths["MotionController"] = rebuilt
    b = m.run(0.5, {}, outs)
    assert all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


#: The FMI 3.0 campaign of the suite: one FMU (the entry points are the same code for every model,
#: fmu_cs_core.h and fmi3_cs.c; the models' own code is fuzzed through FMI 2.0 by test_fmu_fuzz.py),
#: shorter than test_fmu_fuzz.py's; `make fuzz3` runs the long campaign on all three.
SEQUENCES3, MUTATIONS3, SEED3 = 1000, 1000, 3


@pytest.mark.slow
def test_fuzz_campaign_on_fmi3() -> None:
    """tests/c/fuzz_fmu.c on the FMI 3.0 entry points (tests/c/fuzz_fmi3.h) of the MotionController:
    no crash, sanitizer report, hang, state-machine bypass, silent error or non-finite value
    returned with OK."""
    require_tool("gcc", "apt-get install gcc")
    model = "MotionController"
    exe = make_harness(f"fuzz3_{model}")
    r = run_harness(exe, str(SEED3), str(SEQUENCES3), str(MUTATIONS3), "2", timeout=900)
    print("\n" + r.stdout.strip())
    m = re.search(r"sequences=(\d+) mutations=(\d+) calls=(\d+) .* restored=(\d+) refused=(\d+) "
                  r"violations=(\d+)", r.stdout)
    assert m, r.stdout
    seq, mut, calls, restored, refused, violations = map(int, m.groups())
    assert (seq, mut, violations) == (SEQUENCES3, MUTATIONS3, 0)
    assert restored > 0 and refused > 0 and calls > 20 * SEQUENCES3


def _hostile(version: str, *node_ids: str) -> tuple[str, list[str]]:
    """Runs test_fmu_hostile_input.py (or its tests ``node_ids``) on the FMUs of FMI ``version``;
    returns pytest's summary line and the failed tests."""
    env = dict(os.environ, EJCOSIM_TEST_FMI=version, PYTHONPATH=str(ROOT / "python"))
    target = ([f"tests/test_fmu_hostile_input.py::{n}" for n in node_ids]
              or ["tests/test_fmu_hostile_input.py"])
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rf", *target],
                       capture_output=True, text=True, env=env, timeout=900, cwd=ROOT)
    failed = re.findall(r"^FAILED tests/test_fmu_hostile_input.py::(\S+)", r.stdout, re.M)
    return r.stdout.strip().splitlines()[-1], failed


@pytest.mark.slow
def test_hostile_input_campaign_on_fmi3() -> None:
    """Every regression test of the hostile-input campaign (test_fmu_hostile_input.py) on the FMI 3.0
    variants (EJCOSIM_TEST_FMI=3) gives the FMI 2.0 variants' result: passes, or fails there too
    (then test_fmu_hostile_input.py reports it for FMI 2.0); only the memory-callback test, one per FMU,
    does not apply (FMI 3.0 has no memory callbacks)."""
    tail, failed = _hostile("3")
    print("\n" + tail)
    assert re.search(rf"\b{len(MODELS)} skipped\b", tail), tail
    if failed:
        _, failed2 = _hostile("2", *failed)
        assert sorted(failed2) == sorted(failed), f"FMI 3.0 only: {sorted(set(failed) - set(failed2))}"


# ------------------------------------------------------------------------------ SSP, Ecos, libcosim


@pytest.fixture(scope="module")
def archives(tmp_path_factory: pytest.TempPathFactory,
             packed_archives: dict[str, Path]) -> dict[str, dict[str, Path]]:
    """The PTP and CP archives packed with the FMI 2.0 and with the FMI 3.0 FMUs (as `make ssp`),
    each once per test run."""
    from ejcosim.system.archives import pack

    fmi3 = built_once(tmp_path_factory, "ssp3", lambda d: pack(d, FMUS / "fmi3", quiet=True))
    return {"2": packed_archives, "3": {p.stem: p for p in sorted(fmi3.glob("*.ssp"))}}


@pytest.mark.parametrize("experiment", [e.name for e in EXPERIMENTS])
@pytest.mark.slow
def test_fmi3_archive_in_the_master_and_ecos(experiment: str, archives: dict[str, dict[str, Path]]) -> None:
    """The archive binding the FMI 3.0 FMUs runs bit-identically to the FMI 2.0 archive in the
    project's master (Jacobi) and in Ecos (ecospy 0.7.2 loads FMI 3.0 FMUs: its log says "Loading FMI
    version 3..."), and Ecos agrees with the master."""
    from conftest import require_module
    from ejcosim.master.loader import run_ssp

    a2, a3 = archives["2"][experiment], archives["3"][experiment]
    with zipfile.ZipFile(a3) as z:
        assert all(_md_bytes(z.read(f"resources/{m}.fmu")).get("fmiVersion") == "3.0" for m in MODELS)
    outs, stop = ["ElasticJointRobot.theta_M", "MotionController.u"], 0.5
    m2 = run_ssp(a2, stop, outputs=outs, algorithm="jacobi", clock="accumulated")
    m3 = run_ssp(a3, stop, outputs=outs, algorithm="jacobi", clock="accumulated")
    assert all(np.array_equal(m2[n], m3[n]) for n in m2.dtype.names)
    require_module("ecospy", "apt-get install libtbb12 && pip install ecospy==0.7.2")
    from ejcosim.master.ecos import run_ecos

    e3 = run_ecos(a3, stop, outputs=outs)
    e2 = run_ecos(a2, stop, outputs=outs)
    assert all(np.array_equal(e2[n], e3[n]) for n in e2.dtype.names)
    assert all(np.array_equal(e3[n], m3[n]) for n in e3.dtype.names if n != "time")


def _md_bytes(fmu: bytes) -> ET.Element:
    import io

    with zipfile.ZipFile(io.BytesIO(fmu)) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_libcosim_refuses_the_fmi3_archive_naming_the_version(archives: dict[str, dict[str, Path]]) -> None:
    """libcosim (libcosimpy 0.0.6) has no FMI 3.0 support: it refuses the FMI 3.0 archive with an
    error naming the FMI version, and the package reports it as such (the FMI 2.0 archives are the
    ones libcosim runs)."""
    from conftest import require_module

    require_module("libcosimpy", "pip install libcosimpy==0.0.6")
    from ejcosim.formats.ssv import SSPError
    from ejcosim.master.libcosim import run_libcosim

    with pytest.raises(SSPError, match="Unsupported FMI version"):
        run_libcosim(archives["3"]["PTP"], outputs=["ElasticJointRobot.theta_M"], stop_time=0.1)
