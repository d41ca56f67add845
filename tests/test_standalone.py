"""The repository stands alone: nothing in the build, the package or the tests points outside it,
and every "SPEC n.m" reference resolves in docs/spec.md.

The scan covers the tracked files of python/, tests/, ssp/, .ci/, the Makefile and pyproject.toml
(git ls-files; the working tree when the folder is not a git checkout). Refused: the sibling
folder shared/ beside the checkout, any path above the repository root (``ROOT.parent``,
``Path(__file__).parents[n]`` past the root, ``../..``) and absolute /work paths.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT

#: What is scanned, relative to the root.
SCANNED = ("python", "tests", "ssp", ".ci", "Makefile", "pyproject.toml")

#: The product's files, where no tracker history belongs: the scanned ones, the C sources, the docs.
PRODUCT = (*SCANNED, "fmu_src", "docs", "README.md")
#: Tracker history: an issue number, a development branch, "merged tree".
TRACKER = re.compile(r"\b[Ii]ssue #?\d+|\b(fastloop|elasticff) branch|merged tree")

#: This file: it names the forbidden references to test the scan, so the scan leaves it out.
SELF = Path(__file__).resolve().relative_to(ROOT)

#: (reason, pattern).
FORBIDDEN: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("the sibling folder shared/ beside the checkout", re.compile(r"\.\.[/\\]" r"shared\b")),
    ("a path above the repository root", re.compile(r"\b(?:ROOT|root|checkout_root\(\))\.parent\b")),
    ("a path above the repository root", re.compile(r"\.\.[/\\]\.\.(?:[/\\]|\b)")),
    ("an absolute /work path", re.compile(r"(?<![\w.:-])/wor[k](?=[/\"'\s]|$)")),
)
#: ``Path(__file__)...parents[n]``: outside the root when n >= the file's depth below the root.
PARENTS = re.compile(r"__file__\)(?:\.resolve\(\))?\.parents\[(\d+)\]")


def tracked_files(scanned: tuple[str, ...] = SCANNED) -> list[Path]:
    """The tracked files under ``scanned`` (relative paths)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--", *scanned], cwd=ROOT, capture_output=True,
                             check=True).stdout.decode()
        names = [n for n in out.split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        names = [str(p.relative_to(ROOT)) for s in scanned for p in
                 ([ROOT / s] if (ROOT / s).is_file() else (ROOT / s).rglob("*")) if p.is_file()]
    return [Path(n) for n in names if (ROOT / n).is_file()]


def outside_references(rel: Path, text: str) -> list[str]:
    """``line: reason`` for every reference of ``text`` (the file ``rel``) to a path outside the
    repository."""
    found = []
    for i, line in enumerate(text.splitlines(), start=1):
        for reason, pat in FORBIDDEN:
            if pat.search(line):
                found.append(f"{rel}:{i}: {reason}: {line.strip()}")
        for m in PARENTS.finditer(line):
            if int(m.group(1)) >= len(rel.parts):
                found.append(f"{rel}:{i}: Path(__file__).parents[{m.group(1)}] is above the root: "
                             f"{line.strip()}")
    return found


def test_no_tracked_file_refers_outside_the_repository() -> None:
    files = tracked_files()
    assert any(f.parts[0] == "python" for f in files) and Path("Makefile") in files
    found = []
    for rel in files:
        if rel == SELF:
            continue
        try:
            text = (ROOT / rel).read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # binary
        found += outside_references(rel, text)
    assert not found, "references outside the repository:\n" + "\n".join(found)


def test_no_tracker_history_in_the_product() -> None:
    """Code, docs and build files say what the product is, not which tracker issue or branch made it."""
    found = []
    for rel in tracked_files(PRODUCT):
        if rel == SELF:
            continue
        try:
            lines = (ROOT / rel).read_text(encoding="utf-8").splitlines()
        except UnicodeDecodeError:
            continue  # binary
        found += [f"{rel}:{n}: {line.strip()[:80]}" for n, line in enumerate(lines, 1)
                  if TRACKER.search(line)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("line", [
    'PARAMS = ROOT.parent / "sha' 'red" / "reference" / "tv800_params.json"',
    "see ../" "shared/reference/tv800_geometry.md",
    'cp -r ../../elsewhere .',
    'data = Path("/wor' 'k/shared/reference")',
])
def test_the_scan_catches_outside_references(line: str) -> None:
    """The scan itself: each kind of outside reference is found."""
    assert outside_references(Path("python/ejcosim/x.py"), line)


def test_the_scan_catches_parents_beyond_the_root() -> None:
    line = "ROOT = Path(__file__).resolve().parents[3]"
    assert outside_references(Path("python/ejcosim/x.py"), line)
    assert not outside_references(Path("python/ejcosim/model/x.py"), line)


def test_every_spec_reference_resolves_in_docs_spec() -> None:
    """Each "SPEC n" / "SPEC n.m" / "SPEC section(s) n" in the code, tests and README names a
    section of docs/spec.md."""
    spec = (ROOT / "docs" / "spec.md").read_text(encoding="utf-8")
    sections = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)[. ]", spec, re.M))
    assert {"3", "3.2", "4.5", "7", "10"} <= sections
    ref = re.compile(r"SPEC (?:sections? )?(\d+(?:\.\d+)?)")
    missing = []
    for rel in [*tracked_files(), Path("README.md")]:
        try:
            text = (ROOT / rel).read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError):
            continue
        missing += [f"{rel}: SPEC {n}" for n in ref.findall(text) if n not in sections]
    fmu_src = subprocess.run(["git", "ls-files", "fmu_src"], cwd=ROOT, capture_output=True, text=True)
    for name in fmu_src.stdout.split():
        missing += [f"{name}: SPEC {n}" for n in ref.findall((ROOT / name).read_text(encoding="utf-8"))
                    if n not in sections]
    assert not missing, "SPEC references without a section in docs/spec.md:\n" + "\n".join(missing)
