"""One error path for every command: a missing file, a bad value and an output folder that cannot
be made end in one ``error:`` line naming what is wrong and the documented exit code (1 a failed
run, 2 bad usage), never a traceback (ejcosim.cli.main)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT
from ejcosim.cli.main import EXIT_FAILED, EXIT_USAGE, main

MISSING = "/no/such/place"
#: A sweep specification of the package (any valid one).
SWEEP_SPEC = ROOT / "docs" / "sweeps" / "tolerance.toml"


def _cases(tmp: Path, archives: dict[str, Path]) -> list[tuple[str, list[str], int, str]]:
    """(label, argv, exit code, text the message must contain) for every subcommand."""
    not_a_dir = tmp / "a_file"  # a regular file where a folder is needed: no folder can be made under it
    not_a_dir.write_text("x")
    bad_out = str(not_a_dir / "out")
    junk = tmp / "junk.ssv"
    junk.write_text("this is not XML")
    bad_spec = tmp / "bad.toml"
    bad_spec.write_text('[base]\nexperiment = "nothing"\n')
    nominal = str(ROOT / "ssp" / "parameters" / "TV800_nominal.ssv")
    ptp = str(archives["PTP"])
    return [
        ("export: missing FMUs", ["export", "--fmu-dir", MISSING, "--out", str(tmp / "x")], EXIT_FAILED,
         MISSING),
        ("export: bad folder", ["export", "--out", bad_out], EXIT_FAILED, "a_file"),
        ("plant-report: missing FMU", ["plant-report", "--fmu", f"{MISSING}.fmu"], EXIT_FAILED, MISSING),
        ("plant-report: not an FMU", ["plant-report", "--fmu", str(junk)], EXIT_FAILED, "junk.ssv"),
        ("plant-report: bad folder", ["plant-report", "--out", bad_out], EXIT_FAILED, "a_file"),
        ("experiments: bad group", ["experiments", "--only", "nothing"], EXIT_USAGE, "nothing"),
        ("experiments: bad folder", ["experiments", "--out", bad_out], EXIT_FAILED, "a_file"),
        ("robustness: missing set", ["robustness", "--identified", f"{MISSING}.ssv", "--out", str(tmp / "r")],
         EXIT_FAILED, MISSING),
        ("robustness: not a set", ["robustness", "--identified", str(junk), "--out", str(tmp / "r")],
         EXIT_FAILED, "junk.ssv"),
        ("robustness: bad folder", ["robustness", "--identified", nominal, "--out", bad_out], EXIT_FAILED,
         "a_file"),
        ("simulate: missing SSP", ["simulate", f"{MISSING}.ssp"], EXIT_FAILED, MISSING),
        ("simulate: bad stop time", ["simulate", "--stop-time", "-1"], EXIT_USAGE, "--stop-time"),
        ("simulate: bad value", ["simulate", "--stop-time", "0.01", "--set", "MotionController.k_TV=abc"],
         EXIT_USAGE, "k_TV"),
        ("simulate: bad folder", ["simulate", "--stop-time", "0.01", "--csv", f"{bad_out}/x.csv"],
         EXIT_FAILED, "a_file"),
        ("validate-ssv: missing set", ["validate-ssv", f"{MISSING}.ssv"], EXIT_FAILED, MISSING),
        ("validate-ssv: not a set", ["validate-ssv", str(junk)], EXIT_FAILED, "junk.ssv"),
        ("validate-ssv: bad factor", ["validate-ssv", nominal, "--factor", "-1"], EXIT_USAGE, "--factor"),
        ("export-ssv: missing SSP", ["export-ssv", "--ssp", f"{MISSING}.ssp", "--out", str(tmp / "e.ssv")],
         EXIT_FAILED, MISSING),
        ("export-ssv: bad component", ["export-ssv", "--ssp", ptp, "--component", "Nope", "--out",
                                       str(tmp / "e.ssv")], EXIT_FAILED, "Nope"),
        ("export-ssv: bad folder", ["export-ssv", "--ssp", ptp, "--out", f"{bad_out}/e.ssv"], EXIT_FAILED,
         "a_file"),
        ("identify: missing logs", ["identify", "--data", MISSING, "--out", str(tmp / "i")], EXIT_FAILED,
         MISSING),
        ("identify: bad value", ["identify", "--encoder-counts", "-5", "--out", str(tmp / "i")], EXIT_USAGE,
         "--encoder-counts"),
        ("identify: bad folder", ["identify", "--quick", "--out", bad_out], EXIT_FAILED, "a_file"),
        ("perturb-robot: missing sources", ["perturb-robot", "--seed", "1", "--ssp-dir", MISSING, "--out",
                                            str(tmp / "v.ssv")], EXIT_FAILED, MISSING),
        ("perturb-robot: bad seed", ["perturb-robot", "--seed", "x", "--out", str(tmp / "v.ssv")], EXIT_USAGE,
         "--seed"),
        ("perturb-robot: bad folder", ["perturb-robot", "--seed", "1", "--out", f"{bad_out}/v.ssv"],
         EXIT_FAILED, "a_file"),
        ("sweep: missing spec", ["sweep", f"{MISSING}.toml"], EXIT_FAILED, MISSING),
        ("sweep: bad spec", ["sweep", str(bad_spec), "--out", str(tmp / "s")], EXIT_USAGE, "nothing"),
        ("sweep: bad folder", ["sweep", str(SWEEP_SPEC), "--out", bad_out], EXIT_FAILED, "a_file"),
        ("stability: missing set", ["stability", "--posture", "0,90,0,0,0,0", "--ssv",
                                    f"MotionController={MISSING}.ssv"], EXIT_FAILED, MISSING),
        ("stability: bad posture", ["stability", "--posture", "0,90"], EXIT_USAGE, "--posture"),
        ("stability: bad folder", ["stability", "--grid", "2,2,2,2", "--out", bad_out], EXIT_FAILED,
         "a_file"),
    ]


def test_every_subcommand_has_cases(tmp_path: Path, packed_archives: dict[str, Path]) -> None:
    """The cases cover every subcommand the parser offers."""
    import argparse

    from ejcosim.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    labels = {label.split(":")[0] for label, *_ in _cases(tmp_path, packed_archives)}
    assert set(sub.choices) <= labels, f"subcommands without error cases: {sorted(set(sub.choices) - labels)}"


@pytest.mark.slow
def test_every_subcommand_fails_with_one_error_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    packed_archives: dict[str, Path]) -> None:
    monkeypatch.chdir(tmp_path)  # outputs with default paths land here
    failures = []
    for label, argv, code, text in _cases(tmp_path, packed_archives):
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse's usage errors
            rc = e.code
        except Exception as e:  # noqa: BLE001 - an exception out of main is a traceback for the user
            failures.append(f"{label}: raised {type(e).__name__}: {e}")
            capsys.readouterr()
            continue
        out, err = capsys.readouterr()
        lines = [x for x in err.splitlines() if x.strip()]
        if rc != code or len(lines) != 1 or not lines[0].startswith("error:") or text not in lines[0]:
            failures.append(f"{label}: exit {rc} (want {code}), stderr {err!r}")
    assert not failures, "\n".join(failures)


@pytest.mark.slow
def test_the_console_command_prints_no_traceback(tmp_path: Path) -> None:
    """The same path through the real entry point (python -m ejcosim), for one case of each kind."""
    for argv, code in ((["validate-ssv", f"{MISSING}.ssv"], EXIT_FAILED),
                       (["simulate", "--stop-time", "-1"], EXIT_USAGE),
                       (["perturb-robot", "--seed", "1", "--out", str(tmp_path / "f" / "v.ssv")], 0)):
        p = subprocess.run([sys.executable, "-m", "ejcosim", *argv], capture_output=True, text=True,
                           cwd=tmp_path)
        assert p.returncode == code, (argv, p.stderr)
        assert "Traceback" not in p.stderr, p.stderr
        if code:
            assert p.stderr.startswith("error:") and p.stderr.count("\n") == 1, p.stderr
