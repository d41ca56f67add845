"""An SSP: the system structure, the parameter sets it binds and the FMUs it references.

:func:`read_ssp` reads an ``.ssp`` archive, an unpacked folder or an ``.ssd`` file into an
:class:`SSP` of plain data classes: ``ssd`` (:class:`~ejcosim.formats.ssd.SystemStructure`),
``parameter_sets`` (every ``.ssv`` a binding references, parsed, by its path relative to the SSD)
and ``resources`` (every component source, as bytes, by path). :func:`write_ssp` writes one back
(an archive if the name ends in ``.ssp``, else a folder); ``read_ssp(write_ssp(read_ssp(x)))``
equals ``read_ssp(x)``, and the archive bytes are deterministic (sorted members, fixed
timestamps). Only ``SystemStructure.ssd`` and what it references are read (variant SSDs and other
files of an archive are not).

Both files are checked against the SSP 1.0 schemas while reading (``validate=False`` skips it);
a reference that is missing, absolute, a URI or outside the SSP is refused, naming the SSD, the
element and the reference. Reading is bounded (:mod:`ejcosim.formats.limits`): the archive's directory
is checked against the size limits before anything is inflated, every member and file is read
with a cap, and every FMU read from an archive is checked as an archive in turn.
"""

from __future__ import annotations

import io
import os
import posixpath
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ejcosim.formats import limits as archives
from ejcosim.formats import schema
from ejcosim.formats.ssd import SystemStructure, parse_ssd, ssd_string
from ejcosim.formats.ssv import ParameterSet, SSPError, error, parse_ssv, ssv_string

__all__ = ["SSD_NAME", "SSP", "read_ssp", "ssp_bytes", "write_ssp"]

#: The default system structure of an SSP archive.
SSD_NAME = "SystemStructure.ssd"


@dataclass
class SSP:
    """A system structure with the parameter sets and FMUs it references."""

    ssd: SystemStructure
    parameter_sets: dict[str, ParameterSet] = field(default_factory=dict)  #: by path, e.g. parameters/X.ssv
    resources: dict[str, bytes] = field(default_factory=dict)  #: component sources by path
    origin: str = field(default="", compare=False)  #: what it was read from (for messages)

    @property
    def ssd_file(self) -> str:
        """How messages name the SSD: ``<origin>/SystemStructure.ssd``."""
        return f"{self.origin}/{SSD_NAME}" if self.origin else SSD_NAME

    def resource(self, ref: str) -> bytes:
        """The bytes of a component source (``resources/X.fmu``); :class:`SSPError` if absent."""
        key = _norm(ref)
        if key not in self.resources:
            raise SSPError(f"{self.ssd_file}: {ref}: no such resource in the SSP")
        return self.resources[key]

    def binding_sets(self, component: str) -> list[tuple[str, ParameterSet]]:
        """The parameter sets bound to a component, in binding order, with their labels."""
        comp = self.ssd.component(component)
        if comp is None:
            raise KeyError(f"{self.ssd_file}: no Component named {component!r}")
        out = []
        for b in comp.bindings:
            if b.values is not None:
                out.append((f"{self.ssd_file} (inline {b.values.name!r})", b.values))
            else:
                assert b.source is not None
                ps = self.parameter_sets.get(_norm(b.source))
                if ps is None:
                    raise SSPError(f"{self.ssd_file}: ParameterBinding {b.source!r} of Component "
                                   f"{component!r}: the parameter file is missing")
                out.append((self._label(b.source), ps))
        return out

    def _label(self, ref: str) -> str:
        return f"{self.origin}/{_norm(ref)}" if self.origin else _norm(ref)


def _norm(ref: str) -> str:
    return posixpath.normpath(ref.replace("\\", "/"))


def _check_ref(ref: str, file: str, element: str, name: str) -> str:
    """A reference of the SSD as a normalised relative path, or an error naming it."""
    if "://" in ref or ref.startswith(("file:", "/")) or (len(ref) > 1 and ref[1] == ":"):
        raise error(file, element, name, f"source {ref!r} must be a relative path inside the SSP "
                    "(URIs and absolute paths are not supported)")
    p = _norm(ref)
    if p == ".." or p.startswith("../"):
        raise error(file, element, name, f"source {ref!r} points outside the SSP")
    return p


class _Reader:
    """Member access for an archive or a folder."""

    def __init__(self, path: Path, resource_dir: Path | None) -> None:
        self.path = path
        self.resource_dir = resource_dir
        self.zip: zipfile.ZipFile | None = None
        if path.is_file() and path.suffix.lower() == ".ssp":
            self.zip = archives.open_zip(path, str(path))
            self.root = path
            self.ssd = SSD_NAME
        elif path.is_dir():
            self.root, self.ssd = path, SSD_NAME
        elif path.is_file() and path.suffix.lower() == ".ssd":
            self.root, self.ssd = path.parent, path.name
        elif not path.exists():
            raise SSPError(f"{path}: no such SSP (an .ssp archive, a folder or an .ssd file)")
        else:
            raise SSPError(f"{path}: not an SSP (an .ssp archive, a folder or an .ssd file)")

    def read(self, member: str) -> bytes | None:
        """The bytes of a member (None if absent), read with its cap (archives.member_limit); an
        FMU (``*.fmu``) is checked as an archive too, before anything in it is inflated."""
        if self.zip is not None:
            data = archives.read_member(self.zip, member, str(self.path))
            label = f"{self.path}/{member}"
        else:
            p = self.root / member
            if not p.is_file() and self.resource_dir is not None and member.startswith("resources/"):
                p = self.resource_dir / member[len("resources/"):]
            if not p.is_file():
                return None
            data = archives.read_file(p, archives.member_limit(member), "a member of an SSP")
            label = str(p)
        if data is not None and member.lower().endswith(".fmu"):
            archives.open_zip(data, label, fmu=True).close()
        return data

    def close(self) -> None:
        if self.zip is not None:
            self.zip.close()


def read_ssp(path: str | os.PathLike, *, validate: bool = True,
             resource_dir: str | os.PathLike | None = None) -> SSP:
    """Read an ``.ssp`` archive, an unpacked SSP folder or an ``.ssd`` file.

    ``validate``: check the SSD and every ``.ssv`` against the SSP 1.0 schemas; ``resource_dir``:
    a folder in which ``resources/<name>`` is looked up when the folder itself has no
    ``resources/`` (e.g. ``fmus/`` for the sources under ``ssp/``).
    """
    path = Path(path)
    rd = _Reader(path, Path(resource_dir) if resource_dir else None)
    try:
        origin = str(path) if rd.zip is not None or path.is_dir() else str(path.parent)
        ssd_label = f"{origin}/{rd.ssd}"
        data = rd.read(rd.ssd)
        if data is None:
            raise SSPError(f"{path}: {rd.ssd} is missing")
        if validate:
            schema.validate_ssd(data, ssd_label)
        ssd = parse_ssd(data, ssd_label)
        out = SSP(ssd, origin=origin)
        where = path if rd.zip is not None else rd.root
        for comp in ssd.components:
            ref = _check_ref(comp.source, ssd_label, "Component", comp.name)
            blob = rd.read(ref)
            if blob is None:
                also = f" nor in {rd.resource_dir}" if rd.resource_dir is not None else ""
                raise error(ssd_label, "Component", comp.name, f"source {comp.source!r}: the FMU is missing "
                            f"(no {ref} in {where}{also})")
            out.resources[ref] = blob
            for b in comp.bindings:
                if b.source is None:
                    continue
                sref = _check_ref(b.source, ssd_label, "ParameterBinding", b.source)
                if sref in out.parameter_sets:
                    continue
                text = rd.read(sref)
                if text is None:
                    raise error(ssd_label, "ParameterBinding", b.source, f"of Component {comp.name!r}: the "
                                f"parameter file is missing (no {sref} in {where})")
                label = f"{origin}/{sref}"
                if validate:
                    schema.validate_ssv(text, label)
                out.parameter_sets[sref] = parse_ssv(text, label)
        return out
    finally:
        rd.close()


def _members(ssp: SSP) -> list[tuple[str, bytes]]:
    members = [(SSD_NAME, ssd_string(ssp.ssd).encode())]
    for p, ps in ssp.parameter_sets.items():
        members.append((p, ssv_string(ps).encode()))
    members += list(ssp.resources.items())
    return [members[0]] + sorted(members[1:])


def ssp_bytes(ssp: SSP) -> bytes:
    """The ``.ssp`` archive of ``ssp`` (deterministic: SystemStructure.ssd first, then sorted)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, blob in _members(ssp):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, blob)
    return buf.getvalue()


def write_ssp(ssp: SSP, path: str | os.PathLike) -> Path:
    """Write an ``.ssp`` archive (name ending in ``.ssp``; atomically) or an unpacked folder."""
    path = Path(path)
    if path.suffix.lower() == ".ssp":
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(ssp_bytes(ssp))
        os.replace(tmp, path)
        return path
    for name, blob in _members(ssp):
        p = path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(blob)
    return path
