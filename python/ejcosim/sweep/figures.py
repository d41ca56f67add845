"""Figures of merit of one sweep run: the experiments' own functions, plus the peak command.

Residual vibration, settling time and the PTP tip error are
:func:`ejcosim.experiments.runs.residual_vibration` and :func:`~ejcosim.experiments.runs.tip_error_ptp`;
the CP path figures :func:`~ejcosim.experiments.runs.cp_metrics`. The peak command (not an experiment
figure) is :func:`peak_command`.
"""

from __future__ import annotations

import numpy as np

from ejcosim.experiments.runs import EJR, MC, TG, Run, column
from ejcosim.metrics import PTPTiming, cp_metrics, residual_vibration, tip_error_ptp

__all__ = ["COLUMNS", "OUTPUTS", "UNITS", "compute", "outputs_for", "peak_command"]

#: The table columns of each named figure.
COLUMNS: dict[str, tuple[str, ...]] = {
    "residual_vibration": ("residual_rms_um_1", "residual_rms_um_2"),
    "settling_time": ("settle_s_1", "settle_s_2"),
    "tip_error": ("tip_max_mm", "tip_rms_mm"),
    "peak_command": ("u_peak_V", "u_peak_joint"),
    "cp_path": ("cp_max_mm", "cp_rms_mm", "cp_xy_max_mm", "cp_xy_rms_mm", "cp_point_max_mm",
                "cp_point_rms_mm", "cp_residual_rms_um"),
}
#: Units of the columns, for plots.
UNITS = {"residual_rms_um_1": "µm", "residual_rms_um_2": "µm", "settle_s_1": "s", "settle_s_2": "s",
         "tip_max_mm": "mm", "tip_rms_mm": "mm", "u_peak_V": "V", "u_peak_joint": "",
         "cp_max_mm": "mm", "cp_rms_mm": "mm", "cp_xy_max_mm": "mm", "cp_xy_rms_mm": "mm",
         "cp_point_max_mm": "mm", "cp_point_rms_mm": "mm", "cp_residual_rms_um": "µm"}

#: The signals each figure needs recorded.
OUTPUTS: dict[str, tuple[str, ...]] = {
    "residual_vibration": (f"{EJR}.p_tip",),
    "settling_time": (f"{EJR}.p_tip",),
    "tip_error": (f"{EJR}.p_tip", f"{TG}.p_ref"),
    "peak_command": (f"{MC}.u",),
    "cp_path": (f"{EJR}.p_tip", f"{TG}.p_ref", f"{TG}.v_ref"),
}


def outputs_for(figures: tuple[str, ...]) -> tuple[str, ...]:
    """The recorded signals the figures need (each once, in a fixed order)."""
    out: list[str] = []
    for f in figures:
        out += [o for o in OUTPUTS[f] if o not in out]
    return tuple(out)


def peak_command(run: Run) -> dict[str, float]:
    """Largest |u| of the controller's command over the run (V) and its joint (1-based)."""
    u = np.abs(column(run.result, f"{MC}.u"))
    u = u.reshape(len(u), -1)
    k = int(np.argmax(u.max(axis=0)))
    return {"u_peak_V": float(u[:, k].max()), "u_peak_joint": float(k + 1)}


def compute(run: Run, figures: tuple[str, ...], timing: PTPTiming | None) -> dict[str, float]:
    """The named figures of one run as table columns (NaN where a figure is undefined, e.g. a
    settling time not reached within the dwell, or a move whose dwell is not in the run)."""
    out: dict[str, float] = {}
    if {"residual_vibration", "settling_time"} & set(figures):
        rv = residual_vibration(run, timing)
        if "residual_vibration" in figures:
            for k in (1, 2):
                out[f"residual_rms_um_{k}"] = rv.get(f"rms_um_{k}", float("nan"))
        if "settling_time" in figures:
            for k in (1, 2):
                out[f"settle_s_{k}"] = rv.get(f"settle_s_{k}", float("nan"))
    if "tip_error" in figures:
        te = tip_error_ptp(run, timing)
        out["tip_max_mm"], out["tip_rms_mm"] = te["max_mm"], te["rms_mm"]
    if "peak_command" in figures:
        out.update(peak_command(run))
    if "cp_path" in figures:
        out.update({f"cp_{k}": v for k, v in cp_metrics(run).items()})
    return out
