"""Validation of an identified parameter set on the FMUs (the acceptance checks of step 4).

* :func:`step_match` — the closed-loop velocity steps of the plant FMU carrying the identified
  set (controller steady start on the same set) against those of the "real robot" (the plant
  FMU with its own, true parameters): RMS of the θ̇_M difference relative to the RMS θ̇_M of the
  stepped joint, noise-free encoders on both sides so that only the models differ;
* :func:`tvfb_reduction` — the PTP residual vibration of the real robot with the controller's
  model (observer and feedforward) set to the identified parameters, against the same with its
  true parameters: the TVFB reduction 20 log10(RMS with TVFB / RMS without), both feedforward on;
* :func:`workspace_min_eig` — the smallest eigenvalue of M_L over a posture set.

The true parameters are the FMUs' defaults; these checks are the only place (with the report)
where a run of the real robot is compared with a model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.parameters import ALL_BASE_NAMES
from ..model.paramsets import PlantParameters
from ..names import MC
from . import acquire
from .elastic import Consistency


def fmu_values(p: PlantParameters) -> dict[str, Any]:
    """A set as FMU parameter values (both the plant and the controller take these names)."""
    out: dict[str, Any] = {n: p.pi[n] for n in ALL_BASE_NAMES}
    for f in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e"):
        out[f] = list(p.array(f))
    return out


def step_match(
    p: PlantParameters,
    joints: tuple[int, ...] = (1, 2, 3, 4, 5, 6),
    velocity: float = 50.0,
    duration: float = 0.3,
    t_step: float = 0.05,
    after: float = 0.25,
    q0: np.ndarray | None = None,
    fmu_dir: str | None = None,
) -> dict[int, dict[str, Any]]:
    """Per stepped joint: relative RMS difference of θ̇_M of that joint (``rel_rms``), the largest
    over all joints relative to the stepped joint's RMS (``rel_rms_all``), and both logs."""
    ideal = acquire.Sensor(encoder_counts=0, noise_std=0.0)
    vals = fmu_values(p)
    out = {}
    for j in joints:
        kw = dict(
            velocity=velocity, duration=duration, t_step=t_step, after=after, sensor=ideal, fmu_dir=fmu_dir
        )
        if q0 is not None:
            kw["q0"] = list(q0)
        true = acquire.step_experiment(j, **kw)
        ident = acquire.step_experiment(j, plant=vals, controller=vals, **kw)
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


def tvfb_reduction(controller: dict[str, Any] | None, label: str = "") -> dict[str, float]:
    """TVFB's residual-vibration reduction (dB, move 1 and 2) on the real robot with the
    controller's model set by ``controller`` (None: its defaults, the true parameters)."""
    from .. import experiments as ex

    extra = {MC: dict(controller)} if controller else None
    runs = ex.ptp_runs(extra=extra) if extra else ex.ptp_runs()
    on, off = runs["FF + TVFB"].metrics, runs["FF only"].metrics
    return {
        "db_1": ex.db(on["rms_um_1"], off["rms_um_1"]),
        "db_2": ex.db(on["rms_um_2"], off["rms_um_2"]),
        "rms_on_1": on["rms_um_1"],
        "rms_off_1": off["rms_um_1"],
        "rms_on_2": on["rms_um_2"],
        "rms_off_2": off["rms_um_2"],
        "max_mm": on["max_mm"],
    }


def workspace_min_eig(p: PlantParameters, cons: Consistency | None = None) -> tuple[float, np.ndarray]:
    """Smallest eigenvalue of M_L (kg m²) and where, over :func:`.elastic.workspace_postures`."""
    return (cons or Consistency()).min_eig(p.pi_vector())
