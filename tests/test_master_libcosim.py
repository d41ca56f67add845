"""The FMUs and SSPs in other tools: libcosim runs the same .ssp as the fmpy master (Jacobi) and
agrees with it; a partner rebuilds every FMU from its own sources/ bit-identically; the
cross-compiled Windows DLLs export exactly the FMI 2.0 functions (SPEC 7-9)."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from conftest import BUILD, MODELS, ROOT, fmu_path, require_module, require_tool
from ejcosim.experiments import runs as ex
from ejcosim.master.libcosim import available, libcosim_version, run_libcosim
from ejcosim.master.loader import run_ssp
from ejcosim.system import postures
from ejcosim.system.fmu_sources import FMI2_FUNCTIONS, note_flags, pe_exports, pe_imports, rebuild
from ejcosim.system.paper import default_system

GROUPS = ("ElasticJointRobot.theta_M", "MotionController.u", "ElasticJointRobot.p_tip",
          "TipMonitor.p_tip_est")


@pytest.fixture(scope="module")
def packed(packed_archives: dict[str, Path]) -> dict[str, Path]:
    """The archives of `make ssp`, packed once per test run (conftest.packed_archives)."""
    return packed_archives


def _group_diff(a: np.ndarray, b: np.ndarray, group: str) -> tuple[float, float]:
    """Largest absolute difference of a signal group, and relative to its largest magnitude."""
    cols = [n for n in a.dtype.names if n.startswith(group + "[")]
    d = max(float(np.max(np.abs(a[c] - b[c]))) for c in cols)
    scale = max(float(np.max(np.abs(b[c]))) for c in cols)
    return d, d / scale


def _rms_diff(a: np.ndarray, b: np.ndarray, group: str) -> float:
    cols = [n for n in a.dtype.names if n.startswith(group + "[")]
    return float(np.sqrt(np.mean([(a[c] - b[c]) ** 2 for c in cols])))


# ------------------------------------------------------------------------------ libcosim


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["PTP", "CP"])
def test_libcosim_runs_the_ssp_like_the_fmpy_master_in_jacobi_mode(experiment: str,
                                                                   packed: dict[str, Path]) -> None:
    """libcosim reads the .ssp (components, connections, bindings, osp step) and runs it; the fmpy
    master in Jacobi mode with libcosim's integer-nanosecond clock gives the same trajectories of
    theta_M, u and p_tip (required: <= 1e-9 relative; measured: identical)."""
    why = available()
    if why is not None and sys.version_info < (3, 11):
        pytest.skip(f"libcosimpy has no wheel for Python < 3.11 ({why})")
    assert why is None, why
    path = packed[experiment]
    cosim = run_libcosim(path, outputs=GROUPS)
    jacobi = run_ssp(path, outputs=GROUPS, algorithm="jacobi", clock="ns")
    assert cosim.dtype.names == jacobi.dtype.names and len(cosim) == len(jacobi)
    assert np.array_equal(cosim["time"], jacobi["time"])
    print(f"\n{libcosim_version()}, {experiment}.ssp, {len(cosim) - 1} steps:")
    for g in GROUPS:
        d, rel = _group_diff(cosim, jacobi, g)
        print(f"  libcosim vs fmpy master (Jacobi, ns clock): max |d {g}| = {d:.3g} ({rel:.3g} relative)")
        assert rel <= 1e-9
    gs = run_ssp(path, outputs=GROUPS)  # Gauss-Seidel (the master's default), float clock
    jf = run_ssp(path, outputs=GROUPS, algorithm="jacobi")  # Jacobi with the float clock
    for g in GROUPS:
        d, rel = _group_diff(gs, jacobi, g)
        d2, rel2 = _group_diff(jf, jacobi, g)
        rms = _rms_diff(gs, jacobi, g)
        print(f"  Gauss-Seidel vs Jacobi: max |d {g}| = {d:.3g} ({rel:.2g} rel.), RMS {rms:.3g};"
              f"  Jacobi float vs ns clock: max {d2:.3g} ({rel2:.2g} rel.)")
    d, _ = _group_diff(gs, jacobi, "ElasticJointRobot.p_tip")
    assert 0 < d < 1e-3  # one sample more delay in the loop changes the tip by far less than a mm


def test_libcosim_is_refused_an_ssp_it_would_run_differently(packed: dict[str, Path],
                                                             tmp_path: Path) -> None:
    """libcosim applies only the first binding of a component: such an SSP is refused up front."""
    if available() is not None:
        pytest.skip(available())
    from ejcosim.formats.ssd import ParameterBinding
    from ejcosim.formats.ssp import read_ssp, write_ssp
    from ejcosim.formats.ssv import Parameter, ParameterSet, SSPError, Unit

    ssp = read_ssp(packed["PTP"])
    stiffer = ParameterSet("stiffer", [Parameter("k_G[2]", "Real", 5.0e4, "N.m/rad")],
                           units=[Unit("N.m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1})])
    ssp.ssd.component("ElasticJointRobot").bindings.append(ParameterBinding(values=stiffer))
    path = write_ssp(ssp, tmp_path / "two.ssp")
    with pytest.raises(SSPError, match="2 parameter bindings; libcosim applies only the first one"):
        run_libcosim(path, 0.01)


# ------------------------------------------------------------------------------ partner rebuild


def test_fmus_document_their_build_flags() -> None:
    """documentation/build.txt carries the Makefile's code-generation flags."""
    make = (ROOT / "Makefile").read_text()
    flags = re.search(r"^CFLAGS_CODE := (.*)$", make, re.M).group(1).split()
    for model in MODELS:
        with zipfile.ZipFile(fmu_path(model)) as z:
            note = z.read("documentation/build.txt").decode()
        assert note_flags(note) == flags, model
        assert f"-o binaries/linux64/{model}.so" in note


@pytest.mark.slow
def test_rebuild_from_sources_is_bit_identical(tmp_path: Path) -> None:
    """Each FMU rebuilt from its own sources/ with only cc and the FMI headers (flags from its
    build note) runs the closed loop to exactly the same numbers."""
    def one(model: str) -> Path:
        return rebuild(fmu_path(model), tmp_path / f"{model}.fmu", tmp_path / f"work_{model}")

    with ThreadPoolExecutor(max_workers=2) as pool:
        rebuilt = list(pool.map(one, MODELS))
    assert all(p.is_file() for p in rebuilt)
    outs = list(ex.OUTPUTS)
    stop = 2.1
    original = default_system().run(stop, {}, outs)
    again = default_system(tmp_path).run(stop, {}, outs)
    for n in original.dtype.names:
        assert np.array_equal(original[n], again[n]), n
    cp = ex.switches(q_start=postures.initial_posture({"mode": 2}))
    cp["TrajectoryGenerator"] = {"mode": 2}
    a, b = default_system().run(1.0, cp, outs), default_system(tmp_path).run(1.0, cp, outs)
    assert all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


# ------------------------------------------------------------------------------ win64


def _so_exports(model: str) -> list[str]:
    so = BUILD / model / "fmu" / "binaries" / "linux64" / f"{model}.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                         check=True).stdout
    return sorted(line.split()[-1] for line in out.splitlines() if line.strip())


@pytest.mark.parametrize("model", MODELS)
def test_win64_dll_is_in_the_fmu_and_exports_exactly_fmi2(model: str) -> None:
    """With mingw-w64 installed, `make fmus` puts binaries/win64 in every FMU (as the Makefile
    does: without the cross-compiler it leaves them out with a note, and this test is skipped)."""
    require_tool("x86_64-w64-mingw32-gcc", "apt-get install gcc-mingw-w64-x86-64")
    with zipfile.ZipFile(fmu_path(model)) as z:
        name = f"binaries/win64/{model}.dll"
        if name not in z.namelist():
            pytest.fail(f"{model}.fmu has no {name} although mingw-w64 is installed: run `make fmus`")
        dll = z.read(name)
    machine, exports = pe_exports(dll)
    assert machine == 0x8664  # x86-64
    assert len(FMI2_FUNCTIONS) == 44
    assert sorted(exports) == FMI2_FUNCTIONS == _so_exports(model)
    assert {d.lower() for d in pe_imports(dll)} <= {"kernel32.dll", "msvcrt.dll"}  # no MinGW runtime DLLs


def test_cli_runs_the_ssp_in_libcosim(packed: dict[str, Path], tmp_path: Path) -> None:
    """`simulate SSP --tool libcosim` and `--algorithm jacobi --clock ns` write the same CSV bytes."""
    if available() is not None:
        pytest.skip(available())
    from ejcosim.cli.main import main

    a, b = tmp_path / "libcosim.csv", tmp_path / "fmpy.csv"
    run = ["simulate", str(packed["PTP"]), "--stop-time", "0.6"]
    assert main([*run, "--tool", "libcosim", "--csv", str(a)]) == 0
    assert main([*run, "--algorithm", "jacobi", "--clock", "ns", "--csv", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert main(["simulate", str(packed["PTP"]), "--tool", "libcosim", "--set", "MotionController.Ts=1e-3",
                 "--csv", str(a)]) == 1  # the 0.25 ms step is no multiple of Ts: refused by the controller


@pytest.mark.slow
def test_cli_takes_ssv_and_set_to_libcosim_and_ecos(packed: dict[str, Path], tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """`simulate SSP --tool libcosim|ecos --ssv ... --set ...` runs a temporary archive that binds
    the effective values: the elastic FF selected by a set and the 9th-order profile by a value give
    the same CSV bytes as the fmpy Jacobi master with the same options (ns clock for libcosim,
    accumulated for Ecos), and the elastic FF's tip error there."""
    if available() is not None:
        pytest.skip(available())
    from ejcosim.cli.main import main

    require_module("ecospy", "apt-get install libtbb12 && pip install ecospy==0.7.2")
    elastic = ROOT / "ssp" / "parameters" / "Table2_controller_elastic.ssv"
    opts = ["--stop-time", "0.6", "--ssv", f"MotionController={elastic}",
            "--set", "TrajectoryGenerator.ptp_order=9",
            "--output", "MotionController.delta_ref",
            "--output", "TrajectoryGenerator.p_ref", "--output", "ElasticJointRobot.p_tip"]
    runs = {}
    for tool, clock in (("libcosim", "ns"), ("ecos", "accumulated")):
        a, b = tmp_path / f"{tool}.csv", tmp_path / f"{tool}_fmpy.csv"
        assert main(["simulate", str(packed["PTP"]), "--tool", tool, *opts, "--csv", str(a)]) == 0
        assert main(["simulate", str(packed["PTP"]), "--algorithm", "jacobi", "--clock", clock, *opts,
                     "--csv", str(b)]) == 0
        assert a.read_bytes() == b.read_bytes(), tool
        runs[tool] = np.genfromtxt(a, delimiter=",", names=True)
    d = runs["libcosim"]
    assert np.abs(d["MotionControllerdelta_ref2"]).max() > 1e-4  # the elastic FF is on
    e = np.linalg.norm(np.column_stack([d[f"TrajectoryGeneratorp_ref{i}"] - d[f"ElasticJointRobotp_tip{i}"]
                                        for i in (1, 2, 3)]), axis=1)
    assert e[d["time"] >= 0.1].max() <= 5e-6  # the archive's sagged start, lifted by the soft start
    capsys.readouterr()
