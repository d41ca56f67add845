"""The elastic-joint feedforward over the workspace, in every master ordering and from every rest.

Seeded generators of moves across the workspace and the runs that measure the feedforward on
them (SPEC 4.6, 7.1):

* :func:`random_ptp_moves`: PTP moves on the 9th-order profile from a random posture within the
  joint limits, offsets up to ``max_offset`` (1 rad) per joint and T_move in [0.3, 0.8] s, kept
  within the motor-speed and command limits (:data:`OMEGA_M_MAX`, :data:`U_MAX`) by the
  controller's rigid-joint model along the profile;
* :func:`random_cp_squares`: CP squares of random centre, orientation, size and speed that the
  TrajectoryGenerator accepts (reachable, away from the singularities by its margin), within the
  joint limits and the same speed and command limits along the whole path.

Each run sets nothing on the controller but ``ff_model = 1`` and starts from rest at its own start
posture, in one of two rest states (:data:`STARTS`):

* ``deflected``: the plant's links exactly on the start posture (motors at q + K_G⁻¹ g_L(q)),
  where the elastic FF's servo holds them; the move starts after 0.1 s;
* ``stuck``: the plant's motors at q / n_G, links sagged, the move after a 0.5 s hold: the
  controller must lift the arm, and the motors come to rest in their friction band.

and one of the master orderings :data:`MASTERS` (Gauss–Seidel in three orders, Jacobi). Figures of
merit (µm): ``move_max_um``, the largest 3-D tip error |p_ref − p_tip| during the move (the
path for a square), and ``residual_um``, the RMS of |e − e(end)| over the dwell after it.
Conditions as :mod:`ejcosim.experiments.elastic`: nominal plant and controller model, Coulomb
friction, the 17-bit encoder, Table 2 gains with TVFB.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim import paths
from ejcosim.constants import GRAVITY, STEP
from ejcosim.errors import EjcosimError
from ejcosim.experiments.elastic import ENCODER_17BIT, NOMINAL_SET, Q_A, tip_error_figures
from ejcosim.experiments.runs import run_closed_loop
from ejcosim.model.geometry import JOINT_LIMITS, NJ
from ejcosim.model.paramsets import PlantParameters, read_ssv
from ejcosim.names import EJR, MC, TG
from ejcosim.system.postures import deflected_start

__all__ = ["MASTERS", "OMEGA_M_MAX", "STARTS", "U_MAX", "CPSquare", "PTPMove", "cp_error", "ptp_error",
           "random_cp_squares", "random_ptp_moves", "run_workspace", "workspace_markdown"]

#: Largest motor speed a generated move may need (rad/s; 5730 rpm, an AC servo motor's rating).
OMEGA_M_MAX = 600.0
#: Largest motor command a generated move may need by the rigid-joint model (V; the ±10 V of an
#: analog current-reference input).
U_MAX = 10.0
#: Distance kept from the joint limits by generated postures (rad).
LIMIT_MARGIN = 0.1
#: The master orderings: name → (algorithm, Gauss–Seidel step order).
MASTERS: dict[str, tuple[str, tuple[str, ...] | None]] = {
    "Gauss–Seidel, trajectory → controller → plant": ("gauss-seidel", (TG, MC, EJR)),
    "Gauss–Seidel, controller → plant → trajectory": ("gauss-seidel", (MC, EJR, TG)),
    "Gauss–Seidel, plant → controller → trajectory": ("gauss-seidel", (EJR, MC, TG)),
    "Jacobi": ("jacobi", None),
}
#: The rest states a run starts from: name → initial hold before the motion (s).
STARTS: dict[str, float] = {"deflected": 0.1, "stuck": 0.5}
#: Dwell recorded after a move or a square (s).
DWELL = 0.3
#: The control interval (s).


@dataclass(frozen=True)
class PTPMove:
    """A rest-to-rest move on the 9th-order profile."""

    q_A: tuple[float, ...]  #: start posture (rad, 6)
    q_B: tuple[float, ...]  #: end posture (rad, 6)
    T_move: float  #: duration (s)


@dataclass(frozen=True)
class CPSquare:
    """A CP square (the TrajectoryGenerator's mode 2), horizontal, the tool vertical-down."""

    centre: tuple[float, float, float]  #: centre in the floor frame (m)
    side: float  #: side (m)
    angle: float  #: direction of edge P1 → P2 about z0 (rad)
    tool_yaw: float  #: tool orientation about the vertical (rad)
    v_path: float  #: cruise speed (m/s)
    T_acc: float  #: duration of each speed ramp (s)

    def trajectory(self) -> dict[str, Any]:
        """The TrajectoryGenerator parameters of the square (one lap)."""
        return {"mode": 2, "square_centre": list(self.centre), "square_side": self.side,
                "square_angle": self.angle, "tool_yaw": self.tool_yaw, "v_path": self.v_path,
                "T_acc": self.T_acc, "T_corner": 0.0, "n_laps": 1}

    def duration(self) -> float:
        """Time from the start of the first edge to the end of the last (s)."""
        return 4.0 * (self.side / self.v_path + self.T_acc)


def _model() -> PlantParameters:
    return read_ssv(paths.parameter_set(NOMINAL_SET))


def _command_peak(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, model: PlantParameters) -> np.ndarray:
    """|u| (V, per joint) of the rigid-joint feedforward (eqs. 3-5, 12) at the samples (n, 6) of a
    path, by the controller's model: the command a move needs without the servo."""
    from ejcosim.model import symbolic

    rnea = symbolic.functions()["rnea"]
    pi, n = model.pi_vector(), model.array("n_G")
    m_M, d_M, d_L, f_M, e = (model.array(k) for k in ("m_M", "d_M", "d_L", "f_M", "e"))
    peak = np.zeros(NJ)
    for k in range(len(q)):
        tau = np.asarray(rnea(q[k], qd[k], qdd[k], pi, GRAVITY)).ravel()
        tau = tau + m_M / n**2 * qdd[k] + (d_L + d_M / n**2) * qd[k]
        u = (n * tau + f_M * np.sign(qd[k])) / e
        peak = np.maximum(peak, np.abs(u))
    return peak


def _s9(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 9th-order rest-to-rest polynomial and its first two derivatives at x in [0, 1]."""
    s = x**5 * (126 - 420 * x + 540 * x**2 - 315 * x**3 + 70 * x**4)
    d1 = 630 * x**4 * (1 - x) ** 4
    d2 = 2520 * x**3 * (1 - x) ** 3 * (1 - 2 * x)
    return s, d1, d2


def ptp_within_limits(q_a: np.ndarray, q_b: np.ndarray, T: float, model: PlantParameters) -> bool:
    """The move within the joint limits (with margin), the motor-speed and the command limits."""
    lo, hi = JOINT_LIMITS[:, 0] + LIMIT_MARGIN, JOINT_LIMITS[:, 1] - LIMIT_MARGIN
    if np.any(q_a < lo) or np.any(q_a > hi) or np.any(q_b < lo) or np.any(q_b > hi):
        return False
    dq = q_b - q_a
    n_G = model.array("n_G")
    if np.any(315.0 / 128.0 * np.abs(dq) / T / n_G > OMEGA_M_MAX):  # the profile's peak speed
        return False
    x = np.linspace(0.0, 1.0, 41)
    s, d1, d2 = _s9(x)
    q = q_a + np.outer(s, dq)
    return bool(np.all(_command_peak(q, np.outer(d1 / T, dq), np.outer(d2 / T**2, dq), model) <= U_MAX))


def random_ptp_moves(n: int, seed: int = 2026, max_offset: float = 1.0,
                     T_range: tuple[float, float] = (0.3, 0.8)) -> list[PTPMove]:
    """``n`` seeded random moves (module docstring): a posture uniform within the joint limits,
    offsets uniform in ±``max_offset`` rad per joint, T_move uniform in ``T_range`` (s); a draw
    outside the limits is shrunk (offsets × 0.7, at most 8 times) or, failing that, drawn anew."""
    rng = np.random.default_rng(seed)
    model = _model()
    lo, hi = JOINT_LIMITS[:, 0] + LIMIT_MARGIN, JOINT_LIMITS[:, 1] - LIMIT_MARGIN
    out: list[PTPMove] = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        q_a = rng.uniform(lo, hi)
        dq = rng.uniform(-max_offset, max_offset, NJ)
        T = round(float(rng.uniform(*T_range)), 3)  # whole milliseconds: whole control intervals
        for _shrink in range(8):
            q_b = np.clip(q_a + dq, lo, hi)
            if ptp_within_limits(q_a, q_b, T, model):
                out.append(PTPMove(tuple(q_a), tuple(q_b), T))
                break
            dq = dq * 0.7
    if len(out) < n:
        raise EjcosimError(f"random_ptp_moves: found {len(out)} of {n} moves within the limits")
    return out


def _path_of(square: CPSquare, t_start: float) -> dict[str, np.ndarray] | None:
    """The square's joint references (q, qd, qdd at 5 ms) from the TrajectoryGenerator itself, or
    None if it refuses them (unreachable, too close to a singularity, inconsistent ramps)."""
    from ejcosim.master.fmu import FMU, FMUError

    h = 0.005
    n = int(np.ceil((t_start + square.duration()) / h)) + 1
    rows = {k: np.zeros((n + 1, NJ)) for k in ("q_ref", "qd_ref", "qdd_ref")}
    try:
        with FMU(paths.fmu_path(TG)) as f:
            f.initialize(**square.trajectory(), t_start=t_start)
            for k in range(n + 1):
                if k:
                    f.step(h)
                for name, arr in rows.items():
                    arr[k] = f.get(name)
    except FMUError:
        return None
    return rows


def cp_within_limits(square: CPSquare, model: PlantParameters) -> bool:
    """The square accepted by the TrajectoryGenerator, its path within the joint limits (with
    margin), the motor-speed and the command limits."""
    if not square.v_path * square.T_acc <= square.side:
        return False
    path = _path_of(square, 0.1)
    if path is None:
        return False
    q, qd, qdd = path["q_ref"], path["qd_ref"], path["qdd_ref"]
    lo, hi = JOINT_LIMITS[:, 0] + LIMIT_MARGIN, JOINT_LIMITS[:, 1] - LIMIT_MARGIN
    if np.any(q < lo) or np.any(q > hi) or np.any(np.abs(qd) / model.array("n_G") > OMEGA_M_MAX):
        return False
    return bool(np.all(_command_peak(q[::4], qd[::4], qdd[::4], model) <= U_MAX))


def random_cp_squares(n: int, seed: int = 2026) -> list[CPSquare]:
    """``n`` seeded random squares (module docstring): centre in front of the robot (x 0.45–0.8 m,
    y ±0.3 m, z 0.2–0.6 m), side 0.05–0.25 m, any edge direction, tool yaw ±90°, cruise speed
    0.1–0.5 m/s with ramps of 0.05–0.15 s; drawn anew until the TrajectoryGenerator and the limits
    accept them."""
    rng = np.random.default_rng(seed)
    model = _model()
    out: list[CPSquare] = []
    for _ in range(50 * n):
        if len(out) == n:
            break
        side = float(rng.uniform(0.05, 0.25))
        v = float(rng.uniform(0.1, 0.5))
        sq = CPSquare(centre=(float(rng.uniform(0.45, 0.8)), float(rng.uniform(-0.3, 0.3)),
                              float(rng.uniform(0.2, 0.6))),
                      side=side, angle=float(rng.uniform(-np.pi, np.pi)),
                      tool_yaw=float(rng.uniform(-np.pi / 2, np.pi / 2)), v_path=v,
                      T_acc=float(min(rng.uniform(0.05, 0.15), side / v)))
        if cp_within_limits(sq, model):
            out.append(sq)
    if len(out) < n:
        raise EjcosimError(f"random_cp_squares: found {len(out)} of {n} squares within the limits")
    return out


# ------------------------------------------------------------------------------------- runs


def _start(q: np.ndarray, start: str) -> list[float]:
    """The plant's q0 for a rest state (module docstring)."""
    if start not in STARTS:
        raise EjcosimError(f"start must be one of {', '.join(STARTS)}, not {start!r}")
    return list(deflected_start(q)) if start == "deflected" else list(map(float, q))


def _figures(result: np.ndarray, a: float, b: float) -> dict[str, float]:
    """move_max_um over [a, b] and residual_um over the dwell from b to the end of the run
    (:func:`ejcosim.experiments.elastic.tip_error_figures` of that one motion)."""
    f = tip_error_figures(result, [(a, b)], float(result["time"][-1]) - b)
    return {"move_max_um": f["move_max_um"], "residual_um": f["residual_um"]}


OUTPUTS = (f"{TG}.p_ref", f"{EJR}.p_tip")


def _on_grid(t: float) -> float:
    """t (s) rounded up to whole control intervals."""
    return float(np.ceil(t / STEP - 1e-9)) * STEP


def _run(parameters: dict[str, dict[str, Any]], stop: float, master: str,
         outputs: tuple[str, ...] = OUTPUTS, stamps: bool = True) -> np.ndarray:
    if master not in MASTERS:
        raise EjcosimError(f"master must be one of {', '.join(MASTERS)}, not {master!r}")
    algorithm, order = MASTERS[master]
    return run_closed_loop(stop, parameters, algorithm=algorithm, outputs=outputs, order=order,
                           stamps=stamps).result


def ptp_parameters(move: PTPMove, start: str, controller: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The run's parameters: ``ff_model = 1`` (and ``controller``'s), the move, the rest state."""
    t0 = STARTS.get(start, 0.0)
    return {MC: {"ff_model": 1, **(controller or {})},
            EJR: {"q0": _start(np.asarray(move.q_A), start), "encoder_counts": ENCODER_17BIT},
            TG: {"mode": 1, "q_A": list(move.q_A), "q_B": list(move.q_B), "T_move": move.T_move,
                 "ptp_order": 9, "n_cycles": 1, "T_dwell": DWELL, "t_start": t0}}


def ptp_error(move: PTPMove, start: str, master: str, controller: Mapping[str, Any] | None = None,
              outputs: tuple[str, ...] = OUTPUTS, stamps: bool = True) -> tuple[dict[str, float], np.ndarray]:
    """Figures of merit (µm) and result of one move from a rest state in a master ordering;
    ``stamps``: with the timing stamps connected (without, the controller's fixed timing)."""
    p = ptp_parameters(move, start, controller)
    t0 = STARTS[start]
    r = _run(p, _on_grid(t0 + move.T_move + DWELL), master, outputs, stamps)
    return _figures(r, t0, t0 + move.T_move), r


def cp_error(square: CPSquare, start: str, master: str) -> dict[str, float]:
    """Figures of merit (µm) of one square from a rest state in a master ordering."""
    from ejcosim.system.postures import initial_posture

    t0 = STARTS[start]
    tg = {**square.trajectory(), "t_start": t0}
    q0 = initial_posture(tg)
    p = {MC: {"ff_model": 1}, EJR: {"q0": _start(q0, start), "encoder_counts": ENCODER_17BIT}, TG: tg}
    r = _run(p, _on_grid(t0 + square.duration() + DWELL), master)
    return _figures(r, t0, t0 + square.duration())


#: The default PTP move of Fig. 8 (q_A → q_B in 0.3 s) and the default CP square of Fig. 11.
DEFAULT_MOVE = PTPMove(tuple(Q_A), tuple(np.radians([5.0, 95.0, 5.0, 5.0, 5.0, 5.0])), 0.3)
DEFAULT_SQUARE = CPSquare((0.65, 0.0, 0.40), 0.2, 0.0, 0.0, 0.5, 0.15)


def run_workspace(out: Path, say: Callable[..., Any], summary: dict[str, Any], n_moves: int = 20,
                  n_squares: int = 5, seed: int = 2026) -> None:
    """The table master × rest state × move set into ``summary["workspace"]`` and the figure of the
    first move from a stuck rest, the controller before (no stamps, no soft start, no windup
    release: the fixed timing of the Gauss–Seidel master) and after."""
    from ejcosim.experiments import plotting

    say(f"elastic FF over the workspace: {n_moves} random moves, {n_squares} random squares "
        f"(seed {seed}) ...")
    moves, squares = random_ptp_moves(n_moves, seed), random_cp_squares(n_squares, seed)
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for master in MASTERS:
        for start in STARTS:
            say(f"  {master}, {start} rest ...")
            ptp = [ptp_error(m, start, master)[0] for m in moves]
            cp = [cp_error(s, start, master) for s in squares]
            table.setdefault(master, {})[start] = {
                "default_ptp": ptp_error(DEFAULT_MOVE, start, master)[0],
                "default_cp": cp_error(DEFAULT_SQUARE, start, master),
                "ptp": ptp, "cp": cp}
    summary["workspace"] = {"table": table, "moves": [asdict(m) for m in moves],
                            "squares": [asdict(s) for s in squares], "seed": seed}
    first = next(iter(MASTERS))
    before = {"soft_start": 0.0, "release_windup": False}
    runs = {"before: fixed timing, reference step, no windup release":
            ptp_error(DEFAULT_MOVE, "stuck", first, before, stamps=False)[1],
            "after: timing stamps, soft start, windup release": ptp_error(DEFAULT_MOVE, "stuck", first)[1]}
    plotting.fig_stuck_start(runs, STARTS["stuck"], DEFAULT_MOVE.T_move,
                             out / "fig_elastic_ff_stuck_rest.png")


def _stats(rows: list[dict[str, float]], key: str) -> str:
    x = np.array([r[key] for r in rows])
    return f"{x.max():.2f} / {np.median(x):.2f}"


def workspace_markdown(s: Mapping[str, Any]) -> list[str]:
    """The workspace rows of summary.md."""
    if "workspace" not in s:
        return []
    w = s["workspace"]
    n_m, n_s = len(w["moves"]), len(w["squares"])
    lines = [
        "## Elastic-joint feedforward over the workspace, in every master ordering",
        "",
        f"Only `ff_model = 1` set on the controller; nominal plant, Coulomb friction, 17-bit encoder; "
        f"{n_m} seeded random PTP moves (seed {w['seed']}: offsets up to 1 rad per joint, T_move "
        f"0.3–0.8 s, 9th-order profile, within {OMEGA_M_MAX:.0f} rad/s and {U_MAX:.0f} V) and {n_s} "
        "random CP squares. Rest states: *deflected* — links exactly on the start posture, move after "
        "0.1 s; *stuck* — motors at q / n_G, links sagged, move after a 0.5 s hold. Tip error "
        "|p_ref − p_tip| during the motion, max (µm); random sets: max / median over the set; "
        "residual: RMS over the dwell after the motion, worst of the set (µm).",
        "",
        "| master | rest | default PTP | random PTP max / median | default CP | random CP max / median | "
        "worst residual |",
        "|---|---|---|---|---|---|---|",
    ]
    for master, starts in w["table"].items():
        for start, d in starts.items():
            res = max(r["residual_um"] for r in d["ptp"] + d["cp"] + [d["default_ptp"], d["default_cp"]])
            lines.append(f"| {master} | {start} | {d['default_ptp']['move_max_um']:.2f} | "
                         f"{_stats(d['ptp'], 'move_max_um')} | {d['default_cp']['move_max_um']:.2f} | "
                         f"{_stats(d['cp'], 'move_max_um')} | {res:.3f} |")
    lines.append("")
    return lines
