"""Pack a built FMU folder into a ``.fmu`` archive (ZIP, forward-slash paths, fixed timestamps).

Usage: ``python -m ejcosim.formats.fmu_pack BUILD_DIR OUT.fmu``. The archive is written to a temporary
file first and renamed into place, so an interrupted build never leaves a partial ``.fmu``.
"""

from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path

#: Members every FMU of the package must hold (relative to the archive root).
REQUIRED = ("modelDescription.xml", "documentation/index.html")


def pack(folder: Path, out: Path) -> None:
    """Zip the contents of ``folder`` into ``out`` deterministically (sorted, 1980 timestamps)."""
    folder = Path(folder)
    for member in REQUIRED:
        if not (folder / member).is_file():
            raise FileNotFoundError(f"{folder}: required FMU member {member} is missing")
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    tmp = out.with_suffix(out.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for p in files:
            info = zipfile.ZipInfo(p.relative_to(folder).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, p.read_bytes())
    os.replace(tmp, out)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m ejcosim.formats.fmu_pack BUILD_DIR OUT.fmu")
    pack(Path(sys.argv[1]), Path(sys.argv[2]))
