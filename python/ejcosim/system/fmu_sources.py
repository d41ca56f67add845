"""The partner side of an FMU exchange: rebuilding an FMU from its ``sources/``, and checking the
binaries it carries.

Every ``.fmu`` of the package carries its C sources (``sources/``, the compiled files listed in
the model description's ``<SourceFiles>``) and ``documentation/build.txt``, written by
:func:`build_note` when the FMU is packed, with the exact compile commands: only a C99 compiler
and the three standard FMI 2.0 headers are needed. The code-generation flags are part of the
model: ``-std=c99 -O3 -fno-math-errno`` (the Makefile's ``CFLAGS_CODE``); the same compiler with
the same flags reproduces the shipped ``binaries/linux64`` results bit for bit
(:func:`rebuild`, tested), other flags (``-ffast-math``, another ``-O`` level) change the last bits.

:func:`pe_exports` reads the export table of a Windows DLL (PE32+) without any tool, so the
tests can check that ``binaries/win64/<id>.dll`` exports exactly the FMI 2.0 functions.

Usage (the Makefile): ``python -m ejcosim.system.fmu_sources note BUILD_DIR/fmu --cflags "…"
--win64-cflags "…"`` writes ``documentation/build.txt`` into an FMU folder before packing.
"""

from __future__ import annotations

import argparse
import re
import shlex
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from ejcosim.formats import limits as archives

__all__ = ["BUILD_DESCRIPTION", "FMI2_FUNCTIONS", "FMI3_FUNCTIONS", "PLATFORMS", "build_description",
           "build_note", "fmi_functions", "fmi_version", "note_flags", "pe_exports",
           "pe_imports", "rebuild", "source_files"]

NOTE = "documentation/build.txt"
#: FMI 3.0's description of the source build, in ``sources/``.
BUILD_DESCRIPTION = "sources/buildDescription.xml"
#: The (Linux, Windows) 64-bit binary folders of each FMI version.
PLATFORMS = {"2.0": ("linux64", "win64"), "3.0": ("x86_64-linux", "x86_64-windows")}


def fmi_functions(version: int, header: Path | None = None) -> list[str]:
    """The functions an FMI ``version`` (2 or 3) FMU exports, from ``fmi<version>Functions.h``
    (fmpy's copy by default)."""
    if header is None:
        import fmpy

        header = Path(fmpy.__file__).parent / "c-code" / f"fmi{version}Functions.h"
    declaration = rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;"
    return sorted(set(re.findall(declaration, Path(header).read_text())))


#: The 44 FMI 2.0 functions (common, model exchange and co-simulation).
FMI2_FUNCTIONS = fmi_functions(2)
#: The FMI 3.0 functions (common, model exchange, co-simulation, scheduled execution).
FMI3_FUNCTIONS = fmi_functions(3)


def fmi_version(model_description: bytes | str) -> str:
    """The ``fmiVersion`` of a model description (``"2.0"`` or ``"3.0"``)."""
    version = ET.fromstring(model_description).get("fmiVersion", "")
    if version not in PLATFORMS:
        raise ValueError(f"modelDescription.xml: fmiVersion {version!r} is neither 2.0 nor 3.0")
    return version


def build_description(text: bytes | str) -> tuple[list[str], list[str], list[str]]:
    """The C source files, compiler options and include directories of an FMI 3.0
    ``buildDescription.xml`` (its one ``BuildConfiguration`` / ``SourceFileSet``)."""
    root = ET.fromstring(text)
    sets = root.findall("BuildConfiguration/SourceFileSet")
    if len(sets) != 1:
        raise ValueError(f"buildDescription.xml: {len(sets)} SourceFileSet elements, expected one")
    fs = sets[0]
    return ([f.get("name", "") for f in fs.findall("SourceFile")], shlex.split(fs.get("compilerOptions", "")),
            [d.get("name", "") for d in fs.findall("IncludeDirectory")])


def source_files(model_description: bytes | str,
                 build_description_xml: bytes | str | None = None) -> list[str]:
    """The files to compile, in order: FMI 2.0's ``<SourceFiles>`` of a model description, or for
    FMI 3.0 the ``SourceFile`` elements of ``build_description_xml`` (sources/buildDescription.xml)."""
    root = ET.fromstring(model_description)
    cs = root.find("CoSimulation")
    if cs is None:
        raise ValueError("modelDescription.xml has no CoSimulation element")
    if fmi_version(model_description) == "3.0":
        if build_description_xml is None:
            raise ValueError("an FMI 3.0 FMU lists its sources in sources/buildDescription.xml")
        return build_description(build_description_xml)[0]
    return [f.get("name", "") for f in cs.iter("File")]


def build_note(identifier: str, sources: list[str], cflags: str, win64_cflags: str | None,
               version: str = "2.0") -> str:
    """The text of ``documentation/build.txt`` for an FMU of FMI ``version``."""
    files = " ".join(f"sources/{s}" for s in sources)
    linux, windows = PLATFORMS[version]
    prefix = "fmi3" if version == "3.0" else "fmi2"
    needed = [
        "Needed: a C99 compiler and the three standard FMI 2.0 headers fmi2Functions.h,",
        "fmi2FunctionTypes.h, fmi2TypesPlatform.h (e.g. from the fmi-standard.org release or the",
        "fmpy package, fmpy/c-code). No other library but the C maths library.",
    ]
    if version == "3.0":
        needed = [
            "Needed: a C99 compiler, the standard FMI 3.0 headers fmi3Functions.h, fmi3FunctionTypes.h,",
            "fmi3PlatformTypes.h and the FMI 2.0 headers fmi2Functions.h, fmi2FunctionTypes.h,",
            "fmi2TypesPlatform.h (the framework's internal status and callback types are FMI 2.0's;",
            "e.g. from the fmi-standard.org releases or the fmpy package, fmpy/c-code). No other library",
            "but the C maths library. sources/buildDescription.xml describes the same build (FMI 3.0).",
        ]
    lines = [
        f"Rebuilding {identifier} from its sources (FMI {version} co-simulation, C99)",
        "",
        *needed,
        "",
        f"CFLAGS: {cflags}",
        "",
        "These code-generation flags are part of the model: with the same compiler they reproduce the",
        f"results of binaries/{linux} bit for bit; other flags (another -O level, -ffast-math) change",
        "the last bits, which the closed loop's stick-slip friction amplifies.",
        "",
        "Linux (x86_64-linux):",
        f"  cc {cflags} -fPIC -shared -I<FMI headers> -Isources \\",
        f"     -o binaries/{linux}/{identifier}.so {files} -lm",
        "  (the shipped binary also uses -fvisibility=hidden and a linker version script so that only",
        f"  the {prefix}* functions are exported; results do not depend on it)",
    ]
    if win64_cflags is not None:
        lines += [
            "",
            "Windows 64-bit (mingw-w64, e.g. Debian's gcc-mingw-w64-x86-64):",
            f"  x86_64-w64-mingw32-gcc {win64_cflags} -shared -static-libgcc -I<FMI headers> -Isources \\",
            f"     -o binaries/{windows}/{identifier}.dll {files} -lm",
            "  (__USE_MINGW_ANSI_STDIO for C99 printf formats; the DLL needs only KERNEL32 and msvcrt)",
        ]
    return "\n".join(lines) + "\n"


def note_flags(note: str) -> list[str]:
    """The code-generation flags of a build note (its ``CFLAGS:`` line)."""
    for line in note.splitlines():
        if line.startswith("CFLAGS:"):
            return shlex.split(line.split(":", 1)[1])
    raise ValueError(f"{NOTE} has no CFLAGS line")


def rebuild(fmu: Path, out: Path, work: Path, cc: str = "cc", fmi_headers: Path | None = None) -> Path:
    """Rebuild an FMU's Linux binary from its own ``sources/`` (only ``cc`` and the FMI headers):
    FMI 2.0 with the flags of its build note and the model description's ``<SourceFiles>``, FMI 3.0
    from ``sources/buildDescription.xml`` alone (its source files, compiler options and include
    directories); ``out`` is a copy of the FMU with the rebuilt binary."""
    if fmi_headers is None:
        import fmpy

        fmi_headers = Path(fmpy.__file__).parent / "c-code"
    work.mkdir(parents=True, exist_ok=True)
    with archives.open_zip(fmu, str(fmu), fmu=True) as z:  # bounded: the sizes checked, each member capped
        members = {n: archives.read_member(z, n, str(fmu)) or b"" for n in z.namelist()}
    if "modelDescription.xml" not in members:
        raise archives.ArchiveError(f"{fmu}: no modelDescription.xml")
    md = members["modelDescription.xml"]
    version = fmi_version(md)
    needed = BUILD_DESCRIPTION if version == "3.0" else NOTE
    if needed not in members:
        raise archives.ArchiveError(f"{fmu}: no {needed}")
    if version == "3.0":
        sources, flags, includes = build_description(members[BUILD_DESCRIPTION])
    else:
        sources, flags, includes = source_files(md), note_flags(members[NOTE].decode()), ["."]
    for n, blob in members.items():
        if n.startswith("sources/"):
            (work / n).parent.mkdir(parents=True, exist_ok=True)
            (work / n).write_bytes(blob)
    ident = ET.fromstring(md).find("CoSimulation").get("modelIdentifier")  # type: ignore[union-attr]
    so = work / f"{ident}.so"
    cmd = [cc, *flags, "-fPIC", "-shared", f"-I{fmi_headers}",
           *[f"-I{work / 'sources' / d}" for d in includes], "-o", str(so),
           *[str(work / "sources" / s) for s in sources], "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    members[f"binaries/{PLATFORMS[version][0]}/{ident}.so"] = so.read_bytes()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for n in sorted(members):
            z.writestr(n, members[n])
    return out


# --------------------------------------------------------------------------- PE (Windows DLL)


def _pe_sections(data: bytes) -> tuple[int, list[tuple[int, int, int]], int]:
    if data[:2] != b"MZ":
        raise ValueError("not a PE file (no MZ header)")
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    if data[pe:pe + 4] != b"PE\0\0":
        raise ValueError("not a PE file (no PE signature)")
    machine, nsec = struct.unpack_from("<HH", data, pe + 4)
    opt_size = struct.unpack_from("<H", data, pe + 20)[0]
    opt = pe + 24
    if struct.unpack_from("<H", data, opt)[0] != 0x20B:
        raise ValueError("not a PE32+ (64-bit) image")
    sec = opt + opt_size
    sections = []
    for i in range(nsec):
        vsize, va, rsize, rptr = struct.unpack_from("<IIII", data, sec + 40 * i + 8)
        sections.append((va, max(vsize, rsize), rptr))
    return machine, sections, opt


def _rva(sections: list[tuple[int, int, int]], rva: int) -> int:
    for va, size, ptr in sections:
        if va <= rva < va + size:
            return rva - va + ptr
    raise ValueError(f"RVA {rva:#x} is in no section")


def _cstr(data: bytes, off: int) -> str:
    return data[off:data.index(b"\0", off)].decode()


def pe_exports(data: bytes) -> tuple[int, list[str]]:
    """(machine type, exported names) of a PE32+ DLL; machine 0x8664 is x86-64."""
    machine, sections, opt = _pe_sections(data)
    exp_rva, exp_size = struct.unpack_from("<II", data, opt + 112)  # data directory 0: exports
    if exp_rva == 0:
        return machine, []
    e = _rva(sections, exp_rva)
    n_names, _, names_rva = struct.unpack_from("<III", data, e + 24)
    names_off = _rva(sections, names_rva)
    out = [_cstr(data, _rva(sections, struct.unpack_from("<I", data, names_off + 4 * i)[0]))
           for i in range(n_names)]
    return machine, out


def pe_imports(data: bytes) -> list[str]:
    """The DLLs a PE32+ image imports."""
    _, sections, opt = _pe_sections(data)
    imp_rva = struct.unpack_from("<I", data, opt + 120)[0]  # data directory 1: imports
    out = []
    off = _rva(sections, imp_rva) if imp_rva else None
    while off is not None:
        name_rva = struct.unpack_from("<I", data, off + 12)[0]
        if name_rva == 0:
            break
        out.append(_cstr(data, _rva(sections, name_rva)))
        off += 20
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ejcosim.system.fmu_sources")
    sub = ap.add_subparsers(dest="cmd", required=True)
    n = sub.add_parser("note", help=f"write {NOTE} into an FMU folder")
    n.add_argument("folder", type=Path)
    n.add_argument("--cflags", required=True)
    n.add_argument("--win64-cflags", default=None)
    a = ap.parse_args(argv)
    md = (a.folder / "modelDescription.xml").read_bytes()
    ident = ET.fromstring(md).find("CoSimulation").get("modelIdentifier")  # type: ignore[union-attr]
    version = fmi_version(md)
    bd = a.folder / BUILD_DESCRIPTION
    has_win64 = (a.folder / "binaries" / PLATFORMS[version][1]).is_dir()
    text = build_note(ident, source_files(md, bd.read_bytes() if bd.is_file() else None), a.cflags,
                      a.win64_cflags if has_win64 else None, version)
    (a.folder / NOTE).parent.mkdir(parents=True, exist_ok=True)
    (a.folder / NOTE).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
