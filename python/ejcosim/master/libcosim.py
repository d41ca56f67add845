"""Run an SSP in libcosim (Open Simulation Platform) through its Python package ``libcosimpy``.

libcosim reads the ``.ssp`` itself (``cosim_ssp_execution_create``): components, connections,
the parameter bindings and the ``osp:FixedStepAlgorithm`` step. Its fixed-step algorithm is a
Jacobi scheme: every simulator steps from the inputs set after the previous step, then all
outputs are transferred (``fixed_step_algorithm.cpp``: ``do_step`` sets the pending inputs,
calls ``fmi2DoStep``, reads the outputs; ``calculate_and_transfer`` afterwards). Its clock is
integer nanoseconds: ``currentCommunicationPoint`` = t_k as a double, the step t_{k+1} − t_k
(``time.hpp``, ``to_double_duration``). The fmpy master reproduces both with
``algorithm="jacobi", clock="ns"``; since the FMUs snap every communication point to their own
grid, its other clocks give the same result.

Two libcosim behaviours this module guards against, because they would otherwise change results
silently: it applies only the *first* parameter binding of a component (``ssp_loader.cpp``), and
it ignores, with a log warning, parameters the FMU does not have. :func:`run_libcosim` therefore
checks the SSP with :func:`~ejcosim.master.check.check_ssp` and refuses components with more than
one binding before handing it over.

The samples are read with ``cosim_observer_slave_get_real_samples`` directly: libcosimpy's
``time_series_real_samples`` trims one sample per step number 0 it sees, which drops a valid
sample whenever the range starts at step 0 (libcosimpy 0.0.6).
"""

from __future__ import annotations

import ctypes
import os
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ejcosim.formats.ssp import read_ssp
from ejcosim.formats.ssv import SSPError
from ejcosim.master.check import check_ssp, experiment_steps
from ejcosim.master.loader import DEFAULT_OUTPUTS

__all__ = ["available", "libcosim_version", "run_libcosim"]


def available() -> str | None:
    """None if libcosimpy can be used here, else the reason."""
    try:
        from libcosimpy._internal import libcosimc

        libcosimc()
    except Exception as e:  # noqa: BLE001 - import errors and a missing shared library alike
        return f"libcosimpy is not usable: {e}"
    return None


def libcosim_version() -> str:
    """``libcosim a.b.c (libcosimc x.y.z, libcosimpy v)``."""
    from libcosimpy import __about__
    from libcosimpy._internal import libcosimc

    class _V(ctypes.Structure):
        _fields_ = [("major", ctypes.c_int), ("minor", ctypes.c_int), ("patch", ctypes.c_int)]

    lib = libcosimc()
    out = []
    for fn in ("cosim_libcosim_version", "cosim_libcosimc_version"):
        f = getattr(lib, fn)
        f.restype = _V
        v = f()
        out.append(f"{v.major}.{v.minor}.{v.patch}")
    return f"libcosim {out[0]} (libcosimc {out[1]}, libcosimpy {__about__.__version__})"


def run_libcosim(path: str | os.PathLike, stop_time: float | None = None,
                 outputs: Iterable[str] = DEFAULT_OUTPUTS, timing: dict | None = None) -> np.ndarray:
    """Run an ``.ssp`` archive (or folder) in libcosim; the result has the layout of
    :meth:`ejcosim.master.Master.run` (field ``time``, then ``Component.var[i]``).

    ``stop_time``: default the DefaultExperiment's; ``timing``: receives the wall times (s) of
    the set-up (``setup_s``: loading, instantiation) and of the simulation (``loop_s``)."""
    from libcosimpy._internal import get_last_error_message, libcosimc
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    path = Path(path)
    ssp = read_ssp(path)
    models = check_ssp(ssp)
    for c in ssp.ssd.components:
        if len(c.bindings) > 1:
            raise SSPError(f"{ssp.ssd_file}: Component {c.name!r}: {len(c.bindings)} parameter bindings; "
                           "libcosim applies only the first one, so this SSP would run differently there "
                           "(merge them into one set)")
    _, stop, _, n = experiment_steps(ssp, stop_time, "libcosim")

    log_output_level(CosimLogLevel.WARNING)
    w0 = time.perf_counter()
    try:
        execution = CosimExecution.from_ssp_file(str(path))
    except AssertionError:
        raise SSPError(f"{path}: libcosim could not load it: {get_last_error_message()}") from None
    observer = CosimObserver.create_time_series(buffer_size=n + 1)
    execution.add_observer(observer)
    columns: list[tuple[str, int, int]] = []
    for spec in outputs:
        comp, _, var = spec.partition(".")
        if comp not in models:
            raise SSPError(f"output {spec!r}: no component {comp!r}")
        idx = execution.slave_index_from_instance_name(comp)
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(idx)}
        names = [var] if var in refs else [f"{var}[{k}]" for k in range(1, 1000) if f"{var}[{k}]" in refs]
        if not names:
            raise SSPError(f"output {spec!r}: {comp} has no variable {var!r}")
        for nm in names:
            if models[comp].variables[nm].type != "Real":
                raise SSPError(f"output {spec!r}: only Real variables are recorded")
            observer.start_time_series(idx, refs[nm], CosimVariableType.REAL)
            columns.append((f"{comp}.{nm}", idx, refs[nm]))
    order = [c.name for c in ssp.ssd.components]  # the master's column order: by component
    columns.sort(key=lambda c: order.index(c[0].partition(".")[0]))
    w1 = time.perf_counter()
    if not execution.simulate_until(round(stop * 1e9)):
        raise SSPError(f"{path}: libcosim simulation failed: {get_last_error_message()}")
    w2 = time.perf_counter()
    if timing is not None:
        timing.update({"setup_s": w1 - w0, "loop_s": w2 - w1, "steps": n})

    get = libcosimc().cosim_observer_slave_get_real_samples
    get.restype = ctypes.c_int64
    get.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int64, ctypes.c_size_t,
                    ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int64),
                    ctypes.POINTER(ctypes.c_int64)]
    values = np.empty(n + 1)
    steps = np.empty(n + 1, dtype=np.int64)
    times = np.empty(n + 1, dtype=np.int64)
    out = np.zeros(n + 1, dtype=[("time", float)] + [(c, float) for c, _, _ in columns])
    obs_ptr = ctypes.cast(observer.ptr(), ctypes.c_void_p)
    for name, idx, vr in columns:
        got = get(obs_ptr, idx, vr, 0, n + 1, values.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                  steps.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                  times.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)))
        if got != n + 1 or not np.array_equal(steps, np.arange(n + 1)):
            raise SSPError(f"libcosim returned {got} samples of {name} for steps 0..{n}")
        out[name] = values
    out["time"] = times / 1e9
    return out
