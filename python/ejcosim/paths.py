"""Where ejcosim finds its FMUs, SSP sources and caches — the one place that knows the layout.

Resolution order for each location: an explicit argument (a command-line option), then an
environment variable, then the files an installed wheel carries (``<package>/data/``, see
:data:`PACKAGED`), then the source checkout the package runs from (the developer's fallback).

- built FMUs (``*.fmu``): ``fmu_dir(path)``, ``$EJCOSIM_FMU_DIR``, ``<package>/data/fmus``,
  ``<checkout>/fmus``; the FMI 3.0 variants in its subfolder ``fmi3/`` (``fmu_path(model, fmi="3")``);
- SSP sources (``*.ssd``, ``parameters/*.ssv``): ``ssp_dir(path)``, ``$EJCOSIM_SSP_DIR``,
  ``<package>/data/ssp``, ``<checkout>/ssp``; one parameter set: ``parameter_set(name)``;
- caches (compiled simulators, …): ``cache_dir(path)``, ``$EJCOSIM_CACHE_DIR``,
  ``$XDG_CACHE_HOME/ejcosim`` or ``~/.cache/ejcosim`` (never the checkout);
- the paper's transcribed tables and test vectors (``tv800_params.json``, …):
  ``reference_dir(path)``, ``$EJCOSIM_REFERENCE_DIR``, ``<package>/data/reference``,
  ``<checkout>/docs/reference``;
- sources that only a checkout has (``fmu_src/``, ``Makefile``, ``tests/c``), for the build
  tools (code generation, benchmarks): ``source_path(*parts)``, which refuses outside a checkout.

A wheel (``make dist``) carries the FMUs, the SSP sources and the reference data, so an installed
package needs neither option nor variable. A checkout and an editable install (``make setup``)
have no ``data/`` folder and use the checkout's files.
"""

from __future__ import annotations

import os
from pathlib import Path

from ejcosim.errors import EjcosimError

__all__ = ["FMI_VERSIONS", "PACKAGED", "PathsError", "cache_dir", "checkout_root", "fmu_dir", "fmu_path",
           "packaged_root", "parameter_set", "reference_dir", "source_path", "ssp_dir"]


#: The FMI versions of the built FMUs and their subfolder of :func:`fmu_dir`.
FMI_VERSIONS = {"2": "", "3": "fmi3"}

#: What a wheel carries in ``<package>/data/``: per location (its subfolder there), the folder of a
#: source checkout it comes from and the files of that folder (glob patterns); setup.py copies
#: them at the wheel's build, after ``make fmus``.
PACKAGED = {
    "fmus": ("fmus", ("*.fmu", "fmi3/*.fmu")),
    "ssp": ("ssp", ("*.ssd", "parameters/*.ssv", "parameters/*.md")),  # .md: the nominal set's bodies
    "reference": ("docs/reference", ("*.json",)),
}


class PathsError(EjcosimError, FileNotFoundError):
    """A location ejcosim needs could not be found; the message says how to give it."""


def checkout_root() -> Path | None:
    """The source checkout this package runs from (the folder holding ``Makefile`` and
    ``fmu_src/``), or None for an installed copy."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "fmu_src").is_dir() and (root / "Makefile").is_file() else None


def packaged_root() -> Path | None:
    """The folder of the files an installed wheel carries (``<package>/data``, laid out as
    :data:`PACKAGED`), or None for a source checkout or an editable install."""
    d = Path(__file__).resolve().parent / "data"
    return d if d.is_dir() else None


def _resolve(path: str | os.PathLike[str] | None, env: str, key: str, what: str) -> Path:
    """Argument, then environment variable ``env``, then the wheel's ``data/key``, then the
    checkout's folder of ``key`` (:data:`PACKAGED`)."""
    if path is not None:
        return Path(path)
    if os.environ.get(env):
        return Path(os.environ[env])
    data = packaged_root()
    if data is not None and (data / key).is_dir():
        return data / key
    root = checkout_root()
    if root is None:
        raise PathsError(f"no {what}: this ejcosim is neither a wheel with its files nor a source checkout; "
                         f"give the folder with the command's option or the environment variable {env}")
    return root / PACKAGED[key][0]


def fmu_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """Folder of the built FMUs: ``path``, else ``$EJCOSIM_FMU_DIR``, else the wheel's
    ``data/fmus``, else ``<checkout>/fmus``."""
    return _resolve(path, "EJCOSIM_FMU_DIR", "fmus", "FMU folder")


def fmu_path(model: str, path: str | os.PathLike[str] | None = None, fmi: str = "2") -> Path:
    """The ``.fmu`` of ``model`` (its modelIdentifier) in :func:`fmu_dir`, the FMI 2.0 variant or
    (``fmi="3"``) the FMI 3.0 one in its ``fmi3/`` subfolder; raises :class:`PathsError` naming the
    file and how to build it if it is missing."""
    if fmi not in FMI_VERSIONS:
        raise PathsError(f"FMI version {fmi!r}: the FMUs are built for {' and '.join(FMI_VERSIONS)}")
    p = fmu_dir(path) / FMI_VERSIONS[fmi] / f"{model}.fmu"
    if not p.is_file():
        raise PathsError(f"{p}: no such FMU (build it with `make fmus`, or point --fmu-dir / "
                         f"EJCOSIM_FMU_DIR at the folder that holds {model}.fmu)")
    return p


def ssp_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """Folder of the SSP sources: ``path``, else ``$EJCOSIM_SSP_DIR``, else the wheel's ``data/ssp``,
    else ``<checkout>/ssp``."""
    return _resolve(path, "EJCOSIM_SSP_DIR", "ssp", "SSP folder")


def parameter_set(name: str, path: str | os.PathLike[str] | None = None) -> Path:
    """The parameter set ``<ssp_dir>/parameters/<name>.ssv`` (e.g. ``"TV800_nominal"``); raises
    :class:`PathsError` naming the file if it is missing."""
    p = ssp_dir(path) / "parameters" / f"{name}.ssv"
    if not p.is_file():
        raise PathsError(f"{p}: no such parameter set (point EJCOSIM_SSP_DIR at the folder that holds "
                         "parameters/)")
    return p


def cache_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """Folder for caches (created): ``path``, else ``$EJCOSIM_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/ejcosim``, else ``~/.cache/ejcosim``. Never inside the checkout."""
    if path is not None:
        d = Path(path)
    elif os.environ.get("EJCOSIM_CACHE_DIR"):
        d = Path(os.environ["EJCOSIM_CACHE_DIR"])
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        d = Path(base) / "ejcosim"
    d.mkdir(parents=True, exist_ok=True)
    return d


def reference_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """Folder of the paper's transcribed tables (``tv800_params.json``) and the independent test
    vectors (``tv800_test_vectors.json``): ``path``, else ``$EJCOSIM_REFERENCE_DIR``, else the
    wheel's ``data/reference``, else ``<checkout>/docs/reference``."""
    return _resolve(path, "EJCOSIM_REFERENCE_DIR", "reference", "reference-data folder")


def source_path(*parts: str) -> Path:
    """``<checkout>/parts…``: a file or folder only a source checkout holds (``fmu_src``,
    ``Makefile``, ``tests/c``, ``ssp/parameters``), for the build tools; raises
    :class:`PathsError` when the package does not run from a checkout."""
    root = checkout_root()
    if root is None:
        raise PathsError(f"{'/'.join(parts)}: this command works on the source checkout (code generation, "
                         "builds, benchmarks); run it from a clone of the repository")
    return root.joinpath(*parts)
