"""The Python readers' fuzz campaign in the suite (tests/fuzz_readers.py): 2 500 mutated inputs
(10^4 with EJCOSIM_FULL_CAMPAIGNS=1) each for the SSD, SSV, SSP-archive and CSV-log readers and
validate-ssv, derandomized; every input ends in a result or an EjcosimError with a message (no
other exception, no input over 2 s, peak RSS under 500 MB). `make fuzz` runs 10^5 per reader with
the campaign's seed, then this test at its full size."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, campaign, fmu_path, require_module

#: Inputs per reader in the suite (with EJCOSIM_FULL_CAMPAIGNS=1: 10^4).
INPUTS = campaign(2_500, 10_000)
READERS = ("ssd", "ssv", "archive", "csv", "validate-ssv")


@pytest.mark.slow
def test_readers_fuzz_campaign(tmp_path: Path) -> None:
    require_module("hypothesis", "pip install -r requirements.txt")
    fmu_path("ElasticJointRobot")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run([sys.executable, str(ROOT / "tests" / "fuzz_readers.py"), "--inputs", str(INPUTS),
                        str(tmp_path)], capture_output=True, text=True, env=env, timeout=900, cwd=ROOT)
    lines = [json.loads(x) for x in r.stdout.splitlines() if x.startswith("{")]
    print("\n" + "\n".join(map(json.dumps, lines)))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    stats = {s["reader"]: s for s in lines if "reader" in s}
    assert set(stats) == set(READERS)
    for s in stats.values():
        assert s["inputs"] == INPUTS and s["escapes"] == 0, s
        assert s["results"] > 0 and s["refused"] > 0, s  # both outcomes reached
        assert s["max_input_s"] < 2.0, s
    summary = next(s["summary"] for s in lines if "summary" in s)
    assert summary["escapes"] == 0 and summary["rss_mb"] < 500, summary
