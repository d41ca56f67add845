"""Identification of a robot that is not the nominal one, driven by its factory controller.

A seeded variant of the nominal TV800 (ejcosim.model.perturb) plays the robot in the plant FMU; the
MotionController FMU stays as it is (its model: the nominal set). The generator, the controller
data recorded with each log, the step-4 simulator's start from the logged state, and two variants
identified end to end with the --quick settings (seeds 2 and 5), every printed check holding."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT, fmu_path
from ejcosim.cli import identification as cli
from ejcosim.identification import acquire, elastic, pipeline, report, validate
from ejcosim.identification import simulator as sm
from ejcosim.master.fmu import FMU
from ejcosim.model import perturb
from ejcosim.model.paramsets import read_ssv
from ejcosim.model.resonances import ID_POSTURE

PARAMS = ROOT / "ssp" / "parameters"
NOMINAL = read_ssv(PARAMS / "TV800_nominal.ssv")


@pytest.fixture(scope="module")
def variant() -> perturb.Variant:
    return perturb.perturb_robot(2, NOMINAL, PARAMS / "TV800_nominal.md")


def test_variant_is_seeded_consistent_and_changed_enough(variant) -> None:
    again = perturb.perturb_robot(2, NOMINAL, PARAMS / "TV800_nominal.md")
    assert again.params.pi == variant.params.pi and again.params.k_G == variant.params.k_G
    other = perturb.perturb_robot(3, NOMINAL, PARAMS / "TV800_nominal.md")
    assert other.params.pi != variant.params.pi
    for f in perturb.JOINT_FIELDS:  # every joint's k_G, d_M, d_L, d_G, f_M changed by 10-40 %
        r = np.abs(variant.params.array(f) / NOMINAL.array(f) - 1)
        assert np.all((r >= 0.1 - 1e-12) & (r <= 0.4 + 1e-12)), (f, r)
    assert 0.1 <= abs(variant.link_mass_factor[2] - 1) <= 0.4  # link 3's mass
    assert 0.1 <= abs(variant.payload_factor - 1) <= 0.4
    assert variant.min_eig > 1e-4  # M_L positive definite over the workspace postures
    with FMU(fmu_path("ElasticJointRobot")) as f:  # the plant accepts it (its own workspace grid check)
        f.initialize(**validate.fmu_values(variant.params))


def test_no_change_reproduces_the_nominal_set() -> None:
    std, z_p = perturb.nominal_bodies(PARAMS / "TV800_nominal.md")
    from ejcosim.model.nominal_fit import base_map

    pi = base_map() @ std.reshape(-1)
    assert np.max(np.abs(pi - NOMINAL.pi_vector())) < 1e-8  # the report's 10 digits
    body = std[2]
    assert np.allclose(perturb.moved(body, 1.0, np.zeros(3)), body, rtol=1e-14, atol=1e-14)


def test_logs_record_the_controller_that_ran() -> None:
    lg = acquire.step_experiment(2, duration=0.05, after=0.05, controller={"k_PV": [0.3] * 6})
    c = lg.meta["controller"]
    assert c["k_PV"] == [0.3] * 6 and c["enable_TVFB"] is False and c["Ts"] == 0.00025
    assert lg.meta["n_G"] == list(acquire.Drive.paper().n_G)
    setup = elastic.setup_from(NOMINAL, lg)
    assert np.allclose(setup.gains[1 + 6 * 3:1 + 6 * 4], 0.3)  # the law's k_PV slot


@pytest.mark.slow
def test_simulator_starts_where_the_mismatched_robot_starts(variant) -> None:
    """The variant under the nominal controller is not at rest before the step (the controller
    holds its own model's gravity torque); the simulator with the variant's parameters, started
    from the logged state, reproduces that transient."""
    vals = validate.fmu_values(variant.params)
    lg = acquire.step_experiment(5, duration=0.1, after=0.1, plant=vals,
                                 sensor=acquire.Sensor(encoder_counts=0, noise_std=0.0))
    w = lg.omega_M()
    assert np.max(np.abs(w[: int(0.05 / lg.Ts)])) > 1e-3  # moving before the step at t = 0.05 s
    setup = elastic.setup_from(variant.params, lg)
    y = sm.Simulator(compiled=False).run(lg["theta_M"][0], lg["u"][0], lg["q_ref"] / setup.n_G,
                                         elastic.p_vector(variant.params), setup.vector())
    rel = np.sqrt(np.mean((y[:, :6] - w) ** 2)) / np.sqrt(np.mean(w[:, 4] ** 2))
    du = np.max(np.abs(y[:, 6:] - lg["u"]))
    print(f"\nsimulator vs FMU, variant robot: theta_M' {100 * rel:.3f} % RMS, u max error {du:.2e} V")
    assert rel < 0.01


@pytest.mark.parametrize("seed", [2, 5])
@pytest.mark.slow
def test_variant_identified_end_to_end(tmp_path, seed: int) -> None:
    """A variant, the --quick settings with step 1's full PRBS records (with the quick two, the
    ARX reading of one anti-resonance lands 3.05 % off), the unchanged controller: every check the
    CLI prints holds. Seed 2 (soft joint 2: step 2's MX2 was 5.2–5.5 % off before pass b put IA1,
    IA2 and d_M on the motor and the torque got its low-pass before the decimation) and seed 5
    (before the step-3 fixes for such robots: no step-4 fit, the observer diverged in the TVFB check)."""
    variant = perturb.perturb_robot(seed, NOMINAL, PARAMS / "TV800_nominal.md")
    path = perturb.write_variant(variant, tmp_path / f"robot{seed}.ssv")[0]
    a = cli.add_arguments(__import__("argparse").ArgumentParser()).parse_args(
        ["--quick", "--robot", str(path), "--out", str(tmp_path / "id"), "--quiet"])
    cfg = dataclasses.replace(cli.config_from(a), prbs_segments=4)
    res = pipeline.run(cfg)
    chk = report.write_report(res, tmp_path / "id", truth=variant.params)
    print(f"\nvariant {seed} (quick, 4 PRBS records): step 1 {chk.step1_max_dev:.2f} %, "
          f"step 2 {chk.step2_well_max_err:.2f} / "
          f"{chk.step2_friction_max_err:.2f} %, step 4 {chk.step4_identifiable_max_err:.2f} %, steps "
          f"{100 * chk.step4_fit_rms:.3f} / {100 * chk.step4_cross_rms:.3f} %, TVFB "
          f"{chk.tvfb_identified_db:+.2f} vs {chk.tvfb_true_db:+.2f} dB; total {res.timings['total']:.1f} s")
    assert chk.step1_max_dev <= 3.0
    assert chk.step2_well_max_err <= 5.0 and chk.step2_friction_max_err <= 5.0
    assert chk.step4_identifiable_max_err <= 10.0 and chk.step4_min_eig > 0
    assert chk.step4_fit_rms <= 0.02 and chk.step4_cross_rms <= 0.02
    assert abs(chk.tvfb_identified_db - chk.tvfb_true_db) <= 1.0
    assert np.allclose(res.q_step1, ID_POSTURE)
