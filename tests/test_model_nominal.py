"""The nominal TV800 parameter set (SPEC 3.2) and the paper's sets as SSV files.

Checks: SSV round trip, the generated C header against the ``.ssv``, physical consistency of the
nominal set (per link and over 20 000 postures), the six resonances against the paper's, the
resonance analysis against an independent FRF evaluation, and that Table 3 "after opt." is
indefinite at the identification posture. Run with ``-s`` to see the frequency table.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REFERENCE, ROOT
from ejcosim.model import nominal_bodies as nb
from ejcosim.model import nominal_fit as nf
from ejcosim.model import nominal_header as nh
from ejcosim.model import nominal_workspace as nw
from ejcosim.model import paramsets as ps
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.resonances import (
    ID_POSTURE,
    PAPER_FREQUENCIES,
    joint_frequencies,
    link_matrices,
    paper_frequencies,
    system_matrices,
)

SSV_DIR = ROOT / "ssp" / "parameters"
NOMINAL = SSV_DIR / "TV800_nominal.ssv"
HEADER = ROOT / "fmu_src" / "robot_model" / "nominal_parameters_gen.h"
TABLES = ps.load_paper_tables(REFERENCE / "tv800_params.json")


@pytest.fixture(scope="module")
def nominal() -> ps.PlantParameters:
    return ps.read_ssv(NOMINAL)


@pytest.fixture(scope="module")
def fitted() -> nf.FitResult:
    return nf.fit(tables=TABLES)


# --- SSV files ---------------------------------------------------------------------------------


def _paper_sets() -> list[ps.PlantParameters]:
    return [ps.table1_rigid(TABLES), ps.table3(TABLES, "before"), ps.table3(TABLES, "after")]


@pytest.mark.parametrize("p", _paper_sets(), ids=lambda p: p.name)
def test_ssv_round_trip_paper_sets(p: ps.PlantParameters, tmp_path: Path) -> None:
    path = ps.write_ssv(p, tmp_path / f"{p.name}.ssv")
    back = ps.read_ssv(path)
    assert back == p
    assert ps.same(back, p)
    # the shipped file is exactly what the writer produces
    assert (SSV_DIR / f"{p.name}.ssv").read_text(encoding="utf-8") == ps.ssv_string(p)


def test_ssv_round_trip_nominal_bit_exact(nominal: ps.PlantParameters, tmp_path: Path) -> None:
    back = ps.read_ssv(ps.write_ssv(nominal, tmp_path / "n.ssv"))
    assert back == nominal
    assert back.pi_vector().tobytes() == nominal.pi_vector().tobytes()
    for f in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e"):
        assert back.array(f).tobytes() == nominal.array(f).tobytes()
    assert NOMINAL.read_text(encoding="utf-8") == ps.ssv_string(nominal)


def test_ssv_round_trip_awkward_values(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    vals = rng.normal(size=36) * 10.0 ** rng.integers(-12, 6, size=36)
    p = ps.PlantParameters(
        name="x", pi=dict(zip(ALL_BASE_NAMES, vals)), n_G=tuple(1 / np.arange(1.0, 7.0)),
        e=tuple(rng.random(6)), m_M=tuple(rng.random(6) * 1e-5), k_G=tuple(rng.random(6) * 1e5),
        d_M=tuple(rng.random(6)), d_L=tuple(rng.random(6)), d_G=tuple(rng.random(6)),
        f_M=tuple(rng.random(6)), description="<&> \"quoted\" ±", notes={"ZZR1": "ä ß"},
    )
    assert ps.read_ssv(ps.write_ssv(p, tmp_path / "x.ssv")) == p


def test_ssv_structure(nominal: ps.PlantParameters) -> None:
    import xml.etree.ElementTree as ET

    root = ET.parse(NOMINAL).getroot()
    assert root.tag == f"{{{ps.SSV_NS}}}ParameterSet"
    assert root.get("version") == "1.0" and root.get("author") and root.get("description")
    units = {u.get("name") for u in root.iter(f"{{{ps.SSC_NS}}}Unit")}
    names = []
    for par in root.iter(f"{{{ps.SSV_NS}}}Parameter"):
        real = par.find(f"{{{ps.SSV_NS}}}Real")
        assert real is not None and real.get("unit") in units
        names.append(par.get("name"))
    expected = list(ALL_BASE_NAMES) + [f"{f}[{i}]" for f in
                                       ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e")
                                       for i in range(1, 7)]
    assert names == expected
    t1 = ps.read_ssv(SSV_DIR / "Table1_rigid.ssv")
    assert not t1.is_elastic and t1.FV is not None and t1.IA is not None
    assert "rigid" in t1.description.lower()


def test_header_generated_from_ssv() -> None:
    text = HEADER.read_text(encoding="utf-8")
    assert text == nh.header_from_ssv(NOMINAL)
    assert "python -m ejcosim.model.nominal_header" in text
    p = ps.read_ssv(NOMINAL)
    for macro, values in [("NOMINAL_PI", p.pi_vector())] + [
            (f"NOMINAL_{f.upper()}", p.array(f)) for f, _ in nh.HEADER_FIELDS]:
        line = next(x for x in text.splitlines() if x.startswith(f"#define {macro} "))
        body = line.split("{", 1)[1].rsplit("}", 1)[0]
        parsed = np.array([float(v) for v in body.split(",")])
        assert parsed.tobytes() == np.asarray(values, float).tobytes(), macro


# --- physical consistency ----------------------------------------------------------------------


def test_fit_reproduces_the_shipped_set(fitted: nf.FitResult, nominal: ps.PlantParameters) -> None:
    np.testing.assert_allclose(fitted.params.pi_vector(), nominal.pi_vector(), rtol=1e-8,
                               atol=1e-12)
    np.testing.assert_allclose(fitted.params.array("k_G"), nominal.array("k_G"), rtol=1e-8)
    np.testing.assert_allclose(fitted.params.array("m_M"), nominal.array("m_M"), rtol=1e-8)
    # the base parameters are the regrouping of the standard ones
    np.testing.assert_allclose(nb.base_map() @ fitted.std.reshape(-1), nominal.pi_vector(),
                               atol=1e-12)


def test_links_physically_consistent(fitted: nf.FitResult) -> None:
    for j in range(6):
        for std in (fitted.bodies[j], fitted.std[j]):
            c = nb.spatial_check(std)
            assert c["mass"] > 0
            assert c["I1"] > 0
            # triangle inequalities of the central inertia, with margin 2 m r_min²
            assert c["triangle"] >= 2 * c["mass"] * nb.LINKS[j].r_min ** 2 * (1 - 1e-9)
            assert c["pseudo_min_eig"] > 0
            lo, hi = nb.LINKS[j].mass
            if std is fitted.bodies[j]:
                assert lo * (1 - 1e-9) <= c["mass"] <= hi * (1 + 1e-9)
    assert fitted.std[5][0] == pytest.approx(nb.PAYLOAD_MASS + fitted.bodies[5][0])
    assert nb.PAYLOAD_Z[0] - 1e-9 <= fitted.payload_z <= nb.PAYLOAD_Z[1] + 1e-9


@pytest.mark.slow
def test_mass_matrix_positive_definite_over_workspace(nominal: ps.PlantParameters) -> None:
    t0 = time.perf_counter()
    postures = nw.random_postures(20000, seed=2024)
    w = nw.mass_matrix_eigs(nominal.pi_vector()[None, :], postures)[:, 0]
    print(f"\nM_L min eigenvalue over 20000 postures: {w.min():.5f} kg m^2 "
          f"({time.perf_counter() - t0:.1f} s)")
    assert w.min() > 1e-3


def test_crba_agrees_with_base_regressor(fitted: nf.FitResult) -> None:
    import pinocchio as pin

    model = nw.standard_model(fitted.std)
    data = model.createData()
    for q in nw.random_postures(20, seed=3):
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        m_ref, dg_ref = link_matrices(fitted.params.pi_vector(), q)
        np.testing.assert_allclose(m, m_ref, atol=1e-11)
        dg = pin.computeGeneralizedGravityDerivatives(model, data, q)
        np.testing.assert_allclose(0.5 * (dg + dg.T), dg_ref, atol=1e-8)


def test_table3_after_indefinite_at_identification_posture() -> None:
    after = ps.table3(TABLES, "after")
    m_l, _ = link_matrices(after.pi_vector(), ID_POSTURE)
    w = np.linalg.eigvalsh(m_l)[0]
    assert -0.013 < w < -0.009
    with pytest.raises(ValueError, match="smallest eigenvalue"):
        joint_frequencies(after, ID_POSTURE, 1)


# --- resonances --------------------------------------------------------------------------------


def test_six_frequencies_within_5_percent(nominal: ps.PlantParameters) -> None:
    f = paper_frequencies(nominal)
    print("\n   key     paper    nominal   deviation")
    for k, ref in PAPER_FREQUENCIES.items():
        print(f"  {k}  {ref:6.1f} Hz {f[k]:7.2f} Hz  {100 * (f[k] / ref - 1):+6.2f} %")
    for k, ref in PAPER_FREQUENCIES.items():
        assert abs(f[k] / ref - 1) < 0.05, k


def test_frf_structure_as_in_the_paper(nominal: ps.PlantParameters) -> None:
    """Fig. 4: the FRFs of joints 3 and 5 show f_Z2 again; joint 5's also f_Z3."""
    f = paper_frequencies(nominal)
    z3, _ = joint_frequencies(nominal, ID_POSTURE, 3)
    z5, _ = joint_frequencies(nominal, ID_POSTURE, 5)
    assert z3[0] == pytest.approx(f["f_Z2"], rel=1e-9)
    assert z3[1] == pytest.approx(f["f_Z3"], rel=1e-9)
    assert z5[:3] == pytest.approx([f["f_Z2"], f["f_Z3"], f["f_Z5"]], rel=1e-9)


def _sign_changes(params: ps.PlantParameters, joint: int, f_grid: np.ndarray
                  ) -> tuple[list[float], list[float]]:
    """Zeros and poles of the undamped FRF θ_M/u read off a frequency grid (no eigen-solver)."""
    mm, kk = system_matrices(params, ID_POSTURE, (joint - 1,))
    g = np.array([np.linalg.solve(kk - (2 * math.pi * f) ** 2 * mm, np.eye(7)[:, 0])[0]
                  for f in f_grid])
    zeros, poles = [], []
    for i in np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]:
        f_mid = 0.5 * (f_grid[i] + f_grid[i + 1])
        (poles if abs(g[i]) + abs(g[i + 1]) > 10 * np.median(np.abs(g)) else zeros).append(f_mid)
    return zeros, poles


@pytest.mark.parametrize("joint", [1, 2])
def test_frequencies_against_direct_frf(nominal: ps.PlantParameters, joint: int) -> None:
    f_grid = np.arange(5.0, 40.0, 0.001)
    zeros, poles = _sign_changes(nominal, joint, f_grid)
    f = paper_frequencies(nominal)
    assert min(abs(z - f[f"f_Z{joint}"]) for z in zeros) < 2e-3
    assert min(abs(p - f[f"f_P{joint}"]) for p in poles) < 2e-3


def test_nlp_tracked_the_paper_modes(fitted: nf.FitResult) -> None:
    for k, v in fitted.frequencies.items():
        assert fitted.nlp_frequencies[k] == pytest.approx(v, rel=1e-6)


def test_elastic_parameters_close_to_table3(nominal: ps.PlantParameters) -> None:
    after = ps.table3(TABLES, "after")
    r = nominal.array("k_G") / after.array("k_G")
    assert np.all(np.abs(r - 1) <= nf.KG_BAND + 1e-9)
    r = nominal.array("m_M") / after.array("m_M")
    assert np.all(np.abs(r - 1) <= nf.MM_BAND + 1e-9)
    assert np.all(r[2:] == 1.0)
    for f in ("d_M", "d_L", "d_G", "f_M"):
        assert nominal.array(f).tolist() == after.array(f).tolist()
