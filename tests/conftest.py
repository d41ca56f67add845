"""Shared fixtures: paths of the repository, its reference data (docs/reference) and the built FMUs."""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The paper's transcribed tables and the independent test vectors (inside the repository).
REFERENCE = ROOT / "docs" / "reference"
FMUS = ROOT / "fmus"
BUILD = ROOT / "build"
sys.path.insert(0, str(ROOT / "python"))

#: The FMUs of the package: every folder of fmu_src/ with a variable table (as in the Makefile).
MODELS = sorted(p.parent.name for p in (ROOT / "fmu_src").glob("*/variables.h"))


#: The FMI version of the FMUs the tests run (``EJCOSIM_TEST_FMI=3``: the FMI 3.0 variants in
#: fmus/fmi3/, as test_fmu_fmi3.py runs the hostile-input campaign).
FMI = os.environ.get("EJCOSIM_TEST_FMI", "2")


def fmu_path(model: str) -> Path:
    """Path of a built FMU (of version :data:`FMI`); fails with a clear message if it has not been built."""
    p = (FMUS / "fmi3" if FMI == "3" else FMUS) / f"{model}.fmu"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run `make fmus` first")
    return p


#: True under CI (``CI=true``): optional tools are then required, so CI cannot silently skip them.
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def require_tool(command: str, install: str) -> str:
    """Path of the executable ``command``. If it is missing, the test is skipped with the reason
    and the install command ``install`` — except under CI (``CI=true``, where ``.ci/run`` installs
    it), where the test fails instead."""
    path = shutil.which(command)
    if path:
        return path
    why = f"{command} not found: install it with `{install}`"
    if IN_CI:
        pytest.fail(f"{why} (required under CI=true; .ci/run installs it)")
    pytest.skip(why)


def require_module(module: str, install: str) -> object:
    """The imported Python module ``module``; skipped locally (failed under CI) with the install
    command ``install`` if it cannot be imported."""
    import importlib

    try:
        return importlib.import_module(module)
    except Exception as e:  # noqa: BLE001 - an import error and a missing shared library alike
        why = f"Python module {module} not importable ({e}): install it with `{install}`"
        if IN_CI:
            pytest.fail(f"{why} (required under CI=true; .ci/run installs it)")
        pytest.skip(why)


@pytest.fixture(params=MODELS)
def model(request: pytest.FixtureRequest) -> str:
    """Each model identifier in turn."""
    return request.param


@pytest.fixture
def plant_path() -> Path:
    """The ElasticJointRobot FMU."""
    return fmu_path("ElasticJointRobot")


# ------------------------------------------------------------------ several test processes at once
# `make test` runs the suite in pytest-xdist worker processes (one per core). What a test builds
# into a shared folder (the fuzz binaries under build/, the Java master's target/) is built under a
# lock; what a session builds once (the packed archives) is built by one worker and read by all.


@contextlib.contextmanager
def lock(name: str) -> Iterator[None]:
    """An exclusive lock named ``name``, held by one test process at a time (a worker of
    pytest-xdist or a separate pytest run on the same checkout): ``build/.<name>.lock`` with flock."""
    BUILD.mkdir(exist_ok=True)
    with open(BUILD / f".{name}.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def make_harness(target: str) -> Path:
    """Builds a sanitizer harness ``build/fuzz/<kind>_<model>`` with the Makefile's rule (one
    definition of the flags) and returns its path. The objects that every harness shares (the
    Makefile's SHARED_SRC) are built first, by one test process at a time; then one make per model
    at a time, as the harnesses of a model share its build/<model>/ prerequisites."""
    kind, model = target.split("_", 1)
    compiler = "clang" if kind.startswith("libfuzz") else "gcc"
    for name, goal in ((f"make-fuzz-objects-{compiler}", f"fuzz-objects-{compiler}"),
                       (f"make-{model}", f"build/fuzz/{target}")):
        with lock(name):
            r = subprocess.run(["make", "-s", goal], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0, f"make {goal}:\n{r.stdout[-2000:]}{r.stderr[-2000:]}"
    return BUILD / "fuzz" / target


#: What a sanitizer, or a harness's hang watch, prints on a finding.
SANITIZER_REPORTS = ("ERROR: AddressSanitizer", "runtime error", "ERROR: LeakSanitizer", "HANG")


def run_harness(exe: Path, *args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    """Runs a sanitizer harness of :func:`make_harness` with leak detection and stack traces on;
    asserts that it exits 0 and that no sanitizer reported anything."""
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0", UBSAN_OPTIONS="print_stacktrace=1")
    r = subprocess.run([str(exe), *args], capture_output=True, text=True, env=env, timeout=timeout)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]
    assert not any(s in r.stderr for s in SANITIZER_REPORTS), r.stderr[-4000:]
    return r


def run_dir(factory: pytest.TempPathFactory) -> Path:
    """The temporary folder of this test run that every worker process shares: the parent of the
    worker's base folder under pytest-xdist, the base folder itself otherwise."""
    base = factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def built_once(factory: pytest.TempPathFactory, name: str, build: Callable[[Path], object]) -> Path:
    """The folder ``name`` of this test run, filled by ``build(folder)`` in the first worker
    process that asks for it (the others wait for it under a lock, then read it)."""
    folder = run_dir(factory) / name
    done = folder / ".complete"
    with open(run_dir(factory) / f".{name}.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            if not done.is_file():
                shutil.rmtree(folder, ignore_errors=True)
                folder.mkdir()
                build(folder)
                done.touch()
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
    return folder


@pytest.fixture(scope="session")
def packed_archives(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The archives of `make ssp` (the FMI 2.0 FMUs), packed once per test run into a temporary
    folder; name (PTP, CP, ...) -> path. Tests read them, none writes to them."""
    from ejcosim.system.archives import pack

    folder = built_once(tmp_path_factory, "ssp", lambda d: pack(d, quiet=True))
    return {p.stem: p for p in sorted(folder.glob("*.ssp"))}


#: The suite's campaigns at their full size (``EJCOSIM_FULL_CAMPAIGNS=1``, as `make fuzz` runs them
#: after its long campaign); by default the suite runs them smaller (the same checks on fewer inputs).
FULL_CAMPAIGNS = os.environ.get("EJCOSIM_FULL_CAMPAIGNS", "").lower() in ("1", "true", "yes")


def campaign(suite: int, full: int) -> int:
    """A campaign's size: ``suite`` in the suite, ``full`` with :data:`FULL_CAMPAIGNS`."""
    return full if FULL_CAMPAIGNS else suite


#: The tests that take longest, longest first (measured with `pytest --durations`): they start
#: first, so that the two workers of `make test` end together. Only the order depends on it.
LONGEST_FIRST = (
    "test_wheel.py",  # the sdist, the wheel from it and a fresh venv: one worker from the start
    "test_identification_pipeline.py",  # the module's pipeline run (logs_dir, result) and its users
    "test_fmu_fuzz.py::test_fuzz_campaign",
    "test_identification_variants.py::test_variant_identified_end_to_end",
    "test_importers.py",  # the FMI4j master built with Maven (fmi4j_classpath) and its runs
    "test_stability.py::test_cli_one_posture_exit_codes",
    "test_stability.py::test_small_grid_report_and_summary_section",
    "test_fmu_fuzz.py::test_libfuzzer_deserialize",
    "test_sweep.py",
    "test_formats_fuzz_readers.py",
    "test_fmu_fmi3.py::test_hostile_input_campaign_on_fmi3",
    "test_fmu_fmi3.py::test_fuzz_campaign_on_fmi3",
    "test_fmu_fuzz.py::test_grid_extremes_refused_cleanly",
    "test_model_control_law.py",
    "test_fmu_framework.py::test_sanitizers_clean",
    "test_experiments_runs.py",
)


def _uses_module_fixture(item: pytest.Item) -> bool:
    """True if ``item`` uses a fixture computed once per module or class (its module's shared run)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(defs and defs[-1].scope in ("module", "class") for defs in info.name2fixturedefs.values())


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """For pytest-xdist (`make test`: ``-n auto --dist loadgroup --no-loadscope-reorder``): the
    tests of a module that share a module-scoped fixture run in one worker (``xdist_group``: the
    fixture is computed once), every other test wherever a worker is free; the longest ones
    (:data:`LONGEST_FIRST`) first. A group's tests stay together and in their order."""
    def rank(item: pytest.Item) -> int:
        rel = item.nodeid.split("/")[-1]
        return next((i for i, p in enumerate(LONGEST_FIRST) if rel == p or rel.startswith(p + "::")
                     or rel.startswith(p + "[")), len(LONGEST_FIRST))

    group_rank: dict[str, int] = {}
    keys = {}
    for i, item in enumerate(items):
        group = item.nodeid.split("::")[0] if _uses_module_fixture(item) else None
        if group:
            item.add_marker(pytest.mark.xdist_group(group))
            group_rank[group] = min(group_rank.get(group, len(LONGEST_FIRST)), rank(item))
        keys[item.nodeid] = (group, rank(item), i)
    first_index = {}
    for item in items:
        g = keys[item.nodeid][0]
        if g:
            first_index.setdefault(g, keys[item.nodeid][2])

    def key(item: pytest.Item) -> tuple[int, int, int]:
        group, r, i = keys[item.nodeid]
        return (group_rank[group], first_index[group], i) if group else (r, i, i)

    items.sort(key=key)
