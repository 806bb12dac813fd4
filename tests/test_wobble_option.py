"""The benchmark scripts' ``--wobble-damping C`` (benchmarks/wobble_option.py) reaches the
controller of every run they simulate, and C = 0 (the default) patches nothing."""

from __future__ import annotations

import sys

import pytest
from benchmark_modules import load_benchmark

import spherobot_drake
from spherobot_drake import closed_loop, simulation
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig


class _Stop(Exception):
    """Raised by the spy ``simulate`` once it has seen the first run's controller."""


def test_the_option_sets_every_controller_and_restores_the_defaults_after():
    option = load_benchmark("wobble_option")
    for_robot, with_mode = ControllerConfig.__dict__["for_robot"], simulation.controller_with_mode
    with option.wobble_damping(1.0):
        assert ControllerConfig.for_robot(RobotParams()).task_space.wobble_damping == 1.0
        assert ControllerConfig.for_run().task_space.wobble_damping == 0.0  # not for_robot
        resolved = simulation.controller_with_mode(ControllerConfig(), "trajectory")
        assert resolved.task_space.wobble_damping == 1.0
        assert resolved.task_space.mode == "trajectory"       # the mode still resolved
    with option.wobble_damping(0.0):                           # off: nothing patched
        assert simulation.controller_with_mode is with_mode
        assert ControllerConfig.__dict__["for_robot"] is for_robot
    assert ControllerConfig.__dict__["for_robot"] is for_robot
    assert simulation.controller_with_mode is with_mode
    assert ControllerConfig.for_robot(RobotParams()).task_space.wobble_damping == 0.0


@pytest.mark.parametrize("script, argv", [
    ("random_drives", ["--seeds", "1", "--duration", "6"]),
    ("robot_family", ["--family", "1", "--no-presets", "--quick"]),
    ("keyhole", ["--quick"]),
    ("latency_study", ["--quick", "--robots", "small"]),
    ("accuracy_audit", ["--quick"]),
    ("check_targets", []),
    ("speed_table", ["--only", "presets"]),
])
@pytest.mark.parametrize("gain", [0.0, 1.0])
def test_each_scripts_flag_reaches_the_first_runs_controller(script, argv, gain, monkeypatch):
    module = load_benchmark(script)
    seen = []

    def spy(scenario, *, params=None, controller=None, **options):
        if controller is None:
            controller = ControllerConfig.for_run(params)
        seen.append(simulation.controller_with_mode(controller, "trajectory"))
        raise _Stop

    monkeypatch.setattr(module, "simulate", spy, raising=False)
    monkeypatch.setattr(simulation, "simulate", spy)      # accuracy_audit imports it per call
    monkeypatch.setattr(spherobot_drake, "simulate", spy)  # check_targets calls it there
    monkeypatch.setattr(module, "damping_table", lambda: None, raising=False)  # keyhole: no sim
    monkeypatch.setattr(sys, "argv", [script, *argv, "--wobble-damping", str(gain)])
    with pytest.raises(_Stop):
        module.main(*([] if script in ("robot_family", "latency_study") else [None]))
    assert [c.task_space.wobble_damping for c in seen] == [gain]
    assert simulation.controller_with_mode is closed_loop.controller_with_mode  # restored


@pytest.mark.parametrize("robot_given", [False, True])
def test_the_real_simulate_builds_its_loop_with_the_option(robot_given, monkeypatch):
    """Through ``simulate`` itself, to the loop it builds: without a robot (the defaults,
    ``ControllerConfig()``) and with one (``for_robot``)."""
    option = load_benchmark("wobble_option")
    built = []

    def spy(params, *, controller, **options):
        built.append(controller)
        raise _Stop

    monkeypatch.setattr(closed_loop, "build_closed_loop", spy)
    robot = {"params": RobotParams.preset("desk_toy")} if robot_given else {}
    for gain in (1.0, 0.0):
        with option.wobble_damping(gain), pytest.raises(_Stop):
            simulation.simulate("circle", duration=1.0, **robot)
    assert [c.task_space.wobble_damping for c in built] == [1.0, 0.0]
    assert built[0].task_space.mode == "trajectory"
