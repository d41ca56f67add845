"""Physics of the ElasticJointRobot plant FMU (SPEC section 3): equilibrium, brakes, energy,
Coulomb friction, convergence, refusal of inconsistent parameters, divergence."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import REFERENCE
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.pinocchio_reference import PinocchioArm

H = 0.00025
NJ = 6


def plant_parameters(f: FMU) -> dict[str, np.ndarray]:
    """The plant's own parameter values, read back from the FMU."""
    p = {n: f.get(n) for n in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e", "q0", "tcp")}
    p["pi"] = np.array([f.get(n) for n in ALL_BASE_NAMES])
    p["gravity"] = f.get("gravity")
    return p


def hold_current(f: FMU) -> np.ndarray:
    """Motor currents that balance the gear torque at rest: e u = n_G tau_G (V)."""
    return f.get("n_G") * f.get("tau_G") / f.get("e")


def test_static_equilibrium_and_brakes(plant_path) -> None:
    with FMU(plant_path) as f:
        f.initialize(brake=[True] * NJ)
        p = plant_parameters(f)
        arm = PinocchioArm(p["pi"])
        th_L = f.get("theta_L")
        th_M = f.get("theta_M")
        g = arm.gravity(th_L)
        residual = p["k_G"] * (p["n_G"] * th_M - th_L) - g
        assert np.max(np.abs(residual)) <= 1e-9
        assert np.allclose(p["n_G"] * th_M, p["q0"], rtol=0, atol=1e-12)
        assert np.all(f.get("omega_L") == 0) and np.all(f.get("omega_M") == 0)
        # sagged: the tool sits about 2 mm below the virtual-motor tip
        sag = f.get("p_motor_tip")[2] - f.get("p_tip")[2]
        assert 0.5e-3 < sag < 5e-3
        f.step(H, 4000)
        assert np.max(np.abs(f.get("theta_L") - th_L)) <= 1e-9
        assert np.array_equal(f.get("theta_M"), th_M)


def _energy(arm: PinocchioArm, p: dict, th_M, w_M, th_L, w_L) -> float:
    """Total mechanical energy (J): motor and link kinetic, gear elastic, gravity potential."""
    reg = pin.computePotentialEnergyRegressor(arm.model, arm.data, th_L)
    potential = float(reg @ arm.pi_std)
    kin_L = 0.5 * w_L @ arm.mass(th_L) @ w_L
    kin_M = 0.5 * np.sum(p["m_M"] * w_M**2)
    elastic = 0.5 * np.sum(p["k_G"] * (p["n_G"] * th_M - th_L) ** 2)
    return kin_L + kin_M + elastic + potential


def _free_swing_energy(plant_path, lossless: bool) -> tuple[np.ndarray, float]:
    """Energy along 2 s of free motion with u = 0 after an initial excitation, no gravity.

    Gravity and the hold current are switched off so the input does no work once it is zero.
    """
    zero = [0.0] * NJ
    with FMU(plant_path) as f:
        if lossless:
            f.set(f_M=zero, d_M=zero, d_L=zero, d_G=zero)
        f.initialize(n_substeps=8, gravity=0.0)
        p = plant_parameters(f)
        arm = PinocchioArm(p["pi"])
        arm.model.gravity.linear = np.array([0.0, 0.0, -p["gravity"]])
        for k in range(400):  # 0.1 s of excitation
            f.set(u=0.3 * np.sin(2 * np.pi * 7 * k * H + np.arange(NJ)))
            f.step(H)
        f.set(u=zero)
        energy, kinetic = [], []
        for _ in range(801):
            th_L, w_L = f.get("theta_L"), f.get("omega_L")
            energy.append(_energy(arm, p, f.get("theta_M"), f.get("omega_M"), th_L, w_L))
            kinetic.append(0.5 * w_L @ arm.mass(th_L) @ w_L)
            f.step(H, 10)
        return np.array(energy), max(kinetic)


def test_energy_conservation_lossless(plant_path) -> None:
    energy, scale = _free_swing_energy(plant_path, lossless=True)
    assert scale > 1e-4
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    print(f"\nlossless energy drift over 2 s: {drift:.2e} (relative to the initial energy {energy[0]:.4g} J)")
    assert drift <= 1e-6


def test_energy_never_increases_with_losses(plant_path) -> None:
    energy, scale = _free_swing_energy(plant_path, lossless=False)
    assert energy[-1] < 0.5 * energy[0]
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])


def test_motor_at_rest_below_coulomb_stays_at_rest(plant_path) -> None:
    with FMU(plant_path) as f:
        f.initialize(brake=[True] * 5 + [False])
        hold = hold_current(f)
        fM, e = f.get("f_M"), f.get("e")
        th6 = f.get("theta_M")[5]
        u = hold.copy()
        u[5] += 0.9 * fM[5] / e[5]  # net torque 90 % of the Coulomb level
        f.set(u=u)
        f.step(H, 4000)
        assert f.get("theta_M")[5] == th6 and f.get("omega_M")[5] == 0.0
        assert f.get("motor_stuck")[5] == 1
        u[5] = hold[5] + 1.5 * fM[5] / e[5]  # above it: breakaway
        f.set(u=u)
        f.step(H, 40)
        assert f.get("omega_M")[5] > 0 and f.get("motor_stuck")[5] == 0


def test_motor_coast_down_matches_analytic(plant_path) -> None:
    """Joint 1 motor decoupled from its link (k_G, d_G ~ 0): th''= -(d w + f sgn w)/m."""
    with FMU(plant_path) as f:
        k_G = f.variables["k_G[1]"]
        assert k_G
        f.set({"k_G[1]": 1e-9, "d_G[1]": 0.0})
        f.initialize(brake=[False] + [True] * 5)
        m, d, fr, e = (f.get(n)[0] for n in ("m_M", "d_M", "f_M", "e"))
        f.set(u=[2.0 * fr / e] + [0.0] * 5)
        f.step(H, 200)  # spin up for 50 ms
        f.set(u=[0.0] * NJ)
        w0 = f.get("omega_M")[0]
        assert w0 > 10
        t_stop = m / d * np.log(1 + d * w0 / fr)
        n = int(np.ceil(1.2 * t_stop / H))
        ts, ws = [], []
        for k in range(1, n + 1):
            f.step(H)
            ts.append(k * H)
            ws.append(f.get("omega_M")[0])
        ts, ws = np.array(ts), np.array(ws)
        analytic = np.maximum((w0 + fr / d) * np.exp(-d * ts / m) - fr / d, 0.0)
        err = np.max(np.abs(ws - analytic)) / w0
        first_zero = ts[np.argmax(ws == 0.0)]
        print(f"\ncoast-down from {w0:.1f} rad/s: max error {err:.2e} of w0, stop at "
              f"{first_zero * 1e3:.3f} ms (analytic {t_stop * 1e3:.3f} ms)")
        assert err <= 1e-6
        assert abs(first_zero - t_stop) <= H
        assert np.all(ws[ts > t_stop + H] == 0.0)


def _ringing(plant_path, **params) -> float:
    """RMS of the joint-1 link ringing (rad) in the second after its motor stopped.

    Joint 1 only (vertical axis, no gravity), the other motors braked; a bang-bang current
    pulse turns the motor and friction stops it, leaving the link to ring against it.
    """
    with FMU(plant_path) as f:
        f.initialize(brake=[False] + [True] * 5, **params)
        for k in range(600):  # 0.15 s: +, -, then off
            f.set(u=[1.5 if k < 200 else (-1.5 if k < 400 else 0.0)] + [0.0] * 5)
            f.step(H)
        th = []
        for _ in range(4000):
            f.step(H)
            th.append(f.get("theta_L")[0])
        th = np.array(th)
        return float(np.sqrt(np.mean((th - th[-1]) ** 2)))


@pytest.fixture(scope="module")
def ringing() -> dict[str, float]:
    from conftest import fmu_path

    path = fmu_path("ElasticJointRobot")
    return {
        "stick-slip default": _ringing(path),
        "stick-slip n=16": _ringing(path, n_substeps=16),
        "tanh wc=0.03": _ringing(path, friction_model=2, omega_c=0.03, n_substeps=16),
        "tanh wc=0.0075": _ringing(path, friction_model=2, omega_c=0.0075, n_substeps=32),
        "tanh wc=0.00375": _ringing(path, friction_model=2, omega_c=0.00375, n_substeps=64),
    }


@pytest.mark.slow
def test_ringing_after_motor_stop_is_converged(ringing) -> None:
    print("\nlink ringing RMS after the motor stops (rad):")
    for k, v in ringing.items():
        print(f"  {k:16s} {v:.6e}")
    base = ringing["stick-slip n=16"]
    assert base > 1e-6
    # the stick-slip model's only numerical parameter is the sub-step
    assert abs(ringing["stick-slip default"] / base - 1) <= 0.02
    # the smooth model converges as omega_c is halved (0.03 rad/s is not converged here) ...
    assert abs(ringing["tanh wc=0.00375"] / ringing["tanh wc=0.0075"] - 1) <= 0.02
    # ... towards the stick-slip model: two independent friction treatments agree
    assert abs(ringing["tanh wc=0.00375"] / base - 1) <= 0.02


def _rich_run(plant_path, n_substeps: int | None) -> np.ndarray:
    """1 s with a multi-sine current on every joint around the gravity hold; theta_L history
    (``n_substeps`` None: the FMU's default)."""
    with FMU(plant_path) as f:
        f.initialize(**({} if n_substeps is None else {"n_substeps": n_substeps}))
        hold = hold_current(f)
        out = []
        for k in range(4000):
            t = k * H
            f.set(u=hold + 0.4 * np.sin(2 * np.pi * (3 + 2 * np.arange(NJ)) * t)
                  + 0.2 * np.sin(2 * np.pi * (17 + 5 * np.arange(NJ)) * t + 1.0))
            f.step(H)
            out.append(f.get("theta_L"))
        return np.array(out)


def test_substep_convergence_default_vs_16(plant_path) -> None:
    """The default sub-steps (1, with the located friction events) against 16: within the error
    of the former scheme at its default of 4 sub-steps (7.8e-7 rad)."""
    with FMU(plant_path) as f:
        f.initialize()
        n = f.get("n_substeps")
    a = _rich_run(plant_path, None)
    b = _rich_run(plant_path, 16)
    diff = np.max(np.abs(a - b))
    motion = np.max(np.abs(a - a[0]))
    print(f"\nsub-steps {n} vs 16: max |dtheta_L| = {diff:.2e} rad over a motion of {motion:.3f} rad")
    assert motion > 1e-2
    assert diff <= 1e-6


def _paper_set(name: str) -> dict[str, float]:
    P = json.loads((REFERENCE / "tv800_params.json").read_text())
    T3 = P["table3_elastic_joint_parameters"]
    values: dict[str, float] = dict(T3[f"link_base_{name}"])
    for key in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M"):
        for i, v in enumerate(T3[key][name]):
            values[f"{key}[{i + 1}]"] = v
    return values


def test_table3_after_set_is_refused(plant_path) -> None:
    with FMU(plant_path) as f:
        with pytest.raises(FMUError, match=r"not positive definite at theta_L = .*smallest eigenvalue -"):
            f.initialize(**_paper_set("after"))


def test_table3_before_set_refused_by_workspace_check(plant_path) -> None:
    with FMU(plant_path) as f:
        with pytest.raises(FMUError, match=r"check_workspace: .*not positive definite"):
            f.initialize(**_paper_set("before"))


@pytest.mark.parametrize("name,value,message", [
    ("m_M[3]", -1e-5, r"m_M\[3\] = -1\.0*1?e-05 refused: outside its legal range \[1e-07, 0.1\]"),
    ("k_G[2]", 0.0, r"k_G\[2\] = 0 refused: outside its legal range \[1e-09, 1e\+07\]"),
    ("n_G[1]", 0.0, r"n_G\[1\] = 0 refused: outside its legal range \[0.0001, 1\]"),
    ("d_L[4]", -1.0, r"d_L\[4\] = -1 refused"),
    ("q0[5]", 3.0, r"q0\[5\] = 171.887 deg is outside the joint limits \[-120, 120\] deg"),
])
def test_non_physical_parameters_refused(plant_path, name: str, value: float, message: str) -> None:
    with FMU(plant_path) as f:
        with pytest.raises(FMUError, match=message):
            f.initialize(**{name: value})


def test_divergence_is_an_error(plant_path) -> None:
    with FMU(plant_path) as f:
        f.initialize(omega_M_max=50.0)
        f.set(u=[0.0] * 5 + [50.0])
        with pytest.raises(FMUError, match=r"diverged: \|omega_M\[6\]\|"):
            f.step(H, 4000)


def test_tip_kinematics_consistent(plant_path) -> None:
    """v_tip and a_tip are the time derivatives of p_tip along a run (finite differences)."""
    with FMU(plant_path) as f:
        f.initialize(n_substeps=8)
        hold = hold_current(f)
        p, v, a = [], [], []
        for k in range(2000):
            f.set(u=hold + 0.5 * np.sin(2 * np.pi * 4 * k * H + np.arange(NJ)))
            f.step(H)
            p.append(f.get("p_tip"))
            v.append(f.get("v_tip"))
            a.append(f.get("a_tip"))
        p, v, a = map(np.array, (p, v, a))
        v_fd = (p[2:] - p[:-2]) / (2 * H)
        a_fd = (v[2:] - v[:-2]) / (2 * H)
        assert np.max(np.abs(v_fd - v[1:-1])) <= 1e-3 * np.max(np.abs(v))
        assert np.max(np.abs(a_fd - a[1:-1])) <= 2e-2 * np.max(np.abs(a))
        arm = PinocchioArm(plant_parameters(f)["pi"])
        assert np.allclose(arm.tip_position(f.get("theta_L"), tuple(f.get("tcp"))), p[-1], atol=1e-12)


def test_encoder_quantisation(plant_path) -> None:
    with FMU(plant_path) as f:
        f.initialize(encoder_counts=1 << 17, brake=[True] * NJ)
        res = 2 * np.pi / (1 << 17)
        th = f.get("theta_M")
        assert np.allclose(th / res, np.round(th / res), atol=1e-6)
        assert np.all(np.abs(th - f.get("q0") / f.get("n_G")) < res)


@pytest.mark.slow
def test_resonances_at_identification_posture(plant_path) -> None:
    """The linearised FMU's six FRF frequencies vs the paper's (all within 5 %), and the FMU's
    own simulated FRF peaks at the linearised resonances."""
    from ejcosim.experiments.plant import resonance_table

    rows = resonance_table(plant_path)
    print("\n  freq   paper  linearised  simulated  deviation")
    for r in rows:
        print(f"  {r['name']}  {r['paper_Hz']:5.1f}  {r['linearised_Hz']:9.2f}  {r['simulated_Hz']:9.2f}"
              f"  {r['deviation_percent']:+6.1f} %")
    for r in rows:
        assert abs(r["deviation_percent"]) <= 5.0, r
        if r["name"].startswith("f_P"):  # clear peaks: the simulation confirms the linearisation
            assert abs(r["simulated_Hz"] / r["linearised_Hz"] - 1) <= 0.03, r
