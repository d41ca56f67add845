"""The fmpy master's hot loops — compiled (ejcosim/_loop) and Python — against each other and two
independent references on the same build, bit for bit: a plain loop over the FMU wrapper's
Pythonic methods (one get/set/step by name at a time, the obvious implementation of the master's
algorithm), and the C harness tests/c/closed_loop_harness.c (dlopen of the same binaries, the
master's plan), which `make bench` times as the master's floor. Errors mid-run give the same
MasterError from both loops; without a C compiler the Python loop runs, with one warning."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, require_tool
from ejcosim.master.execution import MasterError
from ejcosim.master.fmu import FMU
from ejcosim.system.paper import CLOSED_LOOP_CONNECTIONS, default_system

H = 0.00025
#: Recorded outputs of all three components: some carried by connections (u, theta_M, q_ref),
#: some not (p_tip, omega_L, qd_ref[1] is carried, v_tip is not).
OUTPUTS = ["ElasticJointRobot.p_tip", "MotionController.u", "ElasticJointRobot.theta_M",
           "TrajectoryGenerator.q_ref", "ElasticJointRobot.omega_L", "TrajectoryGenerator.qd_ref"]
PARAMETERS = {"MotionController": {"enable_TVFB": False}}
STIMULI = [(0.1, "ElasticJointRobot.tau_dist[2]", 5.0), (0.2, "ElasticJointRobot.tau_dist[2]", 0.0)]


def _reference(stop: float, algorithm: str) -> dict[str, np.ndarray]:
    """The master's algorithm written plainly with FMU.get/set/step (float clock t0 + k h)."""
    m = default_system(algorithm=algorithm)
    fmus = {n: FMU(m.paths[n], n) for n in m.order}
    try:
        for n, values in PARAMETERS.items():
            fmus[n].set(values)
        for f in fmus.values():
            f.setup_experiment(0.0)
            f.enter_initialization_mode()

        def fetch(dst: str) -> dict[str, object]:
            return {c.dst_var: fmus[c.src].get(c.src_var) for c in CLOSED_LOOP_CONNECTIONS if c.dst == dst}

        def transfer(dst: str) -> None:
            fmus[dst].set(fetch(dst))

        for _ in range(2):
            for n in m.order:
                transfer(n)
        for f in fmus.values():
            f.exit_initialization_mode()
        cols = [(spec.partition(".")[0], spec.partition(".")[2]) for spec in OUTPUTS]
        rows = []

        def record() -> None:
            rows.append(np.concatenate([np.atleast_1d(fmus[n].get(v)) for n, v in cols]))

        record()
        n_steps = int(round(stop / H))
        events = {int(np.ceil(t / H - 1e-9)): (spec, v) for t, spec, v in STIMULI}
        for k in range(n_steps):
            if k in events:
                spec, v = events[k]
                name, _, var = spec.partition(".")
                fmus[name].set({var: v})
            if algorithm == "jacobi":  # every output at t read before any input is set
                inputs = {n: fetch(n) for n in m.order}
                for n in m.order:
                    fmus[n].set(inputs[n])
                for n in m.order:
                    fmus[n].step(H)
            else:
                for n in m.order:
                    transfer(n)
                    fmus[n].step(H)
            record()
        data = np.array(rows)
    finally:
        for f in fmus.values():
            f.free()
    names = [f"{n}.{s}" for n, v in cols for s in fmus[n].names(v)]
    return {c: data[:, j] for j, c in enumerate(names)}


@pytest.mark.parametrize("loop", ["compiled", "python"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_master_loop_equals_plain_loop(algorithm: str, loop: str) -> None:
    stop = 0.3
    ref = _reference(stop, algorithm)
    m = default_system(algorithm=algorithm, loop=loop)
    run = m.run(stop, PARAMETERS, OUTPUTS, stimuli=STIMULI)
    assert m.timing["loop"] == loop
    assert set(ref) == set(run.dtype.names) - {"time"}
    assert run["MotionController.u[2]"].std() > 0  # a real, moving run
    for name, values in ref.items():
        assert np.array_equal(run[name], values), name


@pytest.mark.parametrize("clock", ["float", "ns", "accumulated"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_compiled_loop_python_loop_and_c_harness_agree(tmp_path: Path, algorithm: str, clock: str) -> None:
    """Every algorithm and clock, with stimuli, parameters and recorded outputs (carried by
    transfers and not): the three loops bit-identical."""
    from ejcosim.bench.main import HARNESS, build_c_program

    require_tool("gcc", "apt-get install gcc")
    exe = build_c_program(tmp_path, "closed_loop_harness", [HARNESS])
    params = {**PARAMETERS, "ElasticJointRobot": {"n_substeps": 2, "tcp": [0.0, 0.01, 0.1]}}
    runs = {}
    for loop in ("compiled", "python"):
        m = default_system(algorithm=algorithm, clock=clock, loop=loop)
        runs[loop] = m.run(0.3, params, OUTPUTS, stimuli=STIMULI)
        assert m.timing["loop"] == loop
    columns = m.write_plan(tmp_path / "plan.txt", tmp_path / "fmus", 0.3, params, OUTPUTS, stimuli=STIMULI)
    out = subprocess.run([str(exe), str(tmp_path / "plan.txt"), str(tmp_path / "out.bin")], check=True,
                         capture_output=True, text=True)
    assert "loop_s" in out.stdout
    c = np.fromfile(tmp_path / "out.bin").reshape(-1, len(columns))
    assert list(runs["compiled"].dtype.names[1:]) == columns
    assert runs["compiled"]["ElasticJointRobot.omega_L[2]"].std() > 0  # the stimuli moved the arm
    for j, name in enumerate(columns):
        assert np.array_equal(runs["compiled"][name], c[:, j]), name
        assert np.array_equal(runs["python"][name], c[:, j]), name
    assert np.array_equal(runs["compiled"]["time"], runs["python"]["time"])


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("stimuli,match", [
    # the plant's state diverges under a huge disturbance: its fmi2DoStep fails mid-run
    ([(0.05, "ElasticJointRobot.tau_dist[2]", 1e6)],
     r"ElasticJointRobot: fmi2DoStep at t = 0.050000 s failed: t = 0.050250 s: the state diverged"),
    # a stimulus the controller refuses: fmi2SetReal of the stimulus fails mid-run
    ([(0.1, "ElasticJointRobot.tau_dist[1]", 1.0), (0.12, "MotionController.theta_M[1]", float("inf"))],
     r"MotionController: fmi2SetReal \(stimulus\) at t = 0.120000 s failed: theta_M\[1\] = inf refused"),
])
def test_error_mid_run_same_from_both_loops(algorithm: str, stimuli: list, match: str) -> None:
    errors = []
    for loop in ("compiled", "python"):
        with pytest.raises(MasterError, match=match) as e:
            default_system(algorithm=algorithm, loop=loop).run(0.3, PARAMETERS, OUTPUTS, stimuli=stimuli)
        errors.append(str(e.value))
    assert errors[0] == errors[1]


def test_progress_with_the_compiled_loop(capsys: pytest.CaptureFixture[str]) -> None:
    """The progress bar ticks every 5 % (one compiled call per tick); the results do not change."""
    m = default_system(loop="compiled")
    with_bar = m.run(0.2, PARAMETERS, OUTPUTS, stimuli=STIMULI, progress=True)
    err = capsys.readouterr().err
    assert err.count("%  t = ") == 20 and "100.0 %  t =   0.2000 s" in err
    without = m.run(0.2, PARAMETERS, OUTPUTS, stimuli=STIMULI)
    for name in without.dtype.names:
        assert np.array_equal(with_bar[name], without[name]), name


def test_without_a_compiler_the_python_loop_runs_with_one_warning(tmp_path: Path) -> None:
    """A fresh process with an empty cache and no C compiler on PATH (nor $CC): "auto" runs the
    Python loop and warns once, naming why; "compiled" raises MasterError."""
    script = """
import warnings
from ejcosim.master import MasterError
from ejcosim.system.paper import default_system
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    for _ in range(2):
        m = default_system()
        m.run(0.01)
        print("loop", m.timing["loop"])
print("warnings", len(w))
for x in w:
    print("warning", x.message)
try:
    default_system(loop="compiled").run(0.01)
except MasterError as e:
    print("error", e)
"""
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env.update(PATH=str(tmp_path), EJCOSIM_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=str(ROOT / "python"))
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True,
                         cwd=tmp_path).stdout
    assert out.count("loop python") == 2
    assert "warnings 1" in out
    assert "the compiled loop is unavailable" in out and "no C compiler found" in out
    assert "error loop='compiled': no C compiler found" in out
    assert not list((tmp_path / "cache").glob("ej_loop_*"))


def _fake_fmi_run(jacobi: bool, fail: tuple[str, int, int] | None) -> tuple[list[tuple], int, object]:
    """The compiled loop on fake FMI functions (ctypes callbacks that log every call): a source
    (handle 1, no inputs) and a destination (handle 2, two inputs from one fmi2GetReal of the
    source), a recorder of the destination and one stimulus of the source at step 2; ``fail``:
    (function, handle, n-th call of it on that handle) returns fmi2Error. Returns the call log,
    ejl_run's status and its state."""
    import ctypes

    from ejcosim.master import _loop

    lib = _loop.library()
    log: list[tuple] = []
    count: dict[tuple[str, int], int] = {}

    def status(fn: str, c: int) -> int:
        count[(fn, c)] = count.get((fn, c), 0) + 1
        return 3 if fail == (fn, c, count[(fn, c)]) else 0

    vr_p, d_p = ctypes.POINTER(ctypes.c_uint), ctypes.POINTER(ctypes.c_double)
    get_t = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, vr_p, ctypes.c_size_t, d_p)
    step_t = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)

    def get(c: int, vr: object, n: int, v: object) -> int:
        log.append(("get", c, tuple(vr[i] for i in range(n))))
        for i in range(n):
            v[i] = 10.0 * c + vr[i]
        return status("get", c)

    def set_(c: int, vr: object, n: int, v: object) -> int:
        log.append(("set", c, tuple((vr[i], v[i]) for i in range(n))))
        return status("set", c)

    def step(c: int, t: float, h: float, flag: int) -> int:
        log.append(("step", c, t, h))
        return status("step", c)

    fns = [get_t(get), get_t(set_), step_t(step)]  # kept alive for the run
    addr = [ctypes.cast(f, ctypes.c_void_p).value for f in fns]
    a = ctypes.addressof
    src_vr, in_vr, rec_vr = (ctypes.c_uint * 2)(5, 6), (ctypes.c_uint * 2)(1, 2), (ctypes.c_uint * 1)(9)
    inbuf, recbuf = (ctypes.c_double * 2)(), (ctypes.c_double * 10)()
    groups = (_loop.Group * 1)(_loop.Group(1, addr[0], a(src_vr), 2, 0, 0))
    comps = (_loop.Comp * 2)(_loop.Comp(1, addr[1], addr[2], a(in_vr), 0, a(inbuf), 0, a(groups), 0),
                             _loop.Comp(2, addr[1], addr[2], a(in_vr), 2, a(inbuf), 0, a(groups), 1))
    rec = (_loop.Recorder * 1)(_loop.Recorder(2, addr[0], a(rec_vr), 1, a(recbuf), 1))
    ev = (_loop.Event * 1)(_loop.Event(2, 1, addr[1], 7, 0.5, 0))
    t, h = np.arange(11) * 0.25, np.full(10, 0.25)
    plan = _loop.Plan(a(comps), 2, int(jacobi), a(rec), 1, a(ev), 1, t.ctypes.data, h.ctypes.data)
    state = _loop.State(0, 0, 0, 0)
    rc = lib.ejl_run(ctypes.byref(plan), 0, 0, 10, ctypes.byref(state))
    return log, rc, state


@pytest.mark.parametrize("jacobi", [False, True])
def test_compiled_loop_calls_and_failure_reports(jacobi: bool) -> None:
    """The C loop's calls in order (stimulus, transfers, steps, recorder), and for a failure of each
    kind the step, component and call it reports (from which the master raises its MasterError)."""
    require_tool("gcc", "apt-get install gcc")
    log, rc, _ = _fake_fmi_run(jacobi, None)
    assert rc == 0
    at2 = log[log.index(("set", 1, ((7, 0.5),))):][:6]  # step 2: stimulus first
    transfer = [("get", 1, (5, 6)), ("set", 2, ((1, 15.0), (2, 16.0)))]
    steps = [("step", 1, 0.5, 0.25), ("step", 2, 0.5, 0.25)]
    # Jacobi: every get of the step before any set; Gauss-Seidel: each component's get just before its step
    assert at2 == [("set", 1, ((7, 0.5),))] + ([transfer[0], steps[0], transfer[1], steps[1]] if jacobi else
                                               [steps[0]] + transfer + [steps[1]]) + [("get", 2, (9,))]
    assert len(log) == 10 * 5 + 1  # per step: 2 steps, 1 transfer (get, set), 1 recorder; 1 stimulus
    for fail, call, comp, k in ((("get", 1, 4), 0, 0, 3), (("set", 2, 2), 1, 1, 1), (("step", 2, 7), 2, 1, 6),
                                (("set", 1, 1), 3, 0, 2), (("get", 2, 5), 4, 1, 4)):
        log, rc, state = _fake_fmi_run(jacobi, fail)
        assert (rc, state.call, state.comp, state.k) == (1, call, comp, k), fail
        assert log[-1][:2] == fail[:2]  # stopped at the failed call
