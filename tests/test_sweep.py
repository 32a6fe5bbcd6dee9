"""gyromj sweep: the grid, failures recorded, resumption, bad input, and the Dask cluster path."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyromj.cli import EXIT_BAD_INPUT, main
from gyromj.scenario import ConfigError, scenario_dir
from gyromj.sweep import parse_grid, split_values

RECORDING = str(scenario_dir() / "launcher-vibration.pedestal.npz")


def table(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def test_grid_syntax():
    assert split_values("1,2, 3") == ["1", "2", "3"]
    assert split_values("[1, 2],[3, 4]") == ["[1, 2]", "[3, 4]"]
    assert parse_grid(["road.class=E,F", "vehicle.speed=5,10"]) == {
        "road.class": ["E", "F"],
        "vehicle.speed": ["5", "10"],
    }
    for bad, message in (("speed", "--grid must be key=v1,v2"), ("a..b=1", "--grid must be"), ("x=1,,2", "non-empty")):
        with pytest.raises(ConfigError, match=message):
            parse_grid([bad])
    with pytest.raises(ConfigError, match="given twice"):
        parse_grid(["seed=1", "seed=2"])


def test_bad_grid_gets_a_clear_error_naming_it(tmp_path, capsys):
    assert main(["sweep", "rest", "--grid", "vehicle.sped=1,2", "--out", str(tmp_path / "a")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "vehicle.sped" in err and "unknown key" in err
    assert main(["sweep", "rest", "--grid", "vehicle.speed=1,-2", "--out", str(tmp_path / "b")]) == EXIT_BAD_INPUT
    assert "vehicle.speed=-2" in capsys.readouterr().err
    assert main(["sweep", "rest", "--grid", "vehicle.speed", "--out", str(tmp_path / "c")]) == EXIT_BAD_INPUT
    capsys.readouterr()
    with pytest.raises(SystemExit) as refused:  # --grid is required: argparse's own exit, as for any usage error
        main(["sweep", "rest", "--out", str(tmp_path / "d")])
    assert refused.value.code == EXIT_BAD_INPUT and "--grid" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "d").exists()


def test_a_failing_run_is_recorded_and_the_others_complete(tmp_path):
    # one cell names a recording that does not exist: that run fails in its worker, the others finish
    out = tmp_path / "sweep"
    grid = f"excitation.recording=/no/such/recording.npz,{RECORDING}"
    args = ["sweep", "pedestal-excitation", "--grid", grid, "--seeds", "2", "--duration", "0.2", "--out", str(out)]
    assert main([*args, "--workers", "2"]) == 0
    rows = table(out)
    assert len(rows) == 4
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 2 and all("does not exist" in r["error"] for r in failed)
    ok = [r for r in rows if r["status"] == "ok"]
    assert sorted(r["seed"] for r in ok) == ["0", "1"]
    # the simulated time to round-off of the step count
    assert all(float(r["sim_time_s"]) == pytest.approx(0.2) and float(r["wall_time_s"]) > 0 for r in ok)
    assert ok[0]["platform_rms_error_rad"] != ok[1]["platform_rms_error_rad"]  # the seeds differ (sensor noise)


def test_an_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path):
    out = tmp_path / "sweep"
    args = [sys.executable, "-m", "gyromj.cli", "sweep", "rest", "--grid", "vehicle.speed=0,1,2,3,4,5"]
    args += ["--duration", "0.5", "--workers", "1", "--out", str(out)]
    # run from tmp_path: from the repository's root, `-m` would import the source tree, not the installed package
    process = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, cwd=tmp_path
    )
    deadline = time.monotonic() + 120
    while not list((out / "runs").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(process.pid, signal.SIGINT)
    assert process.wait(timeout=60) == 130
    finished = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    assert 1 <= len(finished) < 6  # stopped after the first run finished, before the last
    assert all(json.loads(p.read_text())["status"] == "ok" for p in (out / "runs").glob("*.json"))
    assert main(["sweep", "rest", "--grid", "vehicle.speed=0,1,2,3,4,5", "--duration", "0.5", "--out", str(out)]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    assert len(after) == 6
    assert all(after[name] == mtime for name, mtime in finished.items())  # not redone
    assert len(table(out)) == 6


def test_same_results_locally_and_on_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    args = ["rest", "--grid", "road.profile=flat,bump", "--set", "vehicle.speed=10.0", "--seeds", "2"]
    args += ["--duration", "0.4"]
    assert main(["sweep", *args, "--workers", "2", "--out", str(tmp_path / "local")]) == 0
    # local_directory: the workers' scratch space in this test's folder, not a shared one outside it
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  local_directory=str(tmp_path / "dask")) as cluster:  # fmt: skip
        assert main(["sweep", *args, "--cluster", cluster.scheduler_address, "--out", str(tmp_path / "cluster")]) == 0
    local = {r["run_id"]: r for r in table(tmp_path / "local")}
    remote = {r["run_id"]: r for r in table(tmp_path / "cluster")}
    assert set(local) == set(remote) and len(local) == 4
    skip = {"wall_time_s", "realtime_factor", "wall_time"}
    for run_id, row in local.items():
        assert {k: v for k, v in row.items() if k not in skip and "wall" not in k} == {
            k: v for k, v in remote[run_id].items() if k not in skip and "wall" not in k
        }


def test_cluster_address_that_does_not_answer():
    pytest.importorskip("distributed")
    from gyromj.executor import ClusterExecutor

    with pytest.raises(ValueError, match="--cluster tcp://127.0.0.1:9: cannot reach the scheduler"):
        ClusterExecutor("tcp://127.0.0.1:9", timeout_s=1.0)


def test_a_resumed_sweep_runs_again_the_runs_whose_records_were_edited_or_damaged(tmp_path, capsys):
    # a record missing a key raised KeyError on resume before, one with bad values a TypeError; now the run
    # is run again and the sweep says so
    out = tmp_path / "sweep"
    args = ["sweep", "rest", "--grid", "vehicle.speed=0,1,2", "--duration", "0.05", "--workers", "1", "--out", str(out)]
    assert main(args) == 0
    records = sorted((out / "runs").glob("*.json"))
    edited, damaged, bad_values = records
    record = json.loads(edited.read_text())
    del record["status"]
    edited.write_text(json.dumps(record))
    damaged.write_text('{"run_id": ')
    record = json.loads(bad_values.read_text())
    bad_values.write_text(json.dumps({**record, "values": [1]}))  # a TypeError in the table before
    foreign = out / "runs" / "zzzz.json"  # another sweep's record copied in: not a row of this one's table
    foreign.write_text(json.dumps({**record, "run_id": "zzzz"}))
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "3 run records" in err and "those runs run again" in err
    assert all(json.loads(p.read_text())["status"] == "ok" for p in records)
    assert len(table(out)) == 3 and foreign.exists()  # (kept: not the sweep's to remove)
    # a folder where the sweep writes its table: refused before any run, the folder left as it is
    (out / "results.csv").unlink()
    (out / "results.csv").mkdir()
    assert main(args) == 2
    assert "results.csv is not a regular file as the sweep writes it" in capsys.readouterr().err
    assert (out / "results.csv").is_dir() and not list(out.glob("*.partial"))
