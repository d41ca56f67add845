"""Issue 12: ``identify`` is deterministic — same inputs and seed, the same figures, whatever the
machine's BLAS thread count or the number of step-4 workers.

Two sources made the figures move between runs before: the excitation design's SVDs ran on the
machine's BLAS threads (a multi-threaded reduction differs in the last bits with the thread count,
and 100 SLSQP iterations turn that into a different design), and step 4 added the workers' parts
in the order the workers held the experiments. Both are checked bit for bit here, cheaply (a few
design iterations, two LM iterations on two step responses)."""

from __future__ import annotations

import dataclasses

import numpy as np
from conftest import ROOT
from ejcosim.identification import acquire, elastic, excitation
from ejcosim.model.paramsets import read_ssv
from ejcosim.model.resonances import ID_POSTURE
from threadpoolctl import threadpool_limits

NOMINAL = read_ssv(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")


def test_excitation_design_does_not_depend_on_the_blas_threads() -> None:
    designs = []
    for threads in (2, 1):
        with threadpool_limits(threads):
            designs.append(excitation.design_excitation(ID_POSTURE, 0.25, 2.0, maxiter=6, seed=1))
    a, b = designs
    assert a.iterations == b.iterations == 6
    assert np.array_equal(a.a, b.a) and np.array_equal(a.b, b.b) and a.cond == b.cond
    assert a.cond < a.cond_start  # it did optimise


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
