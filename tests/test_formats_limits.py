"""Bounded archives and files (ejcosim.formats.limits): ZIP bombs, lying ZIP directories, archives of
10 000 members, nested FMUs, hostile member paths and oversized files are refused with one
message naming the member and the limit, quickly and in little memory; the package's own
archives stay far inside the limits. Every hostile archive is built here, in tmp_path."""

from __future__ import annotations

import functools
import json
import os
import stat
import struct
import subprocess
import sys
import tempfile
import zipfile
import zlib
from pathlib import Path

import pytest
from conftest import MODELS, ROOT, fmu_path
from ejcosim.formats import limits as archives
from ejcosim.formats.limits import LIMITS, ArchiveError
from ejcosim.formats.ssp import read_ssp
from ejcosim.master.check import model_info
from ejcosim.master.fmu import FMU

_MiB = 1 << 20


# ------------------------------------------------------------------------------------ builders


def _zeros_deflate(mib: int) -> bytes:
    """A raw deflate stream of ``mib`` MiB of zero bytes, built in milliseconds: one compressed MiB
    ended by a full flush (byte-aligned, history reset) repeated, then the final block."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    chunk = c.compress(bytes(_MiB)) + c.flush(zlib.Z_FULL_FLUSH)
    return chunk * mib + c.flush()


def _raw_zip(path: Path, members: list[tuple[str, bytes, int, int]], symlink: str | None = None) -> Path:
    """A ZIP archive written byte by byte: ``members`` are (name, deflate data, declared
    uncompressed size, CRC); the directory says what the caller says, true or not. ``symlink``:
    the member whose directory entry marks a symbolic link."""
    local, central = bytearray(), bytearray()
    for name, data, size, crc in members:
        n = name.encode()
        offset = len(local)
        local += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, crc, len(data), size, len(n), 0)
        local += n + data
        mode = (stat.S_IFLNK | 0o777) if name == symlink else (stat.S_IFREG | 0o644)
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 0x031E, 20, 0, 8, 0, 0x21, crc, len(data),
                               size, len(n), 0, 0, 0, 0, mode << 16, offset)
        central += n
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), len(central), len(local), 0)
    path.write_bytes(bytes(local) + bytes(central) + end)
    return path


def _deflated(blob: bytes) -> tuple[bytes, int, int]:
    c = zlib.compressobj(6, zlib.DEFLATED, -15)
    return c.compress(blob) + c.flush(), len(blob), zlib.crc32(blob)


def _bomb(path: Path, name: str, mib: int = 3000, declared: int | None = None) -> Path:
    """An archive whose member ``name`` inflates to ``mib`` MiB of zeros (3 MB of deflate data for
    3 GB); its directory declares ``declared`` bytes (default: the truth). The CRC is not computed
    (it would take a second): the archive must be refused before any CRC is checked."""
    data = _zeros_deflate(mib)
    return _raw_zip(path, [(name, data, mib * _MiB if declared is None else declared, 0)])


def _fmu_with(path: Path, extra: dict[str, bytes]) -> Path:
    """A copy of the plant FMU with extra members."""
    src_path = fmu_path("ElasticJointRobot")
    with zipfile.ZipFile(src_path) as src, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            z.writestr(info, src.read(info))
        for name, blob in extra.items():
            z.writestr(name, blob)
    return path


def _ssp_with(path: Path, resources: dict[str, bytes]) -> Path:
    """ssp/PTP.ssp with some resources/*.fmu members replaced (stored, as an FMU is compressed)."""
    with zipfile.ZipFile(_ptp()) as src, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            if info.filename in resources:
                z.writestr(info.filename, resources[info.filename], compress_type=zipfile.ZIP_STORED)
            else:
                z.writestr(info, src.read(info))
    return path


@functools.cache
def _packed() -> dict[str, Path]:
    """The package's archives, packed from ssp/ and fmus/ into a temporary folder once (a fresh
    checkout's `make test` builds the FMUs, not the archives)."""
    from ejcosim.system.archives import pack

    out = Path(tempfile.mkdtemp(prefix="ejcosim_archives_"))
    return {p.stem: p for p in pack(out, quiet=True)}


def _ptp() -> Path:
    return _packed()["PTP"]


# ------------------------------------------------------------------------------------ the CLI


#: Runs the CLI in a fresh interpreter; prints JSON: exit code, seconds in main() (the modules
#: the SSP commands use imported before, so that the figure is the refusal's, not Python's import
#: time), peak RSS of the whole process (MB, peak_rss: the child's own, not pytest's).
#: The modules the CLI imports when it runs an SSP command (parser set-up included).
_CLI_MODULES = ("ejcosim.cli.main", "ejcosim.formats.assignments", "ejcosim.experiments.runs",
                "ejcosim.cli.identification",
                "ejcosim.master", "ejcosim.master.check", "ejcosim.cli.ssp", "ejcosim.master.loader",
                "ejcosim.formats.schema", "ejcosim.cli.sweep")
_MEASURE = """
import contextlib, importlib, io, json, sys, time
sys.path.insert(0, TESTS)
from peak_rss import peak_rss_mb
for m in MODULES:
    importlib.import_module(m)
from ejcosim.cli.main import main
err = io.StringIO()
t = time.perf_counter()
with contextlib.redirect_stderr(err):
    rc = main(sys.argv[1:])
dt = time.perf_counter() - t
print(json.dumps({"rc": rc, "seconds": dt, "rss_mb": peak_rss_mb(), "stderr": err.getvalue()}))
""".replace("MODULES", repr(_CLI_MODULES)).replace("TESTS", repr(str(Path(__file__).parent)))


def _cli(*args: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run([sys.executable, "-c", _MEASURE, *args], capture_output=True, text=True, env=env,
                       timeout=120, cwd=ROOT)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def _cli_here(*args: str) -> dict:
    """The CLI in this process: exit code, seconds, peak of the Python heap during the call
    (tracemalloc, MB; zlib's output buffers are Python objects, so an inflated member counts)."""
    import contextlib
    import importlib
    import io
    import time
    import tracemalloc

    for m in _CLI_MODULES:  # imported before: the figures are the call's
        importlib.import_module(m)
    from ejcosim.cli.main import main

    err = io.StringIO()
    tracemalloc.start()
    t = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err):
            rc = main(list(args))
        dt = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1] / _MiB
    finally:
        tracemalloc.stop()
    return {"rc": rc, "seconds": dt, "heap_mb": peak, "stderr": err.getvalue()}


def _one_error_line(res: dict, *needles: str) -> str:
    lines = res["stderr"].strip().splitlines()
    assert res["rc"] != 0 and len(lines) == 1 and lines[0].startswith("error: "), res["stderr"]
    assert "Traceback" not in res["stderr"]
    for n in needles:
        assert n in lines[0], lines[0]
    print(f"\n{lines[0]}\n  {res['seconds']:.3f} s, " + ", ".join(
        f"{k} {res[k]:.0f} MB" for k in ("rss_mb", "heap_mb") if k in res))
    return lines[0]


@pytest.mark.slow
def test_ssd_bomb_refused_fast_in_little_memory(tmp_path: Path) -> None:
    """The reported case: a 3 MB .ssp whose SystemStructure.ssd inflates to 3 GB. `ejcosim simulate`
    refuses it from the ZIP directory in < 1 s with < 200 MB peak RSS, in one `error:` line
    naming the member and the limit."""
    bomb = _bomb(tmp_path / "bomb.ssp", "SystemStructure.ssd")
    assert bomb.stat().st_size < 4e6
    res = _cli("simulate", str(bomb))
    _one_error_line(res, "SystemStructure.ssd", "16 MiB")
    assert res["seconds"] < 1.0 and res["rss_mb"] < 200, res


@pytest.mark.slow
def test_lying_directory_stops_at_the_cap(tmp_path: Path) -> None:
    """The same 3 GB stream under a directory entry that declares 1 kB, or 10 MB (within the
    limits): stream-read with a cap, it is refused after at most the declared bytes."""
    bomb = _bomb(tmp_path / "liar.ssp", "SystemStructure.ssd", declared=1000)
    res = _cli("simulate", str(bomb))
    _one_error_line(res, "SystemStructure.ssd", "cannot be read")
    assert res["seconds"] < 1.0 and res["rss_mb"] < 200, res
    bomb = _bomb(tmp_path / "liar10.ssp", "SystemStructure.ssd", declared=10 * _MiB)
    res = _cli_here("simulate", str(bomb))
    _one_error_line(res, "SystemStructure.ssd", "cannot be read")
    assert res["seconds"] < 1.0 and res["heap_mb"] < 200, res


@pytest.mark.slow
def test_fmu_bomb_inside_an_ssp_refused(tmp_path: Path) -> None:
    """An SSP whose plant FMU holds a binary inflating to 3 GB: refused while reading the SSP, from
    the FMU's own directory, naming the FMU, the member and the limit."""
    inner = _bomb(tmp_path / "inner.fmu", "binaries/linux64/ElasticJointRobot.so")
    ssp = _ssp_with(tmp_path / "fmubomb.ssp", {"resources/ElasticJointRobot.fmu": inner.read_bytes()})
    res = _cli("simulate", str(ssp))
    _one_error_line(res, "resources/ElasticJointRobot.fmu", "binaries/linux64/ElasticJointRobot.so", "64 MiB")
    assert res["seconds"] < 1.0 and res["rss_mb"] < 200, res


def test_ten_thousand_members_refused(tmp_path: Path) -> None:
    """A 10 000-member .ssp and FMU: refused from the end record's count, before zipfile builds
    the directory, by the CLI (one line) and the library."""
    names = [f"resources/m{k:05d}.txt" for k in range(10_000)]
    empty = _deflated(b"")
    ssp = _raw_zip(tmp_path / "many.ssp", [(n, *empty) for n in names])
    res = _cli_here("simulate", str(ssp))
    _one_error_line(res, "10000 members", f"limit of {LIMITS.members}")
    assert res["seconds"] < 1.0 and res["heap_mb"] < 200, res
    fmu = _raw_zip(tmp_path / "many.fmu", [(n, *empty) for n in names])
    with pytest.raises(ArchiveError, match="10000 members"):
        FMU(fmu)
    with pytest.raises(ArchiveError, match="10000 members"):
        model_info(fmu)


def test_deeply_nested_fmu_refused(tmp_path: Path) -> None:
    """An .ssp holding an FMU holding an FMU holding ... (20 levels): an FMU holds no archive, so
    the SSP is refused at the second level, naming the member; an archive hidden under another
    name is refused by its first bytes when the FMU is unpacked."""
    blob = fmu_path("ElasticJointRobot").read_bytes()
    md = zipfile.ZipFile(fmu_path("ElasticJointRobot")).read("modelDescription.xml")
    for k in range(20):
        level = tmp_path / f"level{k}.fmu"
        with zipfile.ZipFile(level, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            z.writestr(f"resources/level{k}.fmu", blob, compress_type=zipfile.ZIP_STORED)
        blob = level.read_bytes()
    ssp = _ssp_with(tmp_path / "nested.ssp", {"resources/ElasticJointRobot.fmu": blob})
    res = _cli_here("simulate", str(ssp))
    _one_error_line(res, "resources/ElasticJointRobot.fmu", "resources/level19.fmu",
                    "an FMU holds no archive")
    assert res["seconds"] < 1.0 and res["heap_mb"] < 200, res
    inner = fmu_path("TrajectoryGenerator").read_bytes()
    hidden = _fmu_with(tmp_path / "hidden.fmu", {"resources/data.bin": inner})
    with pytest.raises(ArchiveError, match="'resources/data.bin': refused, an FMU holds no archive"):
        FMU(hidden)


@pytest.mark.parametrize("name, why", [
    ("../evil.txt", "'..' component"), ("/".join(("resources", "..", "..", "evil.txt")), "'..' component"),
    ("/tmp/evil.txt", "absolute path"), ("C:/evil.txt", "absolute path"),
    ("resources\\..\\evil.txt", "backslash"), ("", "is empty"),
])
def test_hostile_member_paths_refused(tmp_path: Path, name: str, why: str) -> None:
    """Absolute, `..` and backslash member paths: refused before anything is written (fmpy's
    extract would strip or refuse some of them silently or with a bare Exception)."""
    fmu = _raw_zip(tmp_path / "paths.fmu", [("modelDescription.xml", *_deflated(b"<x/>")),
                                             (name, *_deflated(b"x"))])
    dest = tmp_path / "out"
    with pytest.raises(ArchiveError, match=why):
        archives.extract(fmu, dest, str(fmu))
    assert not dest.exists() and not (tmp_path / "evil.txt").exists()
    with pytest.raises(ArchiveError, match=why):
        model_info(fmu)


def test_unsupported_zip_version_refused(tmp_path: Path) -> None:
    """A directory entry needing ZIP version 15.6 (zipfile raises NotImplementedError; found by the
    readers' fuzzing) is refused as an unreadable archive."""
    p = _raw_zip(tmp_path / "v.ssp", [("SystemStructure.ssd", *_deflated(b"<x/>"))])
    data = bytearray(p.read_bytes())
    cd = data.rfind(b"PK\x01\x02")
    data[cd + 6:cd + 8] = (156).to_bytes(2, "little")  # version needed to extract
    p.write_bytes(bytes(data))
    with pytest.raises(ArchiveError, match="not a readable ZIP archive"):
        read_ssp(p)


def test_symlink_and_duplicate_members_refused(tmp_path: Path) -> None:
    link = _raw_zip(tmp_path / "link.fmu", [("modelDescription.xml", *_deflated(b"<x/>")),
                                             ("resources/passwd", *_deflated(b"/etc/passwd"))],
                    symlink="resources/passwd")
    with pytest.raises(ArchiveError, match="'resources/passwd': refused, it is a symbolic link"):
        FMU(link)
    twice = _raw_zip(tmp_path / "twice.fmu", [("modelDescription.xml", *_deflated(b"<x/>"))] * 2)
    with pytest.raises(ArchiveError, match="holds it twice"):
        model_info(twice)


def test_ratio_limit_and_its_exemption(tmp_path: Path) -> None:
    """A member of 8 MiB of zeros (ratio ~1000) is refused by the ratio limit; 1 MiB of zeros (at
    the exemption size) is read."""
    big = _raw_zip(tmp_path / "ratio.fmu", [("resources/zeros.bin", _zeros_deflate(8), 8 * _MiB, 0)])
    with pytest.raises(ArchiveError, match=r"compression ratio \d+, more than the limit of 100"):
        archives.open_zip(big, str(big))
    ok = tmp_path / "small.zip"
    with zipfile.ZipFile(ok, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("zeros.bin", bytes(_MiB))
    with archives.open_zip(ok, str(ok)) as zf:
        assert archives.read_member(zf, "zeros.bin", str(ok)) == bytes(_MiB)


def test_oversized_and_endless_files_refused(tmp_path: Path) -> None:
    """An .ssv of 20 MiB (sparse: no disk used) is refused from its size; /dev/zero given as an
    .ssv is refused after the cap; validate-ssv says so in one line."""
    big = tmp_path / "big.ssv"
    with big.open("wb") as fh:
        fh.truncate(20 * _MiB)
    _one_error_line(_cli_here("validate-ssv", str(big), "--no-init"), "big.ssv", "limit of 16 MiB")
    if Path("/dev/zero").exists():
        with pytest.raises(ArchiveError, match="more than the limit of 16 MiB"):
            archives.read_file("/dev/zero", LIMITS.xml_bytes, "an .ssv file")
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "SystemStructure.ssd").write_bytes(b"")
    with (folder / "SystemStructure.ssd").open("wb") as fh:
        fh.truncate(LIMITS.xml_bytes + 1)
    with pytest.raises(ArchiveError, match="SystemStructure.ssd: 16 MiB, more than the limit"):
        read_ssp(folder)


def test_package_archives_far_inside_the_limits() -> None:
    """The FMUs and SSPs the package builds: at most a tenth of every limit (ratio: a fifth)."""
    paths = [fmu_path(m) for m in MODELS] + list(_packed().values())
    for p in paths:
        with zipfile.ZipFile(p) as z:
            infos = z.infolist()
        assert len(infos) <= LIMITS.members / 10, p
        assert sum(i.file_size for i in infos) <= LIMITS.total_bytes / 10, p
        for i in infos:
            assert i.file_size <= archives.member_limit(i.filename) / 10, (p, i.filename)
            assert i.file_size / max(i.compress_size, 1) <= LIMITS.ratio / 5, (p, i.filename)
        archives.open_zip(p, str(p), fmu=p.suffix == ".fmu").close()
    assert read_ssp(_ptp()).resources  # and they read
