"""The installed package: ``python -m build`` makes the sdist and, from it, the platform wheel; the
wheel, installed into a fresh venv outside the checkout, runs the README's commands from an empty
folder with no ``--fmu-dir`` and no ``EJCOSIM_*`` variable, and none of them reads the checkout.

What the installed commands open is recorded by an audit hook (``sys.addaudithook``), which a
``sitecustomize`` in the fresh venv installs in every Python process there: each file opened,
each folder listed and each program started (a compiler's ``-I`` included), with the ``sys.path``
of each process. The tests fail if any of it lies in the checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import FMUS, MODELS, ROOT, require_module, require_tool

pytestmark = pytest.mark.slow

#: The wheel must stay below this size (bytes).
MAX_WHEEL_BYTES = 30 * 2**20

#: Installed into the fresh venv's site-packages: with $EJCOSIM_TEST_AUDIT set, every process
#: appends to that file its sys.path and each path it opens, lists or runs.
SITECUSTOMIZE = '''\
import os, sys
_log = os.environ.get("EJCOSIM_TEST_AUDIT")
if _log:
    _out = open(_log, "a", buffering=1)
    _out.write("".join(f"path\\t{p}\\n" for p in sys.path))

    def _text(p):
        try:
            return os.path.abspath(os.fsdecode(p))
        except (TypeError, ValueError):
            return None

    def _hook(event, args):
        if event in ("open", "os.listdir", "os.scandir", "os.chdir"):
            names = [args[0]] if args else []
        elif event in ("subprocess.Popen", "os.posix_spawn", "os.exec"):
            names = [args[0], *(args[1] or [])]
        else:
            return
        for n in names:
            t = _text(n) if isinstance(n, (str, bytes, os.PathLike)) else None
            if t is not None:
                _out.write(f"{event}\\t{t}\\n")
                if event != "open" and os.sep in os.fsdecode(n):  # a compiler's -I/path
                    _out.write(f"arg\\t{os.fsdecode(n)}\\n")

    sys.addaudithook(_hook)
'''


def _checkout_roots() -> list[str]:
    """The checkout and the real folders behind it (its .venv may be a link to another checkout's)."""
    roots = {str(ROOT), os.path.realpath(ROOT)}
    if (ROOT / ".venv").exists():
        roots.add(os.path.realpath(ROOT / ".venv"))
    return sorted(roots)


def _in_checkout(path: str) -> bool:
    """True if ``path`` (or a ``-I``/``-L`` path argument) lies in the checkout."""
    p = path[2:] if path[:2] in ("-I", "-L") else path
    real = os.path.realpath(p) if os.path.isabs(p) else p
    return any(q == r or q.startswith(r + os.sep) for q in (p, real) for r in _checkout_roots())


@pytest.fixture(scope="module")
def dist(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``python -m build``: the sdist, then the wheel built from it (``make fmus`` inside)."""
    require_tool("make", "apt-get install make")
    require_tool(os.environ.get("CC", "cc"), "apt-get install gcc")
    require_module("build", "pip install -r requirements.txt (PyPI build)")
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)],
                       capture_output=True, text=True, env=_clean_env())
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    sdists, wheels = sorted(out.glob("ejcosim-*.tar.gz")), sorted(out.glob("ejcosim-*.whl"))
    assert len(sdists) == 1 and len(wheels) == 1, sorted(out.iterdir())
    return {"sdist": sdists[0], "wheel": wheels[0]}


def _clean_env(home: Path | None = None) -> dict[str, str]:
    """The environment without the checkout's Python path and ejcosim's variables; with ``home``,
    HOME there (no configuration from this machine's user) and the user's cache folder of this
    test run (:func:`_user_cache`)."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("EJCOSIM_") and k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    if home is not None:
        env.update(HOME=str(home), XDG_CACHE_HOME=str(_user_cache(home)), MPLBACKEND="Agg")
    return env


def _user_cache(home: Path) -> Path:
    """``$XDG_CACHE_HOME`` of the installed commands: the one of the processes of this suite when
    they use the user cache (``<it>/ejcosim``, outside the checkout), so that the compiled simulators
    (``ejcosim.master.cbuild``) are built once per machine, by whichever process needs one first,
    as for a user who runs the checkout and the installed package; else a fresh folder in ``home``."""
    from ejcosim import paths

    if not os.environ.get("EJCOSIM_CACHE_DIR"):
        shared = paths.cache_dir()
        if shared.name == "ejcosim" and not _in_checkout(str(shared)):
            return shared.parent
    return home / "cache"


@pytest.fixture(scope="module")
def venv(dist: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel (and libcosimpy) installed from the package registry, pinned by
    requirements.txt, and the audit hook; its ``bin/`` folder."""
    home = tmp_path_factory.mktemp("home")
    v = home / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(v)], check=True)
    python = str(v / "bin" / "python")
    # --no-compile: each module's byte code is written when a command first imports it
    r = subprocess.run([python, "-m", "pip", "install", "-q", "--no-compile", "-c",
                        str(ROOT / "requirements.txt"), f"{dist['wheel']}[libcosim]"],
                       capture_output=True, text=True, env=_clean_env())
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          capture_output=True, text=True, check=True).stdout.strip()
    Path(site, "sitecustomize.py").write_text(SITECUSTOMIZE)
    return v / "bin"


class Installed:
    """Runs the venv's commands in an empty folder with a clean environment and the audit log."""

    def __init__(self, bin_dir: Path, work: Path) -> None:
        self.bin, self.work = bin_dir, work
        self.cwd = work / "empty"
        self.cwd.mkdir()
        self.log = work / "audit.log"
        self.env = _clean_env(work)
        self.env["EJCOSIM_TEST_AUDIT"] = str(self.log)

    def __call__(self, *argv: str, program: str = "ejcosim") -> subprocess.CompletedProcess[str]:
        r = subprocess.run([str(self.bin / program), *argv], cwd=self.cwd, env=self.env, capture_output=True,
                           text=True, timeout=1800)
        assert r.returncode == 0, (f"{program} {' '.join(argv)}: exit {r.returncode}\n"
                                   f"{r.stdout[-2000:]}\n{r.stderr[-3000:]}")
        assert "Traceback" not in r.stderr, r.stderr
        return r

    def checkout_reads(self) -> list[str]:
        """What the commands opened, listed, ran or had on sys.path in the checkout."""
        assert self.log.is_file(), "the audit hook recorded nothing: sitecustomize did not run"
        lines = self.log.read_text().splitlines()
        assert any(line.startswith("open\t") for line in lines)
        return sorted({line for line in lines if _in_checkout(line.split("\t", 1)[1])})


@pytest.fixture
def installed(venv: Path, tmp_path: Path) -> Installed:
    """The installed commands, run from an empty folder."""
    return Installed(venv, tmp_path)


def test_build_pin_of_fmpy_is_the_requirements_pin() -> None:
    """The wheel's FMUs are built with the FMI headers of the fmpy that the developers' FMUs are."""
    text = (ROOT / "pyproject.toml").read_text()
    req = [line for line in (ROOT / "requirements.txt").read_text().splitlines() if line.startswith("fmpy==")]
    assert len(req) == 1 and f'"{req[0]}"' in text.split("[build-system]", 1)[1].split("\n[", 1)[0]


def test_the_wheel_holds_the_fmus_the_ssp_sources_and_the_tables(dist: dict[str, Path]) -> None:
    """The wheel (built from the sdist, which holds no FMU) is a platform wheel under 30 MB with
    every FMU of ``make fmus`` byte for byte, the SSP sources, the parameter sets and the tables."""
    from ejcosim.paths import PACKAGED

    size = dist["wheel"].stat().st_size
    assert size < MAX_WHEEL_BYTES, f"{dist['wheel'].name}: {size / 2**20:.1f} MB"
    assert dist["wheel"].name.endswith("-py3-none-linux_x86_64.whl"), dist["wheel"].name
    import tarfile

    with tarfile.open(dist["sdist"]) as t:
        assert not [n for n in t.getnames() if n.endswith((".fmu", ".ssp"))]
    with zipfile.ZipFile(dist["wheel"]) as z:
        names = set(z.namelist())
        for key, (folder, patterns) in PACKAGED.items():
            expected = {f for pattern in patterns for f in (ROOT / folder).glob(pattern)}
            assert expected, (folder, patterns)
            for f in expected:
                name = f"ejcosim/data/{key}/{f.relative_to(ROOT / folder).as_posix()}"
                assert name in names, name
                if key != "fmus":
                    assert z.read(name) == f.read_bytes(), name
        for sub in ("", "fmi3/"):
            for m in MODELS:
                fmu = FMUS / f"{sub}{m}.fmu"
                assert z.read(f"ejcosim/data/fmus/{sub}{m}.fmu") == fmu.read_bytes(), (
                    f"{fmu}: the wheel's build from the sdist gives other bytes (fmus/ up to date?)")
                if shutil.which("x86_64-w64-mingw32-gcc"):
                    with zipfile.ZipFile(fmu) as f:
                        assert any(n.startswith("binaries/win64/" if not sub else "binaries/x86_64-windows/")
                                   for n in f.namelist()), fmu


def test_installed_package_finds_its_files_without_option_or_variable(installed: Installed) -> None:
    """``ejcosim.paths`` in the venv: the package's own ``data/``, no checkout; ``--version`` prints
    the version and each FMU's GUID, those of the checkout's FMUs."""
    from ejcosim.system.export import fmu_guid

    code = ("import ejcosim, ejcosim.paths as p; print(ejcosim.__file__); print(p.checkout_root()); "
            "print(p.fmu_dir()); print(p.ssp_dir()); print(p.reference_dir())")
    r = installed("-c", code, program="python")
    pkg, root, *dirs = r.stdout.splitlines()
    venv = str(installed.bin.parent)
    assert pkg.startswith(venv) and root == "None", r.stdout
    assert [Path(d).relative_to(Path(pkg).parent).as_posix() for d in dirs] == [
        "data/fmus", "data/ssp", "data/reference"]
    out = installed("--version").stdout
    assert out.splitlines()[0].startswith("ejcosim 0.")
    for sub, v in (("", "2"), ("fmi3/", "3")):
        for m in MODELS:
            assert f"FMI {v}.0 {m}.fmu {fmu_guid(FMUS / f'{sub}{m}.fmu')}" in out, out
    assert installed.checkout_reads() == []


def test_installed_commands_run_from_an_empty_folder(installed: Installed) -> None:
    """``simulate`` with no options and with the README's options, ``plant-report``,
    ``experiments --only step``, ``identify --quick`` and ``perturb-robot``: each writes its
    results, none reads the checkout."""
    installed("simulate")  # 4 s at 0.25 ms: a header and 16001 rows
    rows = (installed.cwd / "out" / "simulation.csv").read_text().splitlines()
    assert len(rows) == 1 + 16001 and rows[0].startswith("time,"), rows[:2]
    installed("simulate", "--stop-time", "2.1", "--set", "MotionController.enable_TVFB=false", "--output",
              "ElasticJointRobot.p_tip", "--output", "MotionController.u", "--csv", "out/ptp_no_tvfb.csv")
    assert (installed.cwd / "out" / "ptp_no_tvfb.csv").is_file()
    installed("plant-report")
    assert (installed.cwd / "out" / "plant_resonances.md").is_file()
    installed("experiments", "--only", "step")
    assert (installed.cwd / "out" / "summary.md").is_file()
    installed("identify", "--quick", "--quiet")
    assert list((installed.cwd / "out" / "identification").glob("*.ssv"))
    installed("perturb-robot", "--seed", "3", "--out", "variant.ssv")
    assert (installed.cwd / "variant.ssv").is_file()
    assert installed.checkout_reads() == []


def test_export_gives_the_checkout_fmus_and_runs_in_libcosim(installed: Installed) -> None:
    """``export --out parts``: the FMUs byte for byte those of ``make fmus``, fmpy's validation
    clean on each; the archives byte for byte those that ``make ssp`` packs from the checkout;
    ``validate-ssv`` accepts the exported nominal set; the exported ``PTP.ssp`` runs in libcosim,
    bit for bit as the Jacobi master with libcosim's clock."""
    from ejcosim.system.archives import pack

    installed("export", "--out", "parts")
    parts = installed.cwd / "parts"
    exported = [parts / f"{sub}{m}.fmu" for sub in ("", "fmi3/") for m in MODELS]
    # the venv's fmpy validates each (what `fmpy validate` runs, for all eight in one process)
    code = ("import sys\nfrom fmpy.validation import validate_fmu\n"
            "for f in sys.argv[1:]:\n    p = validate_fmu(f)\n    print(f, len(p), *p, sep='\\t')")
    r = installed("-c", code, *map(str, exported), program="python")
    assert r.stdout.splitlines() == [f"{f}\t0" for f in exported], r.stdout
    for f in exported:
        assert f.read_bytes() == (FMUS / f.relative_to(parts)).read_bytes(), f
    for sub in ("", "fmi3/"):
        packed = pack(installed.work / "make_ssp" / sub, FMUS / sub, ROOT / "ssp", quiet=True)
        assert {p.name for p in packed} >= {"PTP.ssp", "CP.ssp"}
        for p in packed:
            assert (parts / sub / p.name).read_bytes() == p.read_bytes(), f"{sub}{p.name}"
    assert (parts / "parameters" / "TV800_nominal.ssv").is_file()
    installed("validate-ssv", "parts/parameters/TV800_nominal.ssv")
    run = ["simulate", "parts/PTP.ssp", "--stop-time", "0.6"]
    installed(*run, "--tool", "libcosim", "--csv", "libcosim.csv")
    installed(*run, "--algorithm", "jacobi", "--clock", "ns", "--csv", "jacobi.csv")
    a, b = (installed.cwd / "libcosim.csv").read_bytes(), (installed.cwd / "jacobi.csv").read_bytes()
    assert a == b and len(a.splitlines()) == 2402, len(a.splitlines())
    assert installed.checkout_reads() == []


def test_the_audit_sees_a_read_of_the_checkout(installed: Installed) -> None:
    """The check can fail: a process that opens a checkout file is caught."""
    installed("-c", f"open({str(ROOT / 'Makefile')!r}).close()", program="python")
    assert [line for line in installed.checkout_reads() if line.endswith("/Makefile")]

