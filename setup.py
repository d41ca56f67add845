"""The wheel's build step (setuptools, through ``setuptools.build_meta`` in pyproject.toml).

``build_py`` runs the project's own C build, ``make fmus``, with the build environment's Python
(``PY=…``: fmpy's FMI headers, no .venv), then copies into the wheel's ``ejcosim/data/`` what
:data:`ejcosim.paths.PACKAGED` lists: the FMUs (FMI 2.0 and 3.0; linux64, and win64 where
mingw-w64 is installed), the SSP sources with the parameter sets, and the paper's tables.
``bdist_wheel`` tags the wheel ``py3-none-<platform>``: the FMUs hold this platform's binaries,
the Python code is the same for every Python 3.

An editable install (``pip install -e .``, ``make setup``) skips the C build: it runs from the
checkout, whose ``fmus/`` ``make fmus`` builds.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.bdist_wheel import bdist_wheel
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT / "python"))
from ejcosim.paths import PACKAGED  # noqa: E402 - the layout's one home, from the tree being built


class BuildWithFMUs(build_py):
    """``build_py`` that first builds the FMUs and then packs them and the SSP sources as data."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        # one compiler per processor: the build's rules are independent (byte for byte as with -j1)
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        subprocess.run(["make", "-C", str(ROOT), f"-j{cpus}", "fmus", f"PY={sys.executable}"], check=True)
        data = Path(self.build_lib) / "ejcosim" / "data"
        shutil.rmtree(data, ignore_errors=True)
        for key, (folder, patterns) in PACKAGED.items():
            src = ROOT / folder
            files = sorted(f for pattern in patterns for f in src.glob(pattern) if f.is_file())
            if not files:
                raise SystemExit(f"{src}: none of {', '.join(patterns)} to put in the wheel")
            for f in files:
                dst = data / key / f.relative_to(src)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(f, dst)


class WithBinaries(Distribution):
    """The distribution holds platform binaries (the FMUs'): the wheel is a platform wheel, its
    files installed into platlib."""

    def has_ext_modules(self) -> bool:
        return True


class PlatformWheel(bdist_wheel):
    """A wheel for this platform (the FMUs' binaries) and any Python 3 (no extension module)."""

    def get_tag(self) -> tuple[str, str, str]:
        return "py3", "none", super().get_tag()[2]


setup(distclass=WithBinaries, cmdclass={"build_py": BuildWithFMUs, "bdist_wheel": PlatformWheel})
