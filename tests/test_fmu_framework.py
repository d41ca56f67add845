"""FMI compliance of every FMU of the package: validation, XML vs compiled defaults, call
sequence, instances and threads, FMU state, exports, sanitizers (SPEC section 8)."""

from __future__ import annotations

import re
import shutil
import subprocess
import threading
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import BUILD, ROOT, fmu_path, make_harness, run_harness
from ejcosim.master.fmu import FMU, FMUError
from fmpy.validation import validate_fmu

FMI_HEADERS = Path(__import__("fmpy").__file__).parent / "c-code"


def test_fmpy_validate_reports_nothing(model: str) -> None:
    assert validate_fmu(str(fmu_path(model))) == []


def test_archive_layout(model: str) -> None:
    with zipfile.ZipFile(fmu_path(model)) as z:
        names = z.namelist()
        md = ET.fromstring(z.read("modelDescription.xml"))
    assert all("\\" not in n for n in names)
    assert f"binaries/linux64/{model}.so" in names
    assert "documentation/index.html" in names
    listed = [f.get("name") for f in md.iter("File")]
    assert listed, "SourceFiles lists no file"
    for name in listed:
        assert f"sources/{name}" in names, f"{name} listed in SourceFiles but not in sources/"
    # every header the sources include is shipped too
    with zipfile.ZipFile(fmu_path(model)) as z:
        shipped = {Path(n).name for n in names if n.startswith("sources/")}
        for n in names:
            if n.startswith("sources/"):
                for inc in re.findall(r'#include "([^"]+)"', z.read(n).decode()):
                    assert inc in shipped or inc.startswith("fmi2"), f"{n} includes {inc}, not shipped"


def test_only_fmi2_symbols_exported(model: str) -> None:
    so = BUILD / model / "fmu" / "binaries" / "linux64" / f"{model}.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                         check=True).stdout
    syms = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert syms and all(s.startswith("fmi2") for s in syms), [s for s in syms if not s.startswith("fmi2")]
    assert "fmi2DoStep" in syms and "fmi2DeSerializeFMUstate" in syms


@pytest.mark.slow
def test_no_writable_global_data(model: str, tmp_path: Path) -> None:
    """No global or static mutable state: no object file has a .data or .bss section of its own.
    The objects `make fmus` links (build/obj/linux64/: every source but the FMI entry points) are
    checked as built; the entry points, which include the FMU's GUID, and the XML generator are
    compiled here with the FMUs' flags (the Makefile's CFLAGS_CODE)."""
    flags = re.search(r"^CFLAGS_CODE := (.*)$", (ROOT / "Makefile").read_text(), re.M).group(1).split()  # type: ignore[union-attr]
    for src in _driver_sources(model):
        obj = BUILD / "obj" / "linux64" / src.relative_to(ROOT / "fmu_src").with_suffix(".o")
        if src.name in ("fmi2_cs.c", "fmi3_cs.c", "gen_model_description.c"):
            obj = tmp_path / (src.stem + ".o")
            subprocess.run(["gcc", *flags, "-fPIC", "-c", f"-I{FMI_HEADERS}", *FMU_SRC_INCLUDES,
                            f"-I{ROOT / 'fmu_src' / model}", f"-I{BUILD / model}", "-o", str(obj),
                            str(src)], check=True)
        assert obj.is_file(), f"{obj} is missing: run `make fmus`"
        out = subprocess.run(["objdump", "-h", str(obj)], capture_output=True, text=True,
                             check=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) >= 3 and parts[1] in (".data", ".bss"):
                assert int(parts[2], 16) == 0, f"{src.name}: {parts[1]} has {int(parts[2], 16)} bytes"


def _xml_starts(path: Path) -> dict[str, str]:
    with zipfile.ZipFile(path) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in md.iter("ScalarVariable"):
        child = next(iter(sv))
        if child.get("start") is not None:
            out[sv.get("name")] = child.get("start")
    return out


def test_xml_start_values_equal_compiled_defaults(model: str) -> None:
    starts = _xml_starts(fmu_path(model))
    assert starts
    with FMU(fmu_path(model)) as f:
        f.slave.setupExperiment(startTime=0.0)
        f.slave.enterInitializationMode()
        for name, text in starts.items():
            v = f.variables[name]
            value = f.get(name)
            if v.type == "Real":
                assert value == float(text), name  # %.17g round-trips exactly
            elif v.type == "Integer":
                assert value == int(text), name
            else:
                assert bool(value) == (text == "true"), name


def test_xml_regenerates_identically(model: str, tmp_path: Path) -> None:
    gen = BUILD / model / "gen_model_description"
    with zipfile.ZipFile(fmu_path(model)) as z:
        xml = z.read("modelDescription.xml")
        md = ET.fromstring(xml)
    files = [f.get("name") for f in md.iter("File")]
    subprocess.run([str(gen), str(tmp_path / "md.xml"), str(tmp_path / "guid.h"),
                    str(tmp_path / "index.html"), *files], check=True)
    assert (tmp_path / "md.xml").read_bytes() == xml
    guid = md.get("guid")
    assert guid in (tmp_path / "guid.h").read_text()
    assert guid in (BUILD / model / "guid.h").read_text()


def test_outputs_and_initial_unknowns_complete(model: str) -> None:
    with zipfile.ZipFile(fmu_path(model)) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
    svs = list(md.iter("ScalarVariable"))
    outputs = {i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"}
    listed = {int(u.get("index")) for u in md.find("ModelStructure/Outputs")}
    initial = {int(u.get("index")) for u in md.find("ModelStructure/InitialUnknowns")}
    assert outputs == listed
    assert outputs <= initial
    units = {u.get("name") for u in md.iter("Unit")}
    displays = {d.get("name") for d in md.iter("DisplayUnit")}
    for sv in svs:
        child = next(iter(sv))
        assert child.get("unit") is None or child.get("unit") in units
        assert child.get("displayUnit") is None or child.get("displayUnit") in displays
        if sv.get("causality") == "input":
            assert sv.get("initial") is None


def _run(path: Path, n: int, name: str = "x") -> np.ndarray:
    """n steps with a deterministic input; returns all Real outputs."""
    with FMU(path, name) as f:
        f.initialize()
        inputs = [v for v in f.variables.values() if v.causality == "input" and v.type == "Real"]
        outs = [v.vr for v in f.variables.values() if v.causality == "output" and v.type == "Real"]
        for k in range(n):
            vals = [0.2 * np.sin(0.013 * k * (j + 1)) for j in range(len(inputs))]
            f.slave.setReal([v.vr for v in inputs], vals)
            f.step(0.00025)
        return np.array(f.slave.getReal(outs))


def test_two_instances_bit_identical_and_threads(model: str) -> None:
    path = fmu_path(model)
    ref = _run(path, 400)
    with FMU(path, "a") as a, FMU(path, "b") as b:  # interleaved in one process
        a.initialize()
        b.initialize()
        ins = [v for v in a.variables.values() if v.causality == "input" and v.type == "Real"]
        outs = [v.vr for v in a.variables.values() if v.causality == "output" and v.type == "Real"]
        for k in range(400):
            vals = [0.2 * np.sin(0.013 * k * (j + 1)) for j in range(len(ins))]
            for f in (a, b):
                f.slave.setReal([v.vr for v in ins], vals)
                f.step(0.00025)
        assert np.array_equal(np.array(a.slave.getReal(outs)), ref)
        assert np.array_equal(np.array(b.slave.getReal(outs)), ref)
    results: dict[int, np.ndarray] = {}

    def work(i: int) -> None:
        results[i] = _run(path, 400, f"t{i}")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(np.array_equal(results[i], ref) for i in range(2))


def test_state_round_trip_bit_exact(model: str) -> None:
    path = fmu_path(model)
    with FMU(path) as f:
        f.initialize()
        outs = [v.vr for v in f.variables.values() if v.causality == "output" and v.type == "Real"]
        ins = [v.vr for v in f.variables.values() if v.causality == "input" and v.type == "Real"]
        f.slave.setReal(ins, [0.3] * len(ins))
        f.step(0.00025, 200)
        state = f.get_state()
        data = f.serialize(state)
        f.step(0.00025, 200)
        ref = np.array(f.slave.getReal(outs))
        f.slave.setReal(ins, [-0.5] * len(ins))  # detour
        f.step(0.00025, 50)
        f.set_state(f.deserialize(data, state[1]))
        f.step(0.00025, 200)
        assert np.array_equal(np.array(f.slave.getReal(outs)), ref)
        f.set_state(state)  # the in-memory state as well
        f.step(0.00025, 200)
        assert np.array_equal(np.array(f.slave.getReal(outs)), ref)
        with pytest.raises(FMUError, match="1912 bytes given, a state of this model has 1920"
                           if len(data) == 1920 else "bytes given"):
            f.deserialize(data[:-8], state[1])
        with pytest.raises(FMUError, match="not a state of this model"):
            f.deserialize(b"\0" * len(data), state[1])


def test_reset_restores_defaults(model: str) -> None:
    path = fmu_path(model)
    ref = _run(path, 100)
    with FMU(path) as f:
        f.initialize()
        f.step(0.00025, 37)
        f.reset()
        f.initialize()
        inputs = [v for v in f.variables.values() if v.causality == "input" and v.type == "Real"]
        outs = [v.vr for v in f.variables.values() if v.causality == "output" and v.type == "Real"]
        for k in range(100):
            f.slave.setReal([v.vr for v in inputs],
                            [0.2 * np.sin(0.013 * k * (j + 1)) for j in range(len(inputs))])
            f.step(0.00025)
        assert np.array_equal(np.array(f.slave.getReal(outs)), ref)


def test_illegal_calls_and_bad_input_are_errors_with_messages(model: str) -> None:
    path = fmu_path(model)
    with FMU(path) as f:
        with pytest.raises(FMUError, match="illegal call in state Instantiated"):
            f.step(0.00025)
    with FMU(path) as f:
        with pytest.raises(FMUError, match="unknown value reference 99999"):
            f._call("fmi2SetReal", f.slave.setReal, [99999], [1.0])
    with FMU(path) as f:
        f.initialize()
        inp = next((v for v in f.variables.values() if v.causality == "input" and v.type == "Real"), None)
        if inp is None:  # no Real input (TrajectoryGenerator): a Real parameter, before initialisation
            inp = next(v for v in f.variables.values() if v.causality == "parameter" and v.type == "Real")
        for bad in (float("nan"), float("inf")):
            if inp.causality == "parameter":
                f.reset()
            with pytest.raises(FMUError, match=re.escape(inp.name) + ".*not a finite number"):
                f.set({inp.name: bad})
            f.reset()
            f.initialize()
        par = next(v for v in f.variables.values()
                   if v.causality == "parameter" and v.variability == "fixed")
        with pytest.raises(FMUError, match="cannot be set in state StepComplete"):
            f._call("fmi2Set", f.slave.setReal if par.type == "Real" else f.slave.setInteger,
                    [par.vr], [1.0] if par.type == "Real" else [1])
    with FMU(path) as f:
        f.initialize()
        with pytest.raises(FMUError, match="does not match the FMU's time"):
            f._call("fmi2DoStep", f.slave.doStep, 1.0, 0.00025)
        with pytest.raises(FMUError, match="illegal call in state Error"):
            f.step(0.00025)
        f.reset()  # the way out of the error state
        f.initialize()
        f.step(0.00025)


def test_fast_and_general_get_set_paths_agree(model: str) -> None:
    """fmi2Get/SetXXX take a call-free fast path unless calls are logged, and fall back to the
    general path (call checks, output refresh, messages) on any doubt; with logCalls on, every
    call takes the general path. A run gives bit-identical values on both, and both refuse the
    same calls with the same messages."""
    path = fmu_path(model)
    seen: list[list[np.ndarray]] = []
    for logging in (False, True):
        with FMU(path, logging=logging) as f:
            f.initialize()
            reals = [v for v in f.variables.values() if v.type == "Real"]
            ints = [v for v in f.variables.values() if v.type == "Integer"]
            inputs = [v for v in reals if v.causality == "input"]
            got: list[np.ndarray] = []
            for _ in range(20):
                if inputs:  # each input set again to its value: one batched set, then one per scalar
                    now = f.slave.getReal([v.vr for v in inputs])
                    f._call("fmi2SetReal", f.slave.setReal, [v.vr for v in inputs], now)
                    for v, x in zip(inputs, now):
                        f._call("fmi2SetReal", f.slave.setReal, [v.vr], [x])
                f.step(0.00025)
                got.append(np.array(f._call("fmi2GetReal", f.slave.getReal, [v.vr for v in reals])))
                got.append(np.array([f._call("fmi2GetReal", f.slave.getReal, [v.vr])[0] for v in reals[::7]]))
                if ints:
                    got.append(np.array(f._call("fmi2GetInteger", f.slave.getInteger, [v.vr for v in ints])))
            if logging:
                assert sum("fmi2GetReal" in m for _, m in f.messages) >= 20  # the general path, logged
            seen.append(got)
            if ints:
                wrong_type = f"value reference {ints[0].vr} .* is of type Integer, not Real"
                with pytest.raises(FMUError, match=wrong_type):
                    f._call("fmi2GetReal", f.slave.getReal, [reals[0].vr, ints[0].vr])
                f.reset()
                f.initialize()
            bounded = next(((v, float(v.max)) for v in f.md.modelVariables
                            if v.type == "Real" and v.causality == "input" and v.max is not None), None)
            if bounded is not None:
                var, hi = bounded
                with pytest.raises(FMUError, match=re.escape(var.name) + ".*outside its legal range"):
                    f._call("fmi2SetReal", f.slave.setReal, [var.valueReference], [2 * hi + 1])
    for a, b in zip(*seen, strict=True):
        assert a.tobytes() == b.tobytes()


def test_logging_silent_when_off_and_by_category(model: str) -> None:
    path = fmu_path(model)
    with FMU(path, logging=False) as f:
        f.initialize()
        f.step(0.00025, 10)
        assert f.messages == []
    with FMU(path, logging=True) as f:
        f.initialize()
        f.step(0.00025, 2)
        cats = {c for c, _ in f.messages}
        assert "logCalls" in cats
        f.slave.setDebugLogging(True, ["logStatusError"])
        n = len(f.messages)
        f.step(0.00025, 2)
        assert len(f.messages) == n
        with pytest.raises(FMUError, match="unknown log category"):
            f._call("fmi2SetDebugLogging", f.slave.setDebugLogging, True, ["noSuchCategory"])
        assert "unknown log category" in f.messages[-1][1]


#: -I options of the shared C sources: framework, robot model, TV800 FMU glue.
FMU_SRC_INCLUDES = [f"-I{ROOT / 'fmu_src' / d}" for d in ("common", "robot_model", "tv800_fmu")]


def _driver_sources(model: str) -> list[Path]:
    return [*sorted((ROOT / "fmu_src" / "common").glob("*.c")),
            *sorted((ROOT / "fmu_src" / "robot_model").glob("*.c")),
            *sorted((ROOT / "fmu_src" / "tv800_fmu").glob("*.c")),
            *sorted((ROOT / "fmu_src" / model).glob("*.c"))]


#: The complete sanitizer set of the fuzz builds, from its one home (the Makefile's SANITIZERS):
#: ASan, UBSan and the float-cast-overflow and float-divide-by-zero checks GCC's UBSan leaves out.
SANITIZERS = re.search(r"^SANITIZERS := (\S+)$", (ROOT / "Makefile").read_text(), re.M).group(1)  # type: ignore[union-attr]


def test_sanitizer_set_is_complete() -> None:
    assert set(SANITIZERS.split(",")) == {"address", "undefined", "float-cast-overflow",
                                          "float-divide-by-zero"}


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_sanitizers_clean(model: str) -> None:
    """The generic C driver (tests/c/fmu_driver.c), linked with the FMU's sources under the
    complete sanitizer set (ASan, UBSan, float-cast-overflow, float-divide-by-zero; the Makefile's
    build/fuzz/driver_<model>), reports nothing."""
    fmu_path(model)
    exe = make_harness(f"driver_{model}")
    r = run_harness(exe, "800", timeout=300)
    assert "all expectations held" in r.stdout
