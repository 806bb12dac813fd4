"""The closed loop end to end: the paper's two experiments against the issue's targets."""

from __future__ import annotations

import numpy as np
import pytest
from achieved_levels import assert_at_achieved_level, cached_run
from pydrake.trajectories import PiecewisePolynomial
from xdist_groups import SHARED_RUNS

from spherobot_drake import (
    ControllerConfig,
    InitialState,
    RobotParams,
    Scenario,
    ServoConfig,
    ServoController,
    build_closed_loop,
    simulate,
)
from spherobot_drake.closed_loop import make_reference
from spherobot_drake.control.task_space import TaskSpaceConfig

pytestmark = SHARED_RUNS  # cached_run's runs, made once per worker

SPEED = 0.15


@pytest.fixture(scope="module")
def direction():
    return cached_run("direction")      # simulate("direction", duration=20.0)


@pytest.fixture(scope="module")
def circle():
    return cached_run("circle")         # simulate("circle", duration=60.0)


@pytest.mark.slow
def test_direction_control_meets_the_targets(direction):
    result = direction
    assert result.completed, result.message
    t, v = result.t, result.velocity
    at5 = v[np.searchsorted(t, 5.0)]
    assert np.all(np.abs(at5 - SPEED) < 0.05 * SPEED), at5
    late = v[t >= 10.0]
    assert np.max(np.abs(late - SPEED)) < 1e-3, np.max(np.abs(late - SPEED), axis=0)
    np.testing.assert_allclose(result.v_ref[-1], [SPEED, SPEED], rtol=0, atol=0)


@pytest.mark.slow
def test_circle_tracking_meets_the_targets(circle):
    result = circle
    assert result.completed, result.message
    assert result.t[-1] == pytest.approx(60.0)
    error = np.linalg.norm(result.position - result.p_ref, axis=1)
    window = (result.t >= 20.0) & (result.t <= 60.0)
    assert np.sqrt(np.mean(error[window] ** 2)) <= 0.02
    assert np.max(error[window]) <= 0.05
    assert np.max(np.abs(result.alpha[:, 1])) < np.pi / 2 - 0.1
    # The reference is the paper's: radius 2 m, period 20 s, starting at the origin. The
    # samples are resampled from the integrator's steps (log_scheme="resample"): linear
    # interpolation between two points of a circle an angle ω h apart falls inside it by at
    # most a factor cos(ω h / 2) (h <= the largest step), for p_ref and v_ref alike.
    np.testing.assert_allclose(result.p_ref[0], [0.0, 0.0], atol=1e-12)
    omega = 2 * np.pi * 0.05
    chord = 1.0 - np.cos(omega * result.statistics["max_step_size"] / 2)
    centre = np.array([-2.0, 0.0])
    radius = np.linalg.norm(result.p_ref - centre, axis=1)
    assert np.all(radius <= 2.0 * (1 + 1e-12)) and np.all(radius >= 2.0 * (1 - chord - 1e-12))
    speed = np.linalg.norm(result.v_ref, axis=1)
    assert np.all(speed <= 2.0 * omega * (1 + 1e-12))
    assert np.all(speed >= 2.0 * omega * (1 - chord - 1e-12))


@pytest.mark.slow
def test_direction_control_at_its_achieved_level(direction):
    """Within 1.5× of what the code achieved (``achieved_levels.json``), not just the targets."""
    assert direction.completed, direction.message
    assert_at_achieved_level("direction", direction)


@pytest.mark.slow
def test_circle_tracking_at_its_achieved_level(circle):
    assert circle.completed, circle.message
    assert_at_achieved_level("circle", circle)


@pytest.mark.slow
def test_demo_summary_is_what_the_runs_give(direction, circle):
    """The committed ``diagrams/figures/summary.md`` (whose table the README shows) is what
    ``spherobot demo`` computes from these runs today."""
    import pathlib

    from spherobot_drake.metrics import circle_metrics, direction_metrics, summary_markdown
    table = summary_markdown(direction_metrics(direction), circle_metrics(circle)).strip()
    summary = (pathlib.Path(__file__).resolve().parents[1] / "diagrams" / "figures"
               / "summary.md").read_text()
    assert table in summary, ("diagrams/figures/summary.md is stale: regenerate with "
                              "`spherobot demo --out diagrams/figures`\n" + table)


def test_result_arrays_have_consistent_shapes_and_units():
    result = simulate("circle", duration=1.0, log_period=0.1)
    n = len(result.t)
    assert n == 11
    shapes = {"state": 13, "gamma": 7, "gamma_dot": 7, "beta": 2, "alpha_desired": 2,
              "torque": 2, "p_ref": 2, "v_ref": 2, "a_ref": 2, "acceleration_desired": 2}
    for name, width in shapes.items():
        assert getattr(result, name).shape == (n, width), name
        assert np.all(np.isfinite(getattr(result, name))), name
    # γ̇'s x, y rates are the rolling velocity of the logged state.
    radius = RobotParams().radius
    np.testing.assert_allclose(result.velocity[:, 0], radius * result.state[:, 9], rtol=1e-15)
    np.testing.assert_allclose(result.velocity[:, 1], -radius * result.state[:, 8], rtol=1e-15)
    assert result.statistics["steps"] > 0


@pytest.mark.parametrize("heading_deg", [0, 45, 90, 135, 180, 225, 270, 315])
def test_velocity_commands_in_eight_directions_move_the_robot_that_way(heading_deg):
    heading = np.deg2rad(heading_deg)
    command = 0.1 * np.array([np.cos(heading), np.sin(heading)])
    result = simulate(Scenario(reference="velocity", velocity=command.tolist(), duration=1.5),
                      log_period=0.05)
    assert result.completed, result.message
    displacement = result.position[-1] - result.position[0]
    direction = displacement / np.linalg.norm(displacement)
    assert direction @ command / 0.1 > np.cos(np.deg2rad(3.0))
    # The robot accelerates toward the command from the very start (no 90° error).
    early = result.velocity[np.searchsorted(result.t, 0.5)]
    assert early @ command > 0.5 * np.linalg.norm(early) * 0.1


def test_waypoints_are_reached_and_the_robot_stops():
    # Scenario(reference="waypoints", waypoints=[[0.3, 0.0], [0.3, 0.3]],
    #          waypoint_tolerance=0.03, duration=8.0), log_period=0.05
    result = cached_run("waypoints")
    assert result.completed, result.message
    np.testing.assert_allclose(result.p_ref[-1], [0.3, 0.3], atol=0)
    assert np.linalg.norm(result.position[-1] - [0.3, 0.3]) < 0.01
    assert np.linalg.norm(result.velocity[-1]) < 0.01


def test_the_servo_block_swaps_in_for_pfl():
    controller = ControllerConfig(stage2="servo", servo=ServoConfig(natural_frequency=30.0))
    result = simulate("direction", duration=4.0, controller=controller, log_period=0.05)
    assert result.completed, result.message
    assert np.all(np.abs(result.velocity[-1] - SPEED) < 0.1 * SPEED)
    scenario = Scenario(reference="velocity")
    diagram = build_closed_loop(
        RobotParams(), reference=make_reference(scenario),
        controller=ControllerConfig(task_space=TaskSpaceConfig(mode="velocity")),
        actuator_controller=ServoController(ServoConfig()))
    assert isinstance(diagram.GetSubsystemByName("actuator_controller"), ServoController)
    for name in ("plant", "reference", "task_space", "angle_mapper", "state_log", "torque_log"):
        assert diagram.HasSubsystemNamed(name), name


def test_closed_loop_converts_to_autodiff():
    diagram = build_closed_loop(RobotParams(), reference=make_reference(Scenario()),
                                controller=ControllerConfig(
                                    task_space=TaskSpaceConfig(mode="velocity")),
                                with_loggers=False)
    diagram_ad = diagram.ToAutoDiffXd()
    assert diagram_ad.num_continuous_states() == 13 + 2 + 4  # plant, ξ, mapper (α_d, α̇_d)


def test_bad_scenarios_are_clear_errors():
    with pytest.raises(ValueError, match="unknown scenario 'square'.*direction, circle"):
        simulate("square")
    with pytest.raises(ValueError, match="Scenario.reference = 'spiral'.*velocity, circle"):
        simulate(Scenario(reference="spiral"))
    with pytest.raises(ValueError, match="Scenario.duration"):
        simulate("circle", duration=-1.0)
    with pytest.raises(ValueError, match="Scenario.velocity"):
        simulate(Scenario(velocity=[np.nan, 0.0]))
    with pytest.raises(ValueError, match="needs a Drake Trajectory"):
        simulate(Scenario(reference="trajectory"))
    with pytest.raises(ValueError, match="Scenario.waypoints is empty"):
        simulate(Scenario(reference="waypoints"))
    with pytest.raises(ValueError, match="stage2 = 'magic'.*pfl, servo"):
        simulate("direction", controller=ControllerConfig(stage2="magic"))
    with pytest.raises(ValueError, match="rolling constraint"):
        simulate(Scenario(initial=InitialState(gamma=[0] * 7,
                                               gamma_dot=[0.1, 0, 0, 0, 0, 0, 0])))
    with pytest.raises(ValueError, match="reference='trajectory'"):
        simulate("circle", trajectory=PiecewisePolynomial.FirstOrderHold([0, 1],
                                                                        np.zeros((2, 2))))


def test_tracks_a_drake_trajectory_with_its_derivatives_as_feed_forward():
    # A cubic spline through (0, 0), (0.4, 0.3), (1.0, 0.2) at t = 0, 4, 8 s, 10 s run.
    result = cached_run("spline_trajectory")
    assert result.completed, result.message
    error = np.linalg.norm(result.position - result.p_ref, axis=1)
    assert np.max(error) < 0.02
    np.testing.assert_allclose(result.p_ref[-1], [1.0, 0.2], atol=1e-12)
    assert np.linalg.norm(result.position[-1] - [1.0, 0.2]) < 0.005


def test_waypoints_and_spline_at_their_achieved_level():
    for run in ("waypoints", "spline_trajectory"):
        result = cached_run(run)
        assert result.completed, result.message
        assert_at_achieved_level(run, result)


@pytest.mark.parametrize("plant", ["no_slip", "contact"])
def test_one_logger_gives_the_loggers_samples(plant):
    """``single_logger=True`` (simulate's loggers): one ``loop_log`` of the stacked signals,
    taken apart by ``collect_logs`` into the very arrays the ten loggers give."""
    from pydrake.systems.analysis import Simulator

    from spherobot_drake.closed_loop import LOGGED_SIGNALS, LOOP_LOG_NAME, logged_layout
    from spherobot_drake.plants import make_plant
    from spherobot_drake.run_result import collect_logs
    from spherobot_drake.simulation import resolve_scenario

    params = RobotParams()
    scenario = resolve_scenario("circle", duration=0.3)
    results = {}
    for single in (False, True):
        diagram = build_closed_loop(
            params, reference=make_reference(scenario),
            controller=ControllerConfig(task_space=TaskSpaceConfig(mode="trajectory")),
            plant=make_plant(params, plant), log_period=0.01, single_logger=single)
        assert diagram.HasSubsystemNamed(LOOP_LOG_NAME) == single
        assert diagram.HasSubsystemNamed("state_log") != single
        simulator = Simulator(diagram)
        simulator.AdvanceTo(scenario.duration)
        results[single] = collect_logs(diagram, simulator, params, "circle")
    layout = dict(logged_layout(diagram))
    expected = [s for s, (name, port) in LOGGED_SIGNALS.items()
                if diagram.GetSubsystemByName(name).HasOutputPort(port)]
    assert list(layout) == expected and ("slip_velocity" in layout) == (plant == "contact")
    loggers, one = results[False], results[True]
    assert len(one.t) == 31 and np.array_equal(loggers.t, one.t)
    for field in ("state", "gamma", "gamma_dot", "beta", "acceleration_desired",
                  "alpha_desired", "torque", "torque_demanded", "pointing_error", "p_ref",
                  "slip_velocity", "normal_force"):
        a, b = getattr(loggers, field), getattr(one, field)
        assert (a is None and b is None) or np.array_equal(a, b), field
