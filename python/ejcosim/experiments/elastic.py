"""Experiments of the elastic-joint feedforward: rigid vs elastic FF, robustness.

The conditions of the issue's acceptance: nominal plant, Coulomb friction on, the 17-bit encoder
on (``encoder_counts`` = 2¹⁷), Table 2 servo gains, the PTP move on the 9th-order rest-to-rest
profile (the 7th-order one's snap jumps by 840 Δq/T⁴ at the move ends, which the inversion cannot
follow: see README) and the CP square. Both feedforward models run on the same reference.

Every run starts where the controller's servo would hold the robot at rest on q_ref(t0): the
motors at θ_MR(t0) — q/n_G for the rigid FF, (q + K̂_G⁻¹ ĝ_L(q))/n_G for the elastic FF, from the
controller's own model — and the plant's links in their (true) static equilibrium for that.

Figures of merit (µm), from the tip error e(t) = p_ref(t) − p_tip(t), both recorded at the same
communication point (the trajectory and the plant outputs after the same step):

* ``move_max_um`` / ``move_rms_um``: |e| during the two moves;
* ``residual_um``: RMS over each dwell of |e − e(end of the dwell)| (the larger of the two dwells);
* ``rest_um``: |e| at the end of the dwells (the larger), the tip at rest.

:func:`ptp_point` is the sensitivity sweep's unit of work: a pure function from the controller
model's scale factors to the figures of merit (no shared state), so a sweep engine can map it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim import paths
from ejcosim.constants import GRAVITY, STEP
from ejcosim.constants import Q_A as CONST_Q_A
from ejcosim.experiments.runs import (
    EJR,
    MC,
    TG,
    Run,
    column,
    cp_tip_metrics,
    ptp_timing,
    ptp_tip_metrics,
    run_closed_loop,
)
from ejcosim.metrics import cp_metrics, cp_window, db
from ejcosim.model.paramsets import PlantParameters, fmu_values, read_ssv
from ejcosim.system.postures import deflected_start, initial_posture

#: The 17-bit motor encoder of the acceptance conditions (counts per motor revolution).
ENCODER_17BIT = 2**17
#: The PTP profile order used for the rigid/elastic comparison (snap continuous).
PTP_ORDER = 9
#: The PTP start posture q_A (rad).
Q_A = np.array(CONST_Q_A)
#: Feedforward models by name: the MotionController's ``ff_model``.
FF_MODELS = {"rigid": 0, "elastic": 1}
#: The name of the nominal parameter set (plant and, unless replaced, controller model).
NOMINAL_SET = "TV800_nominal"


def held_start(q: np.ndarray, model: PlantParameters, ff: str, gravity: float = GRAVITY) -> np.ndarray:
    """Motor-side start posture n_G θ_M (rad) at which the controller's servo holds the robot at
    rest on the link reference q (rad): q for the rigid FF, q + K̂_G⁻¹ ĝ_L(q) for the elastic FF
    (the controller model's static deflection)."""
    if ff == "rigid":
        return np.asarray(q, dtype=float)
    return deflected_start(q, model, gravity)


def scaled_model(p: PlantParameters, k_G: float = 1.0, mass: float = 1.0) -> PlantParameters:
    """p with its gear stiffnesses scaled by ``k_G`` and its link masses by ``mass`` (all base
    parameters, which are proportional to the link masses at fixed geometry)."""
    return replace(
        p,
        name=f"{p.name} k_G x{k_G:g} mass x{mass:g}",
        pi={n: v * mass for n, v in p.pi.items()},
        k_G=tuple(np.asarray(p.array("k_G")) * k_G),
    )


def ff_parameters(
    ff: str,
    tvfb: bool = True,
    controller: PlantParameters | None = None,
    q_start: np.ndarray = Q_A,
    trajectory: Mapping[str, Any] | None = None,
    encoder: bool = True,
) -> dict[str, dict[str, Any]]:
    """Parameter overrides of one run: feedforward model ``ff`` ("rigid" / "elastic"), TVFB,
    the controller's model (None: the nominal defaults), the start posture, the trajectory."""
    if ff not in FF_MODELS:
        raise ValueError(f"ff must be one of {sorted(FF_MODELS)}, not {ff!r}")
    model = controller or read_ssv(paths.parameter_set(NOMINAL_SET))
    mc: dict[str, Any] = {"ff_model": FF_MODELS[ff], "enable_TVFB": tvfb}
    if controller is not None:
        mc.update(fmu_values(controller))
    ejr: dict[str, Any] = {"q0": list(held_start(q_start, model, ff))}
    if encoder:
        ejr["encoder_counts"] = ENCODER_17BIT
    return {MC: mc, EJR: ejr, TG: dict(trajectory or {"ptp_order": PTP_ORDER})}


def tip_error_figures(
    result: np.ndarray, moves: list[tuple[float, float]], T_dwell: float
) -> dict[str, float]:
    """Figures of merit of the tip error (µm; module docstring) over the given moves and dwells."""
    t = result["time"]
    e = column(result, f"{TG}.p_ref") - column(result, f"{EJR}.p_tip")
    en = np.linalg.norm(e, axis=1)
    move = np.zeros_like(t, dtype=bool)
    residual, rest = [], []
    for a, b in moves:
        move |= (t >= a) & (t <= b)
        sel = (t >= b) & (t <= b + T_dwell + 1e-9)
        end = e[sel][-1]
        residual.append(float(np.sqrt(np.mean(np.sum((e[sel] - end) ** 2, axis=1)))))
        rest.append(float(np.linalg.norm(end)))
    return {
        "move_max_um": float(en[move].max() * 1e6),
        "move_rms_um": float(np.sqrt(np.mean(en[move] ** 2)) * 1e6),
        "residual_um": max(residual) * 1e6,
        "rest_um": max(rest) * 1e6,
    }


def ptp_run(ff: str, tvfb: bool = True, controller: PlantParameters | None = None, label: str = "",
            monitor: bool = False) -> Run:
    """The PTP move A → B → A with its two dwells; figures of merit in ``metrics`` (``monitor``:
    with the tip monitor and its figures)."""
    p = ff_parameters(ff, tvfb, controller)
    timing = ptp_timing(p)
    run = run_closed_loop(timing.t_start + 2 * (timing.T_move + timing.T_dwell), p, label, monitor=monitor)
    run.metrics.update(tip_error_figures(run.result, timing.move_windows(2), timing.T_dwell))
    if monitor:
        run.metrics.update(ptp_tip_metrics(run, timing))
    return run


def cp_run(
    ff: str,
    tvfb: bool = True,
    controller: PlantParameters | None = None,
    label: str = "",
    dwell_after: float = 0.6,
    monitor: bool = False,
) -> Run:
    """The CP square; figures of merit of :func:`ejcosim.experiments.runs.cp_metrics` in µm (``monitor``:
    with the tip monitor and its figures)."""
    tg = {"mode": 2}
    p = ff_parameters(ff, tvfb, controller, q_start=initial_posture(tg), trajectory=tg)
    run = run_closed_loop(2.3 + dwell_after, p, label, monitor=monitor)
    run.metrics.update(
        {k.replace("_mm", "_um"): v * 1e3 if k.endswith("_mm") else v for k, v in cp_metrics(run).items()}
    )
    if monitor:
        run.metrics.update(cp_tip_metrics(run))
    return run


def ptp_point(
    k_G: float = 1.0, mass: float = 1.0, ff: str = "elastic", base: PlantParameters | None = None
) -> dict[str, float]:
    """One point of the sensitivity sweep: PTP with TVFB, the plant nominal, the controller's
    model = ``base`` (default nominal) with k_G and link masses scaled; returns the figures of
    merit (µm) with the inputs. Pure: depends on its arguments only."""
    model = scaled_model(base or read_ssv(paths.parameter_set(NOMINAL_SET)), k_G=k_G, mass=mass)
    m = ptp_run(ff, True, model).metrics
    return {"k_G": k_G, "mass": mass, "ff": ff, **m}


#: The sensitivity sweep: (k_G scale, link-mass scale) of the controller's model.
SWEEP: tuple[tuple[float, float], ...] = tuple((k, 1.0) for k in (0.8, 0.9, 1.0, 1.1, 1.2)) + (
    (1.0, 0.9),
    (1.0, 1.1),
)


def sensitivity(points: tuple[tuple[float, float], ...] = SWEEP) -> list[dict[str, float]]:
    """:func:`ptp_point` over the sweep for both feedforward models (a plain loop)."""
    return [ptp_point(k, m, ff) for k, m in points for ff in FF_MODELS]


# ------------------------------------------------------------------------------- the groups


def run_elastic(out: Path, say: Any, summary: dict[str, Any]) -> None:
    """PTP and CP, rigid vs elastic FF, with and without TVFB; Figs. 10e and 13e."""
    from ejcosim.experiments import plotting

    say("elastic-joint feedforward: PTP and CP, rigid vs elastic FF ...")
    cases = {
        f"{ff} FF{' + TVFB' if tvfb else ' only'}": (ff, tvfb) for ff in FF_MODELS for tvfb in (True, False)
    }
    ptp = {k: ptp_run(ff, tv, label=k, monitor=True) for k, (ff, tv) in cases.items()}
    cp = {k: cp_run(ff, tv, label=k, monitor=True) for k, (ff, tv) in cases.items()}
    timing = ptp_timing(ff_parameters("rigid"))
    plotting.fig_ptp_tip_error(ptp, timing.move_windows(2), timing.T_dwell, out / "fig10e_ptp_tip_error.png")
    ref = column(cp["elastic FF + TVFB"].result, f"{TG}.p_ref")
    corner = ref[np.argmax(ref[:, 1] - ref[:, 0])]  # P4
    for name, half in (
        ("fig13e_cp_corner_P4_elastic.png", 0.004),
        ("fig13e_cp_corner_P4_elastic_zoom.png", 0.0002),
    ):
        plotting.fig_cp_corner(
            {k: cp[k] for k in ("rigid FF + TVFB", "elastic FF + TVFB")}, corner, out / name, half=half
        )
    summary["elastic_ptp"] = {k: r.metrics for k, r in ptp.items()}
    summary["elastic_cp"] = {k: r.metrics for k, r in cp.items()}
    on = ptp["elastic FF + TVFB"].result
    summary["elastic_cp_window"] = cp_window(cp["elastic FF + TVFB"])
    summary["elastic_u_max"] = float(np.abs(column(on, f"{MC}.u")).max())
    say("elastic-joint feedforward: the inversion alone, reference smoothness ...")
    summary["elastic_inversion"] = inversion_checks()


def run_robustness(identified: Path, out: Path, say: Any) -> dict[str, Any]:
    """Item 5: the identified controller model (plant nominal), and the k_G / mass sensitivity."""
    from ejcosim.experiments import plotting

    if not identified.is_file():
        raise FileNotFoundError(
            f"{identified}: the identified set is missing (run `python -m ejcosim identify`)"
        )
    model = read_ssv(identified)
    say(f"robustness: controller model from {identified} ...")
    res: dict[str, Any] = {"identified": {}, "identified_cp": {}}
    for ff in FF_MODELS:
        res["identified"][ff] = ptp_run(ff, True, model, label=ff).metrics
        res["identified_cp"][ff] = cp_run(ff, True, model, label=ff).metrics
    say("sensitivity sweep: controller k_G x0.8 ... 1.2, link masses +-10 % ...")
    res["sweep"] = sensitivity()
    plotting.fig_sensitivity(res["sweep"], out / "fig_ff_sensitivity.png")
    return res


def elastic_markdown(s: Mapping[str, Any]) -> list[str]:
    """The elastic-FF rows of summary.md."""
    lines: list[str] = []
    if "elastic_inversion" in s:
        lines.extend(inversion_markdown(s["elastic_inversion"]))
    if "elastic_ptp" in s and "linear" in s:
        lines.extend(
            [
                f"Linearised loop: TVFB gain margin {s['linear']['gain_margin']:.2f} with either "
                "feedforward model "
                "(everything the elastic FF adds is an input from the reference; "
                "tests/test_fmu_motion_controller_elastic_ff.py checks the controller's response to θ_M "
                "sample for sample in both modes).",
                "",
            ]
        )
    if "elastic_ptp" in s:
        lines.extend(
            [
                "## Elastic-joint feedforward: PTP",
                "",
                "Nominal plant and controller model, Coulomb friction, 17-bit encoder, Table 2 gains, "
                f"{PTP_ORDER}th-order PTP profile for both models (tip error e = p_ref − p_tip, µm).",
                "",
                "| case | tip error during moves max / RMS (µm) | residual RMS over the dwell (µm) | "
                "tip at rest (µm) |",
                "|---|---|---|---|",
            ]
        )
        for k, m in s["elastic_ptp"].items():
            lines.append(
                f"| {k} | {m['move_max_um']:.2f} / {m['move_rms_um']:.2f} | {m['residual_um']:.3f} | "
                f"{m['rest_um']:.2f} |"
            )
        r, e = s["elastic_ptp"]["rigid FF + TVFB"], s["elastic_ptp"]["elastic FF + TVFB"]
        lines.extend(
            [
                "",
                "Elastic vs rigid FF (with TVFB): residual "
                f"{db(e['residual_um'], r['residual_um']):+.1f} dB, "
                f"tip error during the moves / {r['move_max_um'] / e['move_max_um']:.0f}.",
                "",
            ]
        )
    if "elastic_cp" in s:
        lines.extend(
            [
                "## Elastic-joint feedforward: CP square",
                "",
                "| case | distance to the path 3-D max / RMS (µm) | in the X0-Y0 plane max (µm) | "
                "distance to the reference point max / RMS (µm) |",
                "|---|---|---|---|",
            ]
        )
        for k, m in s["elastic_cp"].items():
            lines.append(
                f"| {k} | {m['max_um']:.2f} / {m['rms_um']:.2f} | {m['xy_max_um']:.2f} | "
                f"{m['point_max_um']:.2f} / {m['point_rms_um']:.2f} |"
            )
        lines.append("")
    return lines


def robustness_markdown(res: Mapping[str, Any]) -> list[str]:
    """The robustness rows of summary.md."""
    lines = [
        "## Elastic-joint feedforward: robustness (controller model identified or scaled, plant nominal)",
        "",
        "With the identified controller model (out/identification/TV800_identified.ssv), TVFB on:",
        "",
        "| FF | PTP tip error during moves max (µm) | PTP residual RMS (µm) | PTP tip at rest (µm) | "
        "CP distance to the reference point max (µm) | CP distance to the path max (µm) |",
        "|---|---|---|---|---|---|",
    ]
    for ff in FF_MODELS:
        m, c = res["identified"][ff], res["identified_cp"][ff]
        lines.append(
            f"| {ff} | {m['move_max_um']:.1f} | {m['residual_um']:.2f} | {m['rest_um']:.1f} | "
            f"{c['point_max_um']:.1f} | {c['max_um']:.1f} |"
        )
    r, e = res["identified"]["rigid"], res["identified"]["elastic"]
    lines.extend(
        [
            "",
            f"Identified model: elastic vs rigid residual {db(e['residual_um'], r['residual_um']):+.1f} dB, "
            f"tip error during the moves / {r['move_max_um'] / e['move_max_um']:.1f}.",
            "",
            "Sensitivity (PTP, TVFB on; controller model nominal except the scaled quantity):",
            "",
            "| controller k_G scale | link-mass scale | rigid: move max / residual / rest (µm) | "
            "elastic: move max / residual / rest (µm) | elastic ahead |",
            "|---|---|---|---|---|",
        ]
    )
    rows: dict[tuple[float, float], dict[str, dict[str, float]]] = {}
    for pt in res["sweep"]:
        rows.setdefault((pt["k_G"], pt["mass"]), {})[pt["ff"]] = pt
    for (k, m), d in rows.items():
        a, b = d["rigid"], d["elastic"]
        ahead = b["move_max_um"] < a["move_max_um"] and b["residual_um"] < a["residual_um"]
        lines.append(
            f"| {k:g} | {m:g} | {a['move_max_um']:.1f} / {a['residual_um']:.2f} / {a['rest_um']:.1f} | "
            f"{b['move_max_um']:.1f} / {b['residual_um']:.2f} / {b['rest_um']:.1f} | "
            f"{'yes' if ahead else 'NO'} |"
        )
    lines.append("")
    return lines


# ------------------------------------------------------------------ the inversion, the reference


def open_loop_ff(
    algorithm: str = "gauss-seidel",
    timing: Mapping[str, float] | None = None,
    order: int = PTP_ORDER,
    friction: bool = False,
    step_order: tuple[str, ...] | None = None,
    stamps: bool = True,
) -> np.ndarray:
    """The inversion alone: one PTP move A → B and 0.2 s of dwell with the servo gains zero and
    TVFB off, so u is the elastic feedforward's command; Coulomb friction off (or on, in plant and
    model alike), encoder off; the plant starts at rest with its links on q_ref(t0). ``timing``:
    controller parameters (ref_lead, u_delay); ``step_order``, ``stamps``: the master's Gauss-Seidel
    order and whether the timing stamps are connected. Returns θ_L − q_ref (rad, samples × 6) at
    the communication points."""
    p: dict[str, dict[str, Any]] = {
        MC: {"ff_model": 1, "k_PP": [0.0] * 6, "k_PV": [0.0] * 6, "enable_TVFB": False, **(timing or {})},
        EJR: {"q0": list(held_start(Q_A, read_ssv(paths.parameter_set(NOMINAL_SET)), "elastic"))},
        TG: {"ptp_order": order, "n_cycles": 1, "T_dwell": 0.2},
    }
    if not friction:
        p[MC]["f_M"] = [0.0] * 6
        p[EJR]["f_M"] = [0.0] * 6
    run = run_closed_loop(0.6, p, algorithm=algorithm, outputs=(f"{TG}.q_ref", f"{EJR}.theta_L"),
                          order=step_order, stamps=stamps)
    return column(run.result, f"{EJR}.theta_L") - column(run.result, f"{TG}.q_ref")


def reference_jumps(trajectory: Mapping[str, Any], stop: float) -> dict[str, float]:
    """Smoothness of a TrajectoryGenerator reference sampled at 0.25 ms: for each derivative
    k = 1 … 4 the largest one-sample change (rad/s^k) and, for the snap, the time of it. A
    derivative that is continuous changes by about its next derivative × Ts; a jump does not
    shrink with Ts."""
    from ejcosim.master.fmu import FMU

    names = ("qd_ref", "qdd_ref", "qddd_ref", "qdddd_ref")
    n = int(round(stop / STEP))
    with FMU(paths.fmu_path(TG)) as f:
        f.initialize(**dict(trajectory))
        rows = [[f.get(nm) for nm in names]]
        for _ in range(n):
            f.step(STEP)
            rows.append([f.get(nm) for nm in names])
    d = np.abs(np.diff(np.asarray(rows), axis=0))  # (n, 4, 6)
    out = {f"d{k + 1}_max": float(d[:, k].max()) for k in range(4)}
    out["snap_jump_t"] = float((np.argmax(d[:, 3].max(axis=1)) + 1) * STEP)
    out["snap_max"] = float(np.abs(np.asarray(rows)[:, 3]).max())
    return out


def inversion_checks() -> dict[str, Any]:
    """The inversion's exactness (open loop, friction off, and on) for the 9th- and 7th-order PTP
    profiles, and the references' smoothness (PTP 7, PTP 9, CP)."""
    out: dict[str, Any] = {}
    for order in (9, 7):
        out[f"exact_{order}"] = float(np.abs(open_loop_ff(order=order)).max())
    out["exact_9_friction"] = float(np.abs(open_loop_ff(order=9, friction=True)).max())
    out["exact_9_jacobi"] = float(np.abs(open_loop_ff("jacobi", {"ref_lead": 0.0, "u_delay": 1.0})).max())
    out["jumps"] = {
        "PTP, 7th order": reference_jumps({"ptp_order": 7}, 0.5),
        "PTP, 9th order": reference_jumps({"ptp_order": 9}, 0.5),
        "CP square": reference_jumps({"mode": 2}, 2.3),
    }
    return out


def inversion_markdown(s: Mapping[str, Any]) -> list[str]:
    """The inversion rows of summary.md."""
    lines = [
        "## Elastic-joint feedforward: the inversion alone (servo gains zero, TVFB off, open loop)",
        "",
        "Largest |θ_L − q_ref| over one PTP move and 0.2 s of dwell: "
        f"{s['exact_9']:.2e} rad (9th-order profile, friction off; Jacobi master with ref_lead 0, "
        f"u_delay 1: {s['exact_9_jacobi']:.2e} rad), {s['exact_9_friction']:.2e} rad with stick-slip "
        f"friction in plant and model, {s['exact_7']:.2e} rad with the 7th-order profile (its snap jumps).",
        "",
        "| reference | largest one-sample change of q̇ / q̈ / q⃛ / q'''' (rad/s^k) | largest snap (rad/s⁴) | "
        "largest snap change at (s) |",
        "|---|---|---|---|",
    ]
    for k, j in s["jumps"].items():
        lines.append(
            f"| {k} | {j['d1_max']:.3g} / {j['d2_max']:.3g} / {j['d3_max']:.3g} / {j['d4_max']:.3g} | "
            f"{j['snap_max']:.4g} | {j['snap_jump_t']:.4f} |"
        )
    lines.append("")
    return lines
