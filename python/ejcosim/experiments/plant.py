"""Small-signal analysis of the plant FMU at the identification posture (SPEC 6 step 1).

Two independent routes to the resonances of joint i's FRF u_i → θ̇_Mi (the other motors braked):

- :func:`linearised_frequencies`: the linearisation of the plant's equations (1)–(2) with the
  FMU's own parameter values and its sagged equilibrium posture, read back from the FMU
  (:mod:`ejcosim.model.resonances`: undamped, motors at rest);
- :func:`simulated_frf`: the FMU itself, driven by a small current impulse around the gravity
  hold with Coulomb friction off, its response turned into an FRF by FFT. Its peaks and notches
  must sit at the linearised frequencies (damping shifts them slightly).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ejcosim.constants import STEP
from ejcosim.master.fmu import FMU
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.paramsets import PlantParameters
from ejcosim.model.resonances import ID_POSTURE, PAPER_FREQUENCIES, paper_frequencies


def fmu_parameters(f: FMU) -> PlantParameters:
    """The plant parameter set of an FMU instance, read from its variables."""
    return PlantParameters(
        name="from FMU", pi={n: float(f.get(n)) for n in ALL_BASE_NAMES},
        n_G=tuple(f.get("n_G")), e=tuple(f.get("e")), m_M=tuple(f.get("m_M")),
        k_G=tuple(f.get("k_G")), d_M=tuple(f.get("d_M")), d_L=tuple(f.get("d_L")),
        d_G=tuple(f.get("d_G")), f_M=tuple(f.get("f_M")))


def linearised_frequencies(path: str | Path, q0: np.ndarray = ID_POSTURE) -> dict[str, float]:
    """The six frequencies the paper reads off its FRFs (Hz), from the FMU's parameters,
    linearised at the FMU's sagged equilibrium for motor posture ``q0`` (rad)."""
    with FMU(path) as f:
        f.initialize(q0=q0, brake=[True] * 6)
        return paper_frequencies(fmu_parameters(f), f.get("theta_L"))


@dataclass
class SimulatedFRF:
    """An FRF u_i → θ̇_Mi measured on the FMU."""

    joint: int  #: 1-based joint
    freq: np.ndarray  #: frequencies (Hz)
    frf: np.ndarray  #: complex FRF (rad/s per V)


def simulated_frf(path: str | Path, joint: int, q0: np.ndarray = ID_POSTURE,
                  duration: float = 4.0, amplitude: float = 0.02) -> SimulatedFRF:
    """FRF of ``joint`` from the FMU's response to a one-step current impulse (friction off)."""
    n = int(round(duration / STEP))
    with FMU(path) as f:
        brake = [True] * 6
        brake[joint - 1] = False
        f.initialize(q0=q0, brake=brake, f_M=[0.0] * 6)
        hold = f.get("n_G") * f.get("tau_G") / f.get("e")
        u = np.zeros(n)
        u[0] = amplitude
        w = np.empty(n)
        cmd = hold.copy()
        for k in range(n):
            cmd[joint - 1] = hold[joint - 1] + u[k]
            f.set(u=cmd)
            f.step(STEP)
            w[k] = f.get("omega_M")[joint - 1]
    spec = np.fft.rfft(w) / np.fft.rfft(u)
    return SimulatedFRF(joint, np.fft.rfftfreq(n, STEP), spec)


def _extremum(frf: SimulatedFRF, f_guess: float, kind: str, window: float = 0.06) -> float:
    """Frequency (Hz) of the |FRF| maximum ('peak') or minimum ('notch') near ``f_guess``."""
    sel = (frf.freq > f_guess * (1 - window)) & (frf.freq < f_guess * (1 + window))
    mag = np.log(np.abs(frf.frf[sel]))
    k = int(np.argmax(mag) if kind == "peak" else np.argmin(mag))
    f = frf.freq[sel]
    if 0 < k < len(mag) - 1:  # parabolic interpolation of the log magnitude
        a, b, c = mag[k - 1], mag[k], mag[k + 1]
        d = 0.5 * (a - c) / (a - 2 * b + c)
        return float(f[k] + d * (f[1] - f[0]))
    return float(f[k])


def simulated_frequencies(path: str | Path, guess: dict[str, float]) -> dict[str, float]:
    """The six frequencies read off the FMU's simulated FRFs near the linearised ones (Hz)."""
    frfs = {j: simulated_frf(path, j) for j in (1, 2, 3, 5)}
    out = {}
    for key, f0 in guess.items():
        joint = int(key[-1])
        out[key] = _extremum(frfs[joint], f0, "notch" if key.startswith("f_Z") else "peak")
    return out


def resonance_table(path: str | Path, simulate: bool = True) -> list[dict[str, float | str]]:
    """Rows (name, paper, linearised, simulated, deviation %) of the resonance comparison."""
    lin = linearised_frequencies(path)
    sim = simulated_frequencies(path, lin) if simulate else {}
    rows = []
    for key, paper in PAPER_FREQUENCIES.items():
        rows.append({"name": key, "paper_Hz": paper, "linearised_Hz": lin[key],
                     "simulated_Hz": sim.get(key, float("nan")),
                     "deviation_percent": 100 * (lin[key] / paper - 1)})
    return rows
