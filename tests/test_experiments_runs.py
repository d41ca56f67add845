"""The closed loop under the fmpy master: master semantics, the paper's experiments' figures of
merit (SPEC 4, 7, 10), and the linearised loop."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT
from ejcosim import metrics
from ejcosim.experiments import runs as ex
from ejcosim.master.execution import Connection, Master, MasterError, write_csv
from ejcosim.model.closed_loop import Gains, track_mode, tvfb_gain_margin
from ejcosim.model.paramsets import read_ssv
from ejcosim.system import postures
from ejcosim.system.paper import default_system

H = 0.00025


@pytest.fixture(scope="module")
def ptp() -> dict[str, ex.Run]:
    return ex.ptp_runs()


@pytest.fixture(scope="module")
def timing() -> metrics.PTPTiming:
    return ex.ptp_timing({})


def test_time_grid_and_initial_values() -> None:
    r = default_system().run(0.05, {}, ["ElasticJointRobot.theta_M", "MotionController.u",
                                        "TrajectoryGenerator.q_ref"])
    n = len(r)
    assert n == 201
    assert np.array_equal(r["time"], np.arange(n) * H)  # t = t0 + k h, not a running sum
    # initial values propagated: the first row already holds the steady command and references
    assert r["MotionController.u[2]"][0] != 0.0
    assert r["TrajectoryGenerator.q_ref[2]"][0] == pytest.approx(np.pi / 2, abs=1e-15)


def test_steady_start_with_the_master() -> None:
    """Nothing moves before the reference does (the first 0.1 s hold of the PTP move)."""
    r = default_system().run(0.1, {}, ["ElasticJointRobot.theta_M", "ElasticJointRobot.theta_L"])
    th = ex.column(r, "ElasticJointRobot.theta_M")
    assert np.max(np.abs(th - th[0])) <= 1e-9
    th_l = ex.column(r, "ElasticJointRobot.theta_L")
    assert np.max(np.abs(th_l - th_l[0])) <= 1e-9


def test_jacobi_and_gauss_seidel_both_stable_and_close() -> None:
    outs = ["ElasticJointRobot.p_tip"]
    gs = default_system(algorithm="gauss-seidel").run(2.1, {}, outs)
    ja = default_system(algorithm="jacobi").run(2.1, {}, outs)
    z_gs, z_ja = gs["ElasticJointRobot.p_tip[3]"], ja["ElasticJointRobot.p_tip[3]"]
    assert np.all(np.isfinite(z_ja))
    diff = np.max(np.abs(z_gs - z_ja))
    print(f"\nGauss-Seidel vs Jacobi: max |dz_tip| = {diff * 1e6:.1f} um")
    assert 0 < diff < 1e-3  # one extra sample of delay in the loop, no more


def test_errors_name_component_and_call(tmp_path) -> None:
    with pytest.raises(MasterError, match=r"MotionController: fmi2SetReal\(Ts\) failed: Ts = -1"):
        default_system().run(0.01, {"MotionController": {"Ts": -1.0}})
    with pytest.raises(MasterError, match="ElasticJointRobot: no variable named 'nope'"):
        default_system().run(0.01, {"ElasticJointRobot": {"nope": 1.0}})
    with pytest.raises(MasterError,
                       match=r"MotionController: fmi2SetReal\(t_IV\) failed: t_IV\[1\] = 0 refused"):
        default_system().run(0.01, {"MotionController": {"t_IV": [0.0] * 6}})
    with pytest.raises(MasterError, match="output 'Plant.u'"):
        default_system().run(0.01, {}, ["Plant.u"])
    with pytest.raises(MasterError, match="MotionController: fmi2DoStep at t = 0.000000 s failed: .*mult"):
        Master({"MotionController": ROOT / "fmus" / "MotionController.fmu"}, [],
               step=0.0001).run(0.001)
    with pytest.raises(MasterError, match="unit rad vs V"):
        comps = {"ElasticJointRobot": ROOT / "fmus" / "ElasticJointRobot.fmu",
                 "MotionController": ROOT / "fmus" / "MotionController.fmu"}
        Master(comps, [Connection("ElasticJointRobot", "theta_M", "ElasticJointRobot", "u")]).run(0.01)
    with pytest.raises(ValueError, match="not a whole number of steps"):
        default_system().run(0.0001)


def test_csv_is_complete_or_absent(tmp_path) -> None:
    r = default_system().run(0.01, {}, ["ElasticJointRobot.p_tip"])
    path = write_csv(r, tmp_path / "r.csv")
    back = np.genfromtxt(path, delimiter=",", names=True)
    assert len(back) == len(r) and np.array_equal(back["time"], r["time"])
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.slow
def test_cli_simulate(tmp_path) -> None:
    out = tmp_path / "sim.csv"
    p = subprocess.run([sys.executable, "-m", "ejcosim", "simulate", "--stop-time", "0.05", "--set",
                        "MotionController.enable_TVFB=false", "--output", "ElasticJointRobot.p_tip",
                        "--csv", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert out.is_file() and len(out.read_text().splitlines()) == 202
    py = tmp_path / "sim_python.csv"
    p = subprocess.run([sys.executable, "-m", "ejcosim", "simulate", "--stop-time", "0.05", "--set",
                        "MotionController.enable_TVFB=false", "--output", "ElasticJointRobot.p_tip",
                        "--csv", str(py), "--loop", "python"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert py.read_text() == out.read_text()  # the Python loop, bit for bit the compiled one
    p = subprocess.run([sys.executable, "-m", "ejcosim", "simulate", "--stop-time", "0.05", "--set",
                        "MotionController.k_PV=abc", "--csv", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode != 0 and "not a number" in p.stderr


def test_observer_tracks_link_velocity(ptp, timing) -> None:
    e = metrics.observer_error(ptp["FF + TVFB"], timing)
    print(f"\nobserver: {100 * e['move_rel']:.3f} % of RMS link velocity during the moves, "
          f"{e['dwell_rms']:.2e} rad/s RMS in the dwells")
    assert e["move_rel"] <= 0.01


def test_tvfb_reduces_residual_vibration(ptp) -> None:
    on, off = ptp["FF + TVFB"].metrics, ptp["FF only"].metrics
    print(f"\nresidual RMS: {on['rms_um_1']:.1f} um with TVFB, {off['rms_um_1']:.1f} um without "
          f"({metrics.db(on['rms_um_1'], off['rms_um_1']):+.1f} dB)")
    assert on["rms_um_1"] < off["rms_um_1"] and on["rms_um_2"] < off["rms_um_2"]


def test_tvfb_halves_settling_without_friction() -> None:
    runs = {}
    for label, tvfb in (("on", True), ("off", False)):
        p = ex.switches(tvfb=tvfb, friction=False)
        p[ex.TG] = {"T_dwell": 2.0}
        timing = ex.ptp_timing(p)
        run = ex.run_closed_loop(timing.t_start + timing.T_move + timing.T_dwell, p, label)
        runs[label] = metrics.residual_vibration(run, timing)["settle_s_1"]
    print(f"\nsettling to +-10 um without friction: {runs['on']:.3f} s with TVFB, "
          f"{runs['off']:.3f} s without")
    assert runs["on"] <= 0.5 * runs["off"]


def test_feedforward_cuts_ptp_tip_error(ptp) -> None:
    with_ff, without = ptp["FF + TVFB"].metrics, ptp["TVFB only"].metrics
    print(f"\nPTP tip error max: {with_ff['max_mm']:.2f} mm with FF, {without['max_mm']:.2f} mm without")
    assert without["max_mm"] >= 5 * with_ff["max_mm"]
    assert ptp["neither"].metrics["max_mm"] >= 5 * ptp["FF only"].metrics["max_mm"]


@pytest.mark.slow
def test_feedforward_cuts_cp_tracking_error() -> None:
    """CP: the feedforward removes the servo lag (distance to the reference point, ≥ 5×); the
    distance to the path is set by the gravity sag and the gear deflection under acceleration,
    which a rigid-joint feedforward cannot remove (see the experiments' summary)."""
    q0 = postures.initial_posture({"mode": 2})
    m = {}
    for label, ff in (("ff", True), ("no", False)):
        p = ex.switches(tvfb=True, ff=ff, q_start=q0)
        p[ex.TG] = {"mode": 2}
        m[label] = metrics.cp_metrics(ex.run_closed_loop(2.4, p, label))
    print(f"\nCP: point error max {m['ff']['point_max_mm']:.2f} mm with FF, {m['no']['point_max_mm']:.2f} "
          f"without; path distance {m['ff']['max_mm']:.2f} / {m['no']['max_mm']:.2f} mm")
    assert m["no"]["point_max_mm"] >= 5 * m["ff"]["point_max_mm"]
    assert m["no"]["point_rms_mm"] >= 5 * m["ff"]["point_rms_mm"]


def test_command_follows_rigid_feedforward(ptp, timing) -> None:
    r = ptp["FF + TVFB"].result
    t = r["time"]
    move = np.zeros_like(t, dtype=bool)
    for a, b in timing.move_windows(2):
        move |= (t >= a) & (t <= b)
    u, f2 = ex.column(r, "MotionController.u")[move], ex.column(r, "MotionController.tau_FF2")[move]
    share = np.sqrt(np.mean((u - f2) ** 2)) / np.sqrt(np.mean(u**2))
    print(f"\nRMS(u - tau_FF2) / RMS(u) = {share:.3f} during the moves")
    assert share <= 0.15


def test_linearised_loop_tvfb_damping_and_margin() -> None:
    plant = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")
    q = np.radians([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])
    m0, m1 = track_mode(plant, plant, q, Gains())
    gm = tvfb_gain_margin(plant, plant, q, Gains())
    print(f"\ndominant link mode {m0.freq:.2f} Hz zeta {m0.zeta:.3f} -> {m1.freq:.2f} Hz zeta {m1.zeta:.3f} "
          f"with TVFB ({m1.zeta / m0.zeta:.2f}x); TVFB gain margin {gm:.2f}")
    assert m1.zeta >= 1.8 * m0.zeta
    assert 1.0 < gm < 10.0


def test_linearisation_predicts_the_fmus_response() -> None:
    """Two independent routes agree: the linearised sampled loop (closed_loop.py, the package's
    model) and the three FMUs under the master, on a small motor-reference ramp of joint 2
    (feedforward off so the servo alone sees it, Coulomb friction off so the loop is smooth)."""
    from ejcosim.model.closed_loop import XP, closed_loop_matrices

    plant = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")
    q = np.radians([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])
    p = ex.switches(tvfb=True, ff=False, friction=False)
    p[ex.TG] = {"mode": 3, "step_joint": 2, "step_velocity": 0.5, "step_time": 0.01, "step_duration": 0.1}
    n = 1600
    r = default_system().run(n * H, p, ["ElasticJointRobot.theta_M", "MotionController.theta_MR"])
    th_m = ex.column(r, "ElasticJointRobot.theta_M")
    th_mr = ex.column(r, "MotionController.theta_MR")  # row k+1: the reference of the sample at t_k
    a, b = closed_loop_matrices(plant, plant, q, Gains())
    z = np.zeros(a.shape[0])
    lin = np.zeros((n + 1, 6))
    for k in range(n):
        z = a @ z + b @ (th_mr[k + 1] - th_mr[0])
        lin[k + 1] = z[XP][0:6]
    fmu = th_m - th_m[0]
    err = np.max(np.abs(fmu[:, 1] - lin[:, 1]))
    span = np.max(np.abs(fmu[:, 1]))
    print(f"\nlinearised loop vs FMUs, joint-2 motor angle: max difference {err:.2e} rad of {span:.3f} rad")
    assert span > 0.04
    assert err <= 1e-3 * span
