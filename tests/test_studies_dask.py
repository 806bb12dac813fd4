"""Studies on real Dask clusters (short runs, at most 2 workers): a small grid and a small
Monte Carlo, the same table for 1 and 2 workers, resume after an interrupted study, failing
runs recorded, a killed worker retried, nothing listening beyond localhost."""

import csv
import math
import os
import signal

import psutil
import pytest

distributed = pytest.importorskip("distributed")

from spherobot_drake.config import robot_params  # noqa: E402
from spherobot_drake.metrics import circle_metrics  # noqa: E402
from spherobot_drake.simulation import simulate  # noqa: E402
from spherobot_drake.studies import load_study, run_study, study_runs, sweep  # noqa: E402
from spherobot_drake.studies.runner import JOURNAL, read_journal  # noqa: E402
from spherobot_drake.studies.spec import run_config  # noqa: E402

GRID = """
name: small_grid
seed: 11
base: {scenario: {name: circle, reference: circle, duration: 2}}
grid:
  controller.pfl.natural_frequency: [20, 50]
  controller.task_space.natural_frequency: [1.0, 2.0]
metrics: [rms_error, max_error, peak_tau_P]
"""

MONTE_CARLO = """
name: small_mc
seed: 5
base:
  scenario: {name: circle, reference: circle, duration: 2, initial: {gamma: [0, 0, 0, 0, 0, 0, 0]}}
  sensor: {sample_period: 0.01, position_noise: 0.001}
monte_carlo:
  count: 8
  draws:
    controller.pfl.natural_frequency: {uniform: [20, 50]}
    scenario.initial.gamma_dot: {choice: [[0, 0, 0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0, 0, 0]]}
metrics: [rms_error, max_error]
"""


def table(out, drop_wall_time=True):
    with open(out / "results.csv", newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    if drop_wall_time:
        column = rows[0].index("wall_time [s]")
        rows = [row[:column] + row[column + 1:] for row in rows]
    return rows


def listening_addresses():
    """IP addresses this process and its children listen on."""
    me = psutil.Process()
    found = set()
    for process in [me, *me.children(recursive=True)]:
        try:
            connections = process.net_connections(kind="inet")
        except psutil.Error:
            continue
        found |= {c.laddr.ip for c in connections if c.status == psutil.CONN_LISTEN}
    return found


@pytest.fixture(scope="module")
def grid_two_workers(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid2")
    seen = []

    def progress(done, total, failed):
        if done >= 1 and not seen:
            seen.append(listening_addresses())

    links = []
    result = sweep(load_study(text=GRID), out=out, workers=2, progress=progress,
                   on_dashboard=links.append)
    assert len(links) == 1 and links[0].startswith("http://127.0.0.1:")
    return result, out, seen[0]


def test_small_grid_on_two_local_workers(grid_two_workers):
    result, out, _ = grid_two_workers
    assert result.outcome.workers == 2 and result.outcome.executed == 4
    rows = table(out)
    assert rows[0] == ["index", "seed", "controller.pfl.natural_frequency",
                       "controller.task_space.natural_frequency", "rms_error [m]",
                       "max_error [m]", "peak_tau_P [N*m]", "status", "reason"]
    assert [r[2:4] for r in rows[1:]] == [["20", "1.0"], ["20", "2.0"], ["50", "1.0"],
                                         ["50", "2.0"]]
    assert all(r[-2] == "ok" for r in rows[1:])
    # A row is the run itself: the same config simulated here gives the same numbers.
    run = study_runs(result.study)[3]
    config = run_config(result.study.base, run.settings)
    direct = simulate(config.scenario, params=robot_params(config),
                      controller=config.controller, simulator_config=config.simulator)
    metrics = circle_metrics(direct, window=result.study.window)
    assert float(rows[4][4]) == metrics.rms_error and float(rows[4][5]) == metrics.max_error
    names = {p.name for p in out.iterdir()}
    assert {"results.csv", "summary.md", "runs.jsonl", "study.json",
            "small_grid_heatmap_rms_error.png", "small_grid_heatmap_peak_tau_P.png"} <= names
    assert "Runs by status: ok 4." in (out / "summary.md").read_text()


def test_local_cluster_listens_on_localhost_only(grid_two_workers):
    addresses = grid_two_workers[2]
    assert addresses, "the scheduler, workers and dashboard listen somewhere"
    assert addresses <= {"127.0.0.1"}, addresses


def test_one_worker_gives_the_same_table(grid_two_workers, tmp_path):
    _, two, _ = grid_two_workers
    outcome = run_study(load_study(text=GRID), tmp_path, workers=1)
    assert outcome.workers == 1
    sweep(load_study(text=GRID), out=tmp_path, resume=True, plots=False)
    assert table(tmp_path) == table(two)


@pytest.fixture(scope="module")
def scheduler():
    """An existing two-worker cluster, reached by address (the --scheduler path)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address="127.0.0.1:0", memory_limit=0) as cluster:
        yield cluster.scheduler_address


def test_small_monte_carlo_records_failing_runs(scheduler, tmp_path):
    study = load_study(text=MONTE_CARLO)
    result = sweep(study, out=tmp_path, scheduler=scheduler)
    runs = study_runs(study)
    violating = [r.index for r in runs if r.inputs["scenario.initial.gamma_dot"][0] != 0]
    assert 0 < len(violating) < len(runs)
    rows = {row["index"]: row for row in result.outcome.rows}
    for run in runs:
        row = rows[run.index]
        if run.index in violating:
            assert row["status"] == "error" and "ValueError" in row["reason"]
            assert math.isnan(row["metrics"]["rms_error"])
        else:
            assert row["status"] == "ok" and 0 < row["metrics"]["rms_error"] < 0.5
    summary = (tmp_path / "summary.md").read_text()
    assert f"## Failures ({len(violating)})" in summary
    names = {p.name for p in tmp_path.iterdir()}
    assert {"small_mc_histogram_rms_error.png", "small_mc_scatter_rms_error.png"} <= names


def test_resume_after_an_interrupted_study(scheduler, grid_two_workers, tmp_path):
    study = load_study(text=GRID)

    def interrupt(done, total, failed):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(study, tmp_path, scheduler=scheduler, progress=interrupt)
    assert sorted(read_journal(tmp_path)) != [0, 1, 2, 3]
    assert len(read_journal(tmp_path)) == 2
    with pytest.raises(ValueError, match="--resume"):
        run_study(study, tmp_path, scheduler=scheduler)
    with open(tmp_path / JOURNAL, "a") as journal:  # a line torn by a crash
        journal.write('{"index": 3, "sta')
    result = sweep(study, out=tmp_path, scheduler=scheduler, resume=True, plots=False)
    assert (result.outcome.skipped, result.outcome.executed) == (2, 2)
    assert table(tmp_path) == table(grid_two_workers[1])
    with pytest.raises(ValueError, match="another study"):
        run_study(load_study(text=GRID.replace("seed: 11", "seed: 12")), tmp_path,
                  scheduler=scheduler, resume=True)


@pytest.mark.slow
def test_a_killed_worker_is_retried(scheduler, grid_two_workers, tmp_path):
    killed = []

    def kill_a_worker(done, total, failed):
        if done == 1 and not killed:
            with distributed.Client(scheduler, set_as_default=False) as client:
                pids = client.run(os.getpid)
            pid = sorted(pids.values())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    outcome = run_study(load_study(text=GRID), tmp_path, scheduler=scheduler,
                        progress=kill_a_worker)
    assert killed and all(row["status"] == "ok" for row in outcome.rows)
    sweep(load_study(text=GRID), out=tmp_path, resume=True, plots=False)
    assert table(tmp_path) == table(grid_two_workers[1])


@pytest.mark.slow
def test_spherobot_sweep_command(tmp_path):
    import subprocess
    import sys
    study = tmp_path / "one.yaml"
    study.write_text("name: one\nbase: {scenario: {reference: circle, duration: 1}}\n"
                     "grid: {controller.pfl.natural_frequency: [30, 40]}\nmetrics: [rms_error]\n")
    command = [sys.executable, "-m", "spherobot_drake", "sweep", str(study), "--workers", "1",
               "--out", "out"]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    completed = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True,
                               timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert "study one: 2 runs (2 now, 0 from the journal) on 1 workers" in completed.stdout
    assert "ok 2" in completed.stdout
    rows = table(tmp_path / "out")
    assert [r[2] for r in rows[1:]] == ["30", "40"] and all(r[-2] == "ok" for r in rows[1:])
    again = subprocess.run(command + ["--resume"], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0 and "(0 now, 2 from the journal)" in again.stdout
