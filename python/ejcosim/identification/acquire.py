"""The identification experiments, run on the plant FMU as the "real robot" (SPEC section 6).

Only what a drive records is kept (:class:`~.data.Log`: u, θ_M, q_ref); the plant's parameters
are never read. The FMU's own defaults (the nominal set) play the unknown truth.

* :func:`prbs_experiment` — step 1: open-loop PRBS current on one joint around its holding
  current, the other motors braked, at that joint's test posture (:func:`step1_posture`);
* :func:`excitation_experiment` — step 2: the Fourier excitation trajectory (TrajectoryGenerator
  mode 4) under the joint servos;
* :func:`step_experiment` — step 4: a motor-velocity step on one joint (mode 3) under the joint
  servos, TVFB and feedforward off as in the paper's step tests.

Sensor model (:class:`Sensor`): the encoder quantisation is the plant's ``encoder_counts``
(inside the loop, as on a robot); additive white noise of ``noise_std`` rad on the logged θ_M is
measurement noise (in the open-loop PRBS test this is exactly sensor noise; in the closed-loop
tests it is added to the record only, the servo sees the quantised angle).
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal as sig

from ejcosim import paths
from ejcosim.constants import STEP
from ejcosim.identification.data import NJ, IdentificationError, Log
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.model.geometry import N_G as _N_G
from ejcosim.model.resonances import ID_POSTURE
from ejcosim.names import EJR, MC, TG
from ejcosim.system.paper import default_system


@dataclass(frozen=True)
class Drive:
    """The drive's data sheet, known to whoever identifies the robot (not identified): gear ratios
    n_G (1) and torque coefficients e (N m/V) per joint (default, :meth:`paper`: Table 2), and the
    gears' catalogue torsional stiffness k_G (N m/rad; default: the paper's Table 3 'after opt.'),
    used only as step 3's value for a joint whose gear mode step 1 cannot see."""

    n_G: tuple[float, ...] = tuple(float(n) for n in _N_G)
    e: tuple[float, ...] = (0.318, 0.318, 0.283, 0.226, 0.226, 0.219)
    k_G: tuple[float, ...] = (53100.0, 42500.0, 33000.0, 28900.0, 4380.0, 2180.0)

    @classmethod
    def paper(cls) -> Drive:
        """The paper's Table 2 values (the documented default)."""
        return cls()

    @classmethod
    def from_values(cls, values: Mapping[str, Any], where: str) -> Drive:
        """From a mapping with ``n_G`` and ``e`` (6 each): a log's meta, a parameter set's values."""
        try:
            n_g, e = (tuple(float(x) for x in values[k]) for k in ("n_G", "e"))
        except KeyError as err:
            raise KeyError(f"{where}: drive data {err} missing (n_G and e, 6 values each)") from None
        if len(n_g) != NJ or len(e) != NJ:
            raise IdentificationError(f"{where}: n_G and e need {NJ} values each")
        k_g = tuple(float(x) for x in values.get("k_G_drive", cls.k_G))
        return cls(n_g, e, k_g)

    @classmethod
    def from_ssv(cls, path: str | Path) -> Drive:
        """n_G and e of a parameter set (.ssv)."""
        from ejcosim.model.paramsets import read_ssv

        p = read_ssv(path)
        return cls(tuple(p.array("n_G")), tuple(p.array("e")))

    def meta(self) -> dict[str, list[float]]:
        """The log entries of the drive data (``k_G_drive``: the catalogue stiffness)."""
        return {"n_G": list(self.n_G), "e": list(self.e), "k_G_drive": list(self.k_G)}


def controller_parameters(overrides: Mapping[str, Any] | None = None,
                          fmu_dir: str | Path | None = None) -> dict[str, Any]:
    """The parameters of the controller that runs an experiment: read back from the
    MotionController FMU with the experiment's overrides set
    (:func:`ejcosim.model.control_law.read_parameters`)."""
    from ejcosim.model.control_law import read_parameters

    with FMU(fmu_path(MC, fmu_dir)) as f:
        f.set(dict(overrides or {}))
        f.slave.setupExperiment(startTime=0.0)
        f.slave.enterInitializationMode()  # parameters are readable from here on
        return read_parameters(f)


@dataclass(frozen=True)
class Sensor:
    """Motor-side sensor model: encoder counts per motor revolution (0: ideal) and white noise
    on the logged motor angle (rad, standard deviation), seeded. Default: a 17-bit encoder
    (4.8e-5 rad per count, 0.19 rad/s velocity resolution at 0.25 ms) and 2e-5 rad of noise."""

    encoder_counts: int = 2**17
    noise_std: float = 2e-5
    seed: int = 1

    def apply(self, theta: np.ndarray, stream: int = 0) -> np.ndarray:
        """The logged angle: ``theta`` plus the measurement noise (deterministic per stream)."""
        if self.noise_std <= 0:
            return theta
        rng = np.random.default_rng([self.seed, stream])
        return theta + rng.normal(0.0, self.noise_std, theta.shape)


def fmu_path(name: str = EJR, fmu_dir: str | Path | None = None) -> Path:
    """The FMU of ``name`` in ``fmu_dir`` (:func:`ejcosim.paths.fmu_path`: option, environment, checkout)."""
    return paths.fmu_path(name, fmu_dir)


def prbs(n: int, clock: int, amplitude: float, order: int = 15, seed: int = 1) -> np.ndarray:
    """Pseudo-random binary sequence ±amplitude of n samples, held for ``clock`` samples per bit:
    a maximum-length LFSR sequence of the given order (taps of x^15 + x^14 + 1 for 15), started
    from a seed-dependent non-zero state."""
    taps = {15: (15, 14), 11: (11, 9), 10: (10, 7), 9: (9, 5)}[order]
    state = (seed * 2654435761) % (2**order - 1) + 1
    nbits = -(-n // clock)
    bits = np.empty(nbits)
    for k in range(nbits):
        b = ((state >> (taps[0] - 1)) ^ (state >> (taps[1] - 1))) & 1
        state = ((state << 1) | b) & (2**order - 1)
        bits[k] = 1.0 if b else -1.0
    return amplitude * np.repeat(bits, clock)[:n]


#: Step 1's wrist posture (rad) for the PRBS tests of joints 4 and 6: the paper's identification
#: posture with θ5 = +90°. At θ5 = 0 the axes of joints 4 and 6 are collinear, so joint 6's gear
#: mode couples into joint 4's motor-side FRF: where the two gear modes lie close (perturbed
#: robots seeds 1 and 4: 143/146 and 176/178 Hz, 110/114 and 133/136 Hz) joint 4's FRF shows one
#: notch–peak pair between them, 9–13 % from each. With axis 6 perpendicular to axis 4, joint 4's
#: FRF has its own gear mode alone (ζ = 0.02–0.04, 13–21 dB deep in the damped linearisations of
#: the nominal robot and seeds 1–5).
WRIST_POSTURE: np.ndarray = np.radians([0.0, 90.0, 0.0, 0.0, 90.0, 0.0])

#: Joints whose PRBS test is run at :data:`WRIST_POSTURE` (the others at ``ID_POSTURE``).
WRIST_JOINTS: tuple[int, ...] = (4, 6)


def step1_posture(joint: int) -> np.ndarray:
    """The motor posture (rad, link side) of joint ``joint``'s (1-based) PRBS test: the paper's
    ``ID_POSTURE`` (joint 2 at 90°), the wrist joints 4 and 6 at :data:`WRIST_POSTURE`."""
    if not 1 <= joint <= NJ:
        raise IdentificationError(f"joint must be 1..{NJ}, got {joint}")
    return (WRIST_POSTURE if joint in WRIST_JOINTS else ID_POSTURE).copy()


#: Default PRBS current amplitude per joint (V): well above each motor's Coulomb friction
#: (e u ≈ 5–20 f_M), small enough that the links stay within a few degrees.
PRBS_AMPLITUDE: tuple[float, ...] = (9.0, 9.0, 3.0, 4.5, 1.5, 0.75)


def prbs_experiment(
    joint: int,
    duration: float = 4.0,
    segments: int = 4,
    amplitude: float | None = None,
    clock: int = 4,
    q0: Sequence[float] | None = None,
    sensor: Sensor = Sensor(),
    seed: int = 1,
    fmu_dir: str | Path | None = None,
    highpass: float = 2.0,
    plant: Mapping[str, Any] | None = None,
    drive: Drive = Drive(),
) -> Log:
    """Step 1 on the FMU: ``segments`` records of ``duration`` s each (see :func:`prbs_record`),
    every one from rest at ``q0`` with its own PRBS (seeds ``seed``, ``seed + 1``, …), so that
    the open-loop drift of the gravity-loaded joints stays small; concatenated into one log whose
    ``meta["segments"]`` holds the first sample of each record. ``q0`` (rad): the test posture,
    default the joint's :func:`step1_posture`."""
    q0 = step1_posture(joint) if q0 is None else q0
    logs = [
        prbs_record(joint, duration, amplitude, clock, q0, sensor, seed + k, fmu_dir, highpass, plant, drive)
        for k in range(segments)
    ]
    meta = dict(logs[0].meta)
    meta["segments"] = [k * logs[0].n for k in range(segments)]
    meta["seed"] = seed
    return Log(STEP, {s: np.concatenate([lg[s] for lg in logs]) for s in ("u", "theta_M")}, meta)


def prbs_record(
    joint: int,
    duration: float = 4.0,
    amplitude: float | None = None,
    clock: int = 4,
    q0: Sequence[float] | None = None,
    sensor: Sensor = Sensor(),
    seed: int = 1,
    fmu_dir: str | Path | None = None,
    highpass: float = 2.0,
    plant: Mapping[str, Any] | None = None,
    drive: Drive = Drive(),
) -> Log:
    """Step 1 on the FMU: joint ``joint`` (1-based) free, the other five motors braked, at motor
    posture ``q0`` (rad; default the joint's :func:`step1_posture`); u = holding current + PRBS
    (``clock`` samples per bit), open loop.

    The holding current is the one the servo delivered at rest before the loop was opened:
    e u_hold = n_G τ_G at the start (here read once from the plant's gear torque at the sagged
    start, the same number a drive shows). Returns the log at Ts = 0.25 ms.
    """
    j = joint - 1
    q0 = step1_posture(joint) if q0 is None else q0
    amp = PRBS_AMPLITUDE[j] if amplitude is None else amplitude
    n = int(round(duration / STEP))
    brake = [True] * NJ
    brake[j] = False
    with FMU(fmu_path(fmu_dir=fmu_dir)) as f:
        f.initialize(**{**dict(plant or {}), "q0": list(q0), "brake": brake,
                        "encoder_counts": sensor.encoder_counts})
        hold = np.asarray(f.get("n_G")) * np.asarray(f.get("tau_G")) / np.asarray(f.get("e"))
        u_hold = np.where(np.arange(NJ) == j, hold, 0.0)
        excitation = prbs(n, clock, amp, seed=seed)
        if highpass > 0:  # remove the PRBS's low-frequency content: it only makes the joint drift
            bh, ah = sig.butter(2, highpass, "highpass", fs=1 / STEP)
            excitation = sig.lfilter(bh, ah, excitation)
        lib, comp = f.slave.dll, ctypes.c_void_p(f.slave.component)
        step = type(lib.fmi2DoStep)(("fmi2DoStep", lib))
        setr = type(lib.fmi2SetReal)(("fmi2SetReal", lib))
        getr = type(lib.fmi2GetReal)(("fmi2GetReal", lib))
        vr_u = (ctypes.c_uint * NJ)(*f.vrs("u"))
        vr_th = (ctypes.c_uint * NJ)(*f.vrs("theta_M"))
        uu = (ctypes.c_double * NJ)(*u_hold)
        th = np.zeros((n, NJ))
        row = (ctypes.c_double * NJ)()
        six, ch, one, ct = ctypes.c_size_t(NJ), ctypes.c_double(STEP), ctypes.c_int(1), ctypes.c_double()
        u_log = np.tile(u_hold, (n, 1))
        u_log[:, j] += excitation
        for k in range(n):
            if getr(comp, vr_th, six, row) != 0:
                raise FMUError(f"fmi2GetReal failed: {f.messages[-1:]}")
            th[k] = row[:]
            uu[j] = u_log[k, j]
            if setr(comp, vr_u, six, uu) != 0:
                raise FMUError(f"fmi2SetReal failed: {f.messages[-1:]}")
            ct.value = k * STEP
            if step(comp, ct, ch, one) != 0:
                raise FMUError(f"fmi2DoStep failed at t = {k * STEP:.4f} s: {f.messages[-1:]}")
    th = sensor.apply(th, stream=1000 * seed + joint)
    meta = {
        "kind": "prbs",
        "joint": joint,
        "brake": brake,
        "u_hold": u_hold.tolist(),
        "q0": list(map(float, q0)),
        "prbs_amplitude": amp,
        "prbs_clock": clock,
        "prbs_highpass": highpass,
        "encoder_counts": sensor.encoder_counts,
        "noise_std": sensor.noise_std,
        **drive.meta(),
    }
    return Log(STEP, {"u": u_log, "theta_M": th}, meta)


def _closed_loop(
    stop: float,
    params: Mapping[str, Mapping[str, Any]],
    meta: dict[str, Any],
    sensor: Sensor,
    stream: int,
    fmu_dir: str | Path | None,
) -> Log:
    outs = [f"{MC}.u", f"{EJR}.theta_M", f"{TG}.q_ref"]
    res = default_system(fmu_dir).run(stop, {k: dict(v) for k, v in params.items()}, outs)
    sig = {
        "u": np.column_stack([res[f"{MC}.u[{i}]"] for i in range(1, NJ + 1)]),
        "theta_M": np.column_stack([res[f"{EJR}.theta_M[{i}]"] for i in range(1, NJ + 1)]),
        "q_ref": np.column_stack([res[f"{TG}.q_ref[{i}]"] for i in range(1, NJ + 1)]),
    }
    # Row k of the master's record holds theta_M(t_k) and the command of the sample at t_(k-1)
    # (applied over [t_(k-1), t_k)), and, in the Gauss-Seidel order trajectory -> controller ->
    # plant, the reference the controller used at that sample. Log per sample k: the angle it
    # measured, the reference it used and the command it computed.
    sig = {"theta_M": sig["theta_M"][:-1], "u": sig["u"][1:], "q_ref": sig["q_ref"][1:]}
    sig["theta_M"] = sensor.apply(sig["theta_M"], stream)
    return Log(STEP, sig, meta)


def servo_parameters(q0: Sequence[float], sensor: Sensor, ff1: bool) -> dict[str, dict[str, Any]]:
    """Controller and plant overrides of the identification runs: the joint servos only (TVFB
    off, the model-based feedforward τ_FF2 off; τ_FF1 — pure servo gains, no model — as chosen)."""
    mc = {"enable_TVFB": False, "enable_FF": bool(ff1), "enable_FF1": bool(ff1), "enable_FF2": False}
    return {MC: mc, EJR: {"q0": list(q0), "encoder_counts": sensor.encoder_counts}}


def _servo_meta(params: Mapping[str, Mapping[str, Any]], drive: Drive,
                fmu_dir: str | Path | None) -> dict[str, Any]:
    """What a closed-loop log records about its drive: n_G, e, and every parameter of the controller
    that ran (read from the controller FMU with the run's overrides)."""
    return {**drive.meta(), "controller": controller_parameters(params.get(MC), fmu_dir)}


def excitation_experiment(
    a: np.ndarray,
    b: np.ndarray,
    f0: float,
    periods: int,
    q0: Sequence[float] = ID_POSTURE,
    ramp: float = 1.0,
    sensor: Sensor = Sensor(),
    ff1: bool = True,
    fmu_dir: str | Path | None = None,
    plant: Mapping[str, Any] | None = None,
    drive: Drive = Drive(),
) -> Log:
    """Step 2 on the FMU: the Fourier excitation q = q0 + w(t) Σ a sin + b cos (6 × 5 harmonics of
    f0 Hz, faded in over ``ramp`` s after 0.1 s) for ``periods`` periods after the fade-in."""
    a, b = np.asarray(a, float).reshape(NJ, 5), np.asarray(b, float).reshape(NJ, 5)
    stop = 0.1 + ramp + periods / f0
    p = servo_parameters(q0, sensor, ff1)
    p[TG] = {
        "mode": 4,
        "q_A": list(q0),
        "exc_a": a.ravel().tolist(),
        "exc_b": b.ravel().tolist(),
        "exc_f0": f0,
        "exc_ramp": ramp,
        "t_start": 0.1,
    }
    p[EJR].update(plant or {})
    meta = {
        "kind": "excitation",
        "q0": list(map(float, q0)),
        "f0": f0,
        "ramp": ramp,
        "t_start": 0.1,
        "periods": periods,
        "exc_a": a.ravel().tolist(),
        "exc_b": b.ravel().tolist(),
        "encoder_counts": sensor.encoder_counts,
        "noise_std": sensor.noise_std,
        **_servo_meta(p, drive, fmu_dir),
    }
    return _closed_loop(stop, p, meta, sensor, 200, fmu_dir)


def step_experiment(
    joint: int,
    velocity: float = 50.0,
    duration: float = 0.3,
    t_step: float = 0.05,
    after: float = 0.25,
    q0: Sequence[float] = ID_POSTURE,
    sensor: Sensor = Sensor(),
    fmu_dir: str | Path | None = None,
    plant: Mapping[str, Any] | None = None,
    controller: Mapping[str, Any] | None = None,
    drive: Drive = Drive(),
) -> Log:
    """Step 4 on the FMU: motor-velocity step of ``velocity`` rad/s on ``joint`` for ``duration``
    s from ``t_step`` s, observed ``after`` s more; servos only (feedforward and TVFB off).
    ``plant`` / ``controller``: FMU parameter overrides (the robot played, another controller)."""
    stop = t_step + duration + after
    p = servo_parameters(q0, sensor, ff1=False)
    p[TG] = {
        "mode": 3,
        "q_A": list(q0),
        "step_joint": joint,
        "step_velocity": velocity,
        "step_time": t_step,
        "step_duration": duration,
        "t_start": 0.0,
    }
    p[EJR].update(plant or {})
    p[MC].update(controller or {})
    meta = {
        "kind": "step",
        "joint": joint,
        "velocity": velocity,
        "duration": duration,
        "t_step": t_step,
        "q0": list(map(float, q0)),
        "encoder_counts": sensor.encoder_counts,
        "noise_std": sensor.noise_std,
        **_servo_meta(p, drive, fmu_dir),
    }
    return _closed_loop(stop, p, meta, sensor, 300 + joint, fmu_dir)
