"""Robust TVFB gains: k_TV per joint maximising the worst-case link-mode damping over the
workspace subject to gain margins ≥ 2, and their comparison with Table 2 in co-simulation.

Design (:func:`design`): a coordinate search over log k_TV of joints 1..3 (factors 1.5, then
1.2, up and down; joint 3, 0 in Table 2, first tried at 0.02 V s/rad) on the design postures
(:func:`design_postures`: part of the workspace's sub-grid and its worst postures), maximising
the smallest link-mode damping ratio with the TVFB gain margin (all k_TV, and each k_TV alone)
≥ ``min_margin`` at every design posture. The result is then checked on the whole grid with
its refinement and, if given, under the uncertainty draws; every TVFB margin scales as 1/c when
all k_TV are scaled by c, so a shortfall there is closed by scaling all k_TV down by (worst
margin / min_margin) and rechecking.

Comparison (:func:`compare`): PTP with the rigid feedforward (the elastic-joint experiments'
``ptp_run``: 17-bit encoder, friction on) at the default move and at seeded random moves across
the workspace (each joint's start uniform in its limits shrunk by 30 %, a move of ±20° per joint);
residual vibration = the RMS tip error about its final value in the dwells (µm); and the Fig. 6b
disturbance response (50 N m on joint 2 at rest, 0.1 … 0.4 s): the largest tip deviation and the
RMS link-velocity of joint 2 after the step is removed.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.model.geometry import JOINT_LIMITS, NJ
from ejcosim.names import EJR, MC, TG
from ejcosim.stability.analysis import Family, Loop, analyse, discretise, families, margins, matrices, modes
from ejcosim.stability.workspace import Workspace, run_workspace

DESIGN_JOINTS: tuple[int, ...] = (0, 1, 2)
FACTORS: tuple[float, ...] = (1.5, 1.2)
MIN_MARGIN = 2.0


def evaluate(loop: Loop, q: np.ndarray, k_TV: np.ndarray) -> tuple[float, float]:
    """(smallest link-mode ζ, smallest TVFB margin over all-k_TV and per-joint loops) at q."""
    lp = loop.with_gains(k_TV=np.asarray(k_TV, float), tvfb=True)
    maps = discretise(lp, q)
    md = modes(matrices(lp, maps), lp.gains.Ts, lp.observer.array("n_G"))
    fams = [f for f in families(lp.gains) if f.gain == "k_TV"]
    m = min(float(np.min(margins(lp, maps, f))) for f in fams)
    z = md.link_zeta
    return (float(np.nanmin(z)) if np.any(np.isfinite(z)) else -np.inf), m


@dataclass
class Design:
    """The designed gains and the search's record."""

    k_TV: np.ndarray  #: V s/rad
    zeta: float  #: smallest link ζ on the design postures
    margin: float  #: smallest TVFB margin on the design postures
    evaluations: int
    scaled: float  #: the final scaling after the whole-grid / draws check (1: none)
    seconds: float


def design(loop: Loop, q: np.ndarray, min_margin: float = MIN_MARGIN,
           say: Callable[[str], Any] | None = None) -> Design:
    """The coordinate search of the module docstring on the postures q."""
    t0 = time.perf_counter()
    k = np.array(loop.gains.k_TV, float)
    z, m = evaluate(loop, q, k)
    n = 1
    if m < min_margin:  # start feasible: Table 2 scaled to the margin
        k = k * m / (min_margin * 1.01)
        z, m = evaluate(loop, q, k)
        n += 1
    for f in FACTORS:
        improved = True
        while improved:
            improved = False
            for j in DESIGN_JOINTS:
                cands = [k[j] * f, k[j] / f] if k[j] > 0 else [0.02]
                for v in cands:
                    kk = k.copy()
                    kk[j] = v
                    zz, mm = evaluate(loop, q, kk)
                    n += 1
                    if mm >= min_margin and zz > z + 1e-5:
                        k, z, m, improved = kk, zz, mm, True
                        break
            if say:
                say(f"  design: factor {f}, k_TV {np.round(k, 4).tolist()}, zeta {z:.4f}, margin {m:.3f} "
                    f"({n} evaluations, {time.perf_counter() - t0:.0f} s)")
    return Design(k, z, m, n, 1.0, time.perf_counter() - t0)


def design_postures(w: Workspace, n_worst: int = 8) -> np.ndarray:
    """The design postures: every 4th posture of the sub-grid, the ``n_worst`` worst grid postures
    by TVFB margin and by link-mode damping, the refined worst (the whole grid checks the result)."""
    from ejcosim.stability.workspace import sub_grid

    idx = list(sub_grid(w.shape)[::4])
    if "TVFB" in w.grid.margins:
        idx += list(np.argsort(w.grid.margins["TVFB"])[:n_worst])
    z = w.grid.modes.link_zeta
    idx += list(np.argsort(np.where(np.isfinite(z), z, np.inf))[:n_worst])
    q = w.grid.q[sorted(set(int(i) for i in idx))]
    return np.concatenate([q, np.array([r.q for r in w.refined]).reshape(-1, NJ)])


def tvfb_families(loop: Loop) -> list[Family]:
    """The TVFB loops (all k_TV and each non-zero one)."""
    return [f for f in families(loop.gains) if f.gain == "k_TV"]


def worst_tvfb_margin(loop: Loop, w: Workspace) -> float:
    """The smallest TVFB margin (any TVFB loop) over a workspace analysis and its refinement."""
    vals = [float(np.nanmin(v)) for k, v in w.grid.margins.items() if k.startswith("TVFB")]
    vals += [r.value for r in w.refined if r.what == "TVFB"]
    if w.refined:  # every TVFB loop at the refined worst postures
        an = analyse(loop, np.array([r.q for r in w.refined]), tvfb_families(loop))
        vals += [float(np.min(v)) for v in an.margins.values()]
    return min(vals)


def worst_link_zeta(w: Workspace) -> float:
    """The smallest link-mode damping ratio over a workspace analysis and its refinement."""
    refined = [r.value for r in w.refined if r.what == "link_zeta"]
    return min(float(np.nanmin(w.grid.modes.link_zeta)), *refined)


def write_gains_ssv(k_TV: np.ndarray, path: Path, description: str) -> Path:
    """The gains as a MotionController parameter set (k_TV[1..6], V.s/rad; complete or not written)."""
    from ejcosim.formats.ssv import Parameter, ParameterSet, Unit, write_ssv

    ps = ParameterSet(name="robust_TVFB", parameters=[
        Parameter(f"k_TV[{i + 1}]", "Real", float(k_TV[i]), "V.s/rad") for i in range(NJ)],
        units=[Unit("V.s/rad", {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1})],
        description=description, author="ejcosim stability --design")
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_ssv(ps, path)


# ------------------------------------------------------------------------------ co-simulation


def random_moves(n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` seeded PTP moves (q_A, q_B), rad (module docstring)."""
    rng = np.random.default_rng(seed)
    lo, hi = JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1]
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 0.7
    half = np.minimum(half, np.pi)
    out = []
    for _ in range(n):
        qa = mid + half * rng.uniform(-1, 1, NJ)
        qb = np.clip(qa + np.radians(20.0) * rng.uniform(-1, 1, NJ), lo, hi)
        out.append((qa, qb))
    return out


def ptp_residual(k_TV: np.ndarray, move: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """PTP with the rigid FF and TVFB gains k_TV: the elastic-joint experiments' figures (µm)."""
    from ejcosim.experiments.elastic import ff_parameters, run_closed_loop, tip_error_figures
    from ejcosim.experiments.runs import ptp_timing

    if move is None:
        p = ff_parameters("rigid", True)
    else:
        qa, qb = move
        tg = {"q_A": list(map(float, qa)), "q_B": list(map(float, qb)), "ptp_order": 9}
        p = ff_parameters("rigid", True, q_start=qa, trajectory=tg)
    p[MC]["k_TV"] = list(map(float, k_TV))
    timing = ptp_timing(p)
    run = run_closed_loop(timing.t_start + 2 * (timing.T_move + timing.T_dwell), p, "ptp")
    return tip_error_figures(run.result, timing.move_windows(2), timing.T_dwell)


def disturbance(k_TV: np.ndarray, joint: int = 2, torque: float = 50.0, t_on: float = 0.1,
                t_off: float = 0.4) -> dict[str, float]:
    """Fig. 6b: a link-side torque step on one joint at rest: largest tip deviation (µm) and RMS
    link velocity of that joint in the 0.5 s after the step is removed (mrad/s)."""
    from ejcosim.experiments.runs import column, run_closed_loop, switches

    stim = ((t_on, f"{EJR}.tau_dist[{joint}]", torque), (t_off, f"{EJR}.tau_dist[{joint}]", 0.0))
    p = switches(tvfb=True, k_TV=list(map(float, k_TV)))
    p[TG] = {"mode": 3, "step_velocity": 0.0}
    r = run_closed_loop(t_off + 0.5, p, "disturbance", stimuli=stim).result
    t = r["time"]
    tip = column(r, f"{EJR}.p_tip")
    dev = np.linalg.norm(tip - tip[0], axis=1)
    w = column(r, f"{EJR}.omega_L")[:, joint - 1]
    after = t >= t_off
    return {"tip_max_um": float(dev.max() * 1e6),
            "omega_rms_mrad_s": float(np.sqrt(np.mean(w[after] ** 2)) * 1e3)}


def compare(k_table: np.ndarray, k_robust: np.ndarray, n_moves: int = 10, seed: int = 0,
            say: Callable[[str], Any] | None = None) -> dict[str, Any]:
    """Table 2 vs the robust gains in co-simulation (module docstring)."""
    moves = [None, *random_moves(n_moves, seed)]
    res: dict[str, Any] = {"moves": []}
    for k, mv in enumerate(moves):
        a, b = ptp_residual(k_table, mv), ptp_residual(k_robust, mv)
        res["moves"].append((a["residual_um"], b["residual_um"]))
        if say:
            say(f"  PTP move {'default' if mv is None else k}: residual {a['residual_um']:.1f} um "
                f"(Table 2) vs {b['residual_um']:.1f} um (robust)")
    res["disturbance"] = (disturbance(k_table), disturbance(k_robust))
    return res


def design_section(loop: Loop, w: Workspace, a: argparse.Namespace, say: Callable[[str], Any]) -> list[str]:
    """--design: design, check on the grid (and draws), write the .ssv, compare; Markdown lines."""
    from ejcosim.stability.workspace import check_postures, deg

    d = design(loop, design_postures(w), say=say)
    robust = loop.with_gains(k_TV=d.k_TV, tvfb=True)
    wr = run_workspace(robust, w.shape)
    worst = worst_tvfb_margin(robust, wr)
    draws_worst = np.inf
    if a.uncertainty is not None:
        from ejcosim.stability.uncertainty import covariance_draws

        q_stab, q_margin = check_postures(wr)
        dr = covariance_draws(robust, a.uncertainty, q_stab, q_margin, a.draws, a.seed, say)
        draws_worst = dr.worst.margin if dr.unstable == 0 else 0.0
    c = min(worst, draws_worst) / (MIN_MARGIN * 1.005)
    if c < 1.0:
        d.k_TV, d.scaled = d.k_TV * c, c
        robust = loop.with_gains(k_TV=d.k_TV, tvfb=True)
        wr = run_workspace(robust, w.shape)
        worst = worst_tvfb_margin(robust, wr)
    zeta_t, zeta_r = worst_link_zeta(w), worst_link_zeta(wr)
    write_gains_ssv(d.k_TV, a.design, f"robust TVFB gains: worst link-mode zeta {zeta_r:.4f} over the "
                    f"workspace, TVFB gain margins >= {worst:.2f} (ejcosim stability --design)")
    lines = [f"- designed k_TV = {np.round(d.k_TV, 4).tolist()} V s/rad ({d.evaluations} evaluations, "
             f"{d.seconds:.0f} s; scaled x{d.scaled:.3f} after the whole-grid check), written to "
             f"`{a.design}`",
             f"- worst link-mode damping over the workspace (grid + refinement): {zeta_r:.4f} vs Table 2's "
             f"{zeta_t:.4f} ({zeta_r / zeta_t:.2f}x); worst TVFB gain margin {worst:.3f} vs "
             f"{worst_tvfb_margin(loop, w):.3f}; stable on the whole grid: {'yes' if wr.stable else 'NO'}"]
    if a.uncertainty is not None:
        lines.append(f"- under the {a.draws} covariance draws (before the final scaling): worst TVFB margin "
                     f"{_fmt(draws_worst)}")
    k_l = wr.grid.worst("link_zeta")
    lines.append(f"- robust gains' least-damped link mode: {wr.grid.modes.link_freq[k_l]:.2f} Hz at "
                 f"{deg(wr.grid.q[k_l])}")
    for line in lines:
        say(line[2:])
    if a.compare:
        cmp = compare(np.asarray(loop.gains.k_TV), d.k_TV, say=say)
        r = np.array(cmp["moves"])
        dt, dr_ = cmp["disturbance"]
        more = [f"- PTP residual vibration (rigid FF), default move: {r[0, 0]:.1f} um (Table 2) vs "
                f"{r[0, 1]:.1f} um (robust); median over {len(r) - 1} seeded random moves "
                f"{np.median(r[1:, 0]):.1f} vs "
                f"{np.median(r[1:, 1]):.1f} um (worst {r[1:, 0].max():.1f} vs {r[1:, 1].max():.1f})",
                f"- Fig. 6b disturbance (50 N m on joint 2): largest tip deviation {dt['tip_max_um']:.0f} vs "
                f"{dr_['tip_max_um']:.0f} um; RMS joint-2 link velocity after release "
                f"{dt['omega_rms_mrad_s']:.2f} vs {dr_['omega_rms_mrad_s']:.2f} mrad/s"]
        for line in more:
            say(line[2:])
        lines += more
    return lines


def _fmt(x: float) -> str:
    return "unstable" if x == 0 else f"{x:.3f}"
