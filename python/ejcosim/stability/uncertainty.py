"""The loop under the model's uncertainty.

* :func:`covariance_draws`: the identified set's step-4 covariance (of the log parameters,
  :func:`ejcosim.identification.elastic.read_covariance`, written beside the set by ``identify``)
  sampled: p = p̂ · exp(L ξ), ξ ~ N(0, I), L Lᵀ = Σ. The controller's model is the identified set,
  the plant each draw (the robot the identification may have seen); the link base parameters
  other than the six ZZ of step 4 keep their step-2 values (their covariance is step 2's,
  written as standard deviations only). A draw whose M_L is not positive definite at some posture
  analysed is not a robot: it is counted and left out.
* :func:`bands`: the robustness experiment's bands — the controller's model with its k_G scaled
  ×0.8 … 1.2 and its link masses ±10 % (:func:`ejcosim.experiments.elastic.scaled_model`), the plant
  as it is.

Each loop is checked at the check postures (the workspace's sub-grid and its worst postures):
stable or not, and the TVFB gain margin at the worst postures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.model.paramsets import PlantParameters, read_ssv
from ejcosim.stability.analysis import MARGINAL, Family, Loop, discretise, families, margins, matrices


@dataclass
class Outcome:
    """The check of one varied loop."""

    label: str
    stable: bool  #: stable at every check posture
    rho: float  #: largest spectral radius over the check postures (the drift eigenvalue excluded)
    margin: float  #: smallest TVFB gain margin over the margin postures
    at: np.ndarray  #: where that margin is (rad)


def check(loop: Loop, q_stab: np.ndarray, q_margin: np.ndarray,
          fam: Family | None) -> tuple[bool, float, float, np.ndarray]:
    """(stable at every q_stab posture, largest |λ| other than the drift, worst margin of ``fam``
    over q_margin (inf if no family), where)."""
    a = matrices(loop, discretise(loop, q_stab))
    lam = np.abs(np.linalg.eigvals(a))
    stable = bool(np.all(np.max(lam, axis=-1) < MARGINAL))
    lam = np.where(np.abs(lam - 1.0) < 1e-7, 0.0, lam)
    rho = float(np.max(lam))
    if fam is None:
        return stable, rho, float("inf"), q_margin[0]
    m = margins(loop, discretise(loop, q_margin), fam)
    k = int(np.argmin(m))
    return stable, rho, float(m[k]), q_margin[k]


def _tvfb(loop: Loop) -> Family | None:
    return next((f for f in families(loop.gains, per_joint=False) if f.name == "TVFB"), None)


def positive_definite(p: PlantParameters, q: np.ndarray) -> bool:
    """M_L(q) of ``p`` positive definite at every posture of q."""
    from ejcosim.model.linear import link_matrices

    ml, _ = link_matrices(p.pi_vector(), q)
    return bool(np.all(np.linalg.eigvalsh(ml)[:, 0] > 0))


@dataclass
class Draws:
    """The covariance draws' result."""

    n: int  #: draws analysed (physical ones)
    rejected: int  #: draws left out (M_L not positive definite)
    unstable: int  #: draws unstable at some check posture
    outcomes: list[Outcome]
    postures: int  #: check postures per draw
    seconds: float

    @property
    def probability(self) -> float:
        """Observed probability of instability."""
        return self.unstable / self.n if self.n else float("nan")

    @property
    def upper95(self) -> float:
        """One-sided 95 % upper confidence bound of the probability (Clopper–Pearson)."""
        from scipy.stats import beta

        k, n = self.unstable, self.n
        return 1.0 if k >= n else float(beta.ppf(0.95, k + 1, n - k))

    @property
    def worst(self) -> Outcome:
        """The draw with the smallest TVFB margin."""
        return min(self.outcomes, key=lambda o: o.margin)


def covariance_draws(loop: Loop, identified: Path, q_stab: np.ndarray, q_margin: np.ndarray, n: int = 200,
                     seed: int = 0, say: Callable[[str], Any] | None = None) -> Draws:
    """``n`` plants drawn from the identified set's covariance, the controller's model the set
    (the loop's gains kept); each checked (module docstring)."""
    import time

    from ejcosim.identification import elastic

    t0 = time.perf_counter()
    model = read_ssv(identified)
    if not model.is_elastic:
        raise ValueError(f"{identified}: not an elastic-joint set (no k_G, d_G …)")
    cov = elastic.read_covariance(elastic.covariance_path(identified))
    w, v = np.linalg.eigh(cov)
    chol = v * np.sqrt(np.clip(w, 0.0, None))
    p0 = elastic.p_vector(model)
    rng = np.random.default_rng(seed)
    base = replace(loop, observer=model)
    fam = _tvfb(base)
    q_all = np.concatenate([q_stab, q_margin])
    out, rejected = [], 0
    for k in range(n):
        p = p0 * np.exp(chol @ rng.standard_normal(len(p0)))
        plant = elastic.with_p(model, p, f"draw {k}")
        if not positive_definite(plant, q_all):
            rejected += 1
            continue
        st, rho, m, at = check(replace(base, plant=plant), q_stab, q_margin, fam)
        out.append(Outcome(f"draw {k}", st, rho, m, at))
        if say and (k + 1) % 50 == 0:
            say(f"  draws: {k + 1}/{n}, {time.perf_counter() - t0:.0f} s")
    n_unstable = sum(not o.stable for o in out)
    return Draws(len(out), rejected, n_unstable, out, len(q_all), time.perf_counter() - t0)


#: The robustness experiment's bands: (k_G scale, link-mass scale) of the controller's model.
BANDS: tuple[tuple[float, float], ...] = ((0.8, 1.0), (0.9, 1.0), (1.1, 1.0), (1.2, 1.0),
                                          (1.0, 0.9), (1.0, 1.1))


def bands(loop: Loop, q_stab: np.ndarray, q_margin: np.ndarray) -> list[Outcome]:
    """The loop with the controller's model scaled per :data:`BANDS`, the plant as it is."""
    from ejcosim.experiments.elastic import scaled_model

    fam = _tvfb(loop)
    out = []
    for k_g, mass in BANDS:
        varied = replace(loop, observer=scaled_model(loop.observer, k_G=k_g, mass=mass))
        st, rho, m, at = check(varied, q_stab, q_margin, fam)
        out.append(Outcome(f"controller k_G x{k_g:g}, link masses x{mass:g}", st, rho, m, at))
    return out
