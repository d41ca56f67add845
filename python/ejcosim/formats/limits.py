"""Bounded reading of untrusted archives and files: ``.ssp`` and ``.fmu`` (ZIP) archives, and the
``.ssd``, ``.ssv`` and CSV-log files the tools read.

Suppliers exchange these by mail, so none of them may exhaust memory or disk. Every archive is
checked from its ZIP directory before anything is inflated (:func:`open_zip`): the number of
members, each member's uncompressed size and compression ratio, the total, the member paths (no
absolute or ``..`` path, no backslash, no symbolic link, no duplicate) and, for an FMU, nesting
(no archive inside an FMU). The limits are then enforced again while reading: every member is
stream-read with a cap (:func:`read_member`, :func:`extract`), so an archive whose directory
lies about the sizes stops at the limit, never after inflating what it hides. A plain file is
read with a cap too (:func:`read_file`; this also bounds a FIFO or a device given as a path).

Refusals raise :class:`ArchiveError` (an :class:`~ejcosim.errors.EjcosimError`) naming the file,
the member and the limit; the limits are :data:`LIMITS` (documented in ``docs/hostile_input.md``).
Legitimate archives stay far inside them: an FMU of this package has about 30 members and
0.9 MB uncompressed (largest member 0.23 MB, ratio at most 11), an SSP about 15 members.
"""

from __future__ import annotations

import io
import os
import posixpath
import shutil
import stat
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from ejcosim.errors import EjcosimError

__all__ = ["LIMITS", "ArchiveError", "Limits", "extract", "open_zip", "read_file", "read_member"]

_MiB = 1 << 20


class ArchiveError(EjcosimError, ValueError):
    """An archive or file refused: malformed, or beyond one of the documented :data:`LIMITS`; the
    message names the file, the member and the limit."""


@dataclass(frozen=True)
class Limits:
    """Size limits on untrusted archives and files (bytes unless stated)."""

    members: int = 1000  #: entries in one archive's ZIP directory
    directory_bytes: int = 16 * _MiB  #: size of one archive's ZIP directory
    member_bytes: int = 64 * _MiB  #: uncompressed size of one member
    total_bytes: int = 256 * _MiB  #: uncompressed size of all members of one archive
    ratio: float = 100.0  #: uncompressed / compressed size of one member (dimensionless)
    ratio_exempt_bytes: int = 1 * _MiB  #: members up to this uncompressed size may have any ratio
    xml_bytes: int = 16 * _MiB  #: one .ssd, .ssv or modelDescription.xml (member or file)
    csv_bytes: int = 256 * _MiB  #: one CSV experiment log
    nesting: int = 2  #: archive levels: an .ssp holding FMUs (an FMU holds no archive; fixed, not a setting)


#: The limits the tools apply.
LIMITS = Limits()

#: Suffixes of member names that are archives themselves (nesting).
ARCHIVE_SUFFIXES = (".fmu", ".ssp", ".zip")
#: The first bytes of a ZIP member (local file header), of an empty ZIP (end record) and of a
#: spanned one: a member starting with one of them is an archive, whatever its name.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06", b"PK\x07\x08")
#: Bytes read per chunk while streaming a member or a file.
_CHUNK = _MiB


def _size(n: float) -> str:
    """A byte count for messages: 3.2 GB, 64 MiB, 512 bytes."""
    if n >= 1e9:
        return f"{n / 1e9:.1f} GB"
    if n >= _MiB:
        return f"{n / _MiB:.3g} MiB"
    return f"{int(n)} bytes"


# ------------------------------------------------------------------------------------ files


def read_file(path: str | os.PathLike, limit: int, what: str) -> bytes:
    """The bytes of the file at ``path``, at most ``limit`` of them (``what`` names the kind of
    file in the message, e.g. "an .ssv file"): refused from its size before reading, and while
    reading (a file that grows, a FIFO or a device)."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise ArchiveError(f"{path}: is a folder, not {what}")
            if stat.S_ISREG(st.st_mode) and st.st_size > limit:
                raise ArchiveError(f"{path}: {_size(st.st_size)}, more than the limit of {_size(limit)} "
                                   f"for {what}")
            data = fh.read(limit + 1)
    except OSError as e:
        raise ArchiveError(f"{path}: cannot be read: {e.strerror or e}") from None
    if len(data) > limit:
        raise ArchiveError(f"{path}: more than the limit of {_size(limit)} for {what}")
    return data


# ------------------------------------------------------------------------------------ archives


def _directory_extent(fh: IO[bytes], label: str, limits: Limits) -> None:
    """Checks the entry count and size of the ZIP directory from the end record (and its ZIP64
    form), before zipfile parses the directory: a directory of millions of entries is refused
    without building millions of objects."""
    fh.seek(0, io.SEEK_END)
    end = fh.tell()
    tail_len = min(end, 22 + 65535)  # the end record (22 bytes) and its comment (at most 64 KiB)
    fh.seek(end - tail_len)
    tail = fh.read(tail_len)
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or at + 22 > len(tail):
        return  # not a ZIP archive: zipfile says so
    entries, cd_size = struct.unpack_from("<HI", tail, at + 10)
    loc = at - 20
    if (entries == 0xFFFF or cd_size == 0xFFFFFFFF) and loc >= 0 and tail[loc:loc + 4] == b"PK\x06\x07":
        (z64_at,) = struct.unpack_from("<Q", tail, loc + 8)
        if z64_at + 56 <= end:
            fh.seek(z64_at)
            rec = fh.read(56)
            if rec[:4] == b"PK\x06\x06":
                entries, cd_size = struct.unpack_from("<QQ", rec, 32)
    if entries > limits.members:
        raise ArchiveError(f"{label}: {entries} members, more than the limit of {limits.members} per archive")
    if cd_size > limits.directory_bytes:
        raise ArchiveError(f"{label}: a ZIP directory of {_size(cd_size)}, more than the limit of "
                           f"{_size(limits.directory_bytes)}")


def _bad_path(name: str) -> str | None:
    """Why a member path is refused, or None."""
    if not name or posixpath.normpath(name) == ".":
        return "is empty"
    if "\0" in name:
        return "contains a NUL character"
    if "\\" in name:
        return "contains a backslash (ZIP paths use '/')"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "is an absolute path"
    if ".." in name.split("/"):
        return "has a '..' component"
    return None


def _is_symlink(info: zipfile.ZipInfo) -> bool:
    """Does the directory entry mark a symbolic link (Unix mode in the external attributes)?"""
    return info.create_system == 3 and stat.S_ISLNK(info.external_attr >> 16)


def _is_xml(name: str) -> bool:
    return name.lower().endswith((".xml", ".ssd", ".ssv"))


def member_limit(name: str, limits: Limits = LIMITS) -> int:
    """The uncompressed size limit of a member called ``name`` (XML files have their own)."""
    return limits.xml_bytes if _is_xml(name) else limits.member_bytes


def _check_directory(zf: zipfile.ZipFile, label: str, fmu: bool, limits: Limits) -> None:
    """The checks of :func:`open_zip` on the parsed directory (see there)."""
    infos = zf.infolist()
    if len(infos) > limits.members:
        raise ArchiveError(f"{label}: {len(infos)} members, more than the limit of {limits.members} "
                           "per archive")
    seen: set[str] = set()
    total = 0
    for info in infos:
        name = info.filename
        where = f"{label}: member {name!r}"
        why = _bad_path(name)
        if why:
            raise ArchiveError(f"{where}: refused, the path {why}")
        key = posixpath.normpath(name)
        if key in seen:
            raise ArchiveError(f"{where}: refused, the archive holds it twice")
        seen.add(key)
        if _is_symlink(info):
            raise ArchiveError(f"{where}: refused, it is a symbolic link")
        if info.is_dir():
            continue
        if info.flag_bits & 0x1:
            raise ArchiveError(f"{where}: refused, it is encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise ArchiveError(f"{where}: refused, compression method {info.compress_type} "
                               "(only stored and deflate)")
        cap = member_limit(name, limits)
        if info.file_size > cap:
            raise ArchiveError(f"{where}: {_size(info.file_size)} uncompressed, more than the limit of "
                               f"{_size(cap)} per {'XML file' if cap == limits.xml_bytes else 'member'}")
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > limits.ratio_exempt_bytes and ratio > limits.ratio:
            raise ArchiveError(f"{where}: compression ratio {ratio:.0f}, "
                               f"more than the limit of {limits.ratio:g} (members over "
                               f"{_size(limits.ratio_exempt_bytes)})")
        total += info.file_size
        if total > limits.total_bytes:
            raise ArchiveError(f"{label}: more than the limit of {_size(limits.total_bytes)} uncompressed "
                               f"in all (at member {name!r})")
        if fmu and name.lower().endswith(ARCHIVE_SUFFIXES):
            raise ArchiveError(f"{where}: refused, an FMU holds no archive (the limit is {limits.nesting} "
                               "archive levels: an .ssp holding FMUs)")


def open_zip(source: str | os.PathLike | bytes, label: str, *, fmu: bool = False,
             limits: Limits = LIMITS) -> zipfile.ZipFile:
    """Open a ZIP archive (a path, or the bytes of one) after checking its directory against
    ``limits``: member count and directory size (from the end record, before zipfile parses the
    directory), then per member the path, symbolic links, duplicates, encryption, the compression
    method, the uncompressed size (:func:`member_limit`), the compression ratio and the total.
    ``fmu``: the archive is an FMU, which holds no archive (a member named ``*.fmu``, ``*.ssp``
    or ``*.zip``): with an ``.ssp`` holding FMUs, :attr:`Limits.nesting` levels at most. ``label``
    names the archive in messages."""
    try:
        if isinstance(source, bytes):
            _directory_extent(io.BytesIO(source), label, limits)
            zf = zipfile.ZipFile(io.BytesIO(source))
        else:
            with open(source, "rb") as fh:
                _directory_extent(fh, label, limits)
            zf = zipfile.ZipFile(source)  # zipfile closes what it opened
    except ArchiveError:
        raise
    except OSError as e:
        raise ArchiveError(f"{label}: cannot be read: {e.strerror or e}") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, struct.error, NotImplementedError,
            OverflowError) as e:  # what zipfile raises on a malformed directory (the readers' fuzzing)
        raise ArchiveError(f"{label}: not a readable ZIP archive ({e})") from None
    try:
        _check_directory(zf, label, fmu, limits)
    except ArchiveError:
        zf.close()
        raise
    return zf


def _stream(zf: zipfile.ZipFile, info: zipfile.ZipInfo, label: str, cap: int):
    """Yields the member's bytes in chunks, refusing it once more than ``cap`` bytes came out
    (or more than its directory entry declares)."""
    where = f"{label}: member {info.filename!r}"
    n = 0
    try:
        with zf.open(info) as m:
            while True:
                chunk = m.read(_CHUNK)
                if not chunk:
                    break
                n += len(chunk)
                if n > cap:
                    raise ArchiveError(f"{where}: inflates to more than the limit of {_size(cap)}")
                if n > info.file_size:
                    raise ArchiveError(f"{where}: inflates to more than the {_size(info.file_size)} its "
                                       "directory entry declares")
                yield chunk
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError,
            ValueError, struct.error) as e:
        raise ArchiveError(f"{where}: cannot be read ({e})") from None


def read_member(zf: zipfile.ZipFile, name: str, label: str, limits: Limits = LIMITS) -> bytes | None:
    """The bytes of member ``name`` (None if the archive has none), stream-read with the cap
    :func:`member_limit`; ``zf`` comes from :func:`open_zip`."""
    try:
        info = zf.getinfo(name)
    except KeyError:
        return None
    return b"".join(_stream(zf, info, label, member_limit(name, limits)))


def extract(source: str | os.PathLike | bytes, dest: str | os.PathLike, label: str, *,
            limits: Limits = LIMITS) -> str:
    """Unpack an FMU (a path or its bytes) into the empty or new folder ``dest`` (instead of
    ``fmpy.extract``): the directory checks of :func:`open_zip`, then every member stream-written
    with its cap; a member that is itself an archive (by its first bytes, whatever its name) is
    refused. Complete or not at all: on a refusal ``dest`` is removed. Returns ``dest``."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    if any(dest.iterdir()):
        raise ArchiveError(f"{dest}: the folder to unpack {label} into is not empty")
    root = dest.resolve()
    try:
        with open_zip(source, label, fmu=True, limits=limits) as zf:
            for info in zf.infolist():
                target = (root / info.filename).resolve()
                if root != target and root not in target.parents:
                    raise ArchiveError(f"{label}: member {info.filename!r}: refused, it would be written "
                                       f"outside {dest}")
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                first = True
                with target.open("wb") as out:
                    for chunk in _stream(zf, info, label, member_limit(info.filename, limits)):
                        if first and chunk.startswith(_ZIP_MAGIC):
                            raise ArchiveError(f"{label}: member {info.filename!r}: refused, an FMU holds no "
                                               f"archive (the limit is {limits.nesting} archive levels)")
                        first = False
                        out.write(chunk)
    except BaseException:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    return str(dest)
