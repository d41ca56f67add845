"""Co-simulation checks of the linear predictions (the project's master, the three FMUs).

:func:`kick_growth`: the arm held at rest at a posture (trajectory mode 3, the hold posture q_A =
the posture, the plant starting there), Coulomb friction off, a small motor-velocity step on one
joint; the growth of the oscillation after it is the ratio of the RMS TVFB torque command in a
late window to that in an early one: below 1 the loop decays, above 1 it grows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ejcosim.constants import STEP
from ejcosim.experiments.runs import column, run_closed_loop, switches
from ejcosim.master.execution import MasterError
from ejcosim.names import MC, TG


def kick_growth(q: np.ndarray, k_TV: Sequence[float], joint: int = 2, velocity: float = 0.5,
                duration: float = 0.02, windows: tuple[tuple[float, float], ...] = ((0.15, 0.35), (0.8, 1.0)),
                extra: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, float]:
    """RMS of MotionController.tau_TVFB (all joints, V) in the two ``windows`` (s after the
    step's end) and their ratio ``growth`` (``inf`` if an FMU stops the run because a state
    diverged); the step: ``velocity`` (rad/s, motor side) on
    ``joint`` (1..6) for ``duration`` s from t = 0.05 s. Friction off, the encoder ideal."""
    p = switches(tvfb=True, ff=True, friction=False, k_TV=list(k_TV), q_start=np.asarray(q, float))
    p[TG] = {"mode": 3, "q_A": list(map(float, q)), "step_joint": int(joint),
             "step_velocity": float(velocity), "step_time": 0.05, "step_duration": float(duration)}
    for comp, values in (extra or {}).items():
        p.setdefault(comp, {}).update(values)
    t_end = 0.05 + duration
    stop = t_end + windows[-1][1] + 1e-3
    stop = np.ceil(stop / STEP) * STEP
    try:
        run = run_closed_loop(float(stop), p, "kick", outputs=(f"{MC}.tau_TVFB",))
    except MasterError as e:  # the FMUs refuse a diverging state (omega_M_max): it grew
        if "diverged" not in str(e):
            raise
        return {"early": float("nan"), "late": float("inf"), "growth": float("inf"), "finite": 0.0}
    t = run.result["time"]
    tv = column(run.result, f"{MC}.tau_TVFB")
    rms = []
    for a, b in windows:
        sel = (t >= t_end + a) & (t <= t_end + b)
        rms.append(float(np.sqrt(np.mean(np.sum(tv[sel] ** 2, axis=1)))))
    finite = bool(np.all(np.isfinite(tv)))
    return {"early": rms[0], "late": rms[-1], "growth": rms[-1] / rms[0] if rms[0] > 0 else float("inf"),
            "finite": float(finite)}
