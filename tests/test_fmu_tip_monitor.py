"""The tip as the paper measured it: the plant's accelerometer (specific force in its own frame,
seeded counter-based noise, low-pass, ADC) and the TipMonitor FMU's complementary filter, checked
against an offline numpy/scipy implementation of the same filter, the sensor's data-sheet noise
against the noise it produces, and the three-FMU loop against the monitored one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import fmu_path
from ejcosim.experiments import runs as ex
from ejcosim.experiments import tip as tmm
from ejcosim.formats.results import column
from ejcosim.master.fmu import FMU
from ejcosim.model import symbolic
from ejcosim.system.paper import default_system

EJR, TM = "ElasticJointRobot", "TipMonitor"
H = 0.00025
#: The ideal sensor: no noise, bias, scale error, quantisation (its low-pass stays: it is inverted).
IDEAL = {"acc_noise_psd": 0.0, "acc_bias": [0.0] * 3, "acc_scale_error": [0.0] * 3, "acc_lsb": 0.0}
OUTS = list(tmm.MONITOR_OUTPUTS) + [f"{EJR}.theta_M", f"{EJR}.theta_L", f"{EJR}.p_tip", f"{EJR}.p_motor_tip"]


def _ptp(plant: dict | None = None, monitor: dict | None = None, stop: float = 2.1) -> np.ndarray:
    p = ex.switches()
    p[EJR].update(plant or {})
    if monitor:
        p[TM] = dict(monitor)
    return default_system(monitor=True).run(stop, p, OUTS)


@pytest.mark.parametrize("plant, monitor", [(IDEAL, {}),
                                            ({}, {"filter_order": 2, "f_c": 1.0, "deflection_every": 7}),
                                            (IDEAL, {"deflection_model": 0})],
                         ids=["ideal sensor, order 3", "default sensor, order 2", "no deflection model"])
def test_fmu_equals_the_offline_filter(plant: dict, monitor: dict) -> None:
    """Over the PTP move the FMU's estimate equals the offline numpy/scipy filter on the same
    recorded encoder and accelerometer signals to <= 1e-9 m (measured: ~1e-14 m)."""
    r = _ptp(plant, monitor)
    s = tmm.FilterSettings.from_fmu(monitor)
    off = tmm.offline_filter(column(r, f"{EJR}.theta_M"), column(r, f"{EJR}.acc"), H, s)
    for name, tol in (("p_tip_est", 1e-9), ("p_acc_est", 1e-9), ("p_motor_tip", 1e-9), ("v_tip_est", 1e-9),
                      ("acc_bias_est", 1e-9)):
        d = np.abs(off[name] - column(r, f"{TM}.{name}")).max()
        print(f"{name}: max |FMU - offline| = {d:.3g}")
        assert d <= tol, name


def _moves_and_dwells() -> tuple[list[tuple[float, float]], list[tuple[float, float]], float]:
    """The PTP run's two moves and dwells (s) and its end (s)."""
    timing = ex.ptp_timing(ex.switches())
    moves = timing.move_windows(2)
    stop = timing.t_start + 2 * (timing.T_move + timing.T_dwell)
    return moves, [(b, b + timing.T_dwell) for _, b in moves], stop


@pytest.mark.slow
def test_move_error_is_the_sensors_own() -> None:
    """The deflection model (the link dynamics driven by the encoders) leaves the filter's own move
    error below 1 µm (ideal sensor; both high-passed at 3 Hz, the static sag out); with the default
    sensor the error is within the bound its error budget implies (0.1 % scale error and noise,
    docs/tip_monitor.md) or 10 µm, and the residual after each move stays within 5 % of the true one,
    with and without TVFB; without the model the error is ~250 µm. The bound's scale term agrees with
    the filter's response to the scale error alone within 5 %."""
    moves, dwells, stop = _moves_and_dwells()
    plant, mon = ex.defaults(EJR), ex.defaults(TM)
    scale = max(abs(plant[f"acc_scale_error[{i}]"]) for i in (1, 2, 3))
    noise = tmm.noise_bound_um(plant["acc_noise_psd"], mon["f_c"], mon["filter_order"], H,
                               bandwidth=plant["acc_bandwidth"])
    ideal = _ptp(IDEAL, stop=stop)
    own = tmm.move_error(ideal, moves)["rms_um"]
    scale_um = tmm.scale_error_bound_um(ideal, moves, scale)
    bound = tmm.move_error_bound_um(scale_um, noise)
    s = tmm.FilterSettings.from_fmu()
    th, acc = column(ideal, f"{EJR}.theta_M"), column(ideal, f"{EJR}.acc")
    base, scaled = (tmm.offline_filter(th, a, H, s)["p_acc_est"] for a in (acc, acc * (1 + scale)))
    alone = tmm._move_error(ideal["time"], scaled, base, moves, tmm.RESIDUAL_HP)["rms_um"]
    print(f"ideal sensor {own:.2f} um; bound: scale {scale_um:.2f} um (the filter's response to it alone "
          f"{alone:.2f} um), noise {noise:.2f} um, together {bound:.2f} um")
    assert own < 1.0
    assert abs(scale_um / alone - 1) < 0.05
    for tvfb in (True, False):
        p = ex.switches(tvfb=tvfb)
        r = default_system(monitor=True).run(stop, p, OUTS)
        err = tmm.move_error(r, moves)["rms_um"]
        ratios = [x["ratio"] for x in tmm.residual_pair(r, dwells)]
        without = tmm.move_error_without_deflection_model(r, moves)
        print(f"TVFB {tvfb}: move error {err:.2f} um RMS (bound {bound:.2f} um; without the model "
              f"{without:.0f} um), residual est/true {ratios}")
        assert all(abs(x - 1) < 0.05 for x in ratios), ratios
        assert err <= max(10.0, bound), (err, bound)
        assert without > 200


def test_virtual_motor_tip_is_the_forward_kinematics_of_the_encoders() -> None:
    """With the deflection model the monitor evaluates the motor posture's forward kinematics at every
    other sample, linear in between: its virtual motor tip stays within 10 µm of the plant's exact
    one through the PTP moves (measured: 5 µm at most, 1.6 µm RMS)."""
    r = _ptp(IDEAL)
    d = np.linalg.norm(column(r, f"{TM}.p_motor_tip") - column(r, f"{EJR}.p_motor_tip"), axis=1)[2:]
    print(f"virtual motor tip: max {d.max() * 1e6:.2f} um, RMS {np.sqrt(np.mean(d**2)) * 1e6:.2f} um")
    assert d.max() < 10e-6


def test_ideal_sensor_with_link_kinematics_tracks_the_true_point() -> None:
    """The filter itself: fed the link angles instead of the encoders (what no real monitor has),
    the ideal sensor's estimate follows the true sensor point to < 2 µm through the whole PTP move
    (what remains is the encoders' unseen deflection, docs/tip_monitor.md)."""
    r = _ptp(IDEAL)
    s = dataclasses.replace(tmm.FilterSettings.from_fmu(), deflection_model=False)  # link angles: none
    link_as_motor = column(r, f"{EJR}.theta_L") / np.asarray(s.n_G)
    off = tmm.offline_filter(link_as_motor, column(r, f"{EJR}.acc"), H, s)
    err = off["p_acc_est"] - column(r, f"{EJR}.p_acc")
    assert np.abs(err).max() < 2e-6, np.abs(err).max()


def test_accelerometer_measures_specific_force_in_its_frame_at_rest() -> None:
    """At rest the signal is (1 + scale error) R_sᵀ (0, 0, g) + bias, R_s the sensor orientation on
    the sagged link 6 (acc_rpy turns it), quantised to acc_lsb and clipped to acc_range."""
    rpy = [0.3, -0.2, 0.5]
    bias, scale, lsb = [0.1, -0.2, 0.3], [0.01, -0.02, 0.005], 1e-3
    with FMU(fmu_path(EJR)) as f:
        f.initialize(acc_rpy=rpy, acc_bias=bias, acc_scale_error=scale, acc_lsb=lsb, acc_noise_psd=0.0)
        acc, th_l = np.asarray(f.get("acc")), np.asarray(f.get("theta_L"))
        f.reset()
        f.initialize(acc_rpy=rpy, acc_range=5.0, acc_noise_psd=0.0, acc_lsb=0.0)
        clipped = np.asarray(f.get("acc"))
    _, r6 = symbolic.functions()["frame6"](th_l)
    from scipy.spatial.transform import Rotation

    rs = np.asarray(r6) @ Rotation.from_euler("xyz", rpy).as_matrix()
    expected = (1 + np.asarray(scale)) * (rs.T @ [0.0, 0.0, 9.81]) + bias
    assert np.abs(acc - expected).max() <= lsb / 2 + 1e-12
    assert np.allclose(acc / lsb, np.round(acc / lsb), atol=1e-9)  # on the ADC grid
    assert np.abs(clipped).max() == 5.0  # |g| = 9.81 over three axes: one at least beyond 5 m/s²


def test_noise_is_seeded_stateless_and_of_the_data_sheet_density() -> None:
    """Seeded noise: the same seed gives the same samples, another seed others; density 0 gives
    none; a state restored mid-run continues the same samples (counter-based, no generator state);
    its RMS after the low-pass is the density's, sqrt(S / (2 h)) sqrt(α / (2 − α)), within 3 %."""
    def record(**values: object) -> np.ndarray:
        with FMU(fmu_path(EJR)) as f:
            f.initialize(brake=[True] * 6, acc_lsb=0.0, **values)
            out = []
            for _ in range(4000):
                f.step(H)
                out.append(np.asarray(f.get("acc")))
            return np.asarray(out)

    a, b, c, quiet = record(), record(), record(acc_seed=2), record(acc_noise_psd=0.0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.ptp(quiet, axis=0).max() < 1e-9  # braked, at rest: no noise (its RMS is 1e-2 m/s²)
    psd = ex.defaults(EJR)["acc_noise_psd"]
    alpha = -np.expm1(-2 * np.pi * 1000.0 * H)
    expected = np.sqrt(psd / (2 * H)) * np.sqrt(alpha / (2 - alpha))
    measured = (a - quiet)[200:].std(axis=0)
    print(f"noise RMS {measured} m/s², expected {expected:.4g}")
    assert np.all(np.abs(measured / expected - 1) < 0.03)
    with FMU(fmu_path(EJR)) as f:
        f.initialize(brake=[True] * 6, acc_lsb=0.0)
        f.step(H, 1000)
        state = f.get_state()
        f.step(H, 10)
        first = np.asarray(f.get("acc"))
        f.set_state(state)
        f.step(H, 10)
        assert np.array_equal(np.asarray(f.get("acc")), first) and np.array_equal(first, a[1009])


def test_the_monitor_changes_nothing_of_the_closed_loop() -> None:
    """The three-FMU loop and the monitored loop: every signal of the three FMUs bit-identical."""
    names = [f"{EJR}.theta_M", f"{EJR}.p_tip", f"{EJR}.omega_L", f"{EJR}.acc", "MotionController.u"]
    p = ex.switches()
    three = default_system().run(1.0, p, names)
    four = default_system(monitor=True).run(1.0, p, names)
    for n in three.dtype.names:
        assert np.array_equal(three[n], four[n]), n


def test_rest_noise_matches_the_bound_the_data_sheet_implies() -> None:
    """At rest, the high-passed estimate's RMS (the noise floor) agrees with the bound derived from
    the sensor's noise density and the filter (tip_measurement.noise_bound_um) within 25 % (a
    2.5 s record), and the arm itself does not move at that level."""
    z = ex.tip_noise_floor(duration=3.0)
    print(z)
    assert abs(z["hp_um"] / z["bound_um"] - 1) < 0.25
    assert z["true_hp_um"] < 0.1 * z["hp_um"]
    assert z["resolvable_um"] == pytest.approx(max(z["hp_um"], z["bound_um"]) / np.sqrt(1.05**2 - 1))


def test_filter_settings_follow_the_fmu() -> None:
    """The offline filter's settings are the FMU's start values (one source: the variable table)."""
    s = tmm.FilterSettings.from_fmu()
    d = ex.defaults(TM)
    assert s.f_c == d["f_c"] and s.filter_order == d["filter_order"] and s.acc_mount[2] == d["acc_mount[3]"]
    assert s.acc_mount == tuple(ex.defaults(EJR)[f"acc_mount[{i}]"] for i in (1, 2, 3))
    assert dataclasses.replace(s, f_c=2.0).f_c == 2.0


def test_cli_simulate_with_the_monitor(tmp_path, capsys: pytest.CaptureFixture) -> None:
    """`simulate --monitor` records the measured tip; without it, asking for it is one error line."""
    from ejcosim.cli.main import main as cli_main

    csv = tmp_path / "run.csv"
    assert cli_main(["simulate", "--monitor", "--stop-time", "0.05", "--output", f"{TM}.p_tip_est",
                     "--csv", str(csv)]) == 0
    header = csv.read_text().splitlines()[0].split(",")
    assert header == ["time"] + [f"{TM}.p_tip_est[{i}]" for i in (1, 2, 3)]
    capsys.readouterr()
    three = ["simulate", "--stop-time", "0.05", "--output", f"{TM}.p_tip_est", "--csv", str(csv)]
    assert cli_main(three) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and TM in err[0]


def test_monitor_does_not_depend_on_when_the_master_sets_its_inputs() -> None:
    """The filter starts at its first step: inputs set in initialization mode or only before the
    first step (as some masters do) give bit-identical outputs; a restored state continues them."""
    r = _ptp(stop=0.5)
    th, acc = column(r, f"{EJR}.theta_M"), column(r, f"{EJR}.acc")
    names = ("p_tip_est", "v_tip_est", "p_motor_tip", "p_acc_est", "acc_bias_est")

    def run(early: bool) -> np.ndarray:
        with FMU(fmu_path(TM)) as f:
            f.setup_experiment(0.0)
            f.enter_initialization_mode()
            if early:
                f.set(theta_M=th[0], acc=acc[0])
            f.exit_initialization_mode()
            out = []
            for k in range(len(th) - 1):
                f.set(theta_M=th[k], acc=acc[k])
                f.step(H)
                out.append(np.concatenate([f.get(n) for n in names]))
                if k == 1000:
                    state = f.get_state()
                    tail = out[-1]
            f.set_state(state)
            f.set(theta_M=th[1001], acc=acc[1001])
            f.step(H)
            assert np.array_equal(np.concatenate([f.get(n) for n in names]), out[1001]) and tail is out[1000]
            return np.asarray(out)

    early, late = run(True), run(False)
    assert np.array_equal(early, late)
    assert np.array_equal(early[:, :3], column(r, f"{TM}.p_tip_est")[1:])  # as in the master's run
