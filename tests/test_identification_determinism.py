"""``identify`` is deterministic — same inputs and seed, the same figures, whatever the
machine's BLAS thread count or the number of step-4 workers.

Two sources made the figures move between runs before: the excitation design's SVDs ran on the
machine's BLAS threads (a multi-threaded reduction differs in the last bits with the thread count,
and 100 SLSQP iterations turn that into a different design), and step 4 added the workers' parts
in the order the workers held the experiments. Both are checked bit for bit here, cheaply (a few
design iterations, two LM iterations on two step responses)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT
from ejcosim.identification import acquire, elastic, excitation
from ejcosim.model.paramsets import read_ssv
from ejcosim.model.resonances import ID_POSTURE
from threadpoolctl import threadpool_limits

NOMINAL = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")


@pytest.mark.slow
def test_excitation_design_does_not_depend_on_the_blas_threads() -> None:
    designs = []
    for threads in (2, 1):
        with threadpool_limits(threads):
            designs.append(excitation.design_excitation(ID_POSTURE, 0.25, 2.0, maxiter=6, seed=1))
    a, b = designs
    assert a.iterations == b.iterations == 6
    assert np.array_equal(a.a, b.a) and np.array_equal(a.b, b.b) and a.cond == b.cond
    assert a.cond < a.cond_start  # it did optimise


@pytest.mark.slow
def test_step4_does_not_depend_on_the_number_of_workers() -> None:
    logs = {f"step_joint{j}": acquire.step_experiment(j, 50.0, 0.3, after=0.15) for j in (1, 2, 3)}
    exps = elastic.experiments_from_logs(logs)
    # a start 20 % off in the gear stiffnesses, so that Levenberg-Marquardt moves
    start = dataclasses.replace(NOMINAL, k_G=tuple(0.8 * np.asarray(NOMINAL.k_G)))
    setup = elastic.setup_from(start, next(iter(logs.values())))
    # 3 experiments: 2 workers hold [0, 2] and [1], so the old order added them as 0, 2, 1
    fits = [elastic.fit(exps, start, setup, workers=w, max_iter=2) for w in (1, 2)]
    for f in fits[1:]:
        assert f.iterations == fits[0].iterations
        assert f.cost == fits[0].cost and f.cost < f.cost0
        assert np.array_equal(f.p, fits[0].p)
        assert np.array_equal(f.rel_std, fits[0].rel_std)


def _frfs(zeros: dict[int, list[float]]) -> dict:
    from ejcosim.identification.frf import FRFResult

    return {j: FRFResult(j, None, np.zeros(0), np.zeros(0), f_Z=z, f_P=[]) for j, z in zeros.items()}


def test_step3_attributes_anti_resonances_within_coupled_joints_only() -> None:
    """Seed 5's readings (joint 1's own 13.1 Hz beside the in-plane 12.7 Hz) and seed 3's (one
    in-plane mode read at 8.98, 9.33 and 9.16 Hz, 4 % apart): with the coupling of the nominal
    model at the step-1 posture each joint gets its own anti-resonance."""
    from ejcosim.identification import initial
    from ejcosim.model import symbolic

    m = np.asarray(symbolic.functions()["mass"](ID_POSTURE, NOMINAL.pi_vector()))
    m += np.diag(NOMINAL.array("m_M") / NOMINAL.array("n_G") ** 2)
    c = initial.coupled_joints(m)
    groups = {tuple(np.flatnonzero(row) + 1) for row in c}
    assert groups == {(1,), (2, 3, 5), (4,), (6,)}
    seed5 = _frfs({1: [13.1], 2: [12.66, 35.82], 3: [12.64, 35.91, 52.31], 4: [107.54],
                   5: [12.51, 35.86, 52.12], 6: []})
    jf = initial.joint_frequencies(seed5, coupled=c)
    assert np.allclose(jf.f_Z[:5], [13.1, 12.66, 35.91, 107.54, 52.12]) and np.isnan(jf.f_Z[5])
    assert initial.measured_frequencies(seed5, 0.05, c)[0] == [12.66, 13.1, 35.82, 52.31, 107.54]
    seed3 = _frfs({1: [15.55], 2: [8.98, 31.48], 3: [9.33, 31.66, 62.56], 4: [139.19],
                   5: [9.16, 31.66, 62.85]})
    jf = initial.joint_frequencies(seed3, coupled=c)
    assert np.allclose(jf.f_Z[:5], [15.55, 8.98, 31.66, 139.19, 62.85])
    assert initial.measured_frequencies(seed3, 0.05, c)[0] == [8.98, 15.55, 31.48, 62.56, 139.19]
