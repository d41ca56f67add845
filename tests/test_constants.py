"""The constants the FMUs and the package share have one home, ``ejcosim.constants``: the C header
is generated from it, and a copy of one of its values anywhere else in the sources fails here."""

from __future__ import annotations

import io
import re
import tokenize
from pathlib import Path

from conftest import ROOT
from ejcosim import constants

PY_SRC = ROOT / "python" / "ejcosim"
C_SRC = ROOT / "fmu_src"

#: Scalar values that must not appear as literals outside constants.py (and the generated header).
SCALARS = {constants.STEP: "STEP", constants.GRAVITY: "GRAVITY", constants.FLANGE_TCP[2]: "FLANGE_TCP",
           constants.ACC_MOUNT[2]: "ACC_MOUNT"}
#: Sequences (of at least three values) that are copies of a vector constant.
SEQUENCES = {"Q_A (deg)": constants.Q_A_DEG, "Q_A (rad)": constants.Q_A,
             **{f"TABLE2[{k}]": v for k, v in constants.TABLE2.items()
                if isinstance(v, tuple) and len(set(v)) > 1}}


def _python_numbers(path: Path) -> list[tuple[int, float]]:
    """(line, value) of every number literal in a Python file (comments and strings excluded)."""
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline):
        if tok.type == tokenize.NUMBER:
            try:
                out.append((tok.start[0], float(tok.string.replace("_", ""))))
            except ValueError:  # complex or hex
                continue
    return out


_C_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_C_STRING = re.compile(r'"(?:\\.|[^"\\])*"')
_C_NUMBER = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)"
                       r"(?![\w.])")


def _c_numbers(path: Path) -> list[tuple[int, float]]:
    """(line, value) of every floating-point literal in a C file (comments and strings blanked)."""
    text = path.read_text(encoding="utf-8")
    blank = _C_STRING.sub(lambda m: " " * len(m.group(0)),
                          _C_COMMENT.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text))
    return [(blank.count("\n", 0, m.start()) + 1, float(m.group(1))) for m in _C_NUMBER.finditer(blank)]


def _copies(files: list[Path], numbers) -> list[str]:
    found = []
    for f in files:
        nums = numbers(f)
        for line, v in nums:
            if v in SCALARS:
                found.append(f"{f.relative_to(ROOT)}:{line}: {v!r} (constants.{SCALARS[v]})")
        values = [v for _, v in nums]
        for name, seq in SEQUENCES.items():
            n = len(seq)
            for i in range(len(values) - n + 1):
                if all(abs(a - b) <= 1e-15 * max(1.0, abs(b)) for a, b in zip(values[i:i + n], seq)):
                    found.append(f"{f.relative_to(ROOT)}:{nums[i][0]}: a copy of constants.{name}")
    return found


def test_the_c_header_is_generated_from_the_constants() -> None:
    header = ROOT / constants.HEADER
    assert header.read_text() == constants.c_header(), "rerun: python -m ejcosim.constants"


def test_no_python_module_copies_a_shared_constant() -> None:
    files = [p for p in sorted(PY_SRC.rglob("*.py")) if p.name != "constants.py"]
    found = _copies(files, _python_numbers)
    assert not found, "use ejcosim.constants instead of:\n" + "\n".join(found)


def test_no_c_source_copies_a_shared_constant() -> None:
    files = [p for p in sorted(C_SRC.rglob("*.[ch]")) if not p.stem.endswith("_gen")]
    found = _copies(files, _c_numbers)
    assert not found, "use tv800_constants_gen.h instead of:\n" + "\n".join(found)


def test_the_scan_finds_a_copy(tmp_path: Path) -> None:
    """The scans can fail: a planted copy of each kind is found."""
    py = tmp_path / "x.py"
    py.write_text("STEP = 0.00025\nq = [0.0, 90.0, 0.0, 0.0, 0.0, 0.0]  # 9.81 in a comment is fine\n")
    c = tmp_path / "x.c"
    c.write_text('static const double g = 9.81; /* 0.085 */\nconst char *s = "0.00025";\n'
                 "double k[6] = {0.36, 0.36, 0.1, 0.1, 0.05, 0.02};\n")
    saved = ROOT
    try:
        globals()["ROOT"] = tmp_path
        assert len(_copies([py], _python_numbers)) == 2
        assert len(_copies([c], _c_numbers)) == 2
    finally:
        globals()["ROOT"] = saved
