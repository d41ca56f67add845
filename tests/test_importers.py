"""The same result in every co-simulation tool: the unchanged FMUs and the PTP/CP
archives in the project's fmpy master under the three ways masters count time, libcosim, Ecos,
FMI4j (a small Java master, tests/java/fmi4j-master) and the FMU Manipulation Toolbox's container
FMU run in fmpy. Each tool missing here is skipped, naming it (under CI=true it must run)."""

from __future__ import annotations

import functools
import math
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from conftest import IN_CI, MODELS, ROOT, fmu_path, lock, require_module, require_tool
from ejcosim.formats.ssp import read_ssp, write_ssp
from ejcosim.formats.ssv import SSPError
from ejcosim.master.check import check_ssp
from ejcosim.master.execution import CLOCKS, communication_points
from ejcosim.master.loader import DEFAULT_OUTPUTS, run_ssp, ssp_parameters
from ejcosim.system.archives import EXPERIMENTS

GROUPS = DEFAULT_OUTPUTS + ("TipMonitor.p_tip_est",)  # theta_M, u, p_tip; the measured tip
ALGORITHMS = ("jacobi", "gauss-seidel")
#: The paper's archives, which the bit-identity tests drive in every tool, algorithm and clock; the
#: elastic-FF archives are driven once per tool (the elastic-FF section below).
EXPERIMENT_NAMES = ("PTP", "CP")
ELASTIC_NAMES = tuple(e.name for e in EXPERIMENTS if e.name.endswith("_elastic"))
FMI4J = ROOT / "tests" / "java" / "fmi4j-master"
ECOS_INSTALL = "apt-get install libtbb12 && pip install ecospy==0.7.2"
TOOLBOX_INSTALL = "pip install fmu-manipulation-toolbox==2.0"


@pytest.fixture(scope="module")
def packed(packed_archives: dict[str, Path]) -> dict[str, Path]:
    """The archives of `make ssp`, packed once per test run (conftest.packed_archives)."""
    return packed_archives


@functools.cache
def _master_run(path: str, algorithm: str, clock: str) -> np.ndarray:
    """The project's master on an archive (cached: several tests compare with the same run)."""
    return run_ssp(path, outputs=GROUPS, algorithm=algorithm, clock=clock)


def _signal_columns(r: np.ndarray) -> list[str]:
    return [n for n in r.dtype.names if n != "time"]


def _assert_identical(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """theta_M, u and p_tip of two runs are bit-identical over the whole run (prints the largest
    difference of each group, relative to the group's largest magnitude)."""
    assert len(a) == len(b), f"{what}: {len(a)} vs {len(b)} samples"
    assert _signal_columns(a) == _signal_columns(b), what
    for g in GROUPS:
        cols = [c for c in _signal_columns(a) if c.startswith(g + "[")]
        d = max(float(np.max(np.abs(a[c] - b[c]))) for c in cols)
        scale = max(float(np.max(np.abs(b[c]))) for c in cols)
        print(f"  {what}: max |d {g}| = {d:.3g} ({d / scale:.3g} relative)")
    for c in _signal_columns(a):
        assert np.array_equal(a[c], b[c]), f"{what}: {c} differs (first at sample {np.argmax(a[c] != b[c])})"


# ------------------------------------------------------------------------------ the project's master


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("experiment", EXPERIMENT_NAMES)
@pytest.mark.slow
def test_master_clock_conventions_give_identical_results(experiment: str, algorithm: str,
                                                         packed: dict[str, Path]) -> None:
    """t0 + k h, integer ns and accumulated t += h pass communication points that differ in the last
    bits (the accumulated t(400) = 0.10000000000000007, a segment boundary of the trajectory); the
    FMUs snap them to their grid, so theta_M, u and p_tip are identical."""
    path = str(packed[experiment])
    runs = {c: _master_run(path, algorithm, c) for c in CLOCKS}
    t_float, t_acc = runs["float"]["time"], runs["accumulated"]["time"]
    assert t_acc[400] == 0.10000000000000007 and t_acc[400] != t_float[400]
    assert not np.array_equal(runs["ns"]["time"], t_float)  # the conventions really differ
    print(f"\n{experiment}, {algorithm}: end time (float / ns / accumulated) {t_float[-1]!r} / "
          f"{runs['ns']['time'][-1]!r} / {t_acc[-1]!r}")
    for c in ("ns", "accumulated"):
        _assert_identical(runs[c], runs["float"], f"clock {c} vs float")


def test_off_grid_communication_points_are_refused() -> None:
    """A point more than the tolerance (1e-6 of a grid step) off the grid is an error naming it;
    a point off by the accumulated clock's drift (2e-13 s) is not."""
    from ejcosim.master.fmu import FMU, FMUError

    for model in MODELS:
        with FMU(fmu_path(model)) as f:
            f.initialize()
            f._call("fmi2DoStep", f.slave.doStep, 0.0, 0.00025)
            f._call("fmi2DoStep", f.slave.doStep, 0.00025 + 2e-13, 0.00025)
            with pytest.raises(FMUError, match="off the FMU's time grid"):
                f._call("fmi2DoStep", f.slave.doStep, 0.0005 + 1e-9, 0.00025)
    with FMU(fmu_path("TrajectoryGenerator")) as f:  # a long run on an accumulated clock
        f.initialize()
        t, h, n = 0.0, 0.00025, 480_000  # 120 s: the drift reaches 2.5e-10 s (1e-6 steps) after 84 s
        step = f.slave.doStep
        for _ in range(n):
            step(t, h)
            t += h
        assert abs(t - 120.0) > 1e-6 * h and f.get("segment") == 4  # PTP repeats every 2 s: the dwell at q_A


# ------------------------------------------------------------------------------ Ecos


@pytest.mark.parametrize("experiment", EXPERIMENT_NAMES)
@pytest.mark.slow
def test_ecos_runs_each_archive_like_libcosim_and_the_master(experiment: str,
                                                            packed: dict[str, Path]) -> None:
    """Ecos (ecospy) loads the archive itself, applies its parameter set (every binding shares the
    experiment's name) and runs it with its Jacobi algorithm and accumulated clock: bit-identical to
    libcosim and to the project's Jacobi master under every clock. CP starts from the square's start
    posture (CP_start_posture.ssv)."""
    require_module("ecospy", ECOS_INSTALL)
    from ejcosim.master.ecos import ecos_set_name, ecos_version, run_ecos
    from ejcosim.master.libcosim import available as libcosim_missing
    from ejcosim.master.libcosim import run_libcosim

    path = packed[experiment]
    assert ecos_set_name(path) == experiment
    ecos = run_ecos(path, outputs=GROUPS)
    print(f"\n{ecos_version()}, {experiment}.ssp, {len(ecos) - 1} steps:")
    n = len(ecos) - 1
    acc, _ = communication_points("accumulated", 0.0, 0.00025, n)
    assert np.array_equal(ecos["time"], acc)  # Ecos's own clock is t += h
    for clock in CLOCKS:
        _assert_identical(ecos, _master_run(str(path), "jacobi", clock), f"Ecos vs master (Jacobi, {clock})")
    if libcosim_missing() is None:
        _assert_identical(ecos, run_libcosim(path, outputs=GROUPS), "Ecos vs libcosim")
    elif IN_CI:
        pytest.fail(libcosim_missing())
    from ejcosim.experiments import runs as ex

    ssp = read_ssp(path)
    plant = {**ex.defaults("ElasticJointRobot"), **ssp_parameters(ssp, check_ssp(ssp))["ElasticJointRobot"]}
    q0 = [plant[f"q0[{i}]"] for i in range(1, 7)]
    th0 = [ecos[f"ElasticJointRobot.theta_M[{i}]"][0] for i in range(1, 7)]
    assert th0 == [q / plant[f"n_G[{i}]"] for i, q in enumerate(q0, start=1)]  # the archive's start posture
    assert (abs(q0[0] - (-0.1798535)) < 1e-7) == (experiment == "CP")  # CP: the square's P1
    assert (q0[1] == math.pi / 2) == (experiment == "PTP")  # PTP: q_A


def test_ecos_would_drop_bindings_of_other_names(packed: dict[str, Path], tmp_path: Path) -> None:
    """Ecos applies only the sets of the one name given: an archive whose bound sets carry their
    library names (PTP, Table2_controller, TV800_nominal) is refused by the runner."""
    from ejcosim.master.ecos import ecos_set_name

    ssp = read_ssp(ROOT / "ssp" / "SystemStructure.ssd", resource_dir=ROOT / "fmus")
    path = write_ssp(ssp, tmp_path / "library_names.ssp")
    with pytest.raises(SSPError, match="Ecos applies the sets of one name only"):
        ecos_set_name(path)


# ------------------------------------------------------------------------------ FMI4j


@pytest.fixture(scope="module")
def fmi4j_classpath() -> str:
    """Builds tests/java/fmi4j-master with Maven (FMI4j from Maven Central) once per session."""
    require_tool("java", "apt-get install openjdk-17-jdk-headless")
    mvn = require_tool("mvn", "apt-get install maven")
    target = FMI4J / "target"
    jar = target / "fmi4j-master.jar"
    with lock("fmi4j"):  # target/ is shared: one test process builds it at a time
        sources = [FMI4J / "pom.xml", *(f for f in (FMI4J / "src").rglob("*") if f.is_file())]
        built = jar.is_file() and (target / "lib").is_dir() and \
            jar.stat().st_mtime >= max(f.stat().st_mtime for f in sources)
        if not built:  # Maven's own up-to-date check costs a JVM start (~3 s) per test process
            r = subprocess.run([mvn, "-q", "-B", "-f", str(FMI4J / "pom.xml"), "package"],
                               capture_output=True, text=True, timeout=900)
            assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return f"{jar}:{target / 'lib' / '*'}"


def _parameter_texts(ssp: object, models: dict) -> list[tuple[str, str, str, str]]:
    """(component, variable, type, value as text) of every parameter the archive binds: a Real
    as its repr, a Boolean as true/false, an Integer as digits."""
    out = []
    for comp, values in ssp_parameters(ssp, models).items():
        for var, v in values.items():
            kind = models[comp].variables[var].type
            if kind == "Real":
                text = repr(float(v))
            else:
                text = str(bool(v)).lower() if kind == "Boolean" else str(int(v))
            out.append((comp, var, kind, text))
    return out


def _fmi4j_config(archive: Path, work: Path, algorithm: str, clock: str, columns: list[str]) -> Path:
    """The FMI4j master's configuration of one run of the archive's FMUs (unchanged, extracted
    into ``work``) with its parameters; the result goes to ``work/result.csv``."""
    work.mkdir(parents=True, exist_ok=True)
    ssp = read_ssp(archive)
    models = check_ssp(ssp)
    de = ssp.ssd.default_experiment
    n = int(round((de.stop_time - (de.start_time or 0.0)) / de.step_size))
    lines = [f"start {de.start_time or 0.0!r}", f"step {de.step_size!r}", f"steps {n}",
             f"algorithm {algorithm}", f"clock {clock}", f"out {work / 'result.csv'}"]
    for comp in ssp.ssd.components:
        p = work / f"{comp.name}.fmu"
        p.write_bytes(ssp.resource(comp.source))
        lines.append(f"fmu {comp.name} {p}")
    for comp, var, kind, text in _parameter_texts(ssp, models):
        lines.append(f"set {comp} {var} {kind} {text}")
    for c in ssp.ssd.connections:
        lines.append(f"connect {c.start_element} {c.start_connector} {c.end_element} {c.end_connector}")
    for col in columns:
        comp, _, var = col.partition(".")
        lines.append(f"record {comp} {var}")
    cfg = work / "master.cfg"
    cfg.write_text("\n".join(lines) + "\n")
    return cfg


def _fmi4j_result(work: Path, columns: list[str]) -> np.ndarray:
    """The result of a run configured by :func:`_fmi4j_config` (hex doubles, exactly)."""
    rows = (work / "result.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header == ["time", *columns]
    data = np.array([[float.fromhex(x) for x in row.split(",")] for row in rows[1:]])
    out = np.zeros(len(data), dtype=[(h, float) for h in header])
    for j, h in enumerate(header):
        out[h] = data[:, j]
    return out


def _fmi4j_runs(classpath: str, runs: list[tuple[Path, Path, str, str, list[str]]]) -> list[np.ndarray]:
    """Runs (archive, work folder, algorithm, clock, recorded columns) in the FMI4j master, one
    after the other in one JVM, each with its own FMU instances; their results in order."""
    cfgs = [str(_fmi4j_config(*run)) for run in runs]
    # C1 only and the serial collector: a run of a few seconds is mostly the JVM's start, which the
    # optimising compiler's threads double in CPU time; Java's double arithmetic is the same in both
    r = subprocess.run(["java", "-XX:TieredStopAtLevel=1", "-XX:+UseSerialGC", "-cp", classpath,
                        "ejcosim.Fmi4jMaster", *cfgs], capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return [_fmi4j_result(work, columns) for _, work, _, _, columns in runs]


#: The FMI4j runs of this module's tests: the paper's archives in every algorithm and clock, the
#: elastic-FF archive in both algorithms (the float clock), as (archive, algorithm, clock).
FMI4J_RUNS = tuple((e, a, c) for e in EXPERIMENT_NAMES for a in ALGORITHMS for c in CLOCKS) + tuple(
    ("PTP_elastic", a, "float") for a in ALGORITHMS)


@pytest.fixture(scope="module")
def fmi4j_results(packed: dict[str, Path], fmi4j_classpath: str,
                  tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str, str], np.ndarray]:
    """The results of :data:`FMI4J_RUNS` (recording the columns of the master's run each test
    compares with), all in one JVM."""
    work = tmp_path_factory.mktemp("fmi4j")
    runs = []
    for e, a, c in FMI4J_RUNS:
        ref = _elastic_master(str(packed[e]), a) if e in ELASTIC_NAMES else _master_run(str(packed[e]), a, c)
        runs.append((packed[e], work / f"{e}-{a}-{c}", a, c, _signal_columns(ref)))
    return dict(zip(FMI4J_RUNS, _fmi4j_runs(fmi4j_classpath, runs), strict=True))


@pytest.mark.parametrize("clock", CLOCKS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("experiment", EXPERIMENT_NAMES)
@pytest.mark.slow
def test_fmi4j_equals_the_master(experiment: str, algorithm: str, clock: str, packed: dict[str, Path],
                                 fmi4j_results: dict[tuple[str, str, str], np.ndarray]) -> None:
    """FMI4j 0.38.0 (JNI) drives the archive's FMUs with the same algorithm and clock as the project's
    master: bit-identical theta_M, u and p_tip, Jacobi and Gauss-Seidel, under every clock."""
    ref = _master_run(str(packed[experiment]), algorithm, clock)
    got = fmi4j_results[experiment, algorithm, clock]
    assert np.array_equal(got["time"], ref["time"])  # the same clock
    print(f"\nFMI4j 0.38.0, {experiment}, {algorithm}, clock {clock}:")
    _assert_identical(got, ref, "FMI4j vs master")


# ------------------------------------------------------------------------------ FMU Manipulation Toolbox


def test_toolbox_container_of_ptp_runs_in_fmpy_like_the_jacobi_master(packed: dict[str, Path],
                                                                      tmp_path: Path) -> None:
    """The toolbox builds a container FMU from PTP.ssp (its SSP reader takes the components and the
    connections, not the parameter bindings: PTP's sets are the FMU defaults) and initialises the
    MotionController without the values its inputs get from the loop (it warns so). The controller
    then restarts steady from the measured theta_M: u at t = 0 is the hold command, and the container
    (its internal scheduling is Jacobi: every embedded FMU steps from the values at t) run in fmpy
    equals the master's Jacobi run. The stop time comes from the FMUs' DefaultExperiment: 2.1 s."""
    require_module("fmu_manipulation_toolbox", TOOLBOX_INSTALL)
    import fmpy
    from fmu_manipulation_toolbox.assembly import Assembly

    (tmp_path / "PTP.ssp").write_bytes(packed["PTP"].read_bytes())
    asm = Assembly("PTP.ssp", fmu_directory=tmp_path)
    by_model = {Path(n).stem: n for n in asm.root.fmu_names_list}
    ref = _master_run(str(packed["PTP"]), "jacobi", "float")
    columns = _signal_columns(ref)
    for col in columns:  # expose the recorded signals as the container's outputs
        comp, _, var = col.partition(".")
        asm.root.add_output(by_model[comp], var, col)
    asm.make_fmu()
    container = tmp_path / "PTP.fmu"
    md = fmpy.read_model_description(str(container))
    assert md.defaultExperiment.stopTime == "2.1" or float(md.defaultExperiment.stopTime) == 2.1
    r = fmpy.simulate_fmu(str(container), output=columns, output_interval=0.00025)
    u2 = r["MotionController.u[2]"][0]
    print(f"\ntoolbox container of PTP.ssp in fmpy {fmpy.__version__}: u[2](0) = {u2:.6g} V "
          f"(master: {ref['MotionController.u[2]'][0]:.6g} V), {len(r) - 1} steps to t = {r['time'][-1]} s")
    assert u2 == ref["MotionController.u[2]"][0] and abs(u2 - (-2.06)) < 0.01
    got = np.zeros(len(r), dtype=ref.dtype)
    got["time"] = r["time"]
    for c in columns:
        got[c] = r[c]
    _assert_identical(got, ref, "toolbox container vs master (Jacobi)")


# ------------------------------------------------------------------------------ what importers read


def _model_description(model: str) -> ET.Element:
    with zipfile.ZipFile(fmu_path(model)) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_every_input_has_a_start_value_and_experiments_agree() -> None:
    """Unconnected inputs (brake, tau_dist, omega_M) keep their start values: every input declares
    one (FMI 2.0's way to say an input may stay unconnected). Each FMU's DefaultExperiment equals
    the PTP archive's (stop 2.1 s, step 0.25 ms; no tolerance: fixed-step co-simulation)."""
    ssd = read_ssp(ROOT / "ssp" / "SystemStructure.ssd", resource_dir=ROOT / "fmus").ssd.default_experiment
    for model in MODELS:
        root = _model_description(model)
        for sv in root.iter("ScalarVariable"):
            if sv.get("causality") == "input":
                assert sv[0].get("start") is not None, f"{model}: input {sv.get('name')} has no start value"
        de = root.find("DefaultExperiment")
        assert float(de.get("stopTime")) == ssd.stop_time, model
        assert float(de.get("stepSize")) == ssd.step_size, model
        assert float(de.get("startTime")) == ssd.start_time and de.get("tolerance") is None, model


# ------------------------------------------------------------------------------ the elastic FF in every tool

#: The signals of the tip-error check: the reference's motion, the reference tip, the tip.
TIP = ("TrajectoryGenerator.qd_ref", "TrajectoryGenerator.p_ref", "ElasticJointRobot.p_tip")
#: Largest 3-D tip error during the motion, from the deflected rest (m).
TIP_LIMIT = 5e-6


def _tip_error(r: np.ndarray) -> float:
    """Largest |p_ref - p_tip| (m) while the reference moves."""
    from ejcosim.experiments.runs import column

    moving = np.abs(column(r, TIP[0])).max(axis=1) > 0
    e = np.linalg.norm(column(r, TIP[1]) - column(r, TIP[2]), axis=1)
    return float(e[moving].max())


@functools.cache
def _elastic_master(path: str, algorithm: str) -> np.ndarray:
    return run_ssp(path, outputs=TIP, algorithm=algorithm)


@pytest.mark.parametrize("experiment", ELASTIC_NAMES)
def test_elastic_archives_keep_the_tip_in_the_masters(experiment: str, packed: dict[str, Path]) -> None:
    """PTP_elastic.ssp and CP_elastic.ssp, unedited: the controller finds the master's timing from
    the stamps; <= 5 um during the motion under Gauss-Seidel in the archive's order and in reverse,
    and under Jacobi."""
    import dataclasses

    path = packed[experiment]
    errs = {a: _tip_error(_elastic_master(str(path), a)) for a in ALGORITHMS}
    ssp = read_ssp(path)
    rev = dataclasses.replace(ssp, ssd=dataclasses.replace(ssp.ssd, components=ssp.ssd.components[::-1]))
    errs["gauss-seidel, reversed"] = _tip_error(run_ssp(rev, outputs=TIP))
    print(f"\n{experiment}: tip error during the motion (um): "
          + ", ".join(f"{k} {v * 1e6:.3f}" for k, v in errs.items()))
    assert max(errs.values()) <= TIP_LIMIT


@pytest.mark.parametrize("experiment", ELASTIC_NAMES)
@pytest.mark.slow
def test_elastic_archives_in_libcosim_and_ecos(experiment: str, packed: dict[str, Path]) -> None:
    """libcosim and Ecos run the elastic archives as they are (Ecos applies every binding by the
    one set name: the elastic FF, not the rigid one): bit-identical to the project's Jacobi master,
    and <= 5 um during the motion."""
    from ejcosim.master.libcosim import available as libcosim_missing
    from ejcosim.master.libcosim import run_libcosim

    path = packed[experiment]
    ref = _elastic_master(str(path), "jacobi")
    why = libcosim_missing()
    if why is None:
        lc = run_libcosim(path, outputs=TIP)
        _assert_same(lc, ref, f"libcosim, {experiment}")
        assert _tip_error(lc) <= TIP_LIMIT
    elif IN_CI:
        pytest.fail(why)
    require_module("ecospy", ECOS_INSTALL)
    from ejcosim.master.ecos import run_ecos

    ec = run_ecos(path, outputs=TIP)
    _assert_same(ec, ref, f"Ecos, {experiment}")
    assert _tip_error(ec) <= TIP_LIMIT
    print(f"\n{experiment}: libcosim / Ecos tip error {_tip_error(ec) * 1e6:.3f} um (Jacobi master alike)")


def _assert_same(a: np.ndarray, b: np.ndarray, what: str) -> None:
    for c in _signal_columns(b):
        assert np.array_equal(a[c], b[c]), f"{what}: {c} differs"


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.slow
def test_elastic_archive_in_fmi4j(algorithm: str, packed: dict[str, Path],
                                  fmi4j_results: dict[tuple[str, str, str], np.ndarray]) -> None:
    """FMI4j drives PTP_elastic.ssp's FMUs with the archive's parameters: bit-identical to the
    project's master in both algorithms, <= 5 um during the motion."""
    ref = _elastic_master(str(packed["PTP_elastic"]), algorithm)
    got = fmi4j_results["PTP_elastic", algorithm, "float"]
    _assert_same(got, ref, f"FMI4j, {algorithm}")
    assert _tip_error(got) <= TIP_LIMIT


def test_elastic_container_in_fmpy(packed: dict[str, Path], tmp_path: Path) -> None:
    """The toolbox's container of PTP_elastic.ssp, with the archive's parameters as the embedded
    FMUs' start values (its SSP reader drops the bindings): the controller inside the container
    finds the container's Jacobi timing from the stamps; equal to the Jacobi master, <= 5 um."""
    require_module("fmu_manipulation_toolbox", TOOLBOX_INSTALL)
    import fmpy
    from fmu_manipulation_toolbox.assembly import Assembly

    (tmp_path / "PTP_elastic.ssp").write_bytes(packed["PTP_elastic"].read_bytes())
    asm = Assembly("PTP_elastic.ssp", fmu_directory=tmp_path)
    by_model = {Path(n).stem: n for n in asm.root.fmu_names_list}
    ssp = read_ssp(packed["PTP_elastic"])
    for comp, var, _, text in _parameter_texts(ssp, check_ssp(ssp)):
        asm.root.add_start_value(by_model[comp], var, text)
    ref = _elastic_master(str(packed["PTP_elastic"]), "jacobi")
    columns = _signal_columns(ref)
    for col in columns:
        comp, _, var = col.partition(".")
        asm.root.add_output(by_model[comp], var, col)
    asm.make_fmu()
    r = fmpy.simulate_fmu(str(tmp_path / "PTP_elastic.fmu"), output=columns, output_interval=0.00025)
    got = np.zeros(len(r), dtype=ref.dtype)
    got["time"] = r["time"]
    for c in columns:
        got[c] = r[c]
    _assert_same(got, ref, "container vs Jacobi master")
    assert _tip_error(got) <= TIP_LIMIT
