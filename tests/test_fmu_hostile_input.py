"""Hostile input: one regression test per finding, each run where a crash or a hang of
the FMU cannot take the test run down (a subprocess with a time limit), each failing on the code
before the fix. The randomised campaigns are in test_fmu_fuzz.py. With EJCOSIM_TEST_FMI=3 the same
tests run on the FMI 3.0 variants (test_fmu_fmi3.py does)."""

from __future__ import annotations

import ctypes
import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import FMI, ROOT, fmu_path
from ejcosim.master.fmu import FMU, FMUError

TS = 0.00025  #: the paper's control interval and the masters' step (s)
DBL_MAX = sys.float_info.max
#: Byte offset of the FMI-state word in a serialized state (fmi2_cs.c SavedState: magic, size, phase).
PHASE_OFFSET = 8
#: FMU_STEP_COMPLETE in fmu_framework.h.
STEP_COMPLETE = 8


def _reals(f: FMU, vrs: list[int]) -> list[float]:
    """fmi2GetReal / fmi3GetFloat64 of the value references (fmpy)."""
    return f.slave.getFloat64(vrs) if f.fmi == "3.0" else f.slave.getReal(vrs)


def _deserialize_raw(f: FMU) -> object:
    """fmpy's raw fmi2DeSerializeFMUstate / fmi3DeserializeFMUState of the instance's version."""
    return f.slave.fmi3DeserializeFMUState if f.fmi == "3.0" else f.slave.fmi2DeSerializeFMUstate


def _isolated(scenario: str, *args: object, timeout: float = 30.0) -> str:
    """Runs ``scenario(*args)`` of this module in a fresh interpreter; returns what it returned, or
    ``CRASH <returncode>`` / ``HANG`` (no answer within ``timeout`` s)."""
    code = ("import sys, json; sys.path.insert(0, sys.argv[1]); import test_fmu_hostile_input as t; "
            "print('RESULT ' + json.dumps(getattr(t, sys.argv[2])(*json.loads(sys.argv[3]))))")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    try:
        r = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), scenario,
                            json.dumps(args)], capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return "HANG"
    for line in r.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return f"CRASH {r.returncode}: {r.stderr[-600:]}"


def _offset(model: str, name: str, a: float, b: float, **init: object) -> int:
    """Byte offset of variable ``name`` in a serialized state after initialisation: the first byte
    that differs between states made with ``name = a`` and ``name = b`` (a and b differ in their
    lowest byte, and variables precede the internal state in model memory)."""
    blobs = []
    for v in (a, b):
        with FMU(fmu_path(model)) as f:
            f.initialize(**{**init, name: v})
            blobs.append(f.serialize(f.get_state()))
    return next(i for i, (x, y) in enumerate(zip(*blobs, strict=True)) if x != y)


def _restore_and_use(model: str, blob_hex: str, steps: int, h: float) -> str:
    """Deserialize and restore the state, then step and read every Real: 'REFUSED: msg', or
    'ACCEPTED' with whether the outputs were finite."""
    with FMU(fmu_path(model)) as f:
        f.initialize()
        try:
            state = f.deserialize(bytes.fromhex(blob_hex), (0.0, 0, 0.0))
            f.set_state(state)
            if f.fmi == "3.0":  # the independent variable time: the FMU's communication point
                t = f._call("time", f.slave.getFloat64, [f.variables["time"].vr])[0]
            else:
                t = f._call("status", f.slave.getRealStatus, 2)  # fmi2LastSuccessfulTime
            for k in range(steps):
                f._call("fmi2DoStep", f.slave.doStep, t + k * h, h)
            vals = _reals(f, [v.vr for v in f.variables.values() if v.type == "Real"])
        except FMUError as e:
            return f"REFUSED: {e}"
        return f"ACCEPTED finite={all(map(math.isfinite, vals))}"


def _crafted(model: str, patches: dict[int, bytes], **init: object) -> str:
    """A serialized state after initialisation and 4 steps, with bytes replaced at the offsets."""
    with FMU(fmu_path(model)) as f:
        f.initialize(**init)
        f.step(TS, 4)
        blob = bytearray(f.serialize(f.get_state()))
    for off, b in patches.items():
        blob[off:off + len(b)] = b
    return blob.hex()


# ---------------------------------------------------------------- finding 1: index from a state


@pytest.mark.parametrize("bad", [7, 40, 999999999, 100000000, 0, -1])
def test_1_corrupted_step_joint_refused_on_restore(bad: int) -> None:
    off = _offset("TrajectoryGenerator", "step_joint", 1, 2, mode=3)
    blob = _crafted("TrajectoryGenerator", {off: struct.pack("<i", bad)}, mode=3)
    out = _isolated("_restore_and_use", "TrajectoryGenerator", blob, 2, TS)
    assert out.startswith("REFUSED") and "step_joint" in out and "[1, 6]" in out, out


# ---------------------------------------------------------------- finding 2: the phase word


@pytest.mark.parametrize("model", ["MotionController", "ElasticJointRobot", "TrajectoryGenerator"])
@pytest.mark.parametrize("phase", [0x7E, 0xFFFFFFFF, STEP_COMPLETE | 2, 1, 0x10])
def test_2_state_with_forged_phase_refused(model: str, phase: int) -> None:
    blob = bytearray.fromhex(_crafted(model, {}))
    assert struct.unpack_from("<I", blob, PHASE_OFFSET)[0] == STEP_COMPLETE  # the layout this test assumes
    struct.pack_into("<I", blob, PHASE_OFFSET, phase)
    with FMU(fmu_path(model)) as f:
        f.initialize()
        with pytest.raises(FMUError, match="not a state of this model"):
            f.deserialize(bytes(blob), (0.0, 0, 0.0))


def test_2_fixed_parameter_cannot_be_set_after_a_forged_restore() -> None:
    blob = bytearray.fromhex(_crafted("MotionController", {}))
    struct.pack_into("<I", blob, PHASE_OFFSET, 0x7E)
    with FMU(fmu_path("MotionController")) as f:
        f.initialize()
        try:
            f.set_state(f.deserialize(bytes(blob), (0.0, 0, 0.0)))
        except FMUError:
            f.reset()
            f.initialize()
        with pytest.raises(FMUError, match="Ts cannot be set"):
            f.set(Ts=0.0005)


# ---------------------------------------------------------------- finding 3: loop counts in a state


@pytest.mark.parametrize("model,name,a,b,bad", [
    ("ElasticJointRobot", "n_substeps", 4, 5, struct.pack("<i", 2**31 - 1)),
    ("ElasticJointRobot", "n_substeps", 4, 5, struct.pack("<i", 0)),
    ("MotionController", "observer_substeps", 1, 2, struct.pack("<i", 2**31 - 1)),
    ("MotionController", "Ts", TS, np.nextafter(TS, 1.0), struct.pack("<d", 5e-324)),
    ("MotionController", "Ts", TS, np.nextafter(TS, 1.0), struct.pack("<d", TS / 1e6)),
])
def test_3_loop_counts_in_a_restored_state_refused(model: str, name: str, a: float, b: float,
                                                   bad: bytes) -> None:
    off = _offset(model, name, a, b)
    out = _isolated("_restore_and_use", model, _crafted(model, {off: bad}), 2, TS)
    assert out.startswith("REFUSED") and name in out, out


# ---------------------------------------------------------------- finding 4: legal calls that hung


def _controller_step(h: float, params: dict[str, float]) -> str:
    """One controller step of h after initialisation with params: 'REFUSED: msg' or 'OK'."""
    with FMU(fmu_path("MotionController")) as f:
        try:
            f.initialize(**params)
            f._call("fmi2DoStep", f.slave.doStep, 0.0, h)
        except FMUError as e:
            return f"REFUSED: {e}"
        return "OK"


@pytest.mark.parametrize("h", [DBL_MAX, 1e300, 2.25e12, 1e6, 2.0])
def test_4_huge_controller_step_refused_quickly(h: float) -> None:
    out = _isolated("_controller_step", h, {}, timeout=20)
    assert out.startswith("REFUSED") and "maximum step per call" in out, out


@pytest.mark.parametrize("Ts", [5e-324, 1e-12, 1e-9])
def test_4_tiny_Ts_refused(Ts: float) -> None:
    out = _isolated("_controller_step", TS, {"Ts": Ts}, timeout=20)
    assert out.startswith("REFUSED") and "Ts = " in out and "legal range [1e-06, 1]" in out, out


def test_4_samples_per_step_bounded() -> None:
    out = _isolated("_controller_step", 0.5, {"Ts": 1e-6}, timeout=20)  # 500 000 samples
    assert out.startswith("REFUSED") and "control samples" in out and "split the step" in out, out
    out = _isolated("_controller_step", 0.04, {"observer_substeps": 1000}, timeout=20)  # 160 000 sub-steps
    assert out.startswith("REFUSED") and "sub-steps one call may run" in out, out


# ---------------------------------------------------------------- finding 5: non-finite outputs


def _finite_or_refused(model: str, params: dict, inputs: dict, h: float) -> tuple[bool, str]:
    """(True, message) if the FMU refuses with a message; (all outputs finite, '') if it accepts."""
    with FMU(fmu_path(model)) as f:
        try:
            f.initialize(**params)
            f.set(inputs)
            f._call("fmi2DoStep", f.slave.doStep, 0.0, h)
            vals = _reals(f, [v.vr for v in f.variables.values()
                              if v.type == "Real" and v.causality == "output"])
        except FMUError as e:
            return True, str(e)
        return bool(np.all(np.isfinite(vals))), ""


@pytest.mark.parametrize("model,params,inputs,h,name", [
    ("ElasticJointRobot", {}, {"tau_dist": [DBL_MAX] * 6}, TS, "tau_dist"),
    ("ElasticJointRobot", {}, {"tau_dist": [-DBL_MAX] * 6}, TS, "tau_dist"),
    ("ElasticJointRobot", {"tcp": [DBL_MAX] * 3}, {}, TS, "tcp"),
    ("ElasticJointRobot", {"n_G": [5e-324] * 6}, {}, TS, "n_G"),
    ("MotionController", {"t_IV": [5e-324] * 6}, {}, TS, "t_IV"),
    ("MotionController", {"e": [5e-324] * 6}, {}, TS, "e[1]"),
    ("MotionController", {"k_PV": [DBL_MAX] * 6}, {}, TS, "k_PV"),
    ("MotionController", {"m_M": [DBL_MAX] * 6}, {}, TS, "m_M"),
    ("TrajectoryGenerator", {"mode": 4}, {}, DBL_MAX, "maximum step"),
])
def test_5_non_finite_outputs_never_returned_with_ok(model: str, params: dict, inputs: dict, h: float,
                                                      name: str) -> None:
    ok, msg = _finite_or_refused(model, params, inputs, h)
    assert ok and name in msg, msg


# ---------------------------------------------------------------- finding 6: the divergence message


def test_6_huge_input_named_not_blamed_on_M_L() -> None:
    with FMU(fmu_path("ElasticJointRobot")) as f:
        f.initialize()
        with pytest.raises(FMUError) as e:
            f.set(u=[1e20] * 6)
            f.step(TS)
    assert "u[1] = 1e+20" in str(e.value) and "positive definite" not in str(e.value)


def _overflow_stage() -> str:
    """A restored state whose link angle is 1e300 (finite, so it passes): the next step overflows
    inside an RK4 stage; returns the error message. The angle is joint 6's, started at 0.3 rad so
    that its bits are unique in the state, and on whose axis the accelerometer sits (the plant
    checks that a restored state's accelerometer position is that of its link angles)."""
    with FMU(fmu_path("ElasticJointRobot")) as f:
        f.initialize(q0=[0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.3])
        f.step(TS, 4)
        th = f.get("theta_L")[5]
        blob = bytearray(f.serialize(f.get_state()))
        pat = struct.pack("<d", th)
        # the internal state follows the variables: the first copy is the output theta_L[1], the
        # second the state x (a third, in the link-acceleration cache, stays: the cache is keyed by it)
        state = blob.find(pat, blob.find(pat) + 8)
        blob[state:state + 8] = struct.pack("<d", 1e300)
        try:
            f.set_state(f.deserialize(bytes(blob), (0.0, 0, 0.0)))
            f._call("fmi2DoStep", f.slave.doStep, 4 * TS, TS)
        except FMUError as e:
            return str(e)
        return "no error"


def test_6_overflowing_rk4_stage_named_as_such() -> None:
    out = _isolated("_overflow_stage")
    assert "positive definite" not in out and ("RK4 stage" in out or "diverged" in out), out


# ---------------------------------------------------------------- finding 7: callbacks and ownership


def _library(model: str, tmp: Path) -> tuple[ctypes.CDLL, str]:
    import zipfile

    with zipfile.ZipFile(fmu_path(model)) as z:
        z.extract(f"binaries/linux64/{model}.so", tmp)
        guid = z.read("modelDescription.xml").decode().split('guid="')[1].split('"')[0]
    return ctypes.CDLL(str(tmp / "binaries" / "linux64" / f"{model}.so")), guid


def test_7_instantiate_without_allocator_logs(model: str, tmp_path: Path) -> None:
    if FMI == "3":
        pytest.skip("FMI 3.0 has no memory callbacks (the FMU allocates with calloc)")
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    lib, guid = _library(model, tmp_path)
    seen: list[str] = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: seen.append(msg.decode()))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE()  # NULL
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: None)
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    c = lib.fmi2Instantiate(b"x", 1, guid.encode(), b"", ctypes.byref(cb), 0, 0)
    assert c is None
    assert any("allocateMemory" in m for m in seen), seen


def _deserialize_into_foreign_pointer(model: str) -> str:
    """fmi2DeSerializeFMUstate with *FMUstate = a block the importer owns (malloc): the FMU must
    leave it alone; the importer frees it afterwards (a double free if the FMU did)."""
    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    with FMU(fmu_path(model)) as f:
        f.initialize()
        data = f.serialize(f.get_state())
        mine = libc.malloc(64)
        ctypes.memset(mine, 0x5A, 64)
        state = ctypes.c_void_p(mine)
        buf = ((ctypes.c_ubyte if f.fmi == "3.0" else ctypes.c_char) * len(data)).from_buffer_copy(data)
        st = _deserialize_raw(f)(f.slave.component, buf, len(data), ctypes.byref(state))
        untouched = ctypes.string_at(mine, 64) == b"\x5a" * 64
        libc.free(mine)
        new = state.value
        f.slave.setFMUState(ctypes.c_void_p(new))
        f.step(TS)
        return f"status={st} untouched={untouched} new={new != mine}"


def test_7_deserialize_leaves_the_callers_state_alone(model: str) -> None:
    out = _isolated("_deserialize_into_foreign_pointer", model)
    assert out == "status=0 untouched=True new=True", out


def test_7_deserialize_reuses_a_state_of_ours(model: str) -> None:
    with FMU(fmu_path(model)) as f:
        f.initialize()
        f.step(TS, 3)
        st, clock = f.get_state()
        data = f.serialize((st, clock))
        f.step(TS, 3)
        ref = _reals(f, [v.vr for v in f.variables.values() if v.type == "Real"])
        state = ctypes.c_void_p(st.value)
        buf = ((ctypes.c_ubyte if f.fmi == "3.0" else ctypes.c_char) * len(data)).from_buffer_copy(data)
        assert _deserialize_raw(f)(f.slave.component, buf, len(data), ctypes.byref(state)) == 0
        assert state.value == st.value  # written in place, the same pointer
        f.set_state((state, clock))
        f.step(TS, 3)
        assert _reals(f, [v.vr for v in f.variables.values() if v.type == "Real"]) == ref
        f.slave.freeFMUState(state)


# ---------------------------------------------------------------- legal use stays accepted


def test_every_default_within_its_range_and_state_round_trip_accepted(model: str) -> None:
    """The XML start values lie in [min, max] (the build checks it too), and states taken in
    every FMI state restore."""
    import xml.etree.ElementTree as ET
    import zipfile

    with zipfile.ZipFile(fmu_path(model)) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
    for sv in md.find("ModelVariables"):
        t = next(iter(sv)) if sv.tag == "ScalarVariable" else sv  # FMI 2.0 / FMI 3.0
        if sv.get("causality") in ("parameter", "input") and t.tag != "Boolean":
            lo, hi = float(t.get("min")), float(t.get("max"))  # a finite range on every row
            if t.get("start") is not None:
                assert lo <= float(t.get("start")) <= hi, sv.get("name")
    with FMU(fmu_path(model)) as f:
        states = [f.serialize(f.get_state())]
        f.setup_experiment(0.0)
        f.enter_initialization_mode()
        states.append(f.serialize(f.get_state()))
        f.exit_initialization_mode()
        f.step(TS, 5)
        states.append(f.serialize(f.get_state()))
        f.slave.terminate()
        states.append(f.serialize(f.get_state()))
        for blob in states:
            f.set_state(f.deserialize(blob, (0.0, 0, 0.0)))
