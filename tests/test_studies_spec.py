"""Study files without a cluster: validation naming the key, grid and Monte Carlo expansion,
seeds, distributions, the random robot family, the metric registry and the reports."""

import math

import numpy as np
import pytest

from spherobot_drake.config import robot_params
from spherobot_drake.metrics import circle_metrics, direction_metrics, keyhole_passes
from spherobot_drake.params import RobotParams
from spherobot_drake.simulation import simulate
from spherobot_drake.studies import METRICS, Metric, load_study, seed_for_run, study_runs
from spherobot_drake.studies.execute import execute_run
from spherobot_drake.studies.families import random_robot
from spherobot_drake.studies.metric_registry import measure
from spherobot_drake.studies.report import results_table, summary_markdown
from spherobot_drake.studies.runner import StudyProgress
from spherobot_drake.studies.spec import Draw, run_config
from spherobot_drake.studies.sweep import STUDY_NAMES, named_study_path

GRID = """
name: g
seed: 7
base: {scenario: {reference: circle, duration: 3}}
grid:
  controller.pfl.natural_frequency: [20, 50]
  controller.task_space.natural_frequency: [1.0, 2.0, 3.0]
metrics: [rms_error, max_error]
"""


@pytest.mark.parametrize("text, needles", [
    ("grid: {controller.pfl.natural_freq: [1]}", ["grid.controller.pfl.natural_freq",
                                                  "'natural_freq'", "natural_frequency"]),
    ("grid: {robot.pendulum_offset: [0.3]}", ["grid.robot.pendulum_offset", "0.3",
                                              "pendulum_offset"]),
    ("grid: {controller.stage2: [pfl, fancy]}", ["grid.controller.stage2", "fancy", "servo"]),
    ("grid: {controller.pfl.natural_frequency: [fast]}", ["natural_frequency", "'fast'",
                                                           "number"]),
    ("grid: {controller.pfl.natural_frequency: []}", ["grid.controller.pfl.natural_frequency",
                                                       "non-empty"]),
    ("grid: {scenario.duration: [1]}\nmetrics: [rms, max_error]", ["unknown metric 'rms'",
                                                                  "rms_error"]),
    ("grid: {scenario.duration: [1]}\nwindow: [5, 1]", ["window", "start < end"]),
    ("grid: {scenario.duration: [1]}\ntime_limit: 0", ["time_limit", "> 0"]),
    ("grid: {scenario.duration: [1]}\nsed: 3", ["unknown key 'sed'", "seed"]),
    ("base: {robot: {radius: -1}}\ngrid: {scenario.duration: [1]}", ["base", "radius"]),
    ("base: {robot: {radus: 1}}\ngrid: {scenario.duration: [1]}", ["base", "robot.radus"]),
    ("seed: 1", ["exactly one of grid or monte_carlo"]),
    ("grid: {scenario.duration: [1]}\nmonte_carlo: {count: 1}", ["exactly one"]),
    ("monte_carlo: {count: 0, draws: {scenario.duration: {uniform: [1, 2]}}}",
     ["monte_carlo.count", ">= 1"]),
    ("monte_carlo: {count: 2, draws: {scenario.duration: {gauss: [1, 2]}}}",
     ["monte_carlo.draws.scenario.duration", "uniform, normal, log_normal, choice"]),
    ("monte_carlo: {count: 2, draws: {scenario.duration: {uniform: [2, 1]}}}",
     ["monte_carlo.draws.scenario.duration.uniform", "low < high"]),
    ("monte_carlo: {count: 2, draws: {scenario.duration: {normal: [1, -1]}}}",
     ["scenario.duration.normal", "std > 0"]),
    ("monte_carlo: {count: 2, draws: {controller.stage2: {uniform: [1, 2]}}}",
     ["controller.stage2", "use choice"]),
    ("monte_carlo: {count: 2, draws: {sensor.delay: {choice: [0.0, 0.003]}}}",
     ["sensor.delay.choice", "0.003", "whole number of sample periods"]),
    ("monte_carlo: {count: 2, draws: {robot.radus: {uniform: [1, 2]}}}",
     ["monte_carlo.draws.robot.radus", "unknown key 'radus'"]),
    ("monte_carlo: {count: 2, family: robots}", ["monte_carlo.family", "random_robots"]),
    ("monte_carlo: {count: 2, family: random_robots, draws: {family.radius: {uniform: [1, 2]}}}",
     ["monte_carlo.draws.family", "unknown key 'family'"]),
])
def test_bad_study_is_an_error_naming_the_key(text, needles):
    with pytest.raises(ValueError) as error:
        load_study(text=text)
    message = str(error.value)
    for needle in needles:
        assert needle in message, message
    assert "\n" not in message


def test_grid_runs_every_combination_first_key_slowest_with_seeds_from_the_index():
    study = load_study(text=GRID)
    runs = study_runs(study)
    assert [r.index for r in runs] == list(range(6))
    assert [tuple(r.inputs.values()) for r in runs] == [
        (20, 1.0), (20, 2.0), (20, 3.0), (50, 1.0), (50, 2.0), (50, 3.0)]
    assert [r.seed for r in runs] == [seed_for_run(7, i) for i in range(6)]
    assert len({r.seed for r in runs}) == 6
    config = run_config(study.base, runs[4].settings)
    assert config.controller.pfl.natural_frequency == 50.0
    assert config.controller.task_space.natural_frequency == 2.0
    assert config.scenario.duration == 3.0
    assert config.monitor.max_wall_time == study.time_limit == 600.0
    assert study.window == (1.0, 3.0)  # the last two thirds of the run
    repeated = load_study(text=GRID + "repeats: 3\n")
    assert [tuple(r.inputs.values()) for r in study_runs(repeated)][:4] == [
        (20, 1.0)] * 3 + [(20, 2.0)]


def test_monte_carlo_draws_depend_on_the_study_seed_and_index_only():
    text = """
seed: {seed}
base: {{scenario: {{reference: circle, duration: 3}}, sensor: {{sample_period: 0.01}}}}
monte_carlo:
  count: {count}
  draws:
    robot.pendulum_mass: {{uniform: [-0.2, 0.2], relative: true}}
    controller.model_scale: {{log_normal: [0.0, 0.1]}}
    sensor.delay: {{choice: [0.0, 0.01, 0.02]}}
"""
    few = study_runs(load_study(text=text.format(seed=3, count=4)))
    many = study_runs(load_study(text=text.format(seed=3, count=9)))
    other = study_runs(load_study(text=text.format(seed=4, count=4)))
    assert [r.inputs for r in few] == [r.inputs for r in many[:4]]
    assert [r.inputs for r in few] != [r.inputs for r in other]
    study = load_study(text=text.format(seed=3, count=9))
    for run in many:
        assert 1.6 <= run.inputs["robot.pendulum_mass"] <= 2.4
        assert run.inputs["sensor.delay"] in (0.0, 0.01, 0.02)
        config = run_config(study.base, run.settings)
        assert config.robot.pendulum_mass == run.inputs["robot.pendulum_mass"]
        assert config.controller.model_scale == run.inputs["controller.model_scale"]
        assert config.sensor.seed == run.seed  # the sensor noise follows the run's seed


def test_distributions_have_their_moments():
    rng = np.random.default_rng(0)
    n = 20000
    uniform = np.array([Draw("uniform", (-0.2, 0.2), True).sample(rng, 2.0) for _ in range(n)])
    assert uniform.min() >= 1.6 and uniform.max() <= 2.4
    assert abs(uniform.mean() - 2.0) < 4 * 0.4 * 2.0 / math.sqrt(12 * n)
    normal = np.array([Draw("normal", (0.5, 0.1)).sample(rng, 9.0) for _ in range(n)])
    assert abs(normal.mean() - 0.5) < 4 * 0.1 / math.sqrt(n)
    assert abs(normal.std() - 0.1) < 0.003
    log_normal = np.array([Draw("log_normal", (0.0, 0.2), True).sample(rng, 3.0)
                           for _ in range(n)])
    assert abs(np.log(log_normal / 3.0).mean()) < 4 * 0.2 / math.sqrt(n)
    assert abs(np.log(log_normal / 3.0).std() - 0.2) < 0.005
    choices = [Draw("choice", ("a", "b")).sample(rng, None) for _ in range(n)]
    assert abs(choices.count("a") / n - 0.5) < 0.02


def test_random_robot_family_is_inside_the_issue_13_ranges_and_realisable():
    rng = np.random.default_rng(5)
    for _ in range(200):
        recorded, settings = random_robot(rng)
        radius, offset = settings["robot.radius"], settings["robot.pendulum_offset"]
        total = sum(settings[f"robot.{p}_mass"] for p in ("shell", "spar", "pendulum"))
        assert 0.05 <= radius <= 0.5
        assert 0.2 <= settings["robot.pendulum_mass"] / total <= 0.7
        assert 0.3 <= offset / radius <= 0.8
        assert total == pytest.approx(recorded["family.total_mass"], rel=1e-12)
        holding = settings["robot.pendulum_mass"] * 9.81 * offset * math.sin(0.5)
        assert settings["robot.spar_torque_limit"] == pytest.approx(2 * holding)
        RobotParams(**{k.removeprefix("robot."): tuple(v) if isinstance(v, list) else v
                       for k, v in settings.items() if k.startswith("robot.")})
    study = load_study(text="monte_carlo: {count: 3, family: random_robots}")
    runs = study_runs(study)
    assert list(runs[0].inputs) == list(study.input_keys)
    params = robot_params(run_config(study.base, runs[2].settings))
    assert params.radius == runs[2].inputs["family.radius"]


def test_shipped_studies_load():
    assert set(STUDY_NAMES) >= {"robustness", "gains", "robot_design", "random_robots"}
    sizes = {name: len(study_runs(load_study(named_study_path(name)))) for name in STUDY_NAMES}
    assert sizes["robustness"] == 200 and sizes["gains"] == 25
    assert sizes["robot_design"] == 20 and sizes["random_robots"] == 50
    robustness = load_study(named_study_path("robustness"))
    scales = [r.inputs["controller.model_scale"] for r in study_runs(robustness)]
    assert 0.8 <= min(scales) < 0.82 and 1.18 < max(scales) <= 1.2


@pytest.fixture(scope="module")
def short_circle():
    return simulate("circle", duration=4.0)


def test_metrics_are_the_library_metrics(short_circle):
    window = (1.0, 4.0)
    values = measure(tuple(METRICS), short_circle, window, "circle")
    expected = circle_metrics(short_circle, window=window)
    assert values["rms_error"] == expected.rms_error
    assert values["max_error"] == expected.max_error
    assert values["max_abs_alpha_p"] == expected.max_abs_alpha_p
    assert values["peak_tau_P"] == float(np.max(np.abs(short_circle.torque[:, 1])))
    assert values["time_at_tilt_limit"] == short_circle.saturation["tilt"]
    assert math.isnan(values["ripple"])  # not a velocity command
    assert values["simulated_time"] == pytest.approx(4.0)
    assert values["verdict"] == short_circle.verdict.verdict == "feasible"
    assert values["keyhole_passes"] == 0.0 and values["tumbled"] == 0.0
    lock = simulate("gimbal_lock", duration=6.0)
    passes = measure(("keyhole_passes",), lock, (0.0, 6.0), "velocity")["keyhole_passes"]
    assert passes == keyhole_passes(lock).count == len(lock.keyhole_pass_times) >= 1
    assert values["limiting_factor"] == short_circle.verdict.limiting_factor
    direction = simulate("direction", duration=3.0)
    ripple = measure(("ripple",), direction, (1.0, 3.0), "velocity")["ripple"]
    assert ripple == direction_metrics(direction, steady_from=1.0).steady_max_error
    assert 1e-4 < ripple < 0.2


def test_a_new_metric_is_one_line(monkeypatch):
    monkeypatch.setitem(METRICS, "final_x", Metric("m", "x at the end",
                                                   lambda m: float(m.result.position[-1, 0])))
    study = load_study(text=GRID.replace("[rms_error, max_error]", "[final_x, status]"))
    assert study.metrics == ("final_x",)


def test_execute_run_records_errors_timeouts_and_invalid_configs():
    study = load_study(text="""
base:
  scenario: {reference: circle, duration: 3, initial: {gamma: [0, 0, 0, 0, 0, 0, 0]}}
grid:
  scenario.initial.gamma_dot: [[0, 0, 0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0, 0, 0]]
metrics: [rms_error]
time_limit: 30
""")
    good, bad = study_runs(study)
    base = study.base_yaml
    row = execute_run(base, good.settings, study.metrics, study.window)
    assert row["status"] == "ok" and 0 < row["metrics"]["rms_error"] < 0.2
    row = execute_run(base, bad.settings, study.metrics, study.window)
    assert row["status"] == "error" and "ValueError" in row["reason"]
    assert "rolling" in row["reason"] or "constraint" in row["reason"]
    assert math.isnan(row["metrics"]["rms_error"])
    assert good.settings["monitor.max_wall_time"] == 30.0
    row = execute_run(base, {**good.settings, "monitor.max_wall_time": 0.001}, study.metrics,
                      study.window)
    assert row["status"] == "timeout" and "wall-clock limit" in row["reason"]
    row = execute_run(base, {"robot.radius": -1.0}, study.metrics, study.window)
    assert row["status"] == "invalid" and "radius" in row["reason"]


def _row(index, status, rms, reason=""):
    return {"index": index, "seed": seed_for_run(0, index), "inputs": {"scenario.duration": 1.0},
            "status": status, "reason": reason, "wall_time": 0.5,
            "metrics": {"rms_error": rms}}


def test_results_table_is_in_index_order_and_summary_gives_quantiles_and_failures():
    study = load_study(text="grid: {scenario.duration: [1.0]}\nmetrics: [rms_error]")
    rows = [_row(2, "ok", 0.3), _row(0, "ok", 0.1), _row(3, "error", math.nan, "boom at t=1"),
            _row(1, "ok", 0.2)]
    table = results_table(study, rows)
    assert table[0] == ["index", "seed", "scenario.duration", "rms_error [m]", "status",
                        "reason", "wall_time [s]"]
    assert [r[0] for r in table[1:]] == ["0", "1", "2", "3"]
    assert table[2][3] == "0.2" and table[4][3] == "nan" and table[4][5] == "boom at t=1"
    summary = summary_markdown(study, rows)
    assert "Runs by status: error 1, ok 3." in summary
    # quantiles 0, 5, 50, 95, 100 % of (0.1, 0.2, 0.3)
    assert "| rms_error [m] | 0.1 | 0.11 | 0.2 | 0.29 | 0.3 |" in summary
    assert "- run 3 (scenario.duration = 1): boom at t=1" in summary
    study.metrics = ("rms_error", "verdict")
    for row, verdict in zip(rows, ("feasible", "infeasible", "feasible", "")):
        row["metrics"]["verdict"] = verdict
    summary = summary_markdown(study, rows)
    assert "verdict (all runs): (none) 1, feasible 2, infeasible 1." in summary
    assert "| verdict |" not in summary


def test_progress_bar_draws_done_total_and_failures():
    import io
    stream = io.StringIO()
    times = iter([0.0, 10.0])
    bar = StudyProgress("study x", stream=stream, enabled=True, clock=lambda: next(times))
    bar(5, 20, 1)
    bar.close()
    text = stream.getvalue()
    assert "5/20 runs, 1 failed, 10 s, ~30 s left" in text and text.endswith("\n")


def _spherobot(*args, cwd, env=None):
    import os
    import subprocess
    import sys
    return subprocess.run([sys.executable, "-m", "spherobot_drake", *map(str, args)], cwd=cwd,
                          env={**os.environ, "MPLBACKEND": "Agg", **(env or {})},
                          capture_output=True, text=True, timeout=120)


def test_sweep_without_dask_says_how_to_install_it_and_exits_2(tmp_path):
    import os
    fake = tmp_path / "no_dask" / "distributed"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('no distributed here')\n")
    path = os.pathsep.join([str(fake.parent), os.environ.get("PYTHONPATH", "")])
    completed = _spherobot("sweep", "gains", cwd=tmp_path, env={"PYTHONPATH": path})
    assert completed.returncode == 2, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'spherobot_drake[studies]'" in lines[0], lines
    assert not (tmp_path / "spherobot_output").exists()


def test_sweep_rejects_a_bad_study_naming_the_key(tmp_path):
    study = tmp_path / "bad.yaml"
    study.write_text("grid: {controller.pfl.natural_frequncy: [20]}\n")
    completed = _spherobot("sweep", study, cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and "grid.controller.pfl.natural_frequncy" in lines[0], lines
    completed = _spherobot("sweep", "robustnes", cwd=tmp_path)
    assert completed.returncode == 2 and "robustness" in completed.stderr


def test_benchmark_script_runs_its_study_serially():
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "studies.py"
    spec = importlib.util.spec_from_file_location("benchmark_studies", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert len(study_runs(module.study(3))) == 3
    assert module.study(3).base.scenario.duration == 20.0
    assert 0.0 < module.serial(1) < 60.0
