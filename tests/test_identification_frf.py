"""Step 1 of the identification on robots that are not the nominal one: the test postures and the
reading rates.

* Joint 4 at the wrist posture (θ5 = 90°): at the paper's posture axes 4 and 6 are collinear and, in
  perturbed robot seed 1, joint 4's FRF has two close gear modes (its own and joint 6's) whose
  single visible notch–peak pair lies 9–13 % from both; at the wrist posture its own mode is alone
  and the PRBS test on the FMU reads it within 3 %.
* Each frequency read at the lowest sample rate with 10 samples per period: at 1 kHz seed 3's f_Z2
  (9.4 Hz) came out 4.1 % low.
* Joint 6's gear mode shows neither notch nor peak (damped to ζ = 0.23–0.49 on every robot), and
  nothing else is read in its place (seed 2: a 397 Hz "notch" near 0.4 f_s once was).
* The rate rule and the accuracy on synthetic data of a known three-inertia chain.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from conftest import ROOT
from ejcosim.identification import acquire, frf, initial
from ejcosim.identification.data import Log
from ejcosim.identification.evaluate import plant_posture
from ejcosim.model import perturb
from ejcosim.model.paramsets import fmu_values, read_ssv
from ejcosim.model.resonances import ID_POSTURE, joint_frf

PARAMS = ROOT / "ssp" / "parameters"
NOMINAL = read_ssv(PARAMS / "TV800_nominal.ssv")


def _in_band(fs: tuple[float, ...] | list[float], f_max: float = 250.0) -> list[float]:
    return [f for f in fs if 1e-3 < f < f_max]


def test_step1_postures() -> None:
    assert np.allclose(acquire.step1_posture(1), ID_POSTURE)
    assert np.allclose(acquire.step1_posture(4), np.radians([0, 90, 0, 0, 90, 0]))
    assert np.allclose(acquire.step1_posture(6), acquire.WRIST_POSTURE)
    with pytest.raises(ValueError, match="joint"):
        acquire.step1_posture(7)


def test_joint4_at_the_wrist_posture_on_a_perturbed_robot() -> None:
    """Seed 1: two close gear modes in joint 4's FRF at the paper's posture, one at the wrist
    posture, which the PRBS test on the FMU reads within 3 % (the truth: the plant's undamped
    linearisation at its sagged test posture)."""
    v = perturb.perturb_robot(1, NOMINAL, PARAMS / "TV800_nominal.md")
    paper = joint_frf(v.params, ID_POSTURE, 4)
    assert len(_in_band(paper.f_Z)) == 2 and len(_in_band(paper.f_P)) == 2
    z = _in_band(paper.f_Z)
    assert z[1] / z[0] < 1.3  # close: 143 and 176 Hz
    robot = fmu_values(v.params)
    log = acquire.prbs_experiment(4, plant=robot)
    assert np.allclose(log.meta["q0"], acquire.WRIST_POSTURE)
    r = frf.identify_frf(log)
    tf = joint_frf(v.params, plant_posture(None, r.q, robot), 4)
    assert len(_in_band(tf.f_Z)) == 1 and len(_in_band(tf.f_P)) == 1
    assert len(r.f_Z) == 1 and len(r.f_P) == 1, (r.f_Z, r.f_P)
    dev = [abs(r.f_Z[0] / tf.f_Z[0] - 1), abs(r.f_P[0] / tf.f_P[0] - 1)]
    print(f"\nseed 1, joint 4 at the wrist posture: f_Z {r.f_Z[0]:.2f} / {tf.f_Z[0]:.2f} Hz, "
          f"f_P {r.f_P[0]:.2f} / {tf.f_P[0]:.2f} Hz")
    assert max(dev) < 0.03
    # step 3 takes joint 4's inertia at its own test posture
    assert np.allclose(initial.test_posture({4: r}, 4, ID_POSTURE), acquire.WRIST_POSTURE)


def test_low_anti_resonance_read_at_its_own_rate() -> None:
    """Seed 3, joint 2: f_Z2 (9.4 Hz) at 250 Hz within 1 %, where the 1 kHz model reads it 4 % low."""
    v = perturb.perturb_robot(3, NOMINAL, PARAMS / "TV800_nominal.md")
    robot = fmu_values(v.params)
    log = acquire.prbs_experiment(2, plant=robot)
    tf = joint_frf(v.params, plant_posture(None, np.asarray(log.meta["q0"]), robot), 2)
    r = frf.identify_frf(log)
    r1k = frf.identify_frf(log, rates=())
    t = tf.f_Z[0]
    print(f"\nseed 3, f_Z2 {t:.3f} Hz: {frf.nearest(r.f_Z, t):.3f} Hz at "
          f"{r.rate_Z[0]:.0f} Hz, {frf.nearest(r1k.f_Z, t):.3f} Hz at 1 kHz")
    assert r.rate_Z[0] == 250.0
    assert abs(frf.nearest(r.f_Z, t) / t - 1) < 0.01
    assert abs(frf.nearest(r1k.f_Z, t) / t - 1) > 0.03  # the bias the lower rate removes
    for found, true in ((r.f_Z, tf.f_Z), (r.f_P, tf.f_P)):
        for f in _in_band(true):
            assert abs(frf.nearest(found, f) / f - 1) < 0.03, (f, found)


def test_joint6_shows_no_gear_mode_and_nothing_in_its_place() -> None:
    """Seed 2, joint 6 at the wrist posture: no notch or peak in the detection band, so step 3
    takes k_G6 from the drive data (no frequency assumed, none misread)."""
    v = perturb.perturb_robot(2, NOMINAL, PARAMS / "TV800_nominal.md")
    r = frf.identify_frf(acquire.prbs_experiment(6, plant=fmu_values(v.params)))
    assert r.f_Z == [] and r.f_P == [], (r.f_Z, r.f_P)
    jf = initial.joint_frequencies({6: r})
    assert not np.isfinite(jf.f_Z[5]) and "drive data" in jf.source[5]


def _chain_log() -> tuple[Log, np.ndarray, np.ndarray]:
    """A motor on a chain of two link inertias (stiffness-proportional damping, so each mode's
    |s| is its undamped frequency), PRBS-driven as in step 1, 17-bit encoder + 2e-5 rad noise."""
    jm, j1, j2, k1, k2 = 0.02, 0.3, 0.1, 1500.0, 3000.0
    m = np.diag([jm, j1, j2])
    k = np.array([[k1, -k1, 0.0], [-k1, k1 + k2, -k2], [0.0, -k2, k2]])
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(m, k), -np.linalg.solve(m, 2e-4 * k)]])
    b = np.zeros((6, 1))
    b[3, 0] = 1 / jm
    f_z = np.sqrt(sla.eigh(k[1:, 1:], m[1:, 1:], eigvals_only=True)) / (2 * np.pi)
    f_p = np.sqrt(np.abs(sla.eigh(k, m, eigvals_only=True)))[1:] / (2 * np.pi)
    ts, n = acquire.STEP, 16000
    ad, bd, *_ = sig.cont2discrete((a, b, np.eye(6), np.zeros((6, 1))), ts)
    rng = np.random.default_rng(0)
    us, ths = [], []
    bh, ah = sig.butter(2, 2.0, "highpass", fs=1 / ts)
    for rec in range(4):
        u = sig.lfilter(bh, ah, acquire.prbs(n, 4, 1.0, seed=1 + rec))
        x, th = np.zeros(6), np.empty(n)
        for i in range(n):
            th[i] = x[0]
            x = ad @ x + bd[:, 0] * u[i]
        cnt = 2 * np.pi / 2**17
        th = np.round(th / cnt) * cnt + rng.normal(0.0, 2e-5, n)
        uu, tt = np.zeros((n, 6)), np.zeros((n, 6))
        uu[:, 0], tt[:, 0] = u, th
        us.append(uu)
        ths.append(tt)
    meta = {"kind": "prbs", "joint": 1, "segments": [rec * n for rec in range(4)]}
    return Log(ts, {"u": np.vstack(us), "theta_M": np.vstack(ths)}, meta), f_z, f_p


def test_reading_rate_rule_on_a_known_chain() -> None:
    log, f_z, f_p = _chain_log()  # zeros 9.6, 32.4 Hz; poles 31.3, 45.4 Hz
    r = frf.identify_frf(log)
    assert len(r.f_Z) == 2 and len(r.f_P) == 2
    for found, true in ((r.f_Z, f_z), (r.f_P, f_p)):
        assert np.allclose(found, true, rtol=0.01), (found, true)
    # the lowest rate of 1000, 500, 250 Hz with >= 10 samples per period of each frequency
    for f, rate in zip(r.f_Z + r.f_P, r.rate_Z + r.rate_P):
        assert rate == next(x for x in (250.0, 500.0, 1000.0) if f <= x / 10), (f, rate)
    assert frf.identify_frf(log, rates=()).rate_Z == [1000.0, 1000.0]


def test_normal_equations_from_the_lag_structure_are_exact() -> None:
    rng = np.random.default_rng(1)
    y, u = rng.normal(size=500), rng.normal(size=500)
    phi, target = frf._arx_rows(y, u, 7, 5, 2)
    gram, rhs = frf._normal_equations(y, u, 7, 5, 2)
    assert np.allclose(gram, phi.T @ phi, rtol=1e-12, atol=1e-10)
    assert np.allclose(rhs, phi.T @ target, rtol=1e-12, atol=1e-10)
