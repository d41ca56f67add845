"""The fmpy master's hot loop against two independent references on the same build, bit for bit:
a plain loop over the FMU wrapper's Pythonic methods (one get/set/step by name at a time, the
obvious implementation of the master's algorithm), and the C harness tests/c/closed_loop_harness.c
(dlopen of the same binaries, the master's plan), which `make bench` times as the master's floor."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import require_tool
from ejcosim.fmu import FMU
from ejcosim.master import CLOSED_LOOP_CONNECTIONS, default_system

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

        def transfer(dst: str) -> None:
            for c in CLOSED_LOOP_CONNECTIONS:
                if c.dst == dst:
                    fmus[dst].set({c.dst_var: fmus[c.src].get(c.src_var)})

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
            if algorithm == "jacobi":
                for n in m.order:
                    transfer(n)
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


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_master_loop_equals_plain_loop(algorithm: str) -> None:
    stop = 0.3
    ref = _reference(stop, algorithm)
    run = default_system(algorithm=algorithm).run(stop, PARAMETERS, OUTPUTS, stimuli=STIMULI)
    assert set(ref) == set(run.dtype.names) - {"time"}
    assert run["MotionController.u[2]"].std() > 0  # a real, moving run
    for name, values in ref.items():
        assert np.array_equal(run[name], values), name


@pytest.mark.parametrize("algorithm,clock", [("gauss-seidel", "float"), ("jacobi", "ns")])
def test_c_harness_equals_master(tmp_path: Path, algorithm: str, clock: str) -> None:
    from ejcosim.bench import HARNESS, build_c_program

    require_tool("gcc", "apt-get install gcc")
    exe = build_c_program(tmp_path, "closed_loop_harness", [HARNESS])
    m = default_system(algorithm=algorithm, clock=clock)
    params = {**PARAMETERS, "ElasticJointRobot": {"n_substeps": 2, "tcp": [0.0, 0.01, 0.1]}}
    columns = m.write_plan(tmp_path / "plan.txt", tmp_path / "fmus", 0.3, params, OUTPUTS)
    out = subprocess.run([str(exe), str(tmp_path / "plan.txt"), str(tmp_path / "out.bin")], check=True,
                         capture_output=True, text=True)
    assert "loop_s" in out.stdout
    c = np.fromfile(tmp_path / "out.bin").reshape(-1, len(columns))
    run = m.run(0.3, params, OUTPUTS)
    assert list(run.dtype.names[1:]) == columns
    for j, name in enumerate(columns):
        assert np.array_equal(run[name], c[:, j]), name
