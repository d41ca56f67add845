"""Validation of an identified parameter set on the FMUs (the acceptance checks of step 4).

* :func:`step_match` — the closed-loop velocity steps of the plant FMU carrying the identified
  set against those of the "real robot" (the plant FMU with its true parameters), both under the
  same controller: RMS of the θ̇_M difference relative to the RMS θ̇_M of the stepped joint,
  noise-free encoders on both sides so that only the models differ;
* :func:`tvfb_reduction` — the PTP residual vibration of the real robot with the controller's
  model (observer and feedforward) set to the identified parameters, against the same with its
  true parameters: the TVFB reduction 20 log10(RMS with TVFB / RMS without), both feedforward on;
* :func:`workspace_min_eig` — the smallest eigenvalue of M_L over a posture set.

The true parameters are the FMUs' defaults; these checks are the only place (with the report)
where a run of the real robot is compared with a model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.identification import acquire
from ejcosim.model.consistency import Consistency
from ejcosim.model.paramsets import PlantParameters, fmu_values
from ejcosim.names import EJR, MC


def step_match(
    p: PlantParameters,
    joints: tuple[int, ...] = (1, 2, 3, 4, 5, 6),
    velocity: float = 50.0,
    duration: float = 0.3,
    t_step: float = 0.05,
    after: float = 0.25,
    q0: np.ndarray | None = None,
    fmu_dir: str | Path | None = None,
    robot: dict[str, Any] | None = None,
) -> dict[int, dict[str, Any]]:
    """Per stepped joint: relative RMS difference of θ̇_M of that joint (``rel_rms``), the largest
    over all joints relative to the stepped joint's RMS (``rel_rms_all``), and both logs.

    The real robot is the plant FMU with ``robot``'s values (None: its own); the model is the plant
    FMU with the set ``p``; both driven by the same, unchanged controller (the one that ran the
    experiments), so that only the plant models differ."""
    ideal = acquire.Sensor(encoder_counts=0, noise_std=0.0)
    vals = fmu_values(p)
    out = {}
    for j in joints:
        kw = dict(
            velocity=velocity, duration=duration, t_step=t_step, after=after, sensor=ideal, fmu_dir=fmu_dir
        )
        if q0 is not None:
            kw["q0"] = list(q0)
        true = acquire.step_experiment(j, plant=robot, **kw)
        ident = acquire.step_experiment(j, plant=vals, **kw)
        wt, wi = true.omega_M(), ident.omega_M()
        ref = np.sqrt(np.mean(wt[:, j - 1] ** 2))
        err = np.sqrt(np.mean((wi - wt) ** 2, axis=0))
        out[j] = {
            "rel_rms": float(err[j - 1] / ref),
            "rel_rms_all": float(err.max() / ref),
            "true": true,
            "identified": ident,
        }
    return out


def tvfb_reduction(controller: dict[str, Any] | None, label: str = "", fmu_dir: str | Path | None = None,
                   robot: dict[str, Any] | None = None) -> dict[str, float]:
    """TVFB's residual-vibration reduction (dB, move 1 and 2) on the real robot (the plant FMU in
    ``fmu_dir``, with the parameter values ``robot`` if given) with the controller's model set by
    ``controller`` (None: its defaults): the PTP move with feedforward, with and without TVFB."""
    from ejcosim import metrics
    from ejcosim.experiments import runs as ex
    from ejcosim.system.paper import default_system

    d = ex.defaults(ex.TG, Path(fmu_dir) if fmu_dir else None)
    timing = metrics.PTPTiming(float(d["t_start"]), float(d["T_move"]), float(d["T_dwell"]))
    stop = timing.t_start + 2 * (timing.T_move + timing.T_dwell)
    m: dict[str, dict[str, float]] = {}
    for case, tvfb in (("on", True), ("off", False)):
        p = ex.switches(tvfb=tvfb, ff=True)
        p[MC].update(controller or {})
        p[EJR].update(robot or {})
        run = ex.Run(f"{label} TVFB {case}", p, default_system(fmu_dir).run(stop, p, ex.OUTPUTS))
        m[case] = {**metrics.residual_vibration(run, timing), **metrics.tip_error_ptp(run, timing)}
    on, off = m["on"], m["off"]
    return {
        "db_1": metrics.db(on["rms_um_1"], off["rms_um_1"]),
        "db_2": metrics.db(on["rms_um_2"], off["rms_um_2"]),
        "rms_on_1": on["rms_um_1"],
        "rms_off_1": off["rms_um_1"],
        "rms_on_2": on["rms_um_2"],
        "rms_off_2": off["rms_um_2"],
        "max_mm": on["max_mm"],
    }


def workspace_min_eig(p: PlantParameters, cons: Consistency | None = None) -> tuple[float, np.ndarray]:
    """Smallest eigenvalue of M_L (kg m²) and where, over
    :func:`ejcosim.model.consistency.workspace_postures`."""
    return (cons or Consistency()).min_eig(p.pi_vector())
