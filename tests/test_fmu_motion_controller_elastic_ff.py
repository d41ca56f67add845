"""The elastic-joint feedforward of the MotionController: the generated time derivatives
of the link torque, their C code, and the inversion itself — with the servo, TVFB and friction
off, the feedforward's command alone makes the plant's links follow q_ref."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, fmu_path
from ejcosim.experiments.elastic import open_loop_ff
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.model import codegen, symbolic
from ejcosim.model.paramsets import read_ssv

SRC = ROOT / "fmu_src" / "robot_model"
Q_A = np.radians([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])


def test_rnea_derivatives_are_the_time_derivatives_of_the_link_torque() -> None:
    """tau', tau'' of the generated function against 4th-order central differences along a
    polynomial trajectory q(t) (degree 6, random coefficients)."""
    f = symbolic.derivative_functions()["rnea_derivatives"]
    pi = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv").pi_vector()
    rng = np.random.default_rng(9)
    c = rng.uniform(-1.0, 1.0, (7, 6)) * np.array([1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0])[:, None]

    def q_k(t: float, k: int) -> np.ndarray:  # k-th time derivative of sum_j c_j t^j
        out = np.zeros(6)
        for j in range(k, 7):
            out += c[j] * np.prod(np.arange(j - k + 1, j + 1)) * t ** (j - k)
        return out

    def tau(t: float) -> list[np.ndarray]:
        r = f(*[q_k(t, k) for k in range(5)], pi, 9.81)
        return [np.asarray(x).ravel() for x in r]

    h = 1e-4
    for t in (0.1, 0.4, 0.7):
        t0, t1, t2 = tau(t)
        s = [tau(t + k * h) for k in (-2, -1, 1, 2)]

        def d1(i: int, s: list = s) -> np.ndarray:  # 4th-order central difference of output i
            return (s[0][i] - 8 * s[1][i] + 8 * s[2][i] - s[3][i]) / (12 * h)

        np.testing.assert_allclose(t1, d1(0), rtol=1e-7, atol=1e-7 * np.abs(t1).max())
        np.testing.assert_allclose(t2, d1(1), rtol=1e-7, atol=1e-7 * np.abs(t2).max())
        np.testing.assert_allclose(
            t0,
            np.asarray(symbolic.functions()["rnea"](q_k(t, 0), q_k(t, 1), q_k(t, 2), pi, 9.81)).ravel(),
            rtol=1e-13,
            atol=1e-12,
        )


def test_derivative_code_regenerates_byte_identical(tmp_path: Path) -> None:
    for path in codegen.generate_derivatives(tmp_path):
        assert (SRC / path.name).read_bytes() == path.read_bytes(), (
            f"{SRC / path.name} differs from a fresh generation: rerun `python -m ejcosim.model.codegen`"
        )


@pytest.mark.parametrize(
    "algorithm, step_order",
    [
        ("gauss-seidel", None),  # trajectory, controller, plant: the project's master
        ("gauss-seidel", ("MotionController", "ElasticJointRobot", "TrajectoryGenerator")),
        ("gauss-seidel", ("ElasticJointRobot", "MotionController", "TrajectoryGenerator")),
        ("jacobi", None),  # libcosim's and Ecos's algorithm
    ],
)
def test_inversion_exactness_links_follow_q_ref(algorithm: str, step_order: tuple | None) -> None:
    """No servo, the feedforward's command applied to the plant, the controller's timing found
    from the stamps, nothing set: the link angles follow q_ref to <= 1e-6 rad over one PTP move
    (9th-order profile) and its dwell, in every master ordering."""
    err = open_loop_ff(algorithm, step_order=step_order)
    worst = float(np.abs(err).max())
    assert worst <= 1e-6, f"links off q_ref by {worst:.3g} rad"


@pytest.mark.parametrize(
    "algorithm, timing", [("gauss-seidel", {}), ("jacobi", {"ref_lead": 0.0, "u_delay": 1.0})]
)
def test_inversion_without_stamps_uses_the_timing_parameters(algorithm: str, timing: dict) -> None:
    """Without the stamp connections the controller falls back to ref_lead and u_delay: set for
    the master's data flow, the inversion is as exact; the defaults are the project master's."""
    err = open_loop_ff(algorithm, timing, stamps=False)
    assert float(np.abs(err).max()) <= 1e-6


def test_inversion_needs_the_reference_timing() -> None:
    """Without stamps, the reference taken as if it were for the measurement time (ref_lead = 0)
    misses by a sample's motion; with the stamps connected the same wrong parameters are not
    used: the timing matters at this level, and the stamps supply it."""
    assert np.abs(open_loop_ff("gauss-seidel", {"ref_lead": 0.0}, stamps=False)).max() > 1e-4
    assert np.abs(open_loop_ff("gauss-seidel", {"ref_lead": 0.0, "u_delay": 3.0})).max() <= 1e-6


def test_elastic_reference_at_rest_is_the_static_deflection() -> None:
    """At rest the elastic motor reference is (q + K_G^-1 g_L(q)) / n_G, the static deflection
    compensation: its special case (without the soft start, which would begin at the sagged rest)."""
    n_G = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv").array("n_G")
    out = []
    for flag in ({"ff_model": 1, "soft_start": 0.0}, {"deflection_compensation": True}):
        with FMU(fmu_path("MotionController")) as f:
            f.set({**flag, "q_ref": list(Q_A), "theta_M": list(Q_A / n_G)})
            f.initialize()
            out.append((np.asarray(f.get("theta_MR")), np.asarray(f.get("delta_ref"))))
    (th_el, delta), (th_dc, _) = out
    np.testing.assert_allclose(th_el, th_dc, rtol=0, atol=1e-13)
    assert abs(delta[1]) > 1e-4  # joint 2 carries the arm's weight


def test_soft_start_begins_at_the_measured_rest_and_ends_on_the_reference() -> None:
    """The controller started on motors at q_A / n_G (links sagged) with the elastic FF: its first
    motor reference is the measured motor angle (no step for the servo to pull: what remains is
    the truncation of the reference's Taylor shifts at the smoothstep's start, whose 5th
    derivative jumps, under 1e-3 of the lift), and after soft_start it is the static deflection
    compensation of q_A (the controller alone, the motors fed back as if they followed the
    reference exactly)."""
    n_G = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv").array("n_G")
    with FMU(fmu_path("MotionController")) as f:
        f.set({"deflection_compensation": True, "q_ref": list(Q_A), "theta_M": list(Q_A / n_G)})
        f.initialize()
        held = np.asarray(f.get("theta_MR"))
    with FMU(fmu_path("MotionController")) as f:
        f.set({"ff_model": 1, "soft_start": 0.05, "q_ref": list(Q_A), "theta_M": list(Q_A / n_G)})
        f.initialize()
        first = np.asarray(f.get("theta_MR"))
        for _ in range(400):  # 0.1 s: past the soft start
            f.set({"theta_M": list(f.get("theta_MR"))})
            f.step(0.00025)
        np.testing.assert_allclose(np.asarray(f.get("theta_MR")), held, rtol=0, atol=1e-12)
    lift = np.abs(held - Q_A / n_G)
    assert lift.max() > 1e-2  # joint 2's deflection, seen from the motor
    assert np.abs(first - Q_A / n_G).max() <= 1e-3 * lift.max()


@pytest.mark.parametrize(
    "values, message",
    [
        ({"ff_model": 1, "d_G[3]": -1.0}, "d_G[3]"),
        ({"u_delay": -1.0}, "u_delay"),
    ],
)
def test_elastic_parameters_refused(values: dict, message: str) -> None:
    with FMU(fmu_path("MotionController")) as f:
        with pytest.raises(FMUError, match=message.replace("[", r"\[").replace("]", r"\]")):
            f.set(values)
            f.initialize()


def test_ssp_selects_the_elastic_ff_and_libcosim_agrees_exactly(tmp_path: Path) -> None:
    """The SSP's controller binding selects the elastic FF (Table2_controller_elastic_jacobi.ssv,
    Jacobi timing); libcosim and the fmpy master (Jacobi, ns clock) give identical trajectories."""
    import shutil

    from ejcosim.master.libcosim import available, run_libcosim
    from ejcosim.master.loader import run_ssp
    from ejcosim.system.archives import pack

    why = available()
    if why is not None:
        pytest.skip(f"libcosim not available: {why}")
    src = tmp_path / "ssp"
    shutil.copytree(ROOT / "ssp", src, ignore=shutil.ignore_patterns("*.ssp"))
    ssd = src / "SystemStructure.ssd"
    text = ssd.read_text()
    assert text.count("parameters/Table2_controller.ssv") == 1
    ssd.write_text(
        text.replace("parameters/Table2_controller.ssv", "parameters/Table2_controller_elastic_jacobi.ssv")
    )
    path = next(p for p in pack(tmp_path / "out", ssp_dir=src, quiet=True) if p.stem == "PTP")
    outs = (
        "ElasticJointRobot.theta_M",
        "MotionController.u",
        "ElasticJointRobot.p_tip",
        "MotionController.delta_ref",
    )
    cosim = run_libcosim(path, stop_time=0.6, outputs=outs)
    jacobi = run_ssp(path, stop_time=0.6, outputs=outs, algorithm="jacobi", clock="ns")
    assert abs(jacobi["MotionController.delta_ref[2]"][-1]) > 1e-4  # the elastic reference is on
    for name in cosim.dtype.names:
        assert np.array_equal(cosim[name], jacobi[name]), name


def _controller_response(ff_model: int, theta_M: np.ndarray) -> np.ndarray:
    """The controller alone at rest on q_A (controller model without gravity, so both feedforward
    models hold the same motor reference), fed the motor angles theta_M (n, 6); u (n, 6)."""
    out = np.zeros_like(theta_M)
    with FMU(fmu_path("MotionController")) as f:
        f.set({"ff_model": ff_model, "gravity": 0.0, "q_ref": list(Q_A), "theta_M": list(theta_M[0])})
        f.initialize()
        for k, th in enumerate(theta_M):
            f.set({"theta_M": list(th)})
            f.step(0.00025)
            out[k] = f.get("u")
    return out


def test_feedforward_model_does_not_enter_the_loop() -> None:
    """Everything the elastic FF adds (motor reference, model command, tau_FF1 on th_MR, the TVFB
    torsion-rate reference, the observer's bias term, the joint-5 pre-filter) is a function of the
    reference only: the controller's response to the measured motor angles, i.e. the loop that
    closed_loop.py linearises (its TVFB gain margin included), is that of the rigid mode. Checked
    on a perturbation of theta_M at rest: u is identical, sample for sample."""
    n_G = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv").array("n_G")
    k = np.arange(400)[:, None]
    theta = Q_A / n_G + 1e-3 * np.sin(2 * np.pi * k / 57.0 + np.arange(6)) * (k >= 20)
    rigid, elastic = _controller_response(0, theta), _controller_response(1, theta)
    assert np.abs(rigid).max() > 1e-3  # the perturbation is seen
    np.testing.assert_array_equal(elastic, rigid)
