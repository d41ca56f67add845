"""`ejcosim sweep`: spec checks, seeded draws, bit-identical figures on any worker, a killed worker,
an interrupted and resumed sweep — with real Dask worker processes and short runs (0.45 s)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, fmu_path
from ejcosim.sweep import SpecError, load_spec, parse_spec, plan, read_table, run_local, run_sweep
from ejcosim.sweep.figures import COLUMNS
from ejcosim.sweep.table import Journal

EJR, MC, TG = "ElasticJointRobot", "MotionController", "TrajectoryGenerator"
#: A short PTP cycle: start 0.05 s, two 0.1 s moves with 0.1 s dwells = 0.45 s simulated.
SHORT = {TG: {"t_start": 0.05, "T_move": 0.1, "T_dwell": 0.1}}
FIGS = ["residual_vibration", "tip_error", "settling_time", "peak_command"]
FIG_COLS = [c for f in FIGS for c in COLUMNS[f]]


def short_spec(samples: int = 3, seed: int = 7, tvfb_grid: bool = True) -> dict:
    """k_G ±15 % uniform on the plant (Monte Carlo), TVFB on/off (grid), the short PTP cycle."""
    variables = [{"name": "k_G", "components": [EJR], "distribution": "uniform", "relative": 0.15}]
    if tvfb_grid:
        variables.append({"name": "enable_TVFB", "components": [MC], "values": [True, False]})
    return {"figures": FIGS, "base": {"parameters": SHORT},
            "sampling": {"samples": samples, "seed": seed}, "variable": variables}


def same(a: float, b: float) -> bool:
    """Bit-identical (NaN equals NaN)."""
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.fixture(scope="module")
def fmus() -> None:
    for m in (EJR, MC, TG):
        fmu_path(m)


@pytest.fixture(scope="module")
def reference(fmus: None) -> dict[int, dict]:
    """Every variant of short_spec() run in this process, without Dask."""
    spec = parse_spec(short_spec(), "short")
    return {v: run_local(spec, v) for v in range(len(plan(spec).variants))}


def local_cluster(n: int):
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return cluster, Client(cluster)


# ---------------------------------------------------------------------------- spec and draws


def test_spec_errors_name_the_file_and_the_field(tmp_path: Path, fmus: None) -> None:
    bad = {
        "unknown field": ({"variable": [{"name": "k_G", "components": [EJR], "values": [1]}], "colour": 1},
                          "unknown field 'colour'"),
        "no variable": ({"variable": []}, "at least one variable"),
        "distribution name": ({"variable": [{"name": "k_G", "components": [EJR], "distribution": "gauss",
                                             "relative": 0.1}]}, "variable[0].distribution: 'gauss'"),
        "grid and random": ({"variable": [{"name": "k_G", "components": [EJR], "distribution": "uniform",
                                           "relative": 0.1, "values": [1.0]}]}, "not both"),
        "relative too large": ({"variable": [{"name": "k_G", "components": [EJR], "distribution": "uniform",
                                              "relative": 1.5}]}, "variable[0].relative"),
        "cp figure on ptp": ({"figures": ["cp_path"], "variable": [{"name": "k_G", "components": [EJR],
                                                                    "values": [1.0]}]}, "cp_path"),
    }
    for what, (data, msg) in bad.items():
        with pytest.raises(SpecError) as e:
            parse_spec(data, "s.toml")
        assert str(e.value).startswith("s.toml") and msg in str(e.value), (what, str(e.value))
    f = tmp_path / "bad.toml"
    f.write_text("[sampling]\nsamples = 'many'\n")
    with pytest.raises(SpecError, match=r"bad.toml: sampling.samples: 'many' is not an integer"):
        load_spec(f)
    # names checked against the FMUs when the sweep is planned
    for var, msg in (({"name": "k_Q", "components": [EJR], "values": [1.0]}, "has no variable 'k_Q'"),
                     ({"name": "k_G", "components": ["Robot"], "values": [1.0]}, "no component 'Robot'"),
                     ({"name": "u", "components": [EJR], "values": [1.0]}, "not a parameter"),
                     ({"name": "k_G", "components": [EJR], "elements": [7], "distribution": "uniform",
                       "relative": 0.1}, "has 6 element")):
        with pytest.raises(SpecError, match=msg):
            plan(parse_spec({"variable": [var]}, "s.toml"))


def test_draws_are_seeded_and_shared_by_the_grid_points(fmus: None) -> None:
    p = plan(parse_spec(short_spec(samples=50), "s"))
    assert len(p.variants) == 100 and [v.index for v in p.variants] == list(range(100))
    on = [v for v in p.variants if v.values["enable_TVFB"] is True]
    off = [v for v in p.variants if v.values["enable_TVFB"] is False]
    # the same 50 plants with TVFB on and off (common random numbers), independent per joint
    assert [v.values["k_G"] for v in on] == [v.values["k_G"] for v in off]
    f = [x for v in on for x in v.values["k_G"]]
    assert min(f) >= 0.85 and max(f) <= 1.15 and max(f) - min(f) > 0.25
    assert len({v.values["k_G"] for v in on}) == 50
    # relative: the plant's nominal values times the factors, in the table and in the overrides
    from ejcosim.experiments.runs import defaults

    nominal = defaults(EJR)
    v = on[3]
    over, _ = p.tasks[v.index]
    for i in range(6):
        assert over[EJR][f"k_G[{i + 1}]"] == nominal[f"k_G[{i + 1}]"] * v.values["k_G"][i]
        assert p.params[v.index][f"k_G[{i + 1}]"] == over[EJR][f"k_G[{i + 1}]"]
    # same seed: the same draws; another seed: others; sample s does not depend on the sample count
    again = plan(parse_spec(short_spec(samples=50), "s"))
    assert [x.values for x in again.variants] == [x.values for x in p.variants]
    other = plan(parse_spec(short_spec(samples=50, seed=8), "s"))
    assert other.variants[0].values["k_G"] != p.variants[0].values["k_G"]
    fewer = plan(parse_spec(short_spec(samples=5), "s"))
    assert fewer.variants[4].values == p.variants[4].values
    assert p.hash != fewer.hash != other.hash


def test_plant_and_controller_model_get_the_same_factor_and_refusals_are_rows(tmp_path: Path,
                                                                              fmus: None) -> None:
    spec = parse_spec({"base": {"parameters": SHORT}, "sampling": {"samples": 2, "seed": 1},
                       "variable": [{"name": "d_G", "components": [EJR, MC], "elements": [2, 3],
                                     "distribution": "normal", "relative": 0.2}]}, "s")
    p = plan(spec)
    over, _ = p.tasks[0]
    f = p.variants[0].values["d_G"]
    from ejcosim.experiments.runs import defaults

    for comp in (EJR, MC):
        assert set(over[comp]) == {"d_G[2]", "d_G[3]"}
        for j, i in enumerate((2, 3)):
            assert over[comp][f"d_G[{i}]"] == defaults(comp)[f"d_G[{i}]"] * f[j]
    assert p.columns[4:6] == ["d_G[2]", "d_G[3]"]
    # a grid value outside the FMU's range is a refused variant (recorded, not run), not a crash
    bad = parse_spec({"base": {"parameters": SHORT},
                      "variable": [{"name": "k_G", "components": [EJR], "factors": [1.0, -1.0]}]}, "s")
    p = plan(bad)
    assert list(p.refused) == [1] and "k_G" in p.refused[1]


# ------------------------------------------------------------------- Dask: real worker processes


@pytest.mark.slow
def test_sweep_on_two_workers_is_bit_identical_to_a_local_run(tmp_path: Path, reference: dict) -> None:
    spec = parse_spec(short_spec(), "short")
    cluster, client = local_cluster(2)
    try:
        # FMUs by shared path here (the other tests ship them as bytes)
        res = run_sweep(spec, tmp_path / "s", client=client, progress=False, transfer="path")
        assert res.total == res.computed == 6 and res.reused == 0
        workers = {r["worker"] for r in res.rows}
        assert workers <= set(client.scheduler_info()["workers"])
        for r in res.rows:
            ref = reference[r["variant"]]
            assert r["status"] == "ok", r["error"]
            for c in FIG_COLS + [f"k_G[{i}]" for i in range(1, 7)]:
                assert same(r[c], ref[c]), (r["variant"], c, r[c], ref[c])
        # one variant pinned on each worker in turn: the same bits everywhere
        from ejcosim.sweep.worker import FMUFiles, run_variant

        p = plan(spec)
        client.register_plugin(FMUFiles(p.system.blobs), name="test-fmus")
        over, timing = p.tasks[4]
        for addr in client.scheduler_info()["workers"]:
            out = client.submit(run_variant, p.system.without_blobs(), 4, over, p.spec.figures, timing,
                                workers=[addr], pure=False).result()
            assert out["worker"] == addr
            assert all(same(out[c], reference[4][c]) for c in FIG_COLS)
    finally:
        client.close()
        cluster.close()
    # the tables: one row per variant, the journal's exact values (CSV floats round-trip)
    table = read_table(tmp_path / "s")
    assert table["variant"] == list(range(6))
    import csv

    with (tmp_path / "s" / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    for r, ref in zip(rows, (reference[i] for i in range(6))):
        for c in FIG_COLS:
            assert same(float(r[c]), ref[c]) and same(table[c][int(r["variant"])], ref[c])
    # differing parameters give differing figures (the sweep is not constant)
    assert len({reference[i]["residual_rms_um_1"] for i in range(6)}) == 6


@pytest.mark.slow
def test_a_killed_worker_loses_no_variant(tmp_path: Path, reference: dict) -> None:
    """SIGKILL a worker process while it runs a variant: the scheduler re-runs its variants on the
    other (or the restarted) worker; the table holds every variant exactly once, bit-identical."""
    spec = parse_spec(short_spec(), "short")
    cluster, client = local_cluster(2)
    killed: dict[str, object] = {}

    def kill_busy_worker(row: dict, c) -> None:
        if killed:
            return
        for _ in range(200):  # a worker that is running a variant now
            busy = [(w, ks) for w, ks in c.processing().items() if ks]
            if busy:
                break
            time.sleep(0.01)
        addr, keys = busy[0]
        pid = c.run(os.getpid, workers=[addr])[addr]
        os.kill(pid, signal.SIGKILL)
        killed.update(addr=addr, keys=list(keys), pid=pid)

    try:
        res = run_sweep(spec, tmp_path / "k", client=client, progress=False, on_result=kill_busy_worker)
    finally:
        client.close()
        cluster.close()
    assert killed, "no worker was killed"
    lost = {int(str(k).rsplit("-", 1)[1]) for k in killed["keys"]}
    assert lost, "the killed worker was running no variant"
    rows = [json.loads(line) for line in (tmp_path / "k" / "results.jsonl").read_text().splitlines()]
    assert sorted(r["variant"] for r in rows) == list(range(6))  # each exactly once
    assert res.total == 6 and res.computed == 6
    for r in rows:
        assert r["status"] == "ok", r["error"]
        assert all(same(r[c], reference[r["variant"]][c]) for c in FIG_COLS)
        if r["variant"] in lost:  # re-run elsewhere: not on the killed worker
            assert r["worker"] != killed["addr"]
    assert read_table(tmp_path / "k")["variant"] == list(range(6))


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_without_recomputing(tmp_path: Path, reference: dict) -> None:
    """Kill the whole `ejcosim sweep` command (client, scheduler, workers: SIGKILL to its process
    group) after two variants; the same command again runs only the others."""
    spec_file = tmp_path / "short.json"
    spec_file.write_text(json.dumps(short_spec()))
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "ejcosim", "sweep", str(spec_file), "--out", str(out), "--workers", "1",
           "--no-plots", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    journal = out / "results.jsonl"
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.is_file() and len(journal.read_text().splitlines()) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stdout.read().decode()
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the process group of the command started above
        proc.wait()
    done = [json.loads(x)["variant"] for x in journal.read_text().splitlines() if x.endswith("}")]
    assert 2 <= len(done) < 6
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(done)} from earlier runs, {6 - len(done)} computed" in r.stdout
    j = Journal(journal, json.loads((out / "sweep.json").read_text())["hash"])
    assert j.duplicates == 0 and sorted(j.rows) == list(range(6))
    lines = [json.loads(x) for x in journal.read_text().splitlines() if x.strip()]
    assert len(lines) == 6  # nothing recomputed: one journal line per variant
    table = read_table(out)
    assert table["variant"] == list(range(6))
    for i in range(6):
        assert all(same(table[c][i], reference[i][c]) for c in FIG_COLS)
    # a changed spec is not mixed into these results
    changed = short_spec(seed=8)
    spec_file.write_text(json.dumps(changed))
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "different sweep" in r.stderr


@pytest.mark.slow
def test_ssp_base_system_and_grid_heat_map(tmp_path: Path, fmus: None) -> None:
    """An .ssp as the base (its bindings apply), a 2-D grid, plots including the heat map."""
    from ejcosim.sweep import plots
    from ejcosim.system.archives import pack

    archives = {p.stem: p for p in pack(tmp_path / "ssp", quiet=True)}
    spec = parse_spec({"figures": ["tip_error", "peak_command"],
                       "base": {"system": str(archives["PTP"]), "stop_time": 0.45, "parameters": SHORT},
                       "variable": [{"name": "k_G", "components": [EJR], "factors": [0.9, 1.1]},
                                    {"name": "enable_FF", "components": [MC], "values": [True, False]}]},
                      "grid")
    p = plan(spec)
    assert len(p.variants) == 4 and p.system.label.endswith("PTP.ssp")
    assert p.system.parameters[MC]["enable_TVFB"] is True  # from the SSP's Table 2 binding
    cluster, client = local_cluster(1)
    try:
        res = run_sweep(spec, tmp_path / "g", client=client, progress=False)
    finally:
        client.close()
        cluster.close()
    assert [r["status"] for r in res.rows] == ["ok"] * 4
    tip = {(r["k_G"], r["enable_FF"]): r["tip_max_mm"] for r in res.rows}
    for k in (0.9, 1.1):  # the feedforward matters more than ±10 % stiffness
        assert tip[(k, False)] > 2 * tip[(k, True)]
    assert tip[(0.9, True)] != tip[(1.1, True)]
    assert same(run_local(spec, 2)["tip_max_mm"], res.rows[2]["tip_max_mm"])
    files = {f.name for f in plots.plot_all(tmp_path / "g")}
    assert {"heatmap_tip_max_mm.png", "scatter_tip_max_mm.png"} <= files


@pytest.mark.slow
def test_an_existing_cluster_started_with_the_dask_commands(tmp_path: Path, reference: dict) -> None:
    """The documented set-up: `dask scheduler`, `dask worker` (its own local directory, no access
    to the FMUs), then `ejcosim sweep --scheduler ADDRESS`: the FMUs arrive as bytes."""
    dask = Path(sys.executable).parent / "dask"
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    procs = [subprocess.Popen([str(dask), "scheduler", "--scheduler-file", str(sched_file), "--port", "0",
                               "--dashboard-address", ":0"], cwd=tmp_path, env=env, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 120
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        wdir = tmp_path / "worker"
        wdir.mkdir()
        worker = [str(dask), "worker", "--scheduler-file", str(sched_file), "--nworkers", "1", "--nthreads",
                  "1", "--local-directory", str(wdir)]
        procs.append(subprocess.Popen(worker, cwd=wdir, env=env, start_new_session=True,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        address = json.loads(sched_file.read_text())["address"]
        spec_file = tmp_path / "short.json"
        spec_file.write_text(json.dumps(short_spec(samples=1)))
        cmd = [sys.executable, "-m", "ejcosim", "sweep", str(spec_file), "--out", str(tmp_path / "o"),
               "--scheduler", address, "--no-plots", "--quiet"]
        r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert list(wdir.rglob("ejcosim-fmus/*.fmu")), "the FMUs were not shipped to the worker"
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGKILL)  # the process groups started above
            p.wait()
    table = read_table(tmp_path / "o")
    # samples = 1: variants 0 (TVFB on) and 1 (off) are sample 0 of each grid point: reference 0 and 3
    for i, ref in zip(table["variant"], (reference[0], reference[3])):
        assert all(same(table[c][i], ref[c]) for c in FIG_COLS)
