"""A supplier's FMU in the loop (SPEC 7.3, docs/other_tools.md "Bring your own FMU"): a
pass-through y = u without units (tests/supplier_fmu, built here on the package's framework with
the Makefile's compiler flags), inserted into PTP.ssp between MotionController.u[1] and
ElasticJointRobot.u[1]. Its connections run with one unit warning each; Gauss–Seidel puts it
between controller and plant from its ModelStructure, whatever the SSD's order, and gives the
three-FMU run bit for bit (and FMI4j's Gauss–Seidel in that order); Jacobi reads every output
before any input is set, so the pass-through delivers u[1] one step late — bit-identical with
libcosim and Ecos."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import IN_CI, ROOT, require_tool
from ejcosim.formats.ssd import Component, Connection, Connector
from ejcosim.formats.ssp import read_ssp, write_ssp
from ejcosim.formats.ssv import SSPError, Unit
from ejcosim.master import Connection as MasterConnection
from ejcosim.master import Master, MasterError
from ejcosim.master.algorithm import OrderWarning, feedthrough
from ejcosim.master.check import check_ssp, model_info
from ejcosim.master.fmu import FMU
from ejcosim.master.loader import master_for, run_ssp
from ejcosim.master.units import UnitConversion, UnitMismatch, UnitWarning, match_units
from ejcosim.system.archives import pack
from test_importers import _fmi4j_runs, fmi4j_classpath  # noqa: F401 - FMI4j's master and its build fixture

FT = "Feedthrough"
MODEL = ROOT / "tests" / "supplier_fmu"
COMMON = ROOT / "fmu_src" / "common"
#: The signals compared: the plant's motor angles and tip, the controller's command.
GROUPS = ("ElasticJointRobot.theta_M", "MotionController.u", "ElasticJointRobot.p_tip")
#: The connection the pass-through is inserted into.
CUT = ("MotionController", "u[1]", "ElasticJointRobot", "u[1]")


def _makefile_flags() -> tuple[list[str], list[str]]:
    """The Makefile's code-generation and warning flags (CFLAGS_CODE, WARN), so that the test
    model is built as the package's FMUs are."""
    text = (ROOT / "Makefile").read_text()
    code = re.search(r"^CFLAGS_CODE := (.*)$", text, re.M)
    warn = re.search(r"^WARN := (.*)$", text, re.M)
    assert code and warn, "Makefile: CFLAGS_CODE or WARN not found"
    return code.group(1).split(), warn.group(1).split()


@pytest.fixture(scope="module")
def supplier_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Feedthrough.fmu: the generator writes its modelDescription.xml from the variable table, the
    binary is compiled from the framework and the model with the Makefile's flags."""
    import fmpy

    cc = require_tool("gcc", "apt-get install gcc")
    d = tmp_path_factory.mktemp("supplier")
    code, warn = _makefile_flags()
    inc = [f"-I{Path(fmpy.__file__).parent / 'c-code'}", f"-I{COMMON}", f"-I{MODEL}", f"-I{d}"]
    gen = d / "gen_model_description"
    srcs = [str(COMMON / "gen_model_description.c"), str(COMMON / "fmu_common.c"), str(MODEL / "model.c")]
    subprocess.run([cc, "-std=c99", "-O1", *warn, *inc, "-o", str(gen), *srcs, "-lm"],  # as the Makefile's
                   check=True)
    fmu = d / "fmu"
    (fmu / "binaries" / "linux64").mkdir(parents=True)
    subprocess.run([str(gen), str(fmu / "modelDescription.xml"), str(d / "guid.h"), str(d / "index.html")],
                   check=True)
    xml = (fmu / "modelDescription.xml").read_text()
    # The generator writes the units the table uses; with none, an empty <UnitDefinitions>, which
    # the FMI 2.0 schema does not allow (it needs one Unit): a supplier's tool omits the element.
    xml, n = re.subn(r"\s*<UnitDefinitions>\s*</UnitDefinitions>", "", xml)
    assert n == 1
    (fmu / "modelDescription.xml").write_text(xml)
    subprocess.run([cc, *code, *warn, "-fPIC", "-fvisibility=hidden", *inc, "-shared", "-o",
                    str(fmu / "binaries" / "linux64" / f"{FT}.so"), str(COMMON / "fmi2_cs.c"),
                    str(COMMON / "fmu_common.c"), str(MODEL / "model.c"),
                    f"-Wl,--version-script={COMMON / 'exports.map'}", "-lm"], check=True)
    out = d / f"{FT}.fmu"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(fmu.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(fmu).as_posix())
    return out


@pytest.fixture(scope="module")
def archives(tmp_path_factory: pytest.TempPathFactory, supplier_fmu: Path) -> dict[str, Path]:
    """``PTP``: the package's archive; ``last``: the pass-through inserted, listed last in the SSD
    (as a user appends it); ``first``: listed first; ``fmi4j``: listed in the master's step order
    (the order FMI4j steps in is the file's)."""
    d = tmp_path_factory.mktemp("archives")
    ptp = {p.stem: p for p in pack(d, quiet=True)}["PTP"]
    ssp = read_ssp(ptp)
    comp = Component(FT, f"resources/{FT}.fmu",
                     [Connector("u", "input", "Real"), Connector("y", "output", "Real")])
    conns = [c for c in ssp.ssd.connections
             if (c.start_element, c.start_connector, c.end_element, c.end_connector) != CUT]
    assert len(conns) == len(ssp.ssd.connections) - 1
    conns += [Connection(CUT[0], CUT[1], FT, "u"), Connection(FT, "y", CUT[2], CUT[3])]
    resources = {**ssp.resources, f"resources/{FT}.fmu": supplier_fmu.read_bytes()}
    names = [c.name for c in ssp.ssd.components]
    out = {"PTP": ptp}
    for key, order in (("last", [*names, FT]), ("first", [FT, *names]),
                       ("fmi4j", [*names[:names.index(CUT[2])], FT, *names[names.index(CUT[2]):]])):
        comps = {c.name: c for c in [*ssp.ssd.components, comp]}
        ssd = dataclasses.replace(ssp.ssd, components=[comps[n] for n in order], connections=conns)
        out[key] = write_ssp(dataclasses.replace(ssp, ssd=ssd, resources=resources), d / f"PTP_{key}.ssp")
    return out


def _run(path: Path, algorithm: str, clock: str = "float", outputs: tuple[str, ...] = GROUPS) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnitWarning)
        return run_ssp(path, outputs=outputs, algorithm=algorithm, clock=clock)


def _max_diff(a: np.ndarray, b: np.ndarray, column: str) -> float:
    return float(np.max(np.abs(a[column] - b[column])))


def _assert_identical(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """The same columns (in any order: they follow the components' order), bit for bit."""
    assert sorted(a.dtype.names) == sorted(b.dtype.names), what
    for c in a.dtype.names:
        assert np.array_equal(a[c], b[c]), f"{what}: {c} differs"


# ------------------------------------------------------------------------------ the FMU itself


def test_the_supplier_fmu_has_no_units_and_a_direct_feedthrough(supplier_fmu: Path) -> None:
    """What makes it a supplier's FMU for the master: its variables carry no unit, its output
    depends on its input at the same instant (ModelStructure), and y = u."""
    info = model_info(supplier_fmu)
    assert info.unit_of("u") is None and info.unit_of("y") is None and not info.units
    with FMU(supplier_fmu) as f:
        assert feedthrough(f.md) == {"y": frozenset({"u"})}
        f.setup_experiment(0.0)
        f.enter_initialization_mode()
        f.exit_initialization_mode()
        f.set({"u": 1.25})
        assert f.get("y") == 1.25


# ------------------------------------------------------------------------------ units


def test_unit_rules() -> None:
    """A unit against none passes with a note; the same unit, or none at both ends, passes
    silently; units of one dimension convert as SSP 1.0 says (factor and offset of the base
    unit); other dimensions, and a unit without a definition, are refused."""
    v = Unit("V", {"kg": 1, "m": 2, "s": -3, "A": -1})
    mv = Unit("mV", {"kg": 1, "m": 2, "s": -3, "A": -1, "factor": 0.001})
    degc = Unit("degC", {"K": 1, "offset": 273.15})
    degf = Unit("degF", {"K": 1, "factor": 5 / 9, "offset": 273.15 - 32 * 5 / 9})
    rad = Unit("rad", {"rad": 1})
    assert match_units("V", {"V": v}, None, {}).note.startswith("unit 'V' -> 'none'")
    assert match_units(None, {}, "V", {"V": v}).conversion is None
    assert match_units(None, {}, None, {}) == (None, None)
    assert match_units("V", {"V": v}, "V", {}) == (None, None)
    conv = match_units("V", {"V": v}, "mV", {"mV": mv}).conversion
    assert conv == UnitConversion(1.0, 0.0, 0.0, 0.001) and conv.apply(1.5) == 1.5 / 0.001
    assert match_units("degC", {"degC": degc}, "degF", {"degF": degf}).conversion.apply(100.0) == \
        pytest.approx(212.0, rel=1e-15)
    with pytest.raises(UnitMismatch, match="incompatible units"):
        match_units("V", {"V": v}, "rad", {"rad": rad})
    with pytest.raises(UnitMismatch, match="'mV' has no unit definition"):
        match_units("V", {"V": v}, "mV", {})


def test_unit_against_none_runs_with_one_warning_per_connection(archives: dict[str, Path]) -> None:
    """The archive is checked and run: one UnitWarning for each of the pass-through's two
    connections, each naming it; nothing else warns. The Python API warns alike."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        run_ssp(archives["last"], 0.01, outputs=GROUPS)
    texts = sorted(str(x.message) for x in w)
    assert [x.category for x in w] == [UnitWarning, UnitWarning], texts
    assert "Connection 'Feedthrough.y -> ElasticJointRobot.u[1]'" in texts[0] and "'none' -> 'V'" in texts[0]
    assert "Connection 'MotionController.u[1] -> Feedthrough.u'" in texts[1] and "'V' -> 'none'" in texts[1]
    ssp = read_ssp(archives["last"])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        master_for(ssp, _extract(ssp, archives["last"].parent / "fmus_last")).run(0.01)
    assert sorted(str(x.message).split(":")[0] for x in w) == [
        "connection Feedthrough.y -> ElasticJointRobot.u[1]",
        "connection MotionController.u[1] -> Feedthrough.u"]


def _extract(ssp: object, d: Path) -> dict[str, Path]:
    d.mkdir(exist_ok=True)
    out = {}
    for c in ssp.ssd.components:
        out[c.name] = d / f"{c.name}.fmu"
        out[c.name].write_bytes(ssp.resource(c.source))
    return out


def test_converted_and_refused_units(archives: dict[str, Path], tmp_path: Path) -> None:
    """The SSD may give the unit-less pass-through's connectors a unit: mV. The master then
    converts u[1] from V into the pass-through (÷ 0.001) and back to V out of it (× 0.001), by the
    SSP 1.0 expression, exactly; the SSP check accepts it without a warning. A connector unit of
    another dimension is refused by the check and by the master, naming the connection."""
    ssp = read_ssp(archives["fmi4j"])
    mv = Unit("mV", {"kg": 1, "m": 2, "s": -3, "A": -1, "factor": 0.001})

    def with_units(u_in: str, u_out: str, extra: list[Unit]) -> object:
        comps = [dataclasses.replace(c, connectors=[Connector("u", "input", "Real", u_in),
                                                    Connector("y", "output", "Real", u_out)])
                 if c.name == FT else c for c in ssp.ssd.components]
        return dataclasses.replace(ssp, ssd=dataclasses.replace(ssp.ssd, components=comps,
                                                                units=[*ssp.ssd.units, *extra]))

    converted = with_units("mV", "mV", [mv])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_ssp(converted)
        m = master_for(converted, _extract(converted, tmp_path / "fmus"))
        r = m.run(0.2, {}, ["MotionController.u", "Feedthrough.y", "ElasticJointRobot.u"])
    assert not w, [str(x.message) for x in w]
    u1, y = r["MotionController.u[1]"], r["Feedthrough.y"]
    assert u1.std() > 0
    assert np.array_equal(y, (u1 * 1.0 + 0.0 - 0.0) / 0.001)  # V -> mV
    assert np.array_equal(r["ElasticJointRobot.u[1]"], (y * 0.001 + 0.0 - 0.0) / 1.0)  # mV -> V
    d = float(np.max(np.abs(r["ElasticJointRobot.u[1]"] - u1)))
    print(f"\nu[1] through V -> mV -> V: max |d u[1]| = {d:.3g} V (the rounding of the two conversions)")
    bad = with_units("rad", "V", [Unit("rad", {"rad": 1})])
    with pytest.raises(SSPError, match=r"Connection 'MotionController.u\[1\] -> Feedthrough.u': "
                                       r"unit mismatch: 'V' -> 'rad': incompatible units"):
        check_ssp(bad)
    with pytest.raises(MasterError,
                       match=r"connection MotionController.u\[1\] -> Feedthrough.u: unit V vs rad"):
        master_for(bad, _extract(bad, tmp_path / "fmus_bad")).run(0.01)


def test_units_the_master_converts_in_both_loops(supplier_fmu: Path) -> None:
    """A converted connection gives the same bits from the compiled and the Python loop, Jacobi
    and Gauss-Seidel: the controller's command u[1] (V) into the pass-through in mV and back."""
    from conftest import fmu_path

    comps = {"MotionController": fmu_path("MotionController"), "A": supplier_fmu, "B": supplier_fmu}
    mv = Unit("mV", {"kg": 1, "m": 2, "s": -3, "A": -1, "factor": 0.001})
    v = Unit("V", {"kg": 1, "m": 2, "s": -3, "A": -1})
    conns = [MasterConnection("MotionController", "u[1]", "A", "u", dst_unit="mV"),
             MasterConnection("A", "y", "B", "u", src_unit="mV", dst_unit="V")]
    runs = {}
    for algorithm in ("gauss-seidel", "jacobi"):
        for loop in ("compiled", "python"):
            m = Master(comps, conns, algorithm=algorithm, loop=loop, units=[mv, v])
            runs[algorithm, loop] = m.run(0.05, {}, ["A.y", "B.y", "MotionController.u[1]"],
                                          stimuli=[(0.01, "MotionController.theta_M[1]", 0.01)])
        _assert_identical(runs[algorithm, "compiled"], runs[algorithm, "python"], algorithm)
    r = runs["gauss-seidel", "compiled"]
    assert r["MotionController.u[1]"].std() > 0
    assert np.array_equal(r["A.y"], (r["MotionController.u[1]"] * 1.0 + 0.0 - 0.0) / 0.001)
    assert np.array_equal(r["B.y"], (r["A.y"] * 0.001 + 0.0 - 0.0) / 1.0)


# ------------------------------------------------------------------------------ algorithms


def test_gauss_seidel_takes_its_order_from_the_feedthrough(archives: dict[str, Path]) -> None:
    """Listed last or first in the SSD, the pass-through steps between controller and plant, and
    the run is the three-FMU run bit for bit (y = u, read after the controller's step and before
    the plant's). An explicit order that steps the plant first is honoured with one OrderWarning:
    u[1] then arrives one step late."""
    ref = _run(archives["PTP"], "gauss-seidel")
    runs = {}
    for key in ("last", "first"):
        ssp = read_ssp(archives[key])
        m = master_for(ssp, _extract(ssp, archives[key].parent / f"fmus_{key}"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnitWarning)
            runs[key] = m.run(2.1, {}, GROUPS)
        o = m.step_order
        assert o.index("MotionController") < o.index(FT) < o.index("ElasticJointRobot"), o
        _assert_identical(runs[key], ref, f"Gauss-Seidel, pass-through listed {key}")
    ssp = read_ssp(archives["last"])
    paths = _extract(ssp, archives["last"].parent / "fmus_order")
    names = [c.name for c in ssp.ssd.components]
    m0 = master_for(ssp, paths)
    m = Master(paths, m0.connections, order=names, units=ssp.ssd.units, warn_units=False)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        late = m.run(2.1, {}, GROUPS)
    assert [x.category for x in w] == [OrderWarning]
    assert "Feedthrough.y -> ElasticJointRobot.u[1]" in str(w[0].message)
    d = _max_diff(late, ref, "ElasticJointRobot.theta_M[1]")
    print(f"\nGauss-Seidel, the plant stepped before the pass-through (explicit order): "
          f"max |d theta_M[1]| = {d:.3g} rad")
    assert d > 0


def test_jacobi_reads_every_output_before_any_input_is_set(archives: dict[str, Path]) -> None:
    """Under Jacobi the pass-through's output at t_k is the u[1] it was given at t_{k-1}: one
    step late against the three-FMU run (whose plant reads u[1] at t_k), in both loops and every
    file order; the figures of that difference are printed."""
    ref = _run(archives["PTP"], "jacobi")
    outs = (*GROUPS, "Feedthrough.y")
    runs = {}
    for key in ("last", "first"):
        for loop in ("compiled", "python"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UnitWarning)
                runs[key, loop] = run_ssp(archives[key], outputs=outs, algorithm="jacobi", loop=loop)
    for r in runs.values():
        _assert_identical(r, runs["last", "compiled"], "Jacobi runs")
    r = runs["last", "compiled"]
    u1, y = r["MotionController.u[1]"], r["Feedthrough.y"]
    assert np.array_equal(y[1:], u1[:-1])  # one step late, exactly
    assert u1.std() > 0
    print("\nJacobi, pass-through vs three FMUs (u[1] one step late):")
    for c in ("ElasticJointRobot.p_tip[3]", "ElasticJointRobot.theta_M[1]", "MotionController.u[1]"):
        print(f"  max |d {c}| = {_max_diff(r, ref, c):.3g}")
    assert _max_diff(r, ref, "ElasticJointRobot.theta_M[1]") > 0
    gs = _run(archives["last"], "gauss-seidel", outputs=outs)
    assert np.array_equal(gs["Feedthrough.y"], gs["MotionController.u[1]"])  # Gauss-Seidel: no delay


# ------------------------------------------------------------------------------ other tools


@pytest.mark.slow
def test_jacobi_is_bit_identical_with_libcosim_and_ecos(archives: dict[str, Path]) -> None:
    """libcosim and Ecos run the archive with the unit-less pass-through unchanged; the master's
    Jacobi (libcosim's integer-nanosecond clock, Ecos's accumulated one) gives their bits."""
    from ejcosim.master.ecos import available as ecos_missing
    from ejcosim.master.ecos import run_ecos
    from ejcosim.master.libcosim import available as libcosim_missing
    from ejcosim.master.libcosim import run_libcosim

    compared = 0
    path = archives["last"]
    if libcosim_missing() is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnitWarning)
            cosim = run_libcosim(path, outputs=GROUPS)
        _assert_identical(cosim, _run(path, "jacobi", "ns"), "libcosim vs master (Jacobi, ns clock)")
        print("\nlibcosim: bit-identical with the master's Jacobi (ns clock)")
        compared += 1
    elif IN_CI:
        pytest.fail(libcosim_missing())
    if ecos_missing() is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnitWarning)
            ec = run_ecos(path, outputs=GROUPS)
        ref = _run(path, "jacobi", "accumulated")
        assert ec.dtype.names[1:] == ref.dtype.names[1:]
        for c in ref.dtype.names[1:]:
            assert np.array_equal(ec[c], ref[c]), f"Ecos vs master (Jacobi): {c} differs"
        print("\nEcos: bit-identical with the master's Jacobi (accumulated clock)")
        compared += 1
    elif IN_CI:
        pytest.fail(ecos_missing())
    if not compared:
        pytest.skip(f"neither libcosim nor Ecos is usable here: {libcosim_missing()}; {ecos_missing()}")


@pytest.mark.slow
def test_gauss_seidel_is_bit_identical_with_fmi4j(archives: dict[str, Path], fmi4j_classpath: str,  # noqa: F811
                                                  tmp_path: Path) -> None:
    """FMI4j (tests/java/fmi4j-master) steps in the file's order: with the pass-through listed
    between controller and plant (the master's order from the connections) it gives the master's
    Gauss-Seidel bits; listed last, it does not (it then steps the plant before the pass-through)."""
    classpath = fmi4j_classpath
    ref = _run(archives["last"], "gauss-seidel")
    columns = list(ref.dtype.names[1:])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnitWarning)
        got, file_order = _fmi4j_runs(classpath, [
            (archives["fmi4j"], tmp_path / "a", "gauss-seidel", "float", columns),
            (archives["last"], tmp_path / "b", "gauss-seidel", "float", columns)])
    _assert_identical(got, ref, "FMI4j (pass-through before the plant) vs master (Gauss-Seidel)")
    print("\nFMI4j Gauss-Seidel, pass-through listed before the plant: bit-identical with the master")
    assert not np.array_equal(file_order["ElasticJointRobot.theta_M[1]"], ref["ElasticJointRobot.theta_M[1]"])
