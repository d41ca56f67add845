"""The master's clock: the communication step :data:`STEP` (:data:`ejcosim.constants.STEP`) and
the three ways masters count time (SPEC 7).

``"float"`` (default; fmpy, FMI4j, PyFMI) passes t = t0 + k·h and the constant h; ``"ns"`` is
libcosim's clock, integer nanoseconds: t_k = (t0_ns + k·h_ns)/1e9 and the step t_{k+1} − t_k (which
differs from h in the last bits); ``"accumulated"`` (Ecos, FMUComplianceChecker) passes t += h
(t(400) = 0.10000000000000007, t(8400) = 2.1000000000001959 at h = 0.25 ms). The FMUs snap every
communication point to their own grid t0 + n·h (``fmu_grid_step``), so the results are
bit-identical under all three.
"""

from __future__ import annotations

import numpy as np

from ejcosim.constants import STEP
from ejcosim.errors import UsageError

__all__ = ["CLOCKS", "STEP", "check_clock", "communication_points", "n_steps_of"]

# STEP: the paper's control period and the default communication step (s), from ejcosim.constants.
#: The master clocks (module docstring): t0 + k·h, integer nanoseconds, accumulated t += h.
CLOCKS = ("float", "ns", "accumulated")


def check_clock(clock: str, step: float) -> None:
    """ValueError naming the problem unless ``clock`` is one of :data:`CLOCKS` and ``step`` (s) a
    positive step it can count (``"ns"``: whole nanoseconds)."""
    if not step > 0:
        raise UsageError(f"step must be > 0, got {step}")
    if clock not in CLOCKS:
        raise UsageError(f"clock must be one of {', '.join(CLOCKS)}, not {clock!r}")
    if clock == "ns" and abs(step * 1e9 - round(step * 1e9)) > 1e-6:
        raise UsageError(f"clock 'ns' needs a step of whole nanoseconds, got {step}")


def n_steps_of(start_time: float, stop_time: float, step: float) -> int:
    """The number of communication steps of ``step`` (s) from ``start_time`` to ``stop_time`` (s);
    ValueError unless it is a whole number, at least 1."""
    n = int(round((stop_time - start_time) / step))
    if n < 1 or abs(start_time + n * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise UsageError(f"stop_time - start_time = {stop_time - start_time} s is not a whole "
                         f"number of steps of {step} s")
    return n


def communication_points(clock: str, t0: float, h: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The communication points t_0 … t_n (s) and the n steps passed with them (s) under ``clock``
    (:data:`CLOCKS`): ``"float"`` t_k = t0 + k·h, step h; ``"ns"`` t_k = (t0_ns + k·h_ns)/1e9, step
    t_{k+1} − t_k; ``"accumulated"`` t_{k+1} = t_k + h, step h."""
    if clock == "ns":
        t0_ns, h_ns = round(t0 * 1e9), round(h * 1e9)
        # exact int64 nanoseconds, one rounding in the division (as Python's int / 1e9)
        t = (t0_ns + np.arange(n_steps + 1, dtype=np.int64) * h_ns) / 1e9
        return t, np.diff(t)
    if clock == "accumulated":
        t = np.empty(n_steps + 1)
        acc = t0
        for k in range(n_steps + 1):  # one rounding per addition, as a master's t += h
            t[k] = acc
            acc += h
        return t, np.full(n_steps, h)
    if clock == "float":
        return t0 + np.arange(n_steps + 1) * h, np.full(n_steps, h)
    raise UsageError(f"clock must be one of {', '.join(CLOCKS)}, not {clock!r}")
