"""The Python sample law (ejcosim.model.control_law, CasADi) against the MotionController FMU, sample by
sample: the FMU is driven with the inputs it saw in a closed-loop PTP run, and every output the
FMU publishes is recomputed by the law from the same inputs and the observer estimates the FMU
reports (the observer's advance is the plant model, not the law)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import fmu_path
from ejcosim.master.fmu import FMU
from ejcosim.model import control_law as cl
from ejcosim.system.paper import default_system

TS = 0.00025
NJ = 6
REFS = ("q_ref", "qd_ref", "qdd_ref", "qddd_ref", "qdddd_ref")
OBS = ("theta_M_hat", "omega_M_hat", "theta_L_hat", "omega_L_hat")
COMPARED = ("u", *cl.OUTPUTS, "theta_MR", "omega_MR")


def _columns(res: np.ndarray, name: str) -> np.ndarray:
    return np.column_stack([res[f"{name}[{i}]"] for i in range(1, NJ + 1)])


@pytest.fixture(scope="module")
def ptp_inputs() -> dict[str, np.ndarray]:
    """The controller's inputs in a 2.1 s PTP run of the closed loop (defaults: TVFB and the rigid
    feedforward on): row k is what the controller read at t_k."""
    outs = [f"TrajectoryGenerator.{r}" for r in REFS] + ["ElasticJointRobot.theta_M"]
    res = default_system().run(2.1, {}, outs)
    sig = {r: _columns(res, f"TrajectoryGenerator.{r}") for r in REFS}
    sig["theta_M"] = _columns(res, "ElasticJointRobot.theta_M")
    return sig


def _replay(values: dict, inputs: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict]:
    """The MotionController FMU alone, driven by ``inputs``; returns its outputs per sample and
    its parameters as read back."""
    n = len(inputs["theta_M"])
    names = (*COMPARED, *OBS)
    out = {nm: np.zeros((n, NJ)) for nm in names}
    with FMU(fmu_path("MotionController")) as f:
        f.set(values)
        f.slave.setupExperiment(startTime=0.0)
        f.slave.enterInitializationMode()
        f.set({r: inputs[r][0] for r in (*REFS, "theta_M")})
        f.slave.exitInitializationMode()
        params = cl.read_parameters(f)
        for k in range(n):
            f.set({r: inputs[r][k] for r in (*REFS, "theta_M")})
            f.step(TS)
            for nm in names:
                out[nm][k] = f.get(nm)
    return out, params


@pytest.mark.parametrize("values", [
    {},
    {"enable_TVFB": False, "enable_FF": False},
    {"deflection_compensation": True, "lpf5_in_observer": False},
    {"enable_FF2": False, "lpf5_fc": 0.0, "observer_gravity": False},
], ids=["default", "servo_only", "deflection_compensation", "FF1_only_no_filter"])
@pytest.mark.slow
def test_law_matches_the_fmu_sample_by_sample(ptp_inputs, values) -> None:
    """Every output of every sample within 1e-12 of the signal's largest magnitude (per joint)."""
    fmu, par = _replay(values, ptp_inputs)
    model = cl.model_from_values(par)
    g = cl.gains_from_values(par)
    ff2 = par["enable_FF"] and par["enable_FF2"]
    th_m = ptp_inputs["theta_M"]
    m, _ = cl.steady_start(model, g, th_m[0], ptp_inputs["q_ref"][0], ff2_gravity=ff2,
                           observer_gravity=par["observer_gravity"])
    law = cl.sample()
    n = len(th_m)
    py = {nm: np.zeros((n, NJ)) for nm in COMPARED}
    for k in range(n):
        q, qd, qdd = (ptp_inputs[r][k] for r in REFS[:3])
        thr, wr = cl.motor_reference(model, q, qd, par["deflection_compensation"])
        ff = cl.rigid_feedforward(model, q, qd, qdd, wr) if ff2 else np.zeros(NJ)
        xo = np.concatenate([fmu[o][k] for o in OBS])
        res = law(m, xo, th_m[k], np.zeros(NJ), thr, wr, ff, g)
        m = np.asarray(res[1]).ravel()
        py["u"][k] = np.asarray(res[0]).ravel()
        for i, nm in enumerate(cl.OUTPUTS):
            py[nm][k] = np.asarray(res[2 + i]).ravel()
        py["theta_MR"][k], py["omega_MR"][k] = thr, wr
    assert np.max(np.abs(fmu["u"])) > 1.0  # a real move
    worst = 0.0
    for nm in COMPARED:
        scale = np.maximum(np.max(np.abs(fmu[nm]), axis=0), 1e-300)
        err = np.max(np.abs(py[nm] - fmu[nm]), axis=0) / scale
        worst = max(worst, float(err.max()))
        assert np.all(err <= 1e-12), (nm, err)
    print(f"largest relative difference {worst:.2e}")
