"""Taking the parts out for other tools: the FMUs, the SSP archives and the parameter sets in one
folder (``ejcosim export --out DIR``), and the version with each FMU's GUID (``ejcosim --version``).

The parts come from :mod:`ejcosim.paths`: the files an installed wheel carries, or a checkout's
``fmus/`` and ``ssp/``. The FMUs are copied byte for byte; the archives are packed from the SSP
sources and those FMUs exactly as ``make ssp`` packs them (:func:`ejcosim.system.archives.pack`: SSP 1.0
schema and FMUs checked, read back). The folder::

    DIR/ElasticJointRobot.fmu …          the FMI 2.0 FMUs
    DIR/PTP.ssp, DIR/CP.ssp, …           one archive per experiment, binding the FMI 2.0 FMUs
    DIR/parameters/*.ssv                 the parameter sets (the archives hold theirs too)
    DIR/fmi3/*.fmu, DIR/fmi3/*.ssp       the FMI 3.0 variants and their archives
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ejcosim import __version__, paths
from ejcosim.errors import EjcosimError

__all__ = ["ExportError", "export", "fmu_files", "fmu_guid", "version_text"]


class ExportError(EjcosimError, OSError):
    """The export folder could not be written; the message names the file."""


def fmu_files(fmu_dir: str | os.PathLike[str] | None = None) -> dict[str, list[Path]]:
    """The built FMUs by FMI version (``"2"``, ``"3"``: :data:`ejcosim.paths.FMI_VERSIONS`), each
    list sorted by file name, from :func:`ejcosim.paths.fmu_dir`."""
    d = paths.fmu_dir(fmu_dir)
    return {v: sorted((d / sub).glob("*.fmu")) for v, sub in paths.FMI_VERSIONS.items()}


def fmu_guid(fmu: str | os.PathLike[str]) -> str:
    """The FMU's GUID (FMI 2.0 ``guid``, FMI 3.0 ``instantiationToken``) from its model description."""
    from fmpy import read_model_description

    return str(read_model_description(str(fmu), validate=False).guid)


def version_text(fmu_dir: str | os.PathLike[str] | None = None) -> str:
    """``ejcosim X.Y.Z`` and one line per built FMU: FMI version, file, GUID; a line saying where
    the FMUs were looked for if there are none."""
    lines = [f"ejcosim {__version__}"]
    try:
        found = fmu_files(fmu_dir)
    except paths.PathsError as e:
        return "\n".join([*lines, f"no FMUs: {e}"])
    for v, files in found.items():
        lines += [f"FMI {v}.0 {f.name} {fmu_guid(f)}" for f in files]
    if not any(found.values()):
        lines.append(f"no FMUs in {paths.fmu_dir(fmu_dir)}")
    return "\n".join(lines)


def _copy(src: Path, dst: Path) -> Path:
    """Copy ``src`` to ``dst`` byte for byte (through a temporary file, renamed into place)."""
    tmp = dst.with_name(dst.name + ".tmp")
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
    except OSError as e:
        raise ExportError(f"{dst}: cannot be written ({e.strerror or e})") from None
    return dst


def export(out: str | os.PathLike[str], fmu_dir: str | os.PathLike[str] | None = None,
           ssp_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Write the FMUs, one ``.ssp`` per experiment and the parameter sets into ``out`` (created;
    files already there are replaced), the FMI 3.0 variants under ``out/fmi3/``; returns the files
    written. Raises :class:`ExportError` naming a file that cannot be written and
    :class:`ejcosim.paths.PathsError` if the FMUs or the SSP sources are missing."""
    from ejcosim.system.archives import pack

    out = Path(out)
    fmus = fmu_files(fmu_dir)
    if not fmus["2"]:
        raise paths.PathsError(f"{paths.fmu_dir(fmu_dir)}: no FMUs to export (build them with `make fmus`)")
    sources = paths.ssp_dir(ssp_dir)
    written: list[Path] = []
    for v, files in fmus.items():
        sub = paths.FMI_VERSIONS[v]
        written += [_copy(f, out / sub / f.name) for f in files]
        if files:
            try:
                written += pack(out / sub, files[0].parent, sources, quiet=True)
            except OSError as e:
                where = e.filename or out / sub
                raise ExportError(f"{where}: cannot be written ({e.strerror or e})") from None
    written += [_copy(f, out / "parameters" / f.name) for f in sorted((sources / "parameters").glob("*.ssv"))]
    return written
