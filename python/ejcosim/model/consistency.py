"""Physical consistency of the link parameters over the workspace: the smallest eigenvalue of the
link inertia matrix M_L(q) on the plant FMU's check grid and random postures (kg m²). The
identification keeps its estimates, and the perturbed robot variants their draws, where it is
positive."""

from __future__ import annotations

import numpy as np

from ejcosim.model import symbolic
from ejcosim.model.geometry import JOINT_LIMITS, NJ


def workspace_postures(n_random: int = 3000, seed: int = 7) -> np.ndarray:
    """The plant FMU's check grid (1875 postures) plus random ones within the joint limits (rad).
    M_L does not depend on q1."""
    f = [0.0, 0.25, 0.5, 0.75, 1.0]
    lo, hi = JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1]
    grid = []
    for a in f:
        for b in f:
            for c in f:
                for d in f:
                    for e in (0.0, 0.5, 1.0):
                        x = np.array([0.0, a, b, c, d, e])
                        q = lo + x * (hi - lo)
                        q[0] = 0.0
                        grid.append(q)
    rng = np.random.default_rng(seed)
    rand = lo + rng.random((n_random, NJ)) * (hi - lo)
    return np.vstack([grid, rand])


class Consistency:
    """Smallest eigenvalue of M_L over :func:`workspace_postures` for a link parameter vector."""

    def __init__(self, postures: np.ndarray | None = None) -> None:
        self.q = workspace_postures() if postures is None else postures
        self.f = symbolic.functions()["mass"].map(len(self.q))

    def min_eig(self, pi: np.ndarray) -> tuple[float, np.ndarray]:
        m = np.asarray(self.f(self.q.T, pi)).reshape(NJ, len(self.q), NJ).transpose(1, 0, 2)
        ev = np.linalg.eigvalsh(m)[:, 0]
        k = int(np.argmin(ev))
        return float(ev[k]), self.q[k]
