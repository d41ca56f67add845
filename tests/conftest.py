"""Shared fixtures: paths of the repository, the shared reference data and the built FMUs."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
FMUS = ROOT / "fmus"
BUILD = ROOT / "build"
sys.path.insert(0, str(ROOT / "python"))

#: The FMUs of the package: every folder of fmu_src/ with a variable table (as in the Makefile).
MODELS = sorted(p.parent.name for p in (ROOT / "fmu_src").glob("*/variables.h"))


def fmu_path(model: str) -> Path:
    """Path of a built FMU; fails with a clear message if it has not been built."""
    p = FMUS / f"{model}.fmu"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run `make fmus` first")
    return p


@pytest.fixture(params=MODELS)
def model(request: pytest.FixtureRequest) -> str:
    """Each model identifier in turn."""
    return request.param


@pytest.fixture
def plant_path() -> Path:
    """The ElasticJointRobot FMU."""
    return fmu_path("ElasticJointRobot")
