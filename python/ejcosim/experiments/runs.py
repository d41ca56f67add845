"""The paper's experiments on the closed loop, run with the fmpy master (SPEC sections 4, 5, 10).

Each function runs the three FMUs and returns result arrays and figures of merit; the figures
are drawn by :mod:`ejcosim.experiments.plotting` from those arrays only. Units: SI inside; figures of merit
state theirs (µm, mm, dB, s).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim import paths
from ejcosim.constants import Q_A
from ejcosim.experiments.tip import MONITOR_OUTPUTS, tip_metrics
from ejcosim.formats.results import Run, column  # noqa: F401 - re-exported: experiments.Run, experiments.column
from ejcosim.master.fmu import parameter_defaults
from ejcosim.metrics import (
    PTPTiming,
    cp_metrics,
    cp_window,
    db,
    observer_error,
    residual_vibration,
    tip_error_ptp,
)
from ejcosim.names import EJR, MC, TG
from ejcosim.system.paper import default_system
from ejcosim.system.postures import deflected_start, initial_posture

#: Signals recorded in every closed-loop run.
OUTPUTS = (
    f"{TG}.q_ref", f"{TG}.qd_ref", f"{TG}.p_ref", f"{TG}.v_ref",
    f"{MC}.u", f"{MC}.tau_FF", f"{MC}.tau_FF1", f"{MC}.tau_FF2", f"{MC}.tau_TVFB",
    f"{MC}.omega_L_hat", f"{MC}.omega_M_hat",
    f"{EJR}.theta_M", f"{EJR}.omega_M", f"{EJR}.theta_L", f"{EJR}.omega_L",
    f"{EJR}.p_tip", f"{EJR}.v_tip", f"{EJR}.p_motor_tip",
)
#: The same with the tip monitor's signals (runs with the fourth component).
MONITORED_OUTPUTS = OUTPUTS + MONITOR_OUTPUTS


def defaults(model: str, fmu_dir: Path | None = None) -> dict[str, float]:
    """Start values (= compiled defaults) of a built FMU's parameters, by scalar name
    (:func:`ejcosim.master.fmu.parameter_defaults` of :func:`ejcosim.paths.fmu_path`)."""
    return parameter_defaults(paths.fmu_path(model, fmu_dir))


def run_closed_loop(stop_time: float, parameters: Mapping[str, Mapping[str, Any]], label: str = "",
                    algorithm: str = "gauss-seidel", outputs: tuple[str, ...] | None = None,
                    stimuli: tuple = (), order: tuple[str, ...] | None = None, stamps: bool = True,
                    monitor: bool = False) -> Run:
    """Run the paper's closed loop with parameter overrides (``order``, ``stamps``, ``monitor``:
    see :func:`ejcosim.system.paper.default_system`; with the monitor :data:`MONITORED_OUTPUTS` are
    recorded unless ``outputs`` says otherwise)."""
    params = {k: dict(v) for k, v in parameters.items()}
    outputs = outputs if outputs is not None else (MONITORED_OUTPUTS if monitor else OUTPUTS)
    system = default_system(algorithm=algorithm, order=order, stamps=stamps, monitor=monitor)
    result = system.run(stop_time, params, outputs, stimuli=stimuli)
    return Run(label, params, result)




def switches(tvfb: bool = True, ff: bool = True, friction: bool = True, deflection: bool = False,
             k_TV: list[float] | None = None, q_start: np.ndarray | None = None) -> dict[str, dict[str, Any]]:
    """Parameter overrides for the usual on/off comparisons; ``q_start``: the link-side start
    posture when it is not the default q_A (the plant's q0 follows, deflected if compensating)."""
    mc: dict[str, Any] = {"enable_TVFB": tvfb, "enable_FF": ff, "deflection_compensation": deflection}
    p: dict[str, dict[str, Any]] = {MC: mc, EJR: {}}
    if k_TV is not None:
        mc["k_TV"] = list(k_TV)
    if not friction:
        p[EJR]["f_M"] = [0.0] * 6
        mc["f_M"] = [0.0] * 6
    if deflection or q_start is not None:
        q = np.array(Q_A) if q_start is None else np.asarray(q_start)
        p[EJR]["q0"] = list(deflected_start(q) if deflection else q)
    return p


# ---------------------------------------------------------------------------------------- PTP




def ptp_timing(parameters: Mapping[str, Mapping[str, Any]]) -> PTPTiming:
    """PTP timing from the trajectory defaults and overrides."""
    d = defaults(TG)
    over = parameters.get(TG, {})
    return PTPTiming(float(over.get("t_start", d["t_start"])), float(over.get("T_move", d["T_move"])),
                     float(over.get("T_dwell", d["T_dwell"])))








def ptp_tip_metrics(run: Run, timing: PTPTiming) -> dict[str, float]:
    """The measured-tip figures of a monitored PTP run (:func:`ejcosim.experiments.tip.tip_metrics`)."""
    moves = timing.move_windows(2)
    return tip_metrics(run.result, moves, [(b, b + timing.T_dwell) for _, b in moves])


def ptp_runs(friction: bool = True, k_TV: list[float] | None = None, deflection: bool = False,
             extra: Mapping[str, Mapping[str, Any]] | None = None, monitor: bool = False) -> dict[str, Run]:
    """The PTP move with and without TVFB and feedforward (Figs. 8-10); ``monitor``: with the tip
    monitor and its figures of merit."""
    runs: dict[str, Run] = {}
    cases = {"FF + TVFB": (True, True), "FF only": (False, True), "TVFB only": (True, False),
             "neither": (False, False)}
    for label, (tvfb, ff) in cases.items():
        p = switches(tvfb=tvfb, ff=ff, friction=friction, k_TV=k_TV, deflection=deflection)
        for comp, values in (extra or {}).items():
            p.setdefault(comp, {}).update(values)
        timing = ptp_timing(p)
        stop = timing.t_start + 2 * (timing.T_move + timing.T_dwell)
        run = run_closed_loop(stop, p, label, monitor=monitor)
        run.metrics.update(residual_vibration(run, timing))
        run.metrics.update(tip_error_ptp(run, timing))
        if monitor:
            run.metrics.update(ptp_tip_metrics(run, timing))
        runs[label] = run
    return runs




# ---------------------------------------------------------------------------------------- CP










def cp_tip_metrics(run: Run) -> dict[str, float]:
    """The measured-tip figures of a monitored CP run: the path is the move, the rest after it the
    dwell (:func:`ejcosim.experiments.tip.tip_metrics`)."""
    t0, t1 = cp_window(run)
    return tip_metrics(run.result, [(t0, t1)], [(t1, float(run.result["time"][-1]))])


def cp_runs(dwell_after: float = 0.6, deflection: bool = False, monitor: bool = False) -> dict[str, Run]:
    """The CP square with and without TVFB and feedforward (Figs. 11-15); ``monitor``: with the tip
    monitor and its figures of merit."""
    tg = {"mode": 2}
    q0 = initial_posture(tg)
    stop = 2.3 + dwell_after
    runs: dict[str, Run] = {}
    for label, (tvfb, ff) in {"FF + TVFB": (True, True), "FF only": (False, True),
                              "TVFB only": (True, False), "neither": (False, False)}.items():
        p = switches(tvfb=tvfb, ff=ff, deflection=deflection, q_start=q0)
        p[TG] = dict(tg)
        run = run_closed_loop(stop, p, label, monitor=monitor)
        run.metrics.update(cp_metrics(run))
        if monitor:
            run.metrics.update(cp_tip_metrics(run))
        runs[label] = run
    return runs


# ------------------------------------------------------------------- velocity step, disturbance


def step_runs(joint: int = 2, velocity: float = 50.0, duration: float = 0.3) -> dict[str, Run]:
    """Motor-velocity step on one joint (Fig. 6a/7), with and without TVFB, feedforward off as
    in the paper's step tests."""
    runs: dict[str, Run] = {}
    for label, tvfb in (("without TVFB", False), ("with TVFB", True)):
        p = switches(tvfb=tvfb, ff=False)
        p[TG] = {"mode": 3, "step_joint": joint, "step_velocity": velocity, "step_duration": duration}
        runs[label] = run_closed_loop(0.1 + duration + 0.4, p, label)
    return runs


def disturbance_runs(joint: int = 2, torque: float = 50.0, t_on: float = 0.1,
                     t_off: float = 0.4) -> dict[str, Run]:
    """Link-side disturbance torque step on one joint at rest (Fig. 6b), with and without TVFB."""
    runs: dict[str, Run] = {}
    stim = ((t_on, f"{EJR}.tau_dist[{joint}]", torque), (t_off, f"{EJR}.tau_dist[{joint}]", 0.0))
    for label, tvfb in (("without TVFB", False), ("with TVFB", True)):
        p = switches(tvfb=tvfb)
        p[TG] = {"mode": 3, "step_velocity": 0.0}
        runs[label] = run_closed_loop(t_off + 0.5, p, label, stimuli=stim)
    return runs


# ---------------------------------------------------------------------------- the whole set


def _csv(run: Run, path: Path, prefixes: tuple[str, ...], every: int = 4) -> Path:
    """Write the chosen columns of a run, every ``every``-th sample, as CSV."""
    from ejcosim.master.execution import write_csv

    names = ["time"] + [n for n in run.result.dtype.names if n.startswith(prefixes)]
    return write_csv(run.result[names][::every], path)


def run_steps(out: Path, say: Any) -> None:
    """Figs. 6 and 7: velocity step and disturbance responses."""
    from ejcosim.experiments import plotting

    say("velocity step and disturbance (Figs. 6, 7) ...")
    steps = step_runs()
    plotting.fig_step(steps, 2, out / "fig06_velocity_step.png", "Fig. 6a/7: motor-velocity step on joint 2")
    dist = disturbance_runs()
    plotting.fig_step(dist, 2, out / "fig06b_disturbance.png", "Fig. 6b: disturbance torque step on joint 2")
    for name, runs in (("fig06_velocity_step", steps), ("fig06b_disturbance", dist)):
        for label, run in runs.items():
            _csv(run, out / f"{name}_{label.replace(' ', '_')}.csv",
                 (f"{EJR}.omega", f"{MC}.omega", f"{MC}.u"))



def run_ptp(out: Path, say: Any, summary: dict[str, Any]) -> None:
    """Figs. 8-10, the linearised loop and the TVFB tuning."""
    from ejcosim.experiments import plotting
    from ejcosim.model.closed_loop import Gains, track_mode, tune_tvfb, tvfb_gain_margin
    from ejcosim.model.paramsets import read_ssv

    say("PTP reciprocal move (Figs. 8-10) ...")
    ptp = ptp_runs(monitor=True)
    timing = ptp_timing({})
    plotting.fig_ptp_references(ptp["FF + TVFB"], out / "fig08_ptp_references.png")
    plotting.fig_ptp_currents(ptp, out / "fig09_ptp_currents.png")
    plotting.fig_ptp_tip(ptp, out / "fig10_ptp_tip.png")
    for label, run in ptp.items():
        _csv(run, out / f"ptp_{label.replace(' ', '_').replace('+', 'and')}.csv",
             (f"{TG}.q_ref", f"{TG}.p_ref", f"{MC}.u", f"{MC}.tau", f"{EJR}.p_tip", f"{EJR}.p_motor_tip",
              f"{EJR}.p_acc", f"{EJR}.acc", "TipMonitor."))
    summary["ptp"] = {k: r.metrics for k, r in ptp.items()}
    summary["observer"] = observer_error(ptp["FF + TVFB"], timing)
    summary["tip_noise"] = tip_noise_floor()
    on = ptp["FF + TVFB"].result
    t = on["time"]
    move = np.zeros_like(t, dtype=bool)
    for a, b in timing.move_windows(2):
        move |= (t >= a) & (t <= b)
    u, f2 = column(on, f"{MC}.u")[move], column(on, f"{MC}.tau_FF2")[move]
    summary["ff_share"] = float(np.sqrt(np.mean((u - f2) ** 2)) / np.sqrt(np.mean(u**2)))
    ptp_nf = ptp_runs(friction=False)
    summary["ptp_no_friction"] = {k: r.metrics for k, r in ptp_nf.items()}
    ptp_dc = ptp_runs(deflection=True)
    summary["ptp_deflection"] = {k: r.metrics for k, r in ptp_dc.items()}

    say("linearised closed loop and TVFB tuning ...")
    plant = read_ssv(paths.parameter_set("TV800_nominal"))
    q = np.array(Q_A)
    g = Gains()
    m0, m1 = track_mode(plant, plant, q, g)
    gm = tvfb_gain_margin(plant, plant, q, g)
    tuned = tune_tvfb(plant, plant, q, g, k1=np.linspace(0.0, 0.3, 7), k2=np.linspace(0.0, 0.3, 13))
    summary["linear"] = {"f_without": m0.freq, "zeta_without": m0.zeta, "f_with": m1.freq,
                         "zeta_with": m1.zeta, "gain_margin": gm, "tuned_k_TV": tuned.k_TV.tolist(),
                         "tuned_zeta": tuned.zeta_with, "tuned_gain_margin": tuned.gain_margin}
    ptp_tuned = ptp_runs(k_TV=tuned.k_TV.tolist())
    summary["ptp_tuned"] = {k: r.metrics for k, r in ptp_tuned.items()}
    ptp_tuned_nf = ptp_runs(friction=False, k_TV=tuned.k_TV.tolist())
    summary["ptp_tuned_no_friction"] = {k: r.metrics for k, r in ptp_tuned_nf.items()}
    summary["settling"] = {"Table 2": settling_runs(), "tuned": settling_runs(tuned.k_TV.tolist())}



def run_cp(out: Path, say: Any, summary: dict[str, Any]) -> None:
    """Figs. 11-15: the CP square."""
    from ejcosim.experiments import plotting

    say("CP square (Figs. 11-15) ...")
    cp = cp_runs(monitor=True)
    plotting.fig_cp_path(cp, out / "fig11_cp_path.png")
    plotting.fig_cp_velocity(cp["FF + TVFB"], out / "fig12_cp_velocity.png")
    p4 = column(cp["FF + TVFB"].result, f"{TG}.p_ref")
    corner = p4[np.argmax(p4[:, 1] - p4[:, 0])]  # P4: largest y, smallest x
    pair = {k: cp[k] for k in ("FF + TVFB", "FF only")}
    plotting.fig_cp_corner({**pair, "no FF": cp["TVFB only"]}, corner, out / "fig13_cp_corner_P4.png")
    plotting.fig_cp_vertical(pair, out / "fig14_15_cp_vertical.png",
                             t_end=cp_window(cp["FF + TVFB"])[1])
    for label, run in cp.items():
        _csv(run, out / f"cp_{label.replace(' ', '_').replace('+', 'and')}.csv",
             (f"{TG}.p_ref", f"{TG}.v_ref", f"{EJR}.p_tip", f"{EJR}.v_tip", f"{MC}.u", f"{EJR}.p_acc",
              "TipMonitor."))
    summary["cp"] = {k: r.metrics for k, r in cp.items()}
    summary["cp_deflection"] = {k: r.metrics for k, r in cp_runs(deflection=True).items()}


def _settle(x: float) -> str:
    """A settling time (s) for a table; NaN means not settled within the dwell."""
    return "not in dwell" if np.isnan(x) else f"{x:.3f}"


def tip_noise_floor(duration: float = 3.0, t_from: float = 0.5) -> dict[str, float]:
    """The measured tip with the robot at rest (servo on, reference still, default sensor) for
    ``duration`` s: :func:`ejcosim.experiments.tip.rest_noise` from ``t_from`` s, the noise bound
    the sensor's figures imply (:func:`~ejcosim.experiments.tip.noise_bound_um`, high-passed as
    the figures of merit) and the smallest residual it resolves to 5 %."""
    from ejcosim.experiments import tip as tmm
    from ejcosim.names import TM

    p = switches()
    p[TG] = {"mode": 3, "step_velocity": 0.0}
    run = run_closed_loop(duration, p, "at rest", monitor=True)
    plant, mon = defaults(EJR), defaults(TM)
    out = tmm.rest_noise(run.result, t_from)
    out["bound_um"] = tmm.noise_bound_um(plant["acc_noise_psd"], mon["f_c"], int(mon["filter_order"]),
                                         float(run.result["time"][1] - run.result["time"][0]),
                                         bandwidth=plant["acc_bandwidth"])
    out["resolvable_um"] = tmm.resolvable_residual_um(max(out["hp_um"], out["bound_um"]))
    out["f_c"], out["f_hp"] = mon["f_c"], tmm.RESIDUAL_HP
    return out


def settling_runs(k_TV: list[float] | None = None, dwell: float = 2.0) -> dict[str, float]:
    """Settling time to ±10 µm after the first move with a long dwell: with/without TVFB, with and
    without Coulomb friction (s; NaN if not settled within ``dwell``)."""
    out = {}
    for fr in (True, False):
        for tvfb in (True, False):
            p = switches(tvfb=tvfb, friction=fr, k_TV=k_TV)
            p[TG] = {"T_dwell": dwell}
            timing = ptp_timing(p)
            run = run_closed_loop(timing.t_start + timing.T_move + timing.T_dwell, p)
            out[f"{'friction' if fr else 'no friction'}, {'TVFB' if tvfb else 'no TVFB'}"] = \
                residual_vibration(run, timing)["settle_s_1"]
    return out


def summary_markdown(s: Mapping[str, Any]) -> str:
    """The figures of merit as Markdown tables."""
    lines = ["# The paper's experiments: figures of merit", ""]

    def ptp_table(title: str, runs: Mapping[str, Mapping[str, float]]) -> None:
        lines.extend([f"## {title}", "",
                      "| case | residual RMS after move 1 / 2 (µm) | settling to ±10 µm (s) | "
                      "tip error during moves max / RMS (mm) |", "|---|---|---|---|"])
        for k, m in runs.items():
            lines.append(f"| {k} | {m['rms_um_1']:.1f} / {m['rms_um_2']:.1f} | "
                         f"{_settle(m['settle_s_1'])} / {_settle(m['settle_s_2'])} | "
                         f"{m['max_mm']:.2f} / {m['rms_mm']:.2f} |")
        on, off = runs["FF + TVFB"], runs["FF only"]
        lines.extend(["", f"TVFB: {db(on['rms_um_1'], off['rms_um_1']):+.1f} dB (move 1), "
                      f"{db(on['rms_um_2'], off['rms_um_2']):+.1f} dB (move 2); "
                      "feedforward divides the largest "
                      f"tip error by {runs['neither']['max_mm'] / on['max_mm']:.1f} (with TVFB) and "
                      f"{runs['TVFB only']['max_mm'] / runs['FF + TVFB']['max_mm']:.1f}.", ""])

    if "ptp" in s:
        _ptp_summary(s, lines, ptp_table)
    if "cp" in s:
        _cp_summary(s, lines)
    return "\n".join(lines)


def _ptp_summary(s: Mapping[str, Any], lines: list[str], ptp_table: Any) -> None:
    """The PTP, linearisation and observer parts of the summary."""
    ptp_table("PTP, Table 2 gains", s["ptp"])
    ptp_table("PTP, Table 2 gains, Coulomb friction zero", s["ptp_no_friction"])
    ptp_table("PTP, static deflection compensation", s["ptp_deflection"])
    ptp_table("PTP, TVFB gains tuned on the linearised loop", s["ptp_tuned"])
    ptp_table("PTP, tuned gains, Coulomb friction zero", s["ptp_tuned_no_friction"])
    lines.extend(["## Settling to ±10 µm after the first move (2 s dwell, FF on)", "",
                  "| TVFB gains | " + " | ".join(s["settling"]["Table 2"]) + " |",
                  "|---|" + "---|" * len(s["settling"]["Table 2"])])
    for gains, row in s["settling"].items():
        lines.append(f"| {gains} | " + " | ".join(_settle(v) for v in row.values()) + " |")
    lines.append("")
    lin = s["linear"]
    lines.extend(["## Linearised closed loop at [0, 90, 0, 0, 0, 0]°", "",
                  f"Dominant link mode: {lin['f_without']:.2f} Hz, ζ = {lin['zeta_without']:.3f} "
                  "without TVFB; "
                  f"{lin['f_with']:.2f} Hz, ζ = {lin['zeta_with']:.3f} with the Table 2 gains "
                  f"({lin['zeta_with'] / lin['zeta_without']:.2f}×), "
                  f"TVFB gain margin {lin['gain_margin']:.2f}. "
                  f"Tuned for a gain margin ≥ 2: k_TV = {[round(x, 3) for x in lin['tuned_k_TV']]}, "
                  f"ζ = {lin['tuned_zeta']:.3f}, gain margin {lin['tuned_gain_margin']:.2f}.", ""])
    ob = s["observer"]
    lines.extend([f"Observer (plant's own parameters): RMS error of the link-velocity estimate against the "
                  f"truth one sample earlier {100 * ob['move_rel']:.2f} % of the RMS link velocity "
                  "during the "
                  f"moves; {ob['dwell_rms']:.2e} rad/s RMS in the dwells.", "",
                  f"Feedforward share: RMS(u − τ_FF2) / RMS(u) = {s['ff_share']:.3f} during the moves.", ""])


def _cp_summary(s: Mapping[str, Any], lines: list[str]) -> None:
    """The CP part of the summary."""
    for key, title in (("cp", "CP square"), ("cp_deflection", "CP square, static deflection compensation")):
        lines.extend([f"## {title}", "", "| case | distance to the path max / RMS (mm) | "
                      "in the X0-Y0 plane (mm) | distance to the reference point max / RMS (mm) | "
                      "residual at P1 RMS (µm) |", "|---|---|---|---|---|"])
        for k, m in s[key].items():
            lines.append(f"| {k} | {m['max_mm']:.2f} / {m['rms_mm']:.2f} | {m['xy_max_mm']:.2f} / "
                         f"{m['xy_rms_mm']:.2f} | {m['point_max_mm']:.2f} / {m['point_rms_mm']:.2f} | "
                         f"{m['residual_rms_um']:.1f} |")
        lines.append("")
