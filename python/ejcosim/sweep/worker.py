"""What runs on a Dask worker: the FMUs' arrival (:class:`FMUFiles`) and one variant (:func:`run_variant`).

How a worker gets the FMUs — two modes:

- ``"bytes"`` (default): the client registers an :class:`FMUFiles` worker plugin holding the
  ``.fmu`` bytes. The scheduler keeps it and runs its ``setup`` on every worker, including workers
  that join or are restarted later: it writes each FMU once to
  ``<worker local directory>/ejcosim-fmus/<sha256>.fmu``. Nothing needs to be installed or shared
  on the worker machines beyond the ``ejcosim`` package and its requirements.
- ``"path"``: the tasks carry the client's absolute FMU paths, which must be readable on every
  worker (a shared file system); each use checks the file's SHA-256 against the client's.

Either way a task refers to an FMU by its SHA-256, so a variant runs with exactly the client's
FMU binaries: with the same parameters it gives bit-identical figures on any worker.
"""

from __future__ import annotations

import hashlib
import os
import socket
import time
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from ejcosim.errors import EjcosimError
from ejcosim.experiments.runs import Run
from ejcosim.master.execution import Master
from ejcosim.sweep.figures import compute, outputs_for
from ejcosim.sweep.system import System

__all__ = ["FMUFiles", "SweepTaskError", "fmu_cache_dir", "run_variant"]

#: Sub-folder of a worker's local directory (or of the cache) that holds the shipped FMUs.
FOLDER = "ejcosim-fmus"


class SweepTaskError(EjcosimError, RuntimeError):
    """A worker could not find or verify an FMU; the message names the component and the SHA."""


class FMUFiles(WorkerPlugin):
    """Dask worker plugin: writes the sweep's FMUs into each worker's local directory.

    ``blobs``: SHA-256 → ``.fmu`` bytes. Registered with ``client.register_plugin(FMUFiles(...),
    name=...)``; the scheduler re-runs :meth:`setup` on workers that start later.
    """

    def __init__(self, blobs: dict[str, bytes]) -> None:
        self.blobs = dict(blobs)

    def setup(self, worker: Any) -> None:
        """Write the FMUs (once per SHA) into ``<worker.local_directory>/ejcosim-fmus``."""
        d = Path(worker.local_directory) / FOLDER
        d.mkdir(parents=True, exist_ok=True)
        for sha, data in self.blobs.items():
            dst = d / f"{sha}.fmu"
            if not dst.is_file():
                tmp = d / f".{sha}.{os.getpid()}.tmp"
                tmp.write_bytes(data)
                os.replace(tmp, dst)

    def teardown(self, worker: Any) -> None:
        """Nothing to release (the files go with the worker's local directory)."""


def fmu_cache_dir() -> Path | None:
    """The folder of shipped FMUs of the worker this runs on (None outside a Dask worker)."""
    try:
        from distributed import get_worker

        return Path(get_worker().local_directory) / FOLDER
    except (ImportError, ValueError):
        return None


def _sha_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def locate_fmus(system: System, local: dict[str, bytes] | None = None) -> dict[str, Path]:
    """component → a local ``.fmu`` path with the system's SHA-256: the worker's shipped copy,
    else the shared path (checked), else (in-process runs) a copy written from ``local`` bytes
    into the ejcosim cache. Raises :class:`SweepTaskError` naming what is missing."""
    from ejcosim import paths

    shipped = fmu_cache_dir()
    out: dict[str, Path] = {}
    for comp, sha in system.fmus.items():
        if shipped is not None and (shipped / f"{sha}.fmu").is_file():
            out[comp] = shipped / f"{sha}.fmu"
            continue
        shared = system.fmu_paths.get(comp)
        if shared and Path(shared).is_file():
            if _sha_file(Path(shared)) != sha:
                raise SweepTaskError(f"{comp}: {shared} on {socket.gethostname()} is not the client's FMU "
                                     f"(SHA-256 differs from {sha[:12]}…): rebuilt since the sweep started?")
            out[comp] = Path(shared)
            continue
        if local and sha in local:
            d = paths.cache_dir() / FOLDER
            d.mkdir(parents=True, exist_ok=True)
            dst = d / f"{sha}.fmu"
            if not dst.is_file():
                tmp = d / f".{sha}.{os.getpid()}.tmp"
                tmp.write_bytes(local[sha])
                os.replace(tmp, dst)
            out[comp] = dst
            continue
        raise SweepTaskError(f"{comp}: FMU {sha[:12]}… is not on worker {socket.gethostname()}: "
                             "neither shipped (FMUFiles plugin) nor at the shared path "
                             f"{shared or '(none: bytes mode)'}")
    return out


def run_variant(system: System, variant_index: int, overrides: dict[str, dict[str, Any]],
                figures: tuple[str, ...], timing: Any,
                local: dict[str, bytes] | None = None) -> dict[str, Any]:
    """Run one variant and return its figures of merit (table columns) with ``status`` ("ok" or
    "error"), ``error`` (the message), ``worker`` (where it ran) and ``wall_s`` (its wall time).

    ``overrides``: the variant's parameters (component → {scalar: value}), applied over the
    system's base parameters; ``timing``: the PTP timing (None for CP). A simulation error is a
    result (status "error"), not an exception: it would recur on every retry."""
    from ejcosim.master.execution import MasterError

    w0 = time.perf_counter()
    fmus = locate_fmus(system, local)
    params = {c: dict(v) for c, v in system.parameters.items()}
    for comp, values in overrides.items():
        params.setdefault(comp, {}).update(values)
    out: dict[str, Any] = {"variant": variant_index}
    try:
        master = Master(fmus, system.connections, order=system.order, step=system.step,
                        algorithm=system.algorithm)
        result = master.run(system.stop_time, params, outputs_for(figures), start_time=system.start_time)
    except (MasterError, ValueError) as e:
        out["status"], out["error"] = "error", str(e)
    else:
        try:
            out.update(compute(Run(str(variant_index), params, result), figures, timing))
            out["status"], out["error"] = "ok", ""
        except Exception as e:  # noqa: BLE001 - a figure undefined for this run: recorded, not retried
            out["status"], out["error"] = "error", f"figures of merit: {type(e).__name__}: {e}"
    out["worker"] = _worker_name()
    out["wall_s"] = time.perf_counter() - w0
    return out


def _worker_name() -> str:
    """The Dask worker's address, or ``local`` for an in-process run."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"
