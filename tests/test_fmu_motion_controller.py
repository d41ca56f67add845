"""The MotionController FMU (SPEC section 4): steady start with the real plant, sampling and step
timing, the servo (6), feedforward (12) and TVFB (11) as predicted term by term, the switches,
the joint-5 filter, the observer (8)-(10) against the plant's true link velocity, refusals."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REFERENCE, fmu_path
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.paramsets import load_paper_tables, table3
from ejcosim.model.pinocchio_reference import PinocchioArm
from loop_helpers import (
    REF_NAMES,
    closed_loop,
    constant_reference,
    move_reference,
    rigid_feedforward,
    start_loop,
)

TS = 0.00025
NJ = 6
Q_A = np.radians([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])  # PTP start posture
#: the move of the observer / feedforward tests: 5 deg on joints 1 and 2 in 0.3 s, from t = 0.05 s
MOVE = dict(dq=np.radians([5.0, 5.0, 0, 0, 0, 0]), T=0.3, t0=0.05)
N_MOVE = 3200  # 0.8 s: 50 ms rest, 0.3 s move, 0.45 s dwell


@pytest.fixture
def ctrl_path():
    """The MotionController FMU."""
    return fmu_path("MotionController")


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def model_parameters(f: FMU) -> dict[str, np.ndarray]:
    """The controller's model parameters, read back from the FMU."""
    p = {n: f.get(n) for n in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e", "k_PP", "k_FV",
                               "t_IV", "k_PV", "k_TV")}
    p["pi"] = np.array([f.get(n) for n in ALL_BASE_NAMES])
    return p


def set_refs(f: FMU, r: np.ndarray) -> None:
    """Sets the five reference inputs from a (5, 6) array."""
    f.set({nm: r[j] for j, nm in enumerate(REF_NAMES)})


def run_open(path, values: dict, n: int, ref, theta_M) -> dict[str, np.ndarray]:
    """The controller alone (no plant): n samples with the reference ref(t) and the prescribed
    measured motor angles theta_M(t); initialised from the inputs at t = 0. Returns outputs (n, 6)."""
    names = ("u", "u_raw", "u_servo", "tau_FF", "tau_FF1", "tau_FF2", "tau_TVFB", "omega_L_hat",
             "omega_M_hat", "theta_L_hat", "theta_MR", "omega_MR", "omega_M_meas", "tau_obs")
    out = {nm: np.zeros((n, NJ)) for nm in names}
    with FMU(path) as f:
        f.set(values)
        f.slave.setupExperiment(startTime=0.0)
        f.slave.enterInitializationMode()
        set_refs(f, ref(0.0))
        f.set(theta_M=theta_M(0.0))
        f.slave.exitInitializationMode()
        for k in range(n):
            set_refs(f, ref(k * TS))
            f.set(theta_M=theta_M(k * TS))
            f.step(TS)
            for nm in names:
                out[nm][k] = f.get(nm)
    return out


def sagged_links(q0: np.ndarray) -> np.ndarray:
    """The plant's sagged link angles at rest with the motors at q0 / n_G (rad)."""
    with FMU(fmu_path("ElasticJointRobot")) as p:
        p.initialize(q0=q0)
        return p.get("theta_L")


# ------------------------------------------------------------------------------ steady start


@pytest.mark.parametrize("plant_values,ctrl_values", [
    ({}, {}),
    ({}, {"enable_FF": False}),
    ({"f_M": [0.0] * NJ}, {"f_M": [0.0] * NJ}),  # no friction to hide a torque imbalance behind
    ({"f_M": [0.0] * NJ}, {"f_M": [0.0] * NJ, "enable_FF": False}),
    ({}, {"observer_gravity": False}),
], ids=["default", "FF_off", "frictionless", "frictionless_FF_off", "observer_without_gL"])
def test_steady_start_closed_loop_stays_at_rest(plant_path, ctrl_path, plant_values, ctrl_values) -> None:
    """Plant + controller started at rest with a constant reference: nothing moves (1 s)."""
    ref = constant_reference(Q_A)
    with FMU(plant_path) as p, FMU(ctrl_path) as c:
        start_loop(p, c, ref, plant_values, ctrl_values)
        hold = p.get("n_G") * p.get("tau_G") / p.get("e")  # current that holds the sagged links
        th_M0, th_L0 = p.get("theta_M"), p.get("theta_L")
        # the command is available right after initialisation and holds the links exactly
        assert np.allclose(c.get("u"), hold, rtol=1e-9, atol=1e-12)
        if ctrl_values.get("observer_gravity", True):
            assert np.allclose(c.get("theta_L_hat"), th_L0, rtol=0, atol=1e-12)
        log = closed_loop(p, c, ref, 4000, TS, plant_out=("theta_M", "theta_L"),
                          ctrl_out=("u", "u_servo", "tau_FF2", "omega_L_hat"))
        drift = np.max(np.abs(log["theta_M"] - th_M0))
        assert drift <= 1e-9, drift
        assert np.max(np.abs(log["theta_L"] - th_L0)) <= 1e-9
        assert np.max(np.abs(log["omega_L_hat"])) <= 1e-9
        if ctrl_values.get("enable_FF", True):  # tau_FF2 holds gravity at the reference
            arm = PinocchioArm(np.array([c.get(n) for n in ALL_BASE_NAMES]))
            ff_g = c.get("n_G") * arm.gravity(Q_A) / c.get("e")
            assert np.allclose(log["tau_FF2"][0], ff_g, rtol=1e-9, atol=1e-12)
            # the integrator holds only the sag's small difference g_L(theta_L) - g_L(q_ref)
            assert np.max(np.abs(log["u_servo"][0])) < 1e-3
        else:  # the velocity integrator holds gravity
            assert np.allclose(log["u_servo"][0], hold, rtol=1e-9, atol=1e-12)


def test_observer_gravity_switch_sets_the_observer_equilibrium(ctrl_path) -> None:
    """observer_gravity: the observer starts sagged (with g_L in eq. 9) or straight (printed (9))."""
    th_M = Q_A / np.asarray(model_parameters_default()["n_G"])
    for flag, expected in ((True, sagged_links(Q_A)), (False, Q_A)):
        with FMU(ctrl_path) as c:
            c.initialize(observer_gravity=flag, theta_M=th_M)
            assert np.allclose(c.get("theta_L_hat"), expected, rtol=0, atol=1e-12), flag


def model_parameters_default() -> dict[str, np.ndarray]:
    with FMU(fmu_path("MotionController")) as c:
        c.initialize()
        return model_parameters(c)


# ------------------------------------------------------------------------------ timing


def test_preview_at_initialisation_equals_the_first_sample(ctrl_path) -> None:
    """fmi2ExitInitializationMode publishes the command for t0; the first step computes it again
    from the same inputs (bit-identical), without having advanced the state twice."""
    outs = ("u", "u_servo", "tau_FF", "tau_TVFB", "omega_L_hat", "tau_obs")
    r = move_reference(Q_A, **MOVE)(0.1)  # mid-move reference, motors still at q_A
    with FMU(ctrl_path) as a, FMU(ctrl_path) as b:
        for f in (a, b):
            f.slave.setupExperiment(startTime=0.0)
            f.slave.enterInitializationMode()
            set_refs(f, r)
            f.slave.exitInitializationMode()
        preview = {nm: a.get(nm) for nm in outs}
        assert np.max(np.abs(preview["u"])) > 1.0  # a real command, not zeros
        a.step(TS)
        b.step(TS)
        for nm in outs:
            assert np.array_equal(a.get(nm), preview[nm]), nm
        a.step(TS)
        b.step(TS)
        assert np.array_equal(a.get("u"), b.get("u"))


def test_step_must_be_a_whole_multiple_of_Ts(ctrl_path) -> None:
    """h = k Ts runs k samples with the inputs held; any other h is an error with a message."""
    ref = move_reference(Q_A, **MOVE)
    with FMU(ctrl_path) as a, FMU(ctrl_path) as b:
        a.initialize()
        b.initialize()
        for f in (a, b):
            set_refs(f, ref(0.1))
        a.step(3 * TS)
        b.step(TS, 3)
        for nm in ("u", "omega_L_hat", "tau_obs"):
            assert np.array_equal(a.get(nm), b.get(nm)), nm
        for bad in (1.5 * TS, 0.4 * TS):
            with FMU(ctrl_path) as c:
                c.initialize()
                with pytest.raises(FMUError, match=r"is not a whole multiple of the control interval Ts"):
                    c.step(bad)


def test_ts_parameter_sets_the_sampling(ctrl_path) -> None:
    """With Ts = 0.5 ms a 0.5 ms step is one sample; 0.25 ms is refused."""
    with FMU(ctrl_path) as c:
        c.initialize(Ts=0.0005)
        c.step(0.0005, 4)
        with pytest.raises(FMUError, match="Ts = 0.0005"):
            c.step(0.00025)


# ------------------------------------------------------------------------------ control law, term by term


def _open_loop_case():
    """A reference in motion and lagging measured motor angles (controller alone)."""
    ref = move_reference(Q_A, np.radians([5.0, 5.0, 3.0, 4.0, 6.0, 8.0]), 0.1, 0.005)
    n_G = np.asarray(model_parameters_default()["n_G"])

    def theta_M(t: float) -> np.ndarray:
        return ref(t - 0.003)[0] / n_G + 0.01 * np.sin(2 * np.pi * 20 * t + np.arange(NJ))

    return ref, theta_M, n_G


def test_servo_and_feedforward_terms_as_predicted(ctrl_path) -> None:
    """u_servo (6), tau_FF1 and tau_FF2 (12), the sum and the joint-5 filter, recomputed in Python
    (eq. 6 and the trapezoidal FF integral re-implemented, tau_FF2 by pinocchio)."""
    ref, theta_M, n_G = _open_loop_case()
    n = 300
    y = run_open(ctrl_path, {"enable_TVFB": False}, n, ref, theta_M)
    p = model_parameters_default()
    arm = PinocchioArm(p["pi"])
    # steady-start integrator: holds the sagged links minus what tau_FF2 holds at q_ref(0)
    q0 = n_G * theta_M(0.0)
    th_L = sagged_links(q0)
    hold = n_G * p["k_G"] * (q0 - th_L) / p["e"]
    k_I = p["k_PV"] / p["t_IV"]
    I_v = (hold - n_G * arm.gravity(ref(0.0)[0]) / p["e"]) / k_I
    I_ff = np.zeros(NJ)
    th_prev = theta_M(0.0)
    w_MR_prev = np.zeros(NJ)
    a = np.exp(-2 * np.pi * 100.0 * TS)
    lpf = hold[4]
    for k in range(n):
        t = k * TS
        r = ref(t)
        th = theta_M(t)
        w = np.zeros(NJ) if k == 0 else (th - th_prev) / TS
        th_MR, w_MR = r[0] / n_G, r[1] / n_G
        v_MR = p["k_PP"] * (th_MR - th)
        I_v = I_v + TS * (v_MR - w)
        u_servo = p["k_PV"] * (p["k_FV"] * v_MR + I_v / p["t_IV"] - w)
        if k > 0:
            I_ff = I_ff + 0.5 * TS * (w_MR + w_MR_prev)
        ff1 = p["k_PV"] * (w_MR + I_ff / p["t_IV"])
        ff2 = rigid_feedforward(arm, p, r[0], r[1], r[2])
        u = u_servo + ff1 + ff2
        lpf = a * lpf + (1 - a) * u[4]
        scale = 1e-9 * (1 + np.abs(u_servo))
        assert np.all(np.abs(y["u_servo"][k] - u_servo) <= scale), (k, y["u_servo"][k] - u_servo)
        assert np.allclose(y["tau_FF1"][k], ff1, rtol=1e-9, atol=1e-9), k
        assert np.allclose(y["tau_FF2"][k], ff2, rtol=1e-9, atol=1e-9), k
        assert np.allclose(y["omega_M_meas"][k], w, rtol=1e-9, atol=1e-9), k
        assert np.allclose(y["u_raw"][k], u, rtol=1e-9, atol=1e-8), k
        assert abs(y["u"][k][4] - lpf) <= 1e-8, k
        th_prev, w_MR_prev = th, w_MR
    # the sum of the parts, and joints 1-4, 6 unfiltered
    assert np.allclose(y["u_raw"], y["u_servo"] + y["tau_TVFB"] + y["tau_FF"], rtol=0, atol=1e-10)
    assert np.allclose(y["tau_FF"], y["tau_FF1"] + y["tau_FF2"], rtol=0, atol=1e-12)
    assert np.array_equal(y["u"][:, [0, 1, 2, 3, 5]], y["u_raw"][:, [0, 1, 2, 3, 5]])
    assert np.all(y["tau_TVFB"] == 0)


def test_tau_FF2_equals_the_rigid_joint_inverse_dynamics_of_pinocchio(ctrl_path) -> None:
    """tau_FF2 = E^-1 {N_G [M(q) qdd + c_L + g_L + D qd] + f_M sgn(th'_MR)} at random states."""
    rng = np.random.default_rng(7)
    with FMU(ctrl_path) as c:
        c.initialize()
        p = model_parameters(c)
        arm = PinocchioArm(p["pi"])
        for _ in range(6):
            q = Q_A + rng.uniform(-1.0, 1.0, NJ)
            qd = rng.uniform(-1.0, 1.0, NJ)
            qdd = rng.uniform(-5.0, 5.0, NJ)
            c.set(q_ref=q, qd_ref=qd, qdd_ref=qdd)
            c.step(TS)
            ref = rigid_feedforward(arm, p, q, qd, qdd)
            assert np.allclose(c.get("tau_FF2"), ref, rtol=1e-10, atol=1e-12)
        # the motor terms matter: without them the comparison fails
        bare = (p["n_G"] * arm.rnea(q, qd, qdd) + p["f_M"] * np.sign(qd)) / p["e"]
        assert not np.allclose(c.get("tau_FF2"), bare, rtol=1e-3)


@pytest.mark.parametrize("switch", ["enable_FF", "enable_FF1", "enable_FF2", "enable_TVFB"])
def test_switches_change_u_as_predicted(ctrl_path, switch: str) -> None:
    """Each Boolean removes exactly its term from u (same inputs, controller alone)."""
    ref, theta_M, n_G = _open_loop_case()
    n = 200
    base = {} if switch == "enable_TVFB" else {"enable_TVFB": False}
    on = run_open(ctrl_path, base, n, ref, theta_M)
    off = run_open(ctrl_path, {**base, switch: False}, n, ref, theta_M)
    j = [0, 1, 2, 3, 5]  # unfiltered joints (joint 5 is low-pass filtered: checked elsewhere)
    p = model_parameters_default()
    hold_ff = n_G * PinocchioArm(p["pi"]).gravity(ref(0.0)[0]) / p["e"]
    if switch == "enable_FF":
        assert np.all(off["tau_FF"] == 0) and np.all(off["tau_FF1"] == 0) and np.all(off["tau_FF2"] == 0)
        # without the feedforward the integrator holds the initial gravity term instead
        predicted = on["u_raw"] - on["tau_FF"] + hold_ff
    elif switch == "enable_FF1":
        assert np.all(off["tau_FF1"] == 0)
        assert np.array_equal(off["tau_FF"], off["tau_FF2"])
        predicted = on["u_raw"] - on["tau_FF1"]
    elif switch == "enable_FF2":
        assert np.all(off["tau_FF2"] == 0)
        predicted = on["u_raw"] - on["tau_FF2"] + hold_ff
    else:
        assert np.all(off["tau_TVFB"] == 0)
        assert np.max(np.abs(on["tau_TVFB"][:, :2])) > 1e-3  # TVFB acts (k_TV1,2 > 0)
        # eq. (11) from the controller's own estimates
        tv = -p["k_TV"] * (on["omega_L_hat"] / n_G - on["omega_M_hat"])
        assert np.allclose(on["tau_TVFB"], tv, rtol=1e-12, atol=1e-15)
        predicted = on["u_raw"] - on["tau_TVFB"]
    assert np.allclose(off["u_raw"], predicted, rtol=0, atol=1e-9)
    assert np.allclose(off["u"][:, j], predicted[:, j], rtol=0, atol=1e-9)


def test_deflection_compensation(plant_path, ctrl_path) -> None:
    """theta_MR = (q_ref + K_G^-1 g_L(q_ref)) / n_G; with the plant started there the loop is
    steady and the links sit at the reference instead of sagging."""
    r = move_reference(Q_A, **MOVE)(0.15)
    with FMU(ctrl_path) as c:
        c.initialize(deflection_compensation=True)
        p = model_parameters(c)
        arm = PinocchioArm(p["pi"])
        set_refs(c, r)
        c.step(TS)
        q, qd = r[0], r[1]
        assert np.allclose(c.get("theta_MR"), (q + arm.gravity(q) / p["k_G"]) / p["n_G"], rtol=1e-12)
        eps = 1e-6  # d/dt g_L(q(t)) = dg/dq qd, by central differences
        dg = (arm.gravity(q + eps * qd) - arm.gravity(q - eps * qd)) / (2 * eps)
        assert np.allclose(c.get("omega_MR"), (qd + dg / p["k_G"]) / p["n_G"], rtol=1e-6, atol=1e-9)
    q0 = Q_A + arm.gravity(Q_A) / p["k_G"]
    ref = constant_reference(Q_A)
    with FMU(plant_path) as pl, FMU(ctrl_path) as c:
        pl.initialize(q0=q0)
        c.set(deflection_compensation=True)
        c.slave.setupExperiment(startTime=0.0)
        c.slave.enterInitializationMode()
        set_refs(c, ref(0.0))
        c.set(theta_M=pl.get("theta_M"))
        c.slave.exitInitializationMode()
        log = closed_loop(pl, c, ref, 2000, TS, plant_out=("theta_M", "theta_L"))
        assert np.max(np.abs(log["theta_M"] - log["theta_M"][0])) <= 1e-9
        sag = np.max(np.abs(sagged_links(Q_A) - Q_A))
        assert sag > 1e-3
        assert np.max(np.abs(log["theta_L"][-1] - Q_A)) < 1e-2 * sag


def test_use_omega_M_selects_the_velocity_input(ctrl_path) -> None:
    with FMU(ctrl_path) as c:
        c.initialize()
        th = c.get("theta_M")
        c.set(theta_M=th + 1e-3, omega_M=[0.5] * NJ)
        c.step(TS)
        assert np.all(c.get("omega_M_meas") == 0)  # first sample: no backward difference yet
        c.set(theta_M=th + 2e-3)
        c.step(TS)
        assert np.allclose(c.get("omega_M_meas"), 1e-3 / TS, rtol=1e-6)
    with FMU(ctrl_path) as c:
        c.initialize(use_omega_M=True)
        c.set(omega_M=np.arange(1.0, 7.0))
        c.step(TS)
        assert np.array_equal(c.get("omega_M_meas"), np.arange(1.0, 7.0))


def test_joint5_low_pass_step_response(ctrl_path) -> None:
    """A step of the joint-5 command (via qdd_ref[5] in tau_FF2) comes out as the 100 Hz
    first-order response: held over [t_k, t_k + Ts) is 1 - exp(-(t_k + Ts) / tau), tau = 1/(2 pi 100 Hz)."""
    n0, n = 10, 60
    for fc in (100.0, 0.0):
        with FMU(ctrl_path) as c:
            c.initialize(lpf5_fc=fc)
            u0 = c.get("u")
            raw, u5 = [], []
            for k in range(n):
                if k == n0:
                    c.set(qdd_ref=[0, 0, 0, 0, 100.0, 0])
                c.step(TS)
                raw.append(c.get("u_raw")[4])
                u5.append(c.get("u")[4])
            raw, u5 = np.array(raw), np.array(u5)
            step = raw[n0] - u0[4]
            assert abs(step) > 0.1
            assert np.allclose(raw[:n0], u0[4], rtol=0, atol=1e-12)
            assert np.allclose(raw[n0:], raw[n0], rtol=0, atol=1e-12)  # the raw command is a clean step
            k = np.arange(n - n0)
            if fc == 0.0:
                assert np.array_equal(u5, raw)
                continue
            tau = 1 / (2 * np.pi * fc)
            expected = u0[4] + step * (1 - np.exp(-(k + 1) * TS / tau))
            assert np.allclose(u5[n0:], expected, rtol=0, atol=1e-12 + 1e-12 * abs(step))
            # 63.2 % reached after one time constant (1.59 ms, between samples 5 and 6)
            frac = (u5[n0:] - u0[4]) / step
            assert frac[5] < 1 - np.exp(-1) < frac[6]


def test_saturation_and_observer_sees_the_command_sent(ctrl_path) -> None:
    with FMU(ctrl_path) as c:
        c.initialize(u_max=[10.0, 1.0, 10.0, 10.0, 10.0, 10.0])
        assert c.get("u_raw")[1] < -1.5
        assert c.get("u")[1] == -1.0
        c.step(TS)
        assert c.get("u")[1] == -1.0
        # at rest the observer's PI correction is zero: its input is the saturated command
        assert abs(c.get("tau_obs")[1] - (-1.0)) < 1e-12


@pytest.mark.parametrize("in_observer", [True, False])
def test_observer_input_is_eq10(ctrl_path, in_observer: bool) -> None:
    """tau = K_PV [e + t_IV^-1 int e dt] + u, e = th'_M - om^_M (eq. 10), the integral by
    rectangles from 0 (the steady start's value with observer_gravity); on joint 5 the PI part
    also passes the 100 Hz filter if lpf5_in_observer."""
    ref, theta_M, n_G = _open_loop_case()
    n = 200
    y = run_open(ctrl_path, {"lpf5_in_observer": in_observer}, n, ref, theta_M)
    p = model_parameters_default()
    err = y["omega_M_meas"] - y["omega_M_hat"]
    integral = TS * np.cumsum(err, axis=0)
    corr = p["k_PV"] * (err + integral / p["t_IV"])
    if in_observer:
        a = np.exp(-2 * np.pi * 100.0 * TS)
        state = 0.0
        for k in range(n):
            state = a * state + (1 - a) * corr[k, 4]
            corr[k, 4] = state
    assert np.allclose(y["tau_obs"] - y["u"], corr, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(corr)) > 0.1  # the correction is active in this case


# ------------------------------------------------------------------------------ closed-loop move


@pytest.fixture(scope="module")
def move_runs() -> dict[str, object]:
    """Closed-loop 5 deg move on joints 1-2 with the real plant, observer with the plant's own
    parameters: the default controller (one observer RK4 step per Ts), one with 8 observer
    sub-steps, one whose observer has no Coulomb friction."""
    runs = {}
    ref = move_reference(Q_A, **MOVE)
    for name, values in (("default", {}), ("no_observer_friction", {"observer_friction": 0}),
                         ("substeps_8", {"observer_substeps": 8})):
        with FMU(fmu_path("ElasticJointRobot")) as p, FMU(fmu_path("MotionController")) as c:
            start_loop(p, c, ref, None, values)
            runs[name] = closed_loop(p, c, ref, N_MOVE, TS, plant_out=("theta_M", "omega_L"),
                                     ctrl_out=("u", "tau_FF", "tau_FF2", "omega_L_hat"))
    return runs


def _observer_errors(log) -> tuple[float, float]:
    """Relative RMS error of omega_L_hat against the plant's omega_L one sample earlier, during
    the move and in the dwell after it (joints 1-2)."""
    wL, wh = log["omega_L"][:, :2], log["omega_L_hat"][:, :2]
    t = log.t[1:]
    err = wh[1:] - wL[:-1]
    move = (t >= MOVE["t0"]) & (t <= MOVE["t0"] + MOVE["T"])
    dwell = t > MOVE["t0"] + MOVE["T"]
    return rms(err[move]) / rms(wL[:-1][move]), rms(err[dwell]) / rms(wL[:-1][dwell])


@pytest.mark.slow
def test_observer_tracks_the_plants_link_velocity(move_runs) -> None:
    """SPEC 10: with a perfect model the observer's link velocity is within 1 % RMS during the
    move (measured ≈ 0.17 %); in the dwell the residual ringing is tracked to a few %."""
    move, dwell = _observer_errors(move_runs["default"])
    assert move <= 0.01, move
    assert dwell <= 0.05, dwell


@pytest.mark.slow
def test_observer_friction_model_matters_in_the_dwell(move_runs) -> None:
    """An observer without Coulomb friction mis-estimates the ringing against stuck motors."""
    _, dwell_stick_slip = _observer_errors(move_runs["default"])
    move, dwell_none = _observer_errors(move_runs["no_observer_friction"])
    assert dwell_none > 10 * dwell_stick_slip
    assert move <= 0.05


@pytest.mark.slow
def test_observer_substeps_converged(move_runs) -> None:
    """One RK4 step per Ts is enough for the stick-slip observer: 8 sub-steps change the link
    velocity estimate by < 1e-4 of its RMS (measured ~1e-6)."""
    a = move_runs["default"]["omega_L_hat"][:, :2]
    b = move_runs["substeps_8"]["omega_L_hat"][:, :2]
    assert rms(a - b) < 1e-4 * rms(b)


@pytest.mark.slow
def test_feedforward_carries_the_move(move_runs) -> None:
    """With ideal parameters the rigid-joint feedforward is most of the command (the paper's
    Fig. 9). tau_FF1's integral part is cancelled by the servo's integrator (both are large
    after a move), so the comparison is with tau_FF2: measured RMS(u - tau_FF2)/RMS(u) ≈ 0.067."""
    log = move_runs["default"]
    t = log.t
    move = (t >= MOVE["t0"]) & (t <= MOVE["t0"] + MOVE["T"])
    u, ff2 = log["u"][move][:, :2], log["tau_FF2"][move][:, :2]
    ratio = rms(u - ff2) / rms(u)
    assert ratio < 0.15, ratio
    # the total tau_FF contains tau_FF1 = K_PV [th'_MR + t_IV^-1 int th'_MR dt], hundreds of V
    # after 5 deg, cancelled by the servo's integral: it is not comparable with u
    assert np.max(np.abs(log["tau_FF"][-1][:2])) > 50 * np.max(np.abs(log["u"][-1][:2]))


# ------------------------------------------------------------------------------ refusals


def _paper_set(which: str) -> dict[str, object]:
    t3 = table3(load_paper_tables(REFERENCE / "tv800_params.json"), which)
    values: dict[str, object] = dict(t3.pi)
    for key in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M"):
        values[key] = t3.array(key)
    return values


@pytest.mark.parametrize("name,value,message", [
    ("Ts", 0.0, r"Ts = 0 refused: outside its legal range \[1e-06, 1\] s"),
    ("Ts", -1e-4, r"Ts = -0.0001 refused: outside its legal range"),
    ("t_IV[2]", 0.0, r"t_IV\[2\] = 0 refused: outside its legal range \[1e-05, 1000\] s"),
    ("k_PV[1]", -0.1, r"k_PV\[1\] = -0.10*1? refused: outside its legal range \[0, 10000\]"),
    ("n_G[3]", 0.0, r"n_G\[3\] = 0 refused: outside its legal range \[0.0001, 1\]"),
    ("e[4]", 0.0, r"e\[4\] = 0 refused: outside its legal range \[0.001, 100\]"),
    ("m_M[6]", 0.0, r"m_M\[6\] = 0 refused: outside its legal range \[1e-07, 0.1\]"),
    ("k_G[5]", 0.0, r"k_G\[5\] = 0 refused: outside its legal range \[1e-09, 1e\+07\]"),
    ("u_max[2]", 0.0, r"u_max\[2\] = 0: the saturation must be > 0 V"),
])
def test_non_physical_parameters_refused(ctrl_path, name: str, value: float, message: str) -> None:
    with FMU(ctrl_path) as f:
        with pytest.raises(FMUError, match=message):
            f.initialize(**{name: value})


def test_inconsistent_model_parameters_refused_naming_the_posture(ctrl_path) -> None:
    with FMU(ctrl_path) as f:
        with pytest.raises(FMUError, match=r"M_L is not positive definite at theta_L = \[.*\] deg "
                                           r"\(smallest eigenvalue -"):
            f.initialize(**_paper_set("after"))


def test_observer_divergence_is_an_error(ctrl_path) -> None:
    with FMU(ctrl_path) as f:
        f.initialize(omega_M_max=5.0)
        f.set(theta_M=f.get("theta_M") + [0, 0, 0, 0, 0, 0.5])
        f.step(TS)  # first sample: no velocity yet
        f.set(theta_M=f.get("theta_M") + [0, 0, 0, 0, 0, 1.0])
        with pytest.raises(FMUError, match=r"observer diverged: \|omega_M_hat\[6\]\|"):
            f.step(TS, 100)
