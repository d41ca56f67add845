"""Figures of the paper's experiments, drawn from result arrays only (no simulation here)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ejcosim.formats.results import Run, column  # noqa: E402
from ejcosim.names import EJR, MC, TG, TM  # noqa: E402


def _measured(r: np.ndarray, var: str = "p_tip_est") -> np.ndarray | None:
    """The tip monitor's ``var`` (the measured tip) of a result, or None if it was not recorded."""
    return column(r, f"{TM}.{var}") if f"{TM}.{var}[1]" in r.dtype.names else None


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_ptp_references(run: Run, path: Path) -> Path:
    """Fig. 8: the PTP joint references (deg)."""
    t = run.result["time"]
    q = np.degrees(column(run.result, f"{TG}.q_ref"))
    fig, ax = plt.subplots(figsize=(8, 4))
    for j in range(6):
        ax.plot(t, q[:, j] - q[0, j], label=f"joint {j + 1}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("q_ref − q_A (deg)")
    ax.set_title("Fig. 8: PTP reciprocal move references")
    ax.legend(ncol=3)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_ptp_currents(runs: Mapping[str, Run], path: Path) -> Path:
    """Fig. 9: motor current references of joints 1-3 with/without TVFB, and the FF components."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    on, off = runs["FF + TVFB"], runs["FF only"]
    t = on.result["time"]
    for j, ax in enumerate(axes):
        ax.plot(t, column(off.result, f"{MC}.u")[:, j], label="u, without TVFB", lw=1)
        ax.plot(t, column(on.result, f"{MC}.u")[:, j], label="u, with TVFB", lw=1)
        ax.plot(t, column(on.result, f"{MC}.tau_FF2")[:, j], "--", label="τ_FF2 (rigid-joint model)", lw=1)
        ax.plot(t, column(on.result, f"{MC}.tau_TVFB")[:, j], ":", label="τ_TVFB", lw=1)
        ax.set_ylabel(f"joint {j + 1} (V)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    axes[0].set_title("Fig. 9: motor current references and feedforward components")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def fig_ptp_tip(runs: Mapping[str, Run], path: Path) -> Path:
    """Fig. 10: vertical arm-tip position (link side, measured if recorded, virtual motor, reference)
    ± TVFB."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for ax, label in zip(axes, ("FF only", "FF + TVFB"), strict=True):
        r = runs[label].result
        t = r["time"]
        z0 = column(r, f"{TG}.p_ref")[0, 2]
        ax.plot(t, (column(r, f"{EJR}.p_tip")[:, 2] - z0) * 1e3, label="arm tip (link side, true)")
        est = _measured(r)
        if est is not None:
            ax.plot(t, (est[:, 2] - z0) * 1e3, ":", lw=1.2,
                    label="arm tip measured (accelerometer, encoders)")
        ax.plot(t, (column(r, f"{EJR}.p_motor_tip")[:, 2] - z0) * 1e3, "--", label="virtual motor")
        ax.plot(t, (column(r, f"{TG}.p_ref")[:, 2] - z0) * 1e3, "-.", label="reference")
        ax.set_ylabel("z − z_ref(0) (mm)")
        m = runs[label].metrics
        ax.set_title(f"{label}: residual RMS {m['rms_um_1']:.1f} / {m['rms_um_2']:.1f} µm")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 10: vertical arm-tip position with and without TVFB")
    return _save(fig, path)


def fig_cp_path(runs: Mapping[str, Run], path: Path) -> Path:
    """Fig. 11: the CP square in the X0-Y0 plane (reference and tip)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    ref = column(next(iter(runs.values())).result, f"{TG}.p_ref")
    ax.plot(ref[:, 0], ref[:, 1], "k--", label="reference", lw=1)
    for label, run in runs.items():
        p = column(run.result, f"{EJR}.p_tip")
        ax.plot(p[:, 0], p[:, 1], label=label, lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x0 (m)")
    ax.set_ylabel("y0 (m)")
    ax.set_title("Fig. 11: 0.2 m square CP path")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_cp_velocity(run: Run, path: Path) -> Path:
    """Fig. 12: base-frame velocity references of the CP path."""
    t = run.result["time"]
    v = column(run.result, f"{TG}.v_ref")
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, n in enumerate("xyz"):
        ax.plot(t, v[:, k], label=f"v_{n}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("velocity reference (m/s)")
    ax.set_title("Fig. 12: base-frame velocity references")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_cp_corner(runs: Mapping[str, Run], corner: np.ndarray, path: Path, half: float = 0.004) -> Path:
    """Fig. 13: tip path in the X0-Y0 plane around a corner (±half m)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    ref = column(next(iter(runs.values())).result, f"{TG}.p_ref")
    sel = np.all(np.abs(ref[:, :2] - corner[:2]) < half, axis=1)
    ax.plot(ref[sel, 0] * 1e3, ref[sel, 1] * 1e3, "k--", label="reference")
    for label, run in runs.items():
        p = column(run.result, f"{EJR}.p_tip")
        s = np.all(np.abs(p[:, :2] - corner[:2]) < half, axis=1)
        line = ax.plot(p[s, 0] * 1e3, p[s, 1] * 1e3, ".", ms=1.5, label=label)[0]
        est = _measured(run.result)
        if est is not None:
            s = np.all(np.abs(est[:, :2] - corner[:2]) < half, axis=1)
            ax.plot(est[s, 0] * 1e3, est[s, 1] * 1e3, "-", lw=0.6, color=line.get_color(), alpha=0.7,
                    label=f"{label}, measured")
    ax.set_aspect("equal")
    ax.set_xlabel("x0 (mm)")
    ax.set_ylabel("y0 (mm)")
    ax.set_title("Fig. 13: accuracy around corner P4")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_cp_vertical(runs: Mapping[str, Run], path: Path, t_end: float | None = None) -> Path:
    """Fig. 14/15: vertical tip velocity during the path and residual vibration at P1."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    for label, run in runs.items():
        r = run.result
        t = r["time"]
        line = axes[0].plot(t, column(r, f"{EJR}.v_tip")[:, 2] * 1e3, label=label, lw=1)[0]
        z = column(r, f"{EJR}.p_tip")[:, 2]
        sel = t >= (t_end if t_end is not None else t[-1] - 0.5)
        axes[1].plot(t[sel], (z[sel] - z[-1]) * 1e6, label=label, lw=1, color=line.get_color())
        v_est, p_est = _measured(r, "v_tip_est"), _measured(r)
        if v_est is not None and p_est is not None:
            axes[0].plot(t, v_est[:, 2] * 1e3, ":", lw=1, color=line.get_color(), label=f"{label}, measured")
            axes[1].plot(t[sel], (p_est[sel, 2] - p_est[-1, 2]) * 1e6, ":", lw=1, color=line.get_color(),
                         label=f"{label}, measured")
    axes[0].set_ylabel("v_z tip (mm/s)")
    axes[0].set_title("Fig. 14: vertical tip velocity during the CP path")
    axes[1].set_ylabel("z − z_final (µm)")
    axes[1].set_xlabel("time (s)")
    axes[1].set_title("Fig. 15: residual vibration at the final position P1")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_step(runs: Mapping[str, Run], joint: int, path: Path, title: str) -> Path:
    """Figs. 6/7: motor velocity and the observer's link velocity vs the true one, ± TVFB."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    j = joint - 1
    for label, run in runs.items():
        r = run.result
        t = r["time"]
        axes[0].plot(t, column(r, f"{EJR}.omega_M")[:, j], label=f"θ̇_M {label}", lw=1)
        axes[1].plot(t, column(r, f"{EJR}.omega_L")[:, j], label=f"θ̇_L true, {label}", lw=1)
        axes[1].plot(t, column(r, f"{MC}.omega_L_hat")[:, j], "--", label=f"θ̇_L observer, {label}", lw=1)
    axes[0].set_ylabel(f"motor velocity {joint} (rad/s)")
    axes[1].set_ylabel(f"link velocity {joint} (rad/s)")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(title)
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_ptp_tip_error(runs: Mapping[str, Run], moves: list[tuple[float, float]], T_dwell: float,
                      path: Path) -> Path:
    """Fig. 10 in error form: the vertical tip error z_ref − z_tip (µm) over the run, and
    zoomed on the dwell after the first move, rigid vs elastic feedforward."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 10))
    a, b = moves[0][1], moves[0][1] + T_dwell
    for label, run in runs.items():
        r = run.result
        t = r["time"]
        e = column(r, f"{TG}.p_ref") - column(r, f"{EJR}.p_tip")
        axes[0].semilogy(t, np.maximum(np.linalg.norm(e, axis=1) * 1e6, 1e-3), label=label, lw=1)
        sel = (t >= a) & (t <= b)
        axes[1].plot(t[sel], e[sel, 2] * 1e6, label=label, lw=1)
        if label.startswith("elastic"):
            axes[2].plot(t[sel], e[sel, 2] * 1e6, label=label, lw=1)
    axes[0].set_ylabel("|p_ref − p_tip| (µm)")
    axes[0].set_title("Fig. 10e: PTP tip error, rigid vs elastic-joint feedforward (9th-order profile)")
    axes[1].set_ylabel("z_ref − z_tip (µm)")
    axes[1].set_title("dwell after move 1")
    axes[2].set_ylabel("z_ref − z_tip (µm)")
    axes[2].set_title("dwell after move 1, elastic FF only")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_stuck_start(runs: Mapping[str, np.ndarray], t_move: float, T_move: float, path: Path) -> Path:
    """The first move from a friction-stuck rest (plant started sagged, 0.5 s hold), elastic FF:
    the 3-D tip error |p_ref − p_tip| (µm, log scale) against time, the controller before and
    after (``runs``: label → result)."""
    fig, ax = plt.subplots(1, 1, figsize=(9, 4.5))
    for label, r in runs.items():
        e = np.linalg.norm(column(r, f"{TG}.p_ref") - column(r, f"{EJR}.p_tip"), axis=1)
        ax.semilogy(r["time"], np.maximum(e * 1e6, 1e-3), label=label, lw=1)
    ax.axvspan(t_move, t_move + T_move, color="0.9", label="move")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|p_ref − p_tip| (µm)")
    ax.set_title("Elastic FF, first move from a friction-stuck rest (start sagged, 0.5 s hold)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def fig_sensitivity(points: list[dict[str, float]], path: Path) -> Path:
    """Tip error during the moves and residual vibration against the controller model's error
    (k_G scale; link masses ±10 % as separate markers), rigid vs elastic FF."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ff, style in (("rigid", "o-"), ("elastic", "s-")):
        kg = sorted((p for p in points if p["ff"] == ff and p["mass"] == 1.0), key=lambda p: p["k_G"])
        ms = [p for p in points if p["ff"] == ff and p["mass"] != 1.0]
        for ax, key in zip(axes, ("move_max_um", "residual_um"), strict=True):
            ax.semilogy([100 * (p["k_G"] - 1) for p in kg], [p[key] for p in kg], style,
                        label=f"{ff} FF, k_G error")
            ax.semilogy([100 * (p["mass"] - 1) for p in ms], [p[key] for p in ms], style[0], mfc="none", ms=9,
                        label=f"{ff} FF, link-mass error")
    axes[0].set_ylabel("PTP tip error during the moves, max (µm)")
    axes[1].set_ylabel("PTP residual vibration, RMS over the dwell (µm)")
    for ax in axes:
        ax.set_xlabel("controller model error (%)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle("Sensitivity of the feedforward to the controller's model (plant nominal, TVFB on)")
    return _save(fig, path)
