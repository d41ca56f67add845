"""Run an ``.ssp`` in Ecos (PyPI ``ecospy``, which needs the Debian runtime ``libtbb12``).

Ecos (github.com/Ecos-platform/ecos) loads the archive itself (``ssp_loader.cpp``): the
components, the connections, and the parameter sets, which it collects *by name* over all
components (``ssp.cpp`` ``parse_elements``) and applies only when named in
``init(parameter_set=...)`` (the CLI's ``--parameterSet``; without it, none). The package's
archives name every bound set after the experiment (:func:`ejcosim.system.archives.archive_set_names`),
so :func:`run_ecos` passes that one name and Ecos applies every binding; an archive whose bound sets
carry several names is refused here, because Ecos would silently apply only one of them.

Its fixed-step algorithm is Jacobi (every instance steps from the inputs set after the previous
step, then all connections transfer) and its clock is accumulated, t += h
(``fixed_step_algorithm.cpp``: ``return currentTime + stepSize_``), so t(400) =
0.10000000000000007 at h = 0.25 ms. It propagates the initial values in initialization mode
(``simulation.cpp``). The FMUs snap the communication points to their grid, so the result equals
the fmpy master's Jacobi run under every clock.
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

__all__ = ["available", "ecos_command", "ecos_set_name", "ecos_version", "run_ecos"]


def available() -> str | None:
    """None if ecospy can be used here, else the reason."""
    try:
        import ecospy  # noqa: F401
    except Exception as e:  # noqa: BLE001 - a missing package and a missing libtbb12 alike
        return f"ecospy is not usable: {e}"
    return None


def ecos_version() -> str:
    """``Ecos v0.7.2 (ecospy 0.7.2)``: the library's own version and the package's."""
    from importlib.metadata import version

    from ecospy import EcosLib

    return f"Ecos {EcosLib.version()} (ecospy {version('ecospy')})"


def ecos_command() -> Path:
    """The ``ecos`` command-line program shipped inside the ecospy package."""
    import ecospy

    return Path(ecospy.__file__).parent / "binaries" / "ecos"


def ecos_set_name(path: str | os.PathLike) -> str | None:
    """The one name of the parameter sets bound in the SSP (what ``--parameterSet`` must be), or
    None if it binds none; :class:`SSPError` if the bound sets carry several names."""
    ssp = read_ssp(path)
    names = {ps.name for c in ssp.ssd.components for _, ps in ssp.binding_sets(c.name)}
    if len(names) > 1:
        raise SSPError(f"{ssp.ssd_file}: the bound parameter sets are named {', '.join(sorted(names))}; "
                       "Ecos applies the sets of one name only, so this SSP would run differently there "
                       "(give every bound set one name, as `python -m ejcosim.system.archives pack` does)")
    return names.pop() if names else None


def run_ecos(path: str | os.PathLike, stop_time: float | None = None,
             outputs: Iterable[str] = DEFAULT_OUTPUTS, timing: dict | None = None) -> np.ndarray:
    """Run an ``.ssp`` archive (or folder) in Ecos with its parameter set applied; the result has
    the layout of :meth:`ejcosim.master.Master.run` (field ``time``: Ecos's own time, then
    ``Component.var[i]`` at every step).

    ``stop_time``: default the DefaultExperiment's; the step is the ``osp:FixedStepAlgorithm``
    base step; ``timing`` receives the wall times (s) of the set-up and the stepping."""
    from ecospy import EcosSimulation

    path = Path(path)
    ssp = read_ssp(path)
    models = check_ssp(ssp)
    set_name = ecos_set_name(path)
    t0, stop, step, n = experiment_steps(ssp, stop_time, "Ecos")
    columns: list[str] = []
    for spec in outputs:
        comp, _, var = spec.partition(".")
        if comp not in models:
            raise SSPError(f"output {spec!r}: no component {comp!r}")
        mv = models[comp].variables
        names = [var] if var in mv else [f"{var}[{k}]" for k in range(1, 1000) if f"{var}[{k}]" in mv]
        if not names:
            raise SSPError(f"output {spec!r}: {comp} has no variable {var!r}")
        for nm in names:
            if mv[nm].type != "Real":
                raise SSPError(f"output {spec!r}: only Real variables are recorded")
        columns += [f"{comp}.{nm}" for nm in names]
    order = [c.name for c in ssp.ssd.components]  # the master's column order: by component
    columns.sort(key=lambda c: order.index(c.partition(".")[0]))
    out = np.zeros(n + 1, dtype=[("time", float)] + [(c, float) for c in columns])
    data = np.zeros((n + 1, len(columns)))
    times = np.zeros(n + 1)
    w0 = time.perf_counter()
    with EcosSimulation(step_size=step, ssp_path=str(path)) as sim:
        ids = [c.replace(".", "::", 1).encode() for c in columns]
        get, handle, val = sim._get_real, sim.sim, ctypes.c_double()
        ref = ctypes.byref(val)
        if not sim.init(start_time=t0, parameter_set=set_name):
            raise SSPError(f"{path}: Ecos could not initialise it")
        w1 = time.perf_counter()

        def record(k: int) -> None:
            row = data[k]
            for j, ident in enumerate(ids):
                if not get(handle, ident, ref):
                    raise SSPError(f"{path}: Ecos has no variable {ident.decode()}")
                row[j] = val.value
            times[k] = sim.get_time()

        record(0)
        for k in range(n):
            sim.step()
            record(k + 1)
        w2 = time.perf_counter()
        sim.terminate()
    if timing is not None:
        timing.update({"setup_s": w1 - w0, "loop_s": w2 - w1, "steps": n})
    out["time"] = times
    for j, c in enumerate(columns):
        out[c] = data[:, j]
    return out
