"""The bounded, seeded fuzz campaign of every FMU: random FMI call sequences with hostile
values and mutated serialized states (tests/c/fuzz_fmu.c under the complete sanitizer set, the
Makefile's SANITIZERS), the grid's extremes, and the libFuzzer target on deserialisation and the
steps after it (tests/c/fuzz_deserialize.c). `make fuzz` runs the long campaign, then this one at
its full size (EJCOSIM_FULL_CAMPAIGNS=1)."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest
from conftest import BUILD, SANITIZER_REPORTS, campaign, fmu_path, make_harness, require_tool, run_harness

#: The suite's campaign: call sequences and state mutations per FMU (10 000 each with
#: EJCOSIM_FULL_CAMPAIGNS=1, as `make fuzz` runs it), the seed, CPU seconds per sequence.
SEQUENCES, MUTATIONS, SEED, HANG_S = campaign(2_000, 10_000), campaign(2_000, 10_000), 1, 2
#: libFuzzer executions per FMU in the suite.
LIBFUZZER_RUNS = 3000



@pytest.mark.slow
def test_grid_extremes_refused_cleanly(model: str) -> None:
    """fmi2DoStep with h = 1e296 and DBL_MAX, a tiny first step then normal ones, and restored states
    with extreme grid fields (a tiny step on the current point, the index at 2^53 or where
    (n + 1) h_ns overflows, huge steps, a NaN or infinite origin): every call is refused with a
    message or succeeds, with float-cast-overflow watching (before the fix: `inf is outside the
    range of representable values of type 'long long int'` in fmu_grid_step)."""
    require_tool("gcc", "apt-get install gcc")
    fmu_path(model)
    exe = make_harness(f"fuzz_{model}")
    r = run_harness(exe, str(SEED), "0", "0", str(HANG_S), timeout=120)
    m = re.search(r"grid extremes \w+: cases=(\d+) restored=(\d+)", r.stdout)
    assert m, r.stdout
    cases, restored = map(int, m.groups())
    assert cases == 19 and restored >= 2  # some extreme grids pass the restore checks and are stepped


@pytest.mark.slow
def test_fuzz_campaign(model: str) -> None:
    """SEQUENCES call sequences and MUTATIONS state mutations: no crash, sanitizer report, hang (2 s of CPU
    per sequence), state-machine bypass, silent error or non-finite value returned with fmi2OK."""
    require_tool("gcc", "apt-get install gcc")
    fmu_path(model)
    exe = make_harness(f"fuzz_{model}")
    r = run_harness(exe, str(SEED), str(SEQUENCES), str(MUTATIONS), str(HANG_S), timeout=1800)
    print("\n" + r.stdout.strip())
    m = re.search(r"sequences=(\d+) mutations=(\d+) calls=(\d+) .* restored=(\d+) refused=(\d+) "
                  r"violations=(\d+)", r.stdout)
    assert m, r.stdout
    seq, mut, calls, restored, refused, violations = map(int, m.groups())
    assert (seq, mut, violations) == (SEQUENCES, MUTATIONS, 0)
    assert restored + refused == MUTATIONS and restored > 0 and refused > 0  # both paths exercised
    assert calls > 20 * SEQUENCES


@pytest.mark.slow
def test_libfuzzer_deserialize(model: str) -> None:
    """The libFuzzer target on fmi2DeSerializeFMUstate/fmi2SetFMUstate and hostile steps after the
    restore, under the complete sanitizer set: a bounded, seeded run."""
    if not (shutil.which("clang-14") or shutil.which("clang")):
        require_tool("clang-14", "apt-get install clang-14 libclang-rt-14-dev")
    fmu_path(model)
    exe = make_harness(f"libfuzz_{model}")
    r = subprocess.run([str(exe), f"-seed={SEED}", f"-runs={LIBFUZZER_RUNS}",
                        "-timeout=2", "-len_control=0", "-max_len=512",
                        f"-artifact_prefix={BUILD / 'fuzz'}/"],  # a finding's input lands in build/
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-4000:]
    assert f"Done {LIBFUZZER_RUNS} runs" in r.stderr
    assert "FINDING" not in r.stderr and not any(s in r.stderr for s in SANITIZER_REPORTS)
