"""Figures of merit of closed-loop runs, from their result arrays only (SPEC sections 4, 5): the
PTP move's residual vibration and tip error, the observer's error, the CP path's distances. Units:
SI inside; each figure states its own (µm, mm, dB, s)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ejcosim.formats.results import Run, column
from ejcosim.names import EJR, MC, TG


@dataclass(frozen=True)
class PTPTiming:
    """Timing of the PTP reciprocal move (s)."""

    t_start: float  #: first move starts
    T_move: float  #: duration of one move
    T_dwell: float  #: dwell at each end

    def move_windows(self, n: int = 2) -> list[tuple[float, float]]:
        """(start, end) of the first n moves."""
        out = []
        for k in range(n):
            t0 = self.t_start + k * (self.T_move + self.T_dwell)
            out.append((t0, t0 + self.T_move))
        return out


def residual_vibration(run: Run, timing: PTPTiming, band: float = 10e-6) -> dict[str, float]:
    """Residual vibration of the vertical tip position after each of the two moves.

    Over the dwell after the reference stops: RMS of z_tip minus its final value (the mean of the
    last 50 ms of the dwell), in µm; settling time to ±``band`` around it (s, from the end of the
    move; NaN if it never settles within the dwell).
    """
    t = run.result["time"]
    z = column(run.result, f"{EJR}.p_tip")[:, 2]
    out: dict[str, float] = {}
    for k, (_, t_end) in enumerate(timing.move_windows(2), start=1):
        if t_end + timing.T_dwell > t[-1] + 1e-9:  # this move's dwell is not in the run
            break
        sel = (t >= t_end) & (t <= t_end + timing.T_dwell)
        tt, zz = t[sel], z[sel]
        final = zz[tt >= tt[-1] - 0.05].mean()
        dev = zz - final
        out[f"rms_um_{k}"] = float(np.sqrt(np.mean(dev**2)) * 1e6)
        outside = np.nonzero(np.abs(dev) > band)[0]
        if len(outside) == 0:
            out[f"settle_s_{k}"] = 0.0
        elif outside[-1] == len(dev) - 1:
            out[f"settle_s_{k}"] = float("nan")
        else:
            out[f"settle_s_{k}"] = float(tt[outside[-1] + 1] - t_end)
    return out


def tip_error_ptp(run: Run, timing: PTPTiming) -> dict[str, float]:
    """Tip error |p_tip - p_ref| during the moves: maximum and RMS (mm)."""
    t = run.result["time"]
    err = np.linalg.norm(column(run.result, f"{EJR}.p_tip") - column(run.result, f"{TG}.p_ref"), axis=1)
    sel = np.zeros_like(t, dtype=bool)
    for a, b in timing.move_windows(2):
        sel |= (t >= a) & (t <= b)
    return {"max_mm": float(err[sel].max() * 1e3), "rms_mm": float(np.sqrt(np.mean(err[sel] ** 2)) * 1e3)}


def observer_error(run: Run, timing: PTPTiming) -> dict[str, float]:
    """RMS of omega_L_hat minus the true link velocity one sample earlier, relative to the RMS
    link velocity, during the moves and (absolute, rad/s) in the dwells."""
    t = run.result["time"]
    est = column(run.result, f"{MC}.omega_L_hat")[1:]
    true = column(run.result, f"{EJR}.omega_L")[:-1]
    t = t[1:]
    move = np.zeros_like(t, dtype=bool)
    for a, b in timing.move_windows(2):
        move |= (t >= a) & (t <= b)
    dwell = ~move & (t > timing.t_start)
    e = est - true
    rel = np.sqrt(np.mean(e[move] ** 2)) / np.sqrt(np.mean(true[move] ** 2))
    return {"move_rel": float(rel), "dwell_rms": float(np.sqrt(np.mean(e[dwell] ** 2)))}


def db(a: float, b: float) -> float:
    """20 log10(a / b) (dB)."""
    return float(20 * np.log10(a / b))


def path_distance(p: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Distance (m) of each point of p (N×3) to the polyline through the reference points."""
    a, b = ref[:-1], ref[1:]
    d = b - a
    keep = np.linalg.norm(d, axis=1) > 1e-12
    a, d = a[keep], d[keep]
    if len(a) == 0:
        return np.linalg.norm(p - ref[0], axis=1)
    out = np.empty(len(p))
    dd = np.einsum("ij,ij->i", d, d)
    for i in range(0, len(p), 256):
        pp = p[i:i + 256, None, :]
        s = np.clip(np.einsum("nij,ij->ni", pp - a, d) / dd, 0.0, 1.0)
        dist = np.linalg.norm(pp - (a + s[..., None] * d), axis=2)
        out[i:i + 256] = dist.min(axis=1)
    return out


def cp_window(run: Run) -> tuple[float, float]:
    """(start, end) of the path motion (s): where the tip reference velocity is non-zero."""
    t = run.result["time"]
    moving = np.nonzero(np.linalg.norm(column(run.result, f"{TG}.v_ref"), axis=1) > 1e-9)[0]
    return float(t[moving[0]]), float(t[moving[-1]])


def cp_metrics(run: Run) -> dict[str, float]:
    """CP: distance of the tip to the reference path during the motion (max, RMS in mm), the same in
    the X0-Y0 plane (``xy_*``: corner cutting, without the vertical sag), distance to the reference
    point (the lag included: ``point_*``), and the residual vibration at P1 after it (RMS of z
    minus its final value, µm)."""
    t = run.result["time"]
    t0, t1 = cp_window(run)
    sel = (t >= t0) & (t <= t1)
    ref = column(run.result, f"{TG}.p_ref")
    p = column(run.result, f"{EJR}.p_tip")
    dist = path_distance(p[sel], ref[sel][::4])
    dist_xy = path_distance(p[sel][:, :2], ref[sel][::4][:, :2])
    point = np.linalg.norm(p[sel] - ref[sel], axis=1)
    z = p[t > t1, 2]
    final = z[-200:].mean()
    return {"max_mm": float(dist.max() * 1e3), "rms_mm": float(np.sqrt(np.mean(dist**2)) * 1e3),
            "xy_max_mm": float(dist_xy.max() * 1e3), "xy_rms_mm": float(np.sqrt(np.mean(dist_xy**2)) * 1e3),
            "point_max_mm": float(point.max() * 1e3), "point_rms_mm": float(np.sqrt(np.mean(point**2)) * 1e3),
            "residual_rms_um": float(np.sqrt(np.mean((z - final) ** 2)) * 1e6)}
