"""The stability analysis of the sampled closed loop (python -m ejcosim stability): the batched
route against the one-posture linearisation, the CLI's exit codes, and the co-simulation
cross-checks of its predicted boundary."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla
from conftest import ROOT
from ejcosim.model.closed_loop import Gains, closed_loop_matrix, expm_batch
from ejcosim.model.paramsets import read_ssv
from ejcosim.stability.analysis import Loop, analyse, discretise, families, matrices
from ejcosim.stability.cosim import kick_growth
from ejcosim.stability.setup import build_loop

Q_DEFAULT = np.radians([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])
#: The worst posture of the Table 2 gains' TVFB margin found by the workspace refinement.
Q_WORST = np.radians([0.0, 1.6, -25.9, -190.0, -120.0, 0.0])


@pytest.fixture(scope="module")
def loop() -> Loop:
    return build_loop()


def test_batched_route_is_the_one_posture_linearisation(loop) -> None:
    nominal = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")
    qs = np.radians([[0, 90, 0, 0, 0, 0], [30, 10, -40, 60, 80, 20], [0, -60, 120, -150, -100, 90]])
    a = matrices(loop, discretise(loop, qs))
    for k, q in enumerate(qs):
        ref = closed_loop_matrix(nominal, nominal, q, Gains())  # scipy's expm, one posture
        assert np.max(np.abs(a[k] - ref)) <= 1e-8 * np.max(np.abs(ref))
    m = np.random.default_rng(1).normal(size=(4, 9, 9)) * 3
    assert np.allclose(expm_batch(m), np.stack([sla.expm(x) for x in m]), rtol=1e-11, atol=1e-11)


def test_loop_is_affine_in_the_scaled_gains(loop) -> None:
    maps = discretise(loop, Q_DEFAULT)
    for fam in families(loop.gains):
        a0 = matrices(loop, maps, fam.scaled(loop.gains, 0.0))
        a1 = matrices(loop, maps, loop.gains)
        a17 = matrices(loop, maps, fam.scaled(loop.gains, 1.7))
        assert np.max(np.abs(a0 + 1.7 * (a1 - a0) - a17)) <= 1e-12 * np.max(np.abs(a17)), fam.name


def test_q1_does_not_matter(loop) -> None:
    q = np.radians([[0, 20, 30, 40, 50, 60], [120, 20, 30, 40, 50, 60]])
    an = analyse(loop, q)
    assert an.modes.rho[0] == pytest.approx(an.modes.rho[1], abs=1e-12)
    assert an.margins["TVFB"][0] == pytest.approx(an.margins["TVFB"][1], rel=0.006)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ejcosim", "stability", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.mark.slow
def test_cli_one_posture_exit_codes() -> None:
    ok = _cli("--posture", "0,90,0,0,0,0")
    assert ok.returncode == 0, ok.stderr
    assert "stable" in ok.stdout and "TVFB 1.48" in ok.stdout
    bad = _cli("--posture", "0,90,0,0,0,0", "--set", "MotionController.k_TV=0.27,0.36,0,0,0,0")
    assert bad.returncode == 3, bad.stderr
    assert "unstable at [0.0, 90.0, 0.0, 0.0, 0.0, 0.0] deg" in bad.stdout and "Hz" in bad.stdout
    # exit 2: bad usage (a value out of its range, options that exclude each other); 1: a failed run
    for args, msg, code in ((("--posture", "0,90,0"), "expected 6", 2),
                            (("--posture", "0,300,0,0,0,0"), "joint 2 outside its limits", 2),
                            (("--posture", "0,90,0,0,0,0", "--set", "MotionController.k_XX=1"), "k_XX", 1),
                            (("--posture", "0,90,0,0,0,0", "--ssv", "MotionController=/no/such.ssv"),
                             "/no/such.ssv", 1),
                            (("--grid", "9,9,4"), "--grid", 2),
                            (("--posture", "0,90,0,0,0,0", "--bands"), "apply to the workspace grid", 2)):
        p = _cli(*args)
        assert p.returncode == code and p.stderr.startswith("error:") and msg in p.stderr, (args, p.stderr)
        assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1, p.stderr


@pytest.mark.parametrize("q", [Q_DEFAULT, Q_WORST], ids=["default", "worst"])
def test_cosimulation_decays_inside_and_grows_outside_the_boundary(loop, q) -> None:
    """Friction off, a small kick: k_TV at 0.95 and 1.05 times the predicted TVFB margin."""
    an = analyse(loop, q)
    margin = an.margins["TVFB"][0]
    joint = 1 + int(np.argmin([an.margins[f"TVFB {j}"][0] for j in (1, 2)]))
    inside = kick_growth(q, loop.gains.k_TV * margin * 0.95, joint=joint)
    outside = kick_growth(q, loop.gains.k_TV * margin * 1.05, joint=joint)
    print(f"\nmargin {margin:.3f} at {np.degrees(q).round(1).tolist()}: growth {inside['growth']:.3g} "
          f"at 0.95x, {outside['growth']:.3g} at 1.05x")
    assert inside["finite"] and inside["growth"] < 0.5
    assert outside["growth"] > 2.0


def test_covariance_file_round_trip_and_refusals(tmp_path) -> None:
    from ejcosim.identification import elastic
    from ejcosim.identification import simulator as sm

    rng = np.random.default_rng(3)
    x = rng.normal(size=(sm.NP, sm.NP))
    cov = x @ x.T * 1e-4
    path = elastic.write_covariance(tmp_path / "c.csv", cov)
    assert np.array_equal(elastic.read_covariance(path), cov)  # repr round trip: exact
    text = path.read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(text[:-1]) + "\n")
    with pytest.raises(ValueError, match="bad.csv: expected a header"):
        elastic.read_covariance(bad)
    bad.write_text("\n".join([*text[:-1], text[-1].replace(text[-1].split(",")[3], "nan")]) + "\n")
    with pytest.raises(ValueError, match="not finite and symmetric"):
        elastic.read_covariance(bad)
    neg = -np.eye(sm.NP)
    elastic.write_covariance(bad, neg)
    with pytest.raises(ValueError, match="not positive semi-definite"):
        elastic.read_covariance(bad)


@pytest.mark.slow
def test_small_grid_report_and_summary_section(tmp_path) -> None:
    summary = tmp_path / "summary.md"
    summary.write_text("# head\n\n## Other section\n\ntext\n")
    p = _cli("--grid", "3,2,1,2", "--refine", "1", "--bands", "--out", str(tmp_path / "st"), "--summary",
             str(summary))
    assert p.returncode == 0, p.stderr
    assert "stable at all 12 grid postures: yes" in p.stdout
    assert "refinement of the TVFB gain margin" in p.stdout
    assert p.stdout.count("band controller") == 6
    text = summary.read_text()
    assert text.startswith("# head") and "## Other section" in text and "## Stability of the sampled" in text
    assert (tmp_path / "st" / "stability_map.png").stat().st_size > 10000
    # a second run replaces the section, it does not add another
    p = _cli("--grid", "2,2,1,1", "--refine", "0", "--out", str(tmp_path / "st"), "--summary", str(summary))
    assert summary.read_text().count("## Stability of the sampled") == 1
    p = _cli("--grid", "2,2,1,1", "--refine", "0", "--out", str(tmp_path / "st"), "--set",
             "MotionController.k_TV=0.27,0.36,0,0,0,0")
    assert p.returncode == 3 and "unstable at" in p.stdout


@pytest.mark.slow
def test_covariance_draws_and_missing_covariance(loop, tmp_path) -> None:
    import shutil

    from ejcosim.identification import elastic
    from ejcosim.identification import simulator as sm
    from ejcosim.stability.uncertainty import covariance_draws

    ssv = tmp_path / "set.ssv"
    shutil.copy(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv", ssv)
    p = _cli("--grid", "2,2,1,1", "--refine", "0", "--out", str(tmp_path / "o"), "--uncertainty", str(ssv))
    assert p.returncode == 1 and "set_covariance.csv" in p.stderr and "Traceback" not in p.stderr
    elastic.write_covariance(elastic.covariance_path(ssv), np.eye(sm.NP) * 1e-6)  # 0.1 % per parameter
    dr = covariance_draws(loop, ssv, np.array([Q_DEFAULT]), np.array([Q_DEFAULT]), n=3, seed=1)
    assert dr.n == 3 and dr.unstable == 0 and dr.probability == 0.0
    assert dr.upper95 == pytest.approx(1 - 0.05 ** (1 / 3))
    assert abs(dr.worst.margin - 1.486) < 0.02  # 0.1 % model error barely moves the margin


def test_designed_gains_file_binds_to_the_controller(tmp_path) -> None:
    from ejcosim.stability.design import write_gains_ssv

    k = np.array([0.016, 0.1078, 0.0, 0.0, 0.0, 0.0])
    path = write_gains_ssv(k, tmp_path / "robust.ssv", "test")
    lp = build_loop(ssv=[f"MotionController={path}"])  # checked against the FMU's variables and units
    assert np.array_equal(lp.gains.k_TV, k)
    assert analyse(lp, Q_DEFAULT).margins["TVFB"][0] > 2.0


def test_drift_eigenvalues_and_deflation(loop) -> None:
    """Why no strict common Lyapunov function exists for the full maps: eigenvalues at 1."""
    from ejcosim.stability.certificate import deflate

    a = matrices(loop, discretise(loop, np.array([Q_DEFAULT, Q_WORST])))
    lam = np.abs(np.linalg.eigvals(a))
    assert np.all(np.sum(np.abs(lam - 1.0) < 1e-9, axis=1) >= 5)
    at, n = deflate(a)
    assert np.all(n >= 5)
    assert np.all(np.max(np.abs(np.linalg.eigvals(at)), axis=1) < 0.999)
