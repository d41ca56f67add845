"""The Python package as a package: one base exception, FMU errors that keep fmpy's cause, the
locations of ejcosim.paths (option, environment variable, checkout), the console script, and no
import circle between its modules."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from conftest import ROOT, fmu_path
from ejcosim import paths
from ejcosim.errors import EjcosimError
from ejcosim.formats.ssv import SSPError
from ejcosim.master.execution import MasterError
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.model.trajectory import IKError
from fmpy.fmi1 import FMICallException


def test_every_package_exception_derives_from_the_base() -> None:
    for cls in (FMUError, MasterError, SSPError, IKError, paths.PathsError):
        assert issubclass(cls, EjcosimError), cls


def test_fmu_call_keeps_fmpy_exception_as_cause() -> None:
    with FMU(fmu_path("ElasticJointRobot")) as f:
        with pytest.raises(FMUError, match="fmi2DoStep") as e:  # DoStep before initialisation
            f._call("fmi2DoStep", f.slave.doStep, 0.0, 0.00025)
        assert isinstance(e.value.__cause__, FMICallException)
        with pytest.raises(TypeError):  # not an FMI failure: not turned into an FMUError
            f._call("fmi2DoStep", f.slave.doStep)


def test_paths_option_then_environment_then_checkout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("EJCOSIM_FMU_DIR", raising=False)
    assert paths.checkout_root() == ROOT
    assert paths.fmu_dir() == ROOT / "fmus"
    assert paths.reference_dir() == ROOT / "docs" / "reference"
    monkeypatch.setenv("EJCOSIM_FMU_DIR", str(tmp_path))
    assert paths.fmu_dir() == tmp_path
    assert paths.fmu_dir(ROOT / "x") == ROOT / "x"
    with pytest.raises(paths.PathsError, match="ElasticJointRobot.fmu"):
        paths.fmu_path("ElasticJointRobot")
    monkeypatch.setenv("EJCOSIM_CACHE_DIR", str(tmp_path / "cache"))
    assert paths.cache_dir() == tmp_path / "cache" and (tmp_path / "cache").is_dir()


def test_console_script_is_the_cli() -> None:
    text = (ROOT / "pyproject.toml").read_text()
    scripts = text.split("[project.scripts]", 1)[1].split("\n[", 1)[0]
    assert re.search(r'^ejcosim = "ejcosim\.cli\.main:main"$', scripts, re.M)


def _imports(pkg_root: Path) -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere (lazy imports included); importing
    ``a.b.c`` also runs ``a.b``'s ``__init__`` (edges to a module's own parent packages, always
    initialised first, are left out)."""
    mods: dict[str, tuple[Path, bool]] = {}
    for f in pkg_root.rglob("*.py"):
        parts = list(f.relative_to(pkg_root.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        mods[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, (f, is_pkg) in mods.items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = m.split(".") if is_pkg else m.split(".")[:-1]
                if node.level:
                    base = base[: len(base) - node.level + 1]
                    t = ".".join(base + ([node.module] if node.module else []))
                else:
                    t = node.module or ""
                targets = [t] + [f"{t}.{a.name}" for a in node.names]
            else:
                continue
            for t in targets:
                parts = t.split(".")
                for i in range(2, len(parts) + 1):
                    c = ".".join(parts[:i])
                    if c in mods and c != m and not (m + ".").startswith(c + "."):
                        edges[m].add(c)
    return edges


def test_no_import_circle() -> None:
    edges = _imports(ROOT / "python" / "ejcosim")
    assert "ejcosim.cli.ssp" in edges["ejcosim.cli.main"]  # the scan sees lazy imports
    circles = []
    for start in edges:  # a path back to the start is a circle
        seen, todo = set(), list(edges[start])
        while todo:
            m = todo.pop()
            if m == start:
                circles.append(start)
                break
            if m not in seen:
                seen.add(m)
                todo.extend(edges[m])
    assert not circles, f"modules on an import circle: {sorted(circles)}"


def test_every_module_imports() -> None:
    """Every module of the package imports (a stale name, e.g. one a refactoring removed from
    another module, fails here rather than only in the command that uses it)."""
    import importlib
    import pkgutil

    import ejcosim

    failed = []
    for m in pkgutil.walk_packages(ejcosim.__path__, "ejcosim."):
        if m.name.endswith("__main__"):
            continue  # runs the CLI
        try:
            importlib.import_module(m.name)
        except Exception as e:  # noqa: BLE001 - any import-time failure is the finding
            failed.append(f"{m.name}: {e!r}")
    assert not failed, "\n".join(failed)


def test_every_from_import_of_the_package_resolves() -> None:
    """Every ``from ejcosim… import name`` in the package, the lazy ones inside functions too,
    names something that exists (a function-level import of a removed name fails only when that
    command runs, which the import test above does not reach)."""
    import importlib

    src = ROOT / "python"
    missing = []
    for p in sorted(src.rglob("*.py")):
        parts = list(p.relative_to(src).with_suffix("").parts)
        package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
        for node in ast.walk(ast.parse(p.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("ejcosim"):
                continue
            module = importlib.import_module(target)
            for alias in node.names:
                if hasattr(module, alias.name):
                    continue
                try:
                    importlib.import_module(f"{target}.{alias.name}")
                except ImportError:
                    missing.append(f"{p.relative_to(ROOT)}:{node.lineno}: {target} has no {alias.name}")
    assert not missing, "\n".join(missing)


#: The package's layers, bottom-up: a module may import its own layer and those below, never one
#: above (docs/architecture.md). Keys are module-name prefixes; the longest match decides.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("ejcosim.errors", "ejcosim.names", "ejcosim.paths", "ejcosim.constants"),
    ("ejcosim.formats",),
    ("ejcosim.master",),
    ("ejcosim.model",),
    ("ejcosim.system",),
    ("ejcosim.metrics",),
    ("ejcosim.experiments", "ejcosim.identification", "ejcosim.sweep", "ejcosim.stability", "ejcosim.bench"),
    ("ejcosim.cli", "ejcosim.__main__"),
)


def _layer(module: str) -> int:
    best, layer = -1, -1
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, layer = len(p), i
    return layer


def test_every_module_has_a_layer() -> None:
    edges = _imports(ROOT / "python" / "ejcosim")
    unplaced = sorted(m for m in edges if m != "ejcosim" and _layer(m) < 0)
    assert not unplaced, f"modules in no layer (add them to LAYERS and docs/architecture.md): {unplaced}"


def test_no_import_runs_up_the_layers() -> None:
    """The layers read bottom-up: formats, master, model, system, metrics, analyses, CLI. The
    package's face (``ejcosim/__init__``) is outside the order (it may hand on names of any layer)."""
    edges = _imports(ROOT / "python" / "ejcosim")
    upward = sorted(f"{m} -> {t}" for m, ts in edges.items() if m != "ejcosim"
                    for t in ts if t != "ejcosim" and _layer(t) > _layer(m))
    assert not upward, "imports that run up the layers:\n" + "\n".join(upward)
