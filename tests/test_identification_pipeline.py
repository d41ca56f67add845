"""Identification from motor-side data (SPEC 6): the four steps against the plant FMU as
the real robot, whose own (nominal) parameters are the truth the tests — and only the tests and the
report — compare with.

One module-scoped run of the whole pipeline with the default experiments, its logs written to CSV
and read back (the path a user's logged data takes), feeds the step tests; unit tests check the
pieces (ARX, regressor, step-3 formulas, simulator, sensitivities) on their own.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from conftest import ROOT
from ejcosim.cli import identification as cli
from ejcosim.identification import acquire, data, elastic, frf, initial, pipeline, report, rigid, validate
from ejcosim.identification import simulator as sm
from ejcosim.master.fmu import FMU
from ejcosim.model import control_law as cl
from ejcosim.model.paramsets import read_ssv
from ejcosim.model.resonances import ID_POSTURE, joint_frf

TRUTH = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory: pytest.TempPathFactory):
    """Every experiment of the default pipeline, run on the FMU and written as CSV logs."""
    logs, design = pipeline.acquire_logs(pipeline.Config())
    folder = tmp_path_factory.mktemp("id_logs")
    pipeline.save_logs(logs, folder)
    return folder, logs, design


@pytest.fixture(scope="module")
def result(logs_dir) -> pipeline.Result:
    """The pipeline on the logs read back from CSV (compiled simulator, as the CLI runs it)."""
    folder, _, design = logs_dir
    res = pipeline.run(pipeline.Config(data=folder))
    res.design = design
    return res


@pytest.fixture(scope="module")
def sagged() -> np.ndarray:
    with FMU(ROOT / "fmus" / "ElasticJointRobot.fmu") as f:
        f.initialize(q0=list(ID_POSTURE), brake=[True] * 6)
        return np.asarray(f.get("theta_L"))


# ----------------------------------------------------------------------------- logs


@pytest.mark.slow
def test_csv_logs_round_trip_exactly(logs_dir) -> None:
    folder, logs, _ = logs_dir
    back = data.read_logs(folder)
    assert set(back) == set(logs)
    for k, lg in logs.items():
        assert back[k].Ts == lg.Ts and back[k].kind == lg.kind
        for s, v in lg.signals.items():
            assert np.array_equal(back[k][s], v), (k, s)
    assert back["prbs_joint2"].meta["segments"] == logs["prbs_joint2"].meta["segments"]


def test_log_reader_refuses_malformed_files(tmp_path) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("time,u[1]\n0,1\n")
    with pytest.raises(ValueError, match="ejcosim-log"):
        data.read_csv(p)
    with pytest.raises(FileNotFoundError):
        data.read_logs(tmp_path / "empty_dir_that_is_missing")


def test_prbs_is_a_maximum_length_sequence() -> None:
    s = acquire.prbs(2**10 - 1, 1, 1.0, order=10, seed=3)
    assert set(np.unique(s)) == {-1.0, 1.0}
    assert abs(s.sum()) == 1  # an m-sequence has one more +1 than -1 (or the reverse)


# ----------------------------------------------------------------------------- step 1


def test_arx_fit_is_exact_on_arx_data() -> None:
    rng = np.random.default_rng(0)
    a = np.array([1.0, -1.5, 0.7])
    b = np.array([0.5, 0.25])
    u = rng.normal(size=3000)
    y = np.zeros_like(u)
    for k in range(2, len(u)):
        y[k] = -a[1] * y[k - 1] - a[2] * y[k - 2] + b[0] * u[k - 1] + b[1] * u[k - 2]
    m = frf.arx_fit(y, u, 2, 2, 1, 0.001)
    assert np.allclose(m.a, a, atol=1e-10) and np.allclose(m.b, b, atol=1e-10)


@pytest.mark.slow
def test_step1_finds_each_joints_resonances_within_3_percent(result: pipeline.Result, sagged) -> None:
    """Acceptance: f_Z and f_P of each tested joint within 3 % of the plant's linearisation at the
    sagged posture of its own test (joints 4 and 6 at the wrist posture), with the default noise
    (17-bit encoder, 2e-5 rad)."""
    from ejcosim.identification.evaluate import plant_posture

    worst = 0.0
    for j in range(1, 6):
        r = result.frfs[j]
        assert np.allclose(r.q, acquire.step1_posture(j))
        tf = joint_frf(TRUTH, sagged if j != 4 else plant_posture(None, r.q), j)
        for found, true in ((r.f_Z, tf.f_Z), (r.f_P, tf.f_P)):
            assert len(found) == len(true), (j, found, true)
            for f, t in zip(found, true, strict=True):
                worst = max(worst, abs(f / t - 1))
    print(f"\nstep 1: largest deviation {100 * worst:.2f} %")
    assert worst < 0.03
    assert result.frfs[6].f_Z == [] and result.frfs[6].f_P == []  # damped to zeta ~ 0.33: not visible
    jf = initial.joint_frequencies(result.frfs)
    assert jf.source[5].startswith("no anti-resonance")


# ----------------------------------------------------------------------------- step 2


def test_regressor_matches_pinocchio_and_the_truth() -> None:
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.normal(size=(12, 6)) for _ in range(3))
    w = rigid.regressor(q, qd, qdd)
    wp = rigid.pinocchio_regressor(q, qd, qdd)
    assert np.max(np.abs(w - wp)) <= 1e-12 * np.max(np.abs(w))
    from ejcosim.model.pinocchio_reference import PinocchioArm

    arm = PinocchioArm(TRUTH.pi_vector())
    n = TRUTH.array("n_G")
    tau = np.array(
        [
            arm.rnea(q[k], qd[k], qdd[k])
            + TRUTH.array("m_M") / n**2 * qdd[k]
            + (TRUTH.array("d_L") + TRUTH.array("d_M") / n**2) * qd[k]
            + TRUTH.array("f_M") / n * np.sign(qd[k])
            for k in range(12)
        ]
    )
    th = np.array([rigid.truth(TRUTH)[nm] for nm in rigid.RIGID_NAMES])
    assert np.max(np.abs(w @ th - tau.reshape(-1))) <= 1e-10 * np.max(np.abs(tau))


def _elastic_log(p, soft: float, f0: float = 0.25, periods: int = 3, ts: float = 0.00025, seed: int = 3):
    """A log of a robot obeying eqs. (1)-(2) exactly, with the gear stiffness ``soft`` × k_G, no
    gear damping (the deflection δ = τ_G / k_G is static) and no Coulomb friction (whose reversals
    are outside the deflection correction), driven along a 5-harmonic excitation of ``f0`` Hz;
    returns the log and the deflection data of that robot."""
    from ejcosim.identification.excitation import Design
    from ejcosim.model.pinocchio_reference import PinocchioArm

    rng = np.random.default_rng(seed)
    amp = np.array([0.1, 0.1, 0.1, 0.17, 0.17, 0.27])[:, None] / np.arange(1, 6)
    d = Design(rng.uniform(-1, 1, (6, 5)) * amp, rng.uniform(-1, 1, (6, 5)) * amp, f0, 2.0,
               np.asarray(ID_POSTURE, float), 0.0, 0.0)
    t = np.arange(0.0, d.ramp + periods / f0 + 0.1, ts)
    ql, qld, qldd = d.trajectory(t)
    arm = PinocchioArm(p.pi_vector())
    n, k_g = p.array("n_G"), soft * p.array("k_G")
    tau_g = np.array([arm.rnea(ql[i], qld[i], qldd[i]) for i in range(len(t))]) + p.array("d_L") * qld
    q = ql + tau_g / k_g  # motor angle on the link side, n_G θ_M = θ_L + δ
    qd = np.gradient(q, ts, axis=0)
    ia, dm = p.array("m_M") / n**2, p.array("d_M") / n**2
    tau = tau_g + ia * np.gradient(qd, ts, axis=0) + dm * qd  # eq. (1) divided by n_G
    meta = {"kind": "excitation", "n_G": list(n), "e": list(p.array("e")), "t_start": 0.0, "ramp": d.ramp}
    log = data.Log(ts, {"u": tau * n / p.array("e"), "theta_M": q / n}, meta)
    return log, rigid.Deflection(k_g, ia, dm, np.zeros(6))


def _truth_residual(s: rigid.Samples, theta: np.ndarray) -> np.ndarray:
    """Per joint: RMS of τ − W θ over the RMS torque, on the equations step 2 keeps (v_min 0.25)."""
    r = s.tau - (s.w @ theta).reshape(len(s.t), 6)
    keep = np.abs(s.qd) >= 0.25 * np.abs(s.qd).max(0)
    rms = np.array([np.sqrt(np.mean(r[keep[:, j], j] ** 2)) for j in range(6)])
    return rms / np.sqrt(np.mean(s.tau**2, 0))


@pytest.mark.slow
def test_step2_deflection_correction_is_exact_on_an_elastic_robot() -> None:
    """Pass b's equations hold with the true parameters on the data of an elastic robot (a quarter
    of the nominal gear stiffness): the link columns at θ_L, IA1 and IA2 (inside ZZR1, ZZR2) and
    d_M/n_G² (inside FV) acting on the motor, d_L on the link. Pass a, rigid, does not."""
    log, dfl = _elastic_log(TRUTH, soft=0.25)
    th = np.array([0.0 if n.startswith("FS") else rigid.truth(TRUTH)[n] for n in rigid.RIGID_NAMES])
    res_a = _truth_residual(rigid.process(log), th)
    res_b = _truth_residual(rigid.process(log, deflection=dfl), th)
    print("\ntruth residual, pass a", *(f"{x:.1e}" for x in res_a), "pass b", *(f"{x:.1e}" for x in res_b))
    assert res_a.max() > 1e-2  # the deflection matters at this stiffness
    assert res_b.max() < 1e-3


def test_step2_torque_is_low_passed_before_its_decimation() -> None:
    """A ripple on the command near a multiple of the 1 ms decimation rate (998 Hz: it would fold
    to 2 Hz, inside the band) leaves step 2's samples as they are."""
    log, _ = _elastic_log(TRUTH, soft=1e6, periods=1)
    t = log.t[:, None]
    u = log["u"] + 0.05 * np.abs(log["u"]).max(0) * np.sin(2 * np.pi * 998.0 * t)
    rippled = data.Log(log.Ts, {"u": u, "theta_M": log["theta_M"]}, log.meta)
    a, b = rigid.process(log), rigid.process(rippled)
    assert np.max(np.abs(b.tau - a.tau) / np.abs(a.tau).max(0)) < 1e-4


@pytest.mark.slow
def test_excitation_design_respects_its_limits(logs_dir) -> None:
    from ejcosim.model.geometry import JOINT_LIMITS, forward_kinematics

    _, _, d = logs_dir
    from ejcosim.identification import excitation as ex

    t = np.linspace(0, d.ramp + 1 / d.f0, 3000)
    q, qd, qdd = d.trajectory(t)
    assert np.all(np.abs(q - d.q0).max(0) <= ex.Q_MAX * 1.0001)
    assert np.all(np.abs(qd).max(0) <= ex.QD_MAX * 1.05)  # the fade-in adds a little
    assert np.all(np.abs(qdd).max(0) <= ex.QDD_MAX * 1.05)
    amp = np.abs(d.a).sum(1) + np.abs(d.b).sum(1)  # the TrajectoryGenerator's own check
    assert np.all(d.q0 - amp >= JOINT_LIMITS[:, 0]) and np.all(d.q0 + amp <= JOINT_LIMITS[:, 1])
    assert min(forward_kinematics(x)[2] for x in q[::15]) >= ex.Z_MIN - 0.01
    assert d.cond < 0.1 * d.cond_start and d.cond < 15


@pytest.mark.slow
def test_step2_recovers_well_excited_and_friction_parameters(result: pipeline.Result) -> None:
    """Acceptance: the well-excited base parameters and the 12 friction parameters within 5 %."""
    rr = result.rigid
    tr = rigid.truth(TRUTH)
    well = report.well_excited(rr)
    inertial = [n for n in rigid.RIGID_NAMES if well[n] and not n.startswith(("FV", "FS"))]
    assert {"ZZR1", "XXR2", "ZZR2", "MYR2", "ZZR3", "MXR3", "MYR5", "IA3", "IA5", "IA6"} <= set(inertial)
    err = {n: abs(rr.value[n] / tr[n] - 1) for n in rigid.RIGID_NAMES if tr[n] != 0}
    worst_i = max(err[n] for n in inertial)
    worst_f = max(err[n] for n in rigid.RIGID_NAMES if n.startswith(("FV", "FS")))
    print(
        f"\nstep 2: cond {rr.cond:.2f}; well excited {len(inertial)}: {100 * worst_i:.2f} %, "
        f"friction {100 * worst_f:.2f} %"
    )
    assert worst_i < 0.05 and worst_f < 0.05
    assert rr.crosscheck < 1e-12
    assert rr.cond < 15
    assert all(w for n, w in well.items() if n.startswith(("FV", "FS")))


# ----------------------------------------------------------------------------- step 3


@pytest.mark.slow
def test_step3_two_inertia_formulas(result: pipeline.Result) -> None:
    ip = result.initial_paper
    n = ip.params.array("n_G")
    assert np.allclose(ip.J_M + ip.J_L, ip.M_ii)
    seen = np.isfinite(ip.freqs.f_Z)
    assert np.allclose(ip.params.array("k_G")[seen], ((2 * np.pi * ip.freqs.f_Z) ** 2 * ip.J_L)[seen])
    # joint 6's gear mode is not seen: its k_G is the drive data's (given), no frequency assumed
    assert not seen[5] and ip.params.array("k_G")[5] == acquire.Drive.paper().k_G[5]
    assert np.allclose(ip.J_M[:2], ip.M_ii[:2] * (ip.freqs.f_Z[:2] / ip.freqs.f_P[:2]) ** 2)
    fv = np.array([result.rigid.value[f"FV{i}"] for i in range(1, 7)])
    for f in ("d_L", "d_G"):
        assert np.allclose(ip.params.array(f), 0.5 * fv)
    assert np.allclose(ip.params.array("d_M") / n**2, 0.5 * fv)
    # the refinement matches every step-1 frequency with the 6-DOF linearisation
    ref = result.refinement
    assert ref is not None
    assert max(abs(a / f - 1) for _, f, _, a in ref.pairs) < 0.015


# ----------------------------------------------------------------------------- step 4


@pytest.mark.slow
def test_simulator_reproduces_the_fmu_closed_loop(result: pipeline.Result) -> None:
    """The step-4 simulator with the true parameters against the FMU's velocity step (noisy
    encoder there): within the measurement noise."""
    lg = result.logs["step_joint2"]
    setup = elastic.setup_from(TRUTH, lg)
    sim = sm.Simulator(compiled=False)
    y = sim.run(lg["theta_M"][0], lg["u"][0], lg["q_ref"] / TRUTH.array("n_G"), elastic.p_vector(TRUTH),
                setup.vector())
    w = lg.omega_M()
    rel = np.sqrt(np.mean((y[:, 1] - w[:, 1]) ** 2)) / np.sqrt(np.mean(w[:, 1] ** 2))
    du = np.sqrt(np.mean((y[:, 6:] - lg["u"]) ** 2, axis=0))
    print(f"\nsimulator vs FMU: theta_M2' {100 * rel:.2f} % RMS, u RMS errors {du.round(4)} V")
    assert rel < 0.01 and du.max() < 0.05


@pytest.mark.slow
def test_sensitivities_match_finite_differences() -> None:
    n_g = TRUTH.array("n_G")
    gains = cl.gain_vector(0.00025, np.full(6, 20.0), np.full(6, 0.3), np.full(6, 0.015),
                           np.array([0.36, 0.36, 0.1, 0.1, 0.05, 0.02]), np.zeros(6), n_g,
                           tvfb=False, ff1=False)
    setup = sm.Setup(TRUTH.pi_vector(), n_g, TRUTH.array("e"), gains)
    c, p = setup.vector(), elastic.p_vector(TRUTH)
    n = 600
    th_mr = np.tile(ID_POSTURE / n_g, (n, 1))
    th_mr[200:, 1] += 50.0 * np.arange(n - 200) * 0.00025  # a velocity step on joint 2
    model = cl.model_from_values(validate.fmu_values(TRUTH))
    u0 = n_g * TRUTH.array("k_G") * (ID_POSTURE - cl.static_equilibrium(model, ID_POSTURE)) / TRUTH.array("e")
    sim = sm.Simulator(compiled=False)
    y, dy = sim.run_sens(th_mr[0], u0, th_mr, p, c)
    for k in (1, 7, 13, 25, 31, 37):
        h = 1e-6 * p[k]
        yp = sim.run(th_mr[0], u0, th_mr, p + h * np.eye(sm.NP)[k], c)
        ym = sim.run(th_mr[0], u0, th_mr, p - h * np.eye(sm.NP)[k], c)
        fd = (yp - ym) / (2 * h)
        # (finite differences straddle the stick–slip mode switches: agreement to 1 %)
        assert np.max(np.abs(fd - dy[:, :, k])) <= 1e-2 * np.max(np.abs(dy[:, :, k])), sm.P_NAMES[k]


def test_step4_covariance_takes_each_residuals_noise() -> None:
    """The identifiability σ with each residual's own variance (θ̇_M noisy, u nearly not, both
    noisier while the motor moves) matches the spread of least-squares estimates over noise
    realisations; one pooled σ² does not (a linear problem with the step-4 shapes: 12 channels,
    42 parameters)."""
    rng = np.random.default_rng(5)
    n, ny = 300, sm.NY
    jac = rng.normal(size=(n, ny, sm.NP))
    jac[:, 6:, : sm.NP // 2] *= 3.0  # half the parameters seen mostly in the commands …
    jac[:, 6:, sm.NP // 2 :] *= 0.2  # … the other half in the velocities
    moving = np.arange(n) >= n // 2
    jac[moving, :, ::3] *= 4.0  # a third seen mostly while moving …
    sd = np.r_[np.full(6, 1.0), np.full(6, 0.05)][None, :] * np.where(moving, 2.0, 1.0)[:, None]  # … noisier
    j2 = jac.reshape(-1, sm.NP)
    h = j2.T @ j2
    est = np.array([np.linalg.solve(h, j2.T @ (rng.normal(size=(n, ny)) * sd).ravel()) for _ in range(1500)])
    spread = est.std(axis=0)
    res = (rng.normal(size=(n, ny)) * sd).ravel()  # one realisation's residuals at the solution
    cost, p = float(res @ res), np.ones(sm.NP)
    pooled, _, _ = elastic.identifiability(h, p, cost, n * ny, 0.0)
    score = j2 * res[:, None]
    robust, _, _ = elastic.identifiability(h, p, cost, n * ny, 0.0, score.T @ score)
    print(f"\nsigma / spread: robust {np.min(robust / spread):.3f}..{np.max(robust / spread):.3f}, pooled "
          f"{np.min(pooled / spread):.3f}..{np.max(pooled / spread):.3f}")
    assert np.max(np.abs(robust / spread - 1)) < 0.15
    assert np.max(np.abs(pooled / spread - 1)) > 0.5


@pytest.mark.slow
def test_compiled_and_interpreted_simulators_agree(result: pipeline.Result) -> None:
    lg = result.logs["step_joint1"]
    setup = elastic.setup_from(result.start, lg)
    args = (
        lg["theta_M"][0],
        lg["u"][0],
        lg["q_ref"][:800] / TRUTH.array("n_G"),
        elastic.p_vector(result.start),
        setup.vector(),
    )
    a = sm.Simulator(compiled=True).run_sens(*args)
    b = sm.Simulator(compiled=False).run_sens(*args)
    assert np.allclose(a[0], b[0], rtol=1e-9, atol=1e-9) and np.allclose(a[1], b[1], rtol=1e-7, atol=1e-9)


@pytest.mark.slow
def test_step4_identifies_the_physical_parameters(result: pipeline.Result) -> None:
    """Acceptance: the identifiable parameters within 10 %, M_L positive definite over the workspace,
    the cost decreased; and the wall time."""
    r4 = result.elastic
    pt = elastic.p_vector(TRUTH)
    ident = r4.rel_std <= report.IDENTIFIABLE_STD
    err = np.abs(r4.p / pt - 1)
    print(
        f"\nstep 4: {ident.sum()} identifiable, worst {100 * err[ident].max():.2f} %; E_V {r4.cost0:.4g} -> "
        f"{r4.cost:.4g} in {r4.iterations} iterations, {result.timings['step4']:.1f} s; min eig "
        f"{r4.min_eig:.3g}"
    )
    named = {"k_G[1]", "k_G[2]", "k_G[3]", "m_M[1]", "m_M[2]", "ZZR2", "ZZR3"} | {
        f"f_M[{i}]" for i in range(1, 6)
    }
    assert named <= {sm.P_NAMES[k] for k in np.flatnonzero(ident)}
    assert err[ident].max() < 0.10
    assert r4.cost < r4.cost0
    assert r4.min_eig > 0
    from ejcosim.model.consistency import Consistency, workspace_postures

    lam, _ = validate.workspace_min_eig(r4.params, Consistency(workspace_postures(20000, seed=3)))
    assert lam > 0
    # the d_M / d_L split is not identifiable from these steps (they see FV only)
    assert not ident[sm.P_NAMES.index("d_M[4]")]


@pytest.mark.slow
def test_identified_set_on_the_fmus(result: pipeline.Result, tmp_path) -> None:
    """Acceptance: the identified model's closed-loop steps match the real robot's to ≤ 2 % RMS of
    θ̇_M (here joints 1 and 2, fitted and at another posture), the plant FMU accepts the written set,
    and TVFB with the identified controller model is within 1 dB of TVFB with the true one."""
    chk = report.write_report(result, tmp_path, truth=TRUTH, run_validation=False)
    assert chk.step1_max_dev is not None and chk.step1_max_dev < 3
    for name in (
        "TV800_identified.ssv",
        "report.md",
        "fig03_frf_joint1.png",
        "fig04_frf_joints.png",
        "fig06_step_responses.png",
        "fig_step2_torques.png",
        "rigid_parameters.csv",
    ):
        assert (tmp_path / name).is_file(), name
    ident = read_ssv(tmp_path / "TV800_identified.ssv")
    assert ident.is_elastic
    with FMU(ROOT / "fmus" / "ElasticJointRobot.fmu") as f:  # check_workspace is on: M_L PD on its grid
        f.initialize(**validate.fmu_values(ident))
    fit = validate.step_match(ident, joints=(1, 2))
    cross = validate.step_match(ident, joints=(2,), velocity=-50.0, q0=report.CROSS_POSTURE)
    worst = max(v["rel_rms"] for v in (*fit.values(), *cross.values()))
    print(f"\nstep responses: largest {100 * worst:.3f} % RMS")
    assert worst < 0.02
    a = validate.tvfb_reduction(None)
    b = validate.tvfb_reduction(validate.fmu_values(ident))
    print(f"TVFB: {b['db_1']:+.2f} dB identified, {a['db_1']:+.2f} dB true")
    assert abs(a["db_1"] - b["db_1"]) < 1.0 and b["db_1"] < -2.0


# ----------------------------------------------------------------------------- CLI


def test_cli_arguments_and_errors(tmp_path, capsys) -> None:
    p = cli.add_arguments(argparse.ArgumentParser())
    a = p.parse_args(["--quick", "--workers", "1", "--noise-std", "0", "--out", str(tmp_path)])
    cfg = cli.config_from(a)
    assert cfg.workers == 1 and cfg.sensor.noise_std == 0 and cfg.step1_joints == (1, 2, 3, 5)
    (tmp_path / "logs").mkdir()
    lg = data.Log(
        0.00025,
        {"u": np.zeros((10, 6)), "theta_M": np.zeros((10, 6))},
        {"kind": "prbs", "joint": 1, "n_G": [1] * 6, "e": [1] * 6},
    )
    data.write_csv(lg, tmp_path / "logs" / "prbs_joint1.csv")
    a = p.parse_args(["--data", str(tmp_path / "logs"), "--out", str(tmp_path / "o"), "--quiet"])
    from ejcosim.cli.main import guarded

    assert guarded(cli.run, a) == 1  # through the commands' one error path
    assert "excitation" in capsys.readouterr().err
    assert math.isfinite(cfg.exc_f0)
