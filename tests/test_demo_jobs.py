"""``spherobot demo --jobs``: the forked workers give the serial path's files, byte for byte,
and its errors."""

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys

import pytest
from test_cli import DIVERGING, ENV  # a run the monitor stops within a fraction of a second

from spherobot_drake import cli_demo, plotting
from spherobot_drake.cli_output import BadInput, RunFailed
from spherobot_drake.cli_run import run_config_from_args
from spherobot_drake.plotting import FIGURES


def demo(*args, cwd: pathlib.Path):
    return subprocess.run([sys.executable, "-m", "spherobot_drake", "demo", *map(str, args)],
                          cwd=cwd, env=ENV, capture_output=True, text=True, timeout=120)


def test_serial_and_parallel_demo_write_the_same_files(tmp_path):
    runs = {jobs: demo("--out", f"jobs{jobs}", "--duration-scale", "0.1", "--jobs", jobs,
                       cwd=tmp_path) for jobs in (1, 2)}
    for completed in runs.values():
        assert completed.returncode == 0, completed.stderr
    assert runs[1].stdout.replace("jobs1", "OUT") == runs[2].stdout.replace("jobs2", "OUT")
    files = {jobs: {p.name: p.read_bytes() for p in (tmp_path / f"jobs{jobs}").iterdir()}
             for jobs in (1, 2)}
    expected = {f"{scenario}_{stem}.png" for scenario in cli_demo.DEMO_SCENARIOS
                for stem in FIGURES} | {"summary.md", "closed_loop.dot"}
    assert expected <= set(files[1])
    assert set(files[1]) == set(files[2])
    different = [name for name in files[1] if files[1][name] != files[2][name]]
    assert different == []
    assert b"position error RMS" in files[2]["summary.md"]


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_run_is_the_same_one_line_error_serial_or_parallel(tmp_path, jobs):
    config = tmp_path / "diverging.yaml"
    config.write_text(DIVERGING)
    completed = demo("--out", "out", "--config", config, "--jobs", jobs, cwd=tmp_path)
    assert completed.returncode == 1, completed.stderr
    assert "Traceback" not in completed.stderr, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    # the direction run is the first scenario: its error, whichever run ends first
    assert lines[0].startswith("spherobot demo: failed: direction: "), lines[0]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def _dies_in_a_worker(function):
    """``function``, except that it kills the process it runs in (as a crash in native code
    would end it) when that is a forked worker, not this test's process."""
    parent = os.getpid()

    def wrapped(*args, **kwargs):
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return function(*args, **kwargs)
    return wrapped


@pytest.fixture(scope="module")
def short_configs():
    args = argparse.Namespace(config=None, robot=None)
    configs = {name: run_config_from_args(args, scenario=name)
               for name in cli_demo.DEMO_SCENARIOS}
    for config in configs.values():
        config.scenario.duration = 0.2
    return configs


@pytest.mark.parametrize("worker", ["run", "figure"])
def test_a_worker_that_dies_is_reported_as_such(tmp_path, monkeypatch, short_configs, worker):
    # the forked workers inherit the patched functions: the circle's run worker, or the figure
    # worker (this process draws figures too: its own calls pass)
    name = "run_scenario" if worker == "run" else "save_figures"
    module = cli_demo if worker == "run" else plotting
    monkeypatch.setattr(module, name, _dies_in_a_worker(getattr(module, name)))
    with pytest.raises(RunFailed, match="a demo worker process died .*--jobs 1"):
        cli_demo.run_demo(short_configs, tmp_path, jobs=2)


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_figure_is_the_serial_paths_first_error(tmp_path, monkeypatch, short_configs,
                                                         jobs):
    # both scenarios' torque figures fail, in whichever process draws them: the error raised
    # is the direction's, the first the serial path meets
    real = plotting.save_figures

    def failing(result, directory, *, prefix="", stems=None, **options):
        if "torques" in (stems or plotting.FIGURES):
            raise ValueError(f"cannot draw {prefix}torques")
        return real(result, directory, prefix=prefix, stems=stems, **options)
    monkeypatch.setattr(plotting, "save_figures", failing)
    with pytest.raises(ValueError, match="^cannot draw direction_torques$"):
        cli_demo.run_demo(short_configs, tmp_path, jobs=jobs)


_COUNT_THREADS_AT_FORKS = """
import argparse, json, os, pathlib, sys
from spherobot_drake import cli_demo
from spherobot_drake.cli_run import run_config_from_args
configs = {name: run_config_from_args(argparse.Namespace(config=None, robot=None), scenario=name)
           for name in cli_demo.DEMO_SCENARIOS}
for config in configs.values():
    config.scenario.duration = 0.2
counts = []
def count_threads():
    with open(f"/proc/{os.getpid()}/status") as status:
        counts.append(int(status.read().split("Threads:")[1].split()[0]))
os.register_at_fork(after_in_parent=count_threads)
results, _ = cli_demo.run_demo(configs, pathlib.Path(sys.argv[1]), jobs=2)
print(json.dumps({"results": sorted(results), "counts": counts}))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc: Linux only")
def test_parallel_demo_forks_only_single_threaded(tmp_path):
    # Python 3.12+ warns when a multi-threaded process forks. It counts the threads as the
    # kernel does, in the parent just after the fork (OpenBLAS stops its thread in the fork
    # itself): so here, at every fork of the demo, in a fresh process (pytest-xdist's worker
    # has a thread of its own)
    completed = subprocess.run([sys.executable, "-c", _COUNT_THREADS_AT_FORKS, str(tmp_path)],
                               env=ENV, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    report = json.loads(completed.stdout.splitlines()[-1])
    assert report["results"] == sorted(cli_demo.DEMO_SCENARIOS)
    counts = report["counts"]
    assert len(counts) >= 2  # the circle's run worker and a figure worker
    assert set(counts) == {1}, counts
    figures = {f"{name}_{stem}.png" for name in cli_demo.DEMO_SCENARIOS for stem in FIGURES}
    assert figures <= {path.name for path in tmp_path.iterdir()}


def test_jobs_zero_is_one_per_cpu_at_most_max_jobs_and_negative_is_bad_input():
    assert 1 <= cli_demo.demo_jobs(0) <= min(cli_demo.MAX_JOBS, os.cpu_count())
    assert cli_demo.demo_jobs(3) == 3
    with pytest.raises(BadInput, match="--jobs = -1 is invalid"):
        cli_demo.demo_jobs(-1)


@pytest.mark.parametrize("platform", ["darwin", "win32"])
def test_jobs_are_one_off_linux(monkeypatch, platform):
    monkeypatch.setattr(sys, "platform", platform)
    assert cli_demo.demo_jobs(0) == 1
    assert cli_demo.demo_jobs(3) == 1


@pytest.mark.parametrize(("command", "frozen"), [("demo", True), ("robots", False)])
def test_program_freezes_the_heap_before_exiting_after_demo_only(monkeypatch, command, frozen):
    import gc

    from spherobot_drake import cli
    monkeypatch.setattr(cli, "main", lambda argv: 3)
    assert gc.get_freeze_count() == 0
    try:
        with pytest.raises(SystemExit) as exit_:
            cli.program([command, "--out", "x"])
        assert exit_.value.code == 3
        assert (gc.get_freeze_count() > 0) == frozen
    finally:
        gc.unfreeze()
