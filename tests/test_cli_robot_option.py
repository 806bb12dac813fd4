"""``--robot NAME|FILE.yaml`` on every command, how it combines with ``--config``, and
``predict_state`` (config key and ``--predict-state``): in process, parse and short runs."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import types

import pytest

from spherobot_drake import cli
from spherobot_drake.config import load_run_config, simulate_options
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.sensors import SensorConfig

#: Minimal arguments each command needs besides --robot (what a short run or parse needs).
COMMAND_ARGS = {
    "simulate": ["circle", "--print-config"],
    "check": ["circle"],
    "robots": [],
    "demo": ["--duration-scale", "0.01"],
    "diagram": [],
    "analyze": [],
    "animate": ["circle", "--html", "x.html"],
    "export-model": ["--out", "x.sdf"],
    "sweep": ["gains"],
}
SENSOR = "sensor: {sample_period: 0.01, delay: 0.01}\n"


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return dict(action.choices)


def run(argv, capsys) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def printed_config(capsys, *argv):
    code, out, err = run(["simulate", "circle", "--print-config", *argv], capsys)
    assert code == 0, err
    return load_run_config(text=out)


def test_every_command_takes_robot_and_the_table_covers_them_all():
    commands = subcommands()
    assert set(commands) == set(COMMAND_ARGS)
    for name, parser in commands.items():
        options = {o for a in parser._actions for o in a.option_strings}
        assert "--robot" in options, name
        if name not in ("robots", "sweep"):  # robots lists presets; a study is sweep's config
            assert "--config" in options, name


@pytest.mark.parametrize("command", sorted(COMMAND_ARGS))
def test_an_unknown_preset_is_bad_input_naming_the_presets(command, capsys, tmp_path,
                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run([command, *COMMAND_ARGS[command], "--robot", "nosuch"], capsys)
    assert code == 2, (out, err)
    assert err.count("\n") == 1, err
    assert "--robot 'nosuch': not a preset (" + ", ".join(PRESET_NAMES) + ")" in err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("text, needles", [
    ("radius: -1.0\n", ("bad.yaml", "RobotParams.radius = -1.0", "> 0")),
    ("radiu: 0.3\n", ("bad.yaml", "unknown key 'radiu'", "allowed keys: radius")),
    ("radius: [0.3\n", ("bad.yaml", "malformed YAML", "line")),
    ("radius: big\n", ("bad.yaml", "radius = 'big'", "expected a number")),
    ("name: x\nparameters:\n  radius: {value: 0.3}\n",
     ("bad.yaml", "parameters.radius.source is missing")),
])
@pytest.mark.parametrize("command", ["simulate", "diagram", "sweep"])
def test_a_malformed_robot_file_names_the_field(command, text, needles, capsys, tmp_path,
                                                monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.yaml").write_text(text)
    code, _, err = run([command, *COMMAND_ARGS[command], "--robot", "bad.yaml"], capsys)
    assert code == 2 and err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, err


def test_robot_and_config_precedence_and_gains(capsys, tmp_path):
    (tmp_path / "sensor.yaml").write_text(SENSOR)
    (tmp_path / "robot_only.yaml").write_text("robot: {pendulum_mass: 2.5}\n")
    (tmp_path / "gains.yaml").write_text("robot: {radius: 0.25}\n"
                                         "controller: {pfl: {natural_frequency: 30}}\n")
    rtg = RobotParams.preset("rt_g")
    # No robot, no gains, no sensor: the defaults.
    assert printed_config(capsys).controller == ControllerConfig()
    # --robot: the robot's gains (for_robot), the robot replacing the default.
    config = printed_config(capsys, "--robot", "rt_g")
    assert config.robot.radius == 0.4
    assert config.controller == ControllerConfig.for_robot(rtg)
    assert config.controller.pfl.natural_frequency == pytest.approx(8.2514514, rel=1e-6)
    # A robot section in the file without a controller section: derived just the same.
    config = printed_config(capsys, "--config", tmp_path / "robot_only.yaml")
    assert config.robot.pendulum_mass == 2.5
    assert config.controller == ControllerConfig.for_robot(
        RobotParams(pendulum_mass=2.5))
    # Only a sensor: the latency rule, with the predictor (the delay is > 0).
    config = printed_config(capsys, "--config", tmp_path / "sensor.yaml")
    assert config.controller == ControllerConfig.for_latency(0.01, 0.01, predicted=True)
    assert config.controller.pfl.natural_frequency == pytest.approx(48.586827, rel=1e-6)
    # Sensor and --robot: the robot's rule with the latency.
    config = printed_config(capsys, "--config", tmp_path / "sensor.yaml", "--robot", "rt_g")
    assert config.controller == ControllerConfig.for_robot(rtg, sample_period=0.01,
                                                           delay=0.01, predicted=True)
    # A controller section is used as written; --robot still replaces the file's robot.
    config = printed_config(capsys, "--config", tmp_path / "gains.yaml", "--robot", "rt_g")
    assert config.robot.radius == 0.4 and config.controller.pfl.natural_frequency == 30.0
    assert config.controller.task_space == ControllerConfig().task_space


def test_predict_state_flag_and_config_key(capsys, tmp_path):
    (tmp_path / "sensor.yaml").write_text(SENSOR)
    off = printed_config(capsys, "--config", tmp_path / "sensor.yaml", "--no-predict-state")
    assert off.predict_state is False
    # Without the predictor the latency rule sees the whole delay: theta = 15 ms.
    assert off.controller == ControllerConfig.for_latency(0.01, 0.01, predicted=False)
    assert off.controller.pfl.natural_frequency == pytest.approx(16.195609, rel=1e-6)
    assert simulate_options(off)["predict_state"] is False
    (tmp_path / "on.yaml").write_text(SENSOR + "predict_state: true\n")
    on = printed_config(capsys, "--config", tmp_path / "on.yaml")
    assert on.predict_state is True and simulate_options(on)["predict_state"] is True
    assert printed_config(capsys).predict_state is None  # left out: on with a delay
    code, _, err = run(["simulate", "circle", "--predict-state"], capsys)
    assert code == 2 and "--predict-state needs a sensor" in err
    (tmp_path / "bad.yaml").write_text("predict_state: true\n")
    code, _, err = run(["simulate", "--config", tmp_path / "bad.yaml"], capsys)
    assert code == 2 and "predict_state = true needs a sensor" in err
    (tmp_path / "worse.yaml").write_text(SENSOR + "predict_state: maybe\n")
    code, _, err = run(["simulate", "--config", tmp_path / "worse.yaml"], capsys)
    assert code == 2 and "predict_state = 'maybe': expected true or false" in err


def test_fixed_rolling_steps_flag_and_config_key(capsys, tmp_path):
    """``fixed_rolling_steps`` (simulate's opt-in): off by default, on from the config key or
    ``--fixed-rolling-steps``, passed to ``simulate``; with a ``simulator`` section it is an
    error naming the key, from the file and from the flag."""
    assert printed_config(capsys).fixed_rolling_steps is False
    assert simulate_options(load_run_config(text="{}"))["fixed_rolling_steps"] is False
    flagged = printed_config(capsys, "--fixed-rolling-steps")
    assert flagged.fixed_rolling_steps is True
    assert simulate_options(flagged)["fixed_rolling_steps"] is True
    (tmp_path / "on.yaml").write_text("fixed_rolling_steps: true\n")
    assert printed_config(capsys, "--config", tmp_path / "on.yaml").fixed_rolling_steps is True
    (tmp_path / "both.yaml").write_text("fixed_rolling_steps: true\nsimulator:\n"
                                         "  accuracy: 0.001\n")
    code, _, err = run(["simulate", "--config", tmp_path / "both.yaml"], capsys)
    assert code == 2 and "fixed_rolling_steps = true needs the chosen integrator" in err
    (tmp_path / "given.yaml").write_text("simulator:\n  accuracy: 0.001\n")
    code, _, err = run(["simulate", "circle", "--config", tmp_path / "given.yaml",
                        "--fixed-rolling-steps"], capsys)
    assert code == 2 and "--fixed-rolling-steps needs the chosen integrator" in err


def test_diagram_draws_the_configs_robot_sensor_and_predictor(capsys, tmp_path):
    from spherobot_drake.diagram_export import graphviz_text
    (tmp_path / "sensor.yaml").write_text(SENSOR)
    assert run(["diagram", "--out", tmp_path / "plain"], capsys)[0] == 0
    assert (tmp_path / "plain" / "closed_loop.dot").read_text() == graphviz_text()
    assert run(["diagram", "--out", tmp_path / "d", "--robot", "desk_toy", "--config",
                tmp_path / "sensor.yaml"], capsys)[0] == 0
    dot = (tmp_path / "d" / "closed_loop.dot").read_text()
    assert '"sensor"' in dot and '"state_predictor"' in dot
    assert run(["diagram", "--out", tmp_path / "n", "--config", tmp_path / "sensor.yaml",
                "--no-predict-state"], capsys)[0] == 0
    dot = (tmp_path / "n" / "closed_loop.dot").read_text()
    assert '"sensor"' in dot and '"state_predictor"' not in dot


def test_analyze_and_animate_get_the_robot_and_its_gains(monkeypatch, capsys, tmp_path):
    seen = {}
    analysis = types.ModuleType("spherobot_drake.analysis")

    def write_analysis_report(out_dir, *, params, controller, robot_label):
        seen["analyze"] = (params, controller, robot_label)
        (out_dir / "analysis_report.md").write_text("# report\n")
        return "# report\n"

    analysis.write_analysis_report = write_analysis_report
    visualization = types.ModuleType("spherobot_drake.visualization")

    def animate(scenario, *, duration, html, live, config=None):
        seen["animate"] = config
        html.write_text("<html></html>")
        return html

    visualization.animate = animate
    monkeypatch.setitem(sys.modules, "spherobot_drake.analysis", analysis)
    monkeypatch.setitem(sys.modules, "spherobot_drake.visualization", visualization)
    assert run(["analyze", "--out", tmp_path / "a", "--robot", "roboball2"], capsys)[0] == 0
    params, controller, label = seen["analyze"]
    roboball = RobotParams.preset("roboball2")
    assert params == roboball and label == "roboball2"
    assert controller == ControllerConfig.for_robot(roboball)
    assert run(["animate", "circle", "--html", tmp_path / "v.html", "--robot", "rt_g"],
               capsys)[0] == 0
    config = seen["animate"]
    assert config.robot.radius == 0.4
    assert config.controller == ControllerConfig.for_robot(RobotParams.preset("rt_g"))


def test_demo_runs_the_robot_with_its_gains_and_says_so(capsys, tmp_path):
    code, out, err = run(["demo", "--out", tmp_path / "demo", "--robot", "desk_toy",
                          "--duration-scale", "0.02"], capsys)
    assert code == 0, err
    summary = (tmp_path / "demo" / "summary.md").read_text()
    derived = ControllerConfig.for_robot(RobotParams.preset("desk_toy"))
    assert "Robot: desk_toy;" in summary
    assert f"stage 2 wn2 = {derived.pfl.natural_frequency:.4g} rad/s" in summary
    assert "direction 0.4 s, circle 1.2 s" in summary


def test_check_and_export_model_use_the_robot(capsys, tmp_path):
    (tmp_path / "robot_only.yaml").write_text(
        "robot: {spar_torque_limit: 0.1, pendulum_torque_limit: 0.1}\n")
    code, out, _ = run(["check", "circle", "--config", tmp_path / "robot_only.yaml"], capsys)
    assert code == 1 and "robot: the robot of" in out  # derived gains, weak motors
    assert "verdict: infeasible" in out
    code, out, _ = run(["export-model", "--robot", "desk_toy", "--out", tmp_path / "t.sdf"],
                       capsys)
    assert code == 0
    assert "<radius>0.05</radius>" in (tmp_path / "t.sdf").read_text()


def test_robots_with_robot_prints_every_parameter_and_its_source(capsys, tmp_path):
    code, out, _ = run(["robots", "--robot", "rt_g"], capsys)
    assert code == 0
    assert "pendulum_mass = 73.4  [RT-G, arXiv:2511.01288 Table I]" in out
    assert len([line for line in out.splitlines() if " = " in line]) == len(
        dataclasses.fields(RobotParams))
    (tmp_path / "mine.yaml").write_text("radius: 0.3\n")
    code, out, _ = run(["robots", "--robot", tmp_path / "mine.yaml"], capsys)
    assert code == 0
    assert f"radius = 0.3  [{tmp_path / 'mine.yaml'}]" in out
    assert "shell_mass = 1.5  [default]" in out


def test_sweep_robot_replaces_the_base_robot_and_changes_the_fingerprint(tmp_path):
    from spherobot_drake.studies.command import study_with_robot
    from spherobot_drake.studies.spec import load_study, study_runs
    study_file = tmp_path / "study.yaml"
    study_file.write_text("name: s\nbase: {scenario: {duration: 2}}\n"
                          "grid: {robot.pendulum_mass: [60.0, 70.0]}\n")
    study = load_study(study_file)
    mine = study_with_robot(study, "rt_g", study_file)
    assert mine.base.robot.radius == 0.4 and study.base.robot.radius == 0.2
    assert mine.base.controller == ControllerConfig.for_robot(RobotParams.preset("rt_g"))
    assert mine.fingerprint != study.fingerprint
    assert [r.settings["robot.pendulum_mass"] for r in study_runs(mine)] == [60.0, 70.0]
    kept = tmp_path / "kept.yaml"
    kept.write_text("name: k\nbase: {controller: {model_scale: 1.2}}\n"
                    "grid: {controller.pfl.natural_frequency: [10.0]}\n")
    with_gains = study_with_robot(load_study(kept), "rt_g", kept)
    assert with_gains.base.controller.model_scale == 1.2
    assert with_gains.base.controller.pfl.natural_frequency == 50.0  # as written


def test_simulate_with_a_sensor_and_no_gains_uses_the_rule_the_library_uses():
    # simulate(controller=None) and the CLI derive the gains with one function.
    sensor = SensorConfig(sample_period=0.02, delay=0.02)
    assert ControllerConfig.for_run(None, sensor=sensor, predicted=True) == \
        ControllerConfig.for_latency(0.02, 0.02, predicted=True)
    assert ControllerConfig.for_run(None) == ControllerConfig()
    rtg = RobotParams.preset("rt_g")
    assert ControllerConfig.for_run(rtg, sensor=sensor) == ControllerConfig.for_robot(
        rtg, sample_period=0.02, delay=0.02)
    from spherobot_drake.simulation import simulate
    with pytest.raises(ValueError, match="simulate: predict_state = true needs a sensor"):
        simulate("direction", duration=0.1, predict_state=True)
