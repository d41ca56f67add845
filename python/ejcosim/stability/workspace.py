"""The workspace analysis of one loop: the grid, the refinement between its points, the worst case."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ejcosim.stability.analysis import (
    DEFAULT_SHAPE,
    Analysis,
    Family,
    Loop,
    Refinement,
    analyse,
    families,
    grid_postures,
    refine,
)


def sub_grid(shape: tuple[int, ...]) -> np.ndarray:
    """Indices (C order) of every other grid point along each axis: the sub-grid on which the
    per-joint servo margins are computed (they barely vary with the posture: the servo loops'
    limit is the motor side's sampling, see docs/stability.md)."""
    idx = np.arange(int(np.prod(shape))).reshape(shape)
    return idx[tuple(slice(None, None, 2) for _ in shape)].ravel()


@dataclass
class Workspace:
    """The grid's analysis and what was found between its points."""

    shape: tuple[int, ...]  #: grid counts over joints 2..5
    grid: Analysis  #: per grid posture: modes, TVFB margins (together, per joint), servo (together)
    servo_joints: Analysis  #: per-joint servo margins on :func:`sub_grid`
    refined: list[Refinement]  #: the TVFB margin and the link damping searched between points
    seconds: float  #: wall time of the grid and the refinement

    @property
    def stable(self) -> bool:
        """Stable at every posture analysed."""
        return bool(np.all(self.grid.stable)) and all(r.value > 1.0 or r.what == "link_zeta" and r.value > 0
                                                      for r in self.refined)


def grid_families(loop: Loop) -> tuple[list[Family], list[Family]]:
    """(families on the whole grid, families on the sub-grid)."""
    fams = families(loop.gains)
    full = [f for f in fams if f.gain == "k_TV" or f.name == "servo"]
    return full, [f for f in fams if f not in full]


def run_workspace(loop: Loop, shape: tuple[int, ...] = DEFAULT_SHAPE,
                  refine_what: tuple[str, ...] | None = None,
                  say: Callable[[str], Any] | None = None, starts: int = 3) -> Workspace:
    """Grid, sub-grid and refinement (of the TVFB margin if TVFB is on, and the link damping)
    around the ``starts`` worst grid postures (0: none)."""
    t0 = time.perf_counter()
    q = grid_postures(shape)
    full, sub = grid_families(loop)
    grid = analyse(loop, q, full)
    if say:
        say(f"  grid: {len(q)} postures, {time.perf_counter() - t0:.1f} s")
    sj = analyse(loop, q[sub_grid(shape)], sub)
    what = refine_what if refine_what is not None else \
        (("TVFB",) if "TVFB" in grid.margins else ()) + ("link_zeta",)
    refined = [refine(loop, grid, shape, w, starts=starts) for w in what] if starts > 0 else []
    if say:
        say(f"  sub-grid and refinement: {time.perf_counter() - t0:.1f} s")
    return Workspace(shape, grid, sj, refined, time.perf_counter() - t0)


def deg(q: np.ndarray) -> str:
    """A posture (rad) as degrees, for messages."""
    return "[" + ", ".join(f"{x:.1f}" for x in np.degrees(q)) + "] deg"


def check_postures(w: Workspace, n_worst: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(postures checked for stability, postures whose TVFB margin is computed) for the varied
    loops: the sub-grid plus the worst grid postures and the refined worst; the margin at the
    ``n_worst`` worst grid postures and the refined worst."""
    worst = []
    if "TVFB" in w.grid.margins:
        worst = list(np.argsort(w.grid.margins["TVFB"])[:n_worst])
    worst += [w.grid.worst("link_zeta")]
    refined = [r.q for r in w.refined]
    q_margin = np.concatenate([w.grid.q[worst], np.array(refined).reshape(-1, 6)])
    return np.concatenate([w.grid.q[sub_grid(w.shape)], q_margin]), q_margin
