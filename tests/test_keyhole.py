"""Issue 12: the singularity-robust β → α stage, the well-damped inner loop, the keyhole."""

import dataclasses

import numpy as np
import pytest

from spherobot_drake.analysis.linearization import linearize_closed_loop, steady_rolling_state
from spherobot_drake.analysis.report import fast_mode_damping
from spherobot_drake.control.actuator_loop import TorqueLimits
from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.control.pointing import AngleMapperConfig, pointing_law, resolved_config
from spherobot_drake.control.tilt import tilt_vector
from spherobot_drake.drives import max_speed_of, random_drive_trajectory
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.metrics import keyhole_metrics, keyhole_passes, tracking_metrics
from spherobot_drake.monitor import KeyholePassCounter
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant
from spherobot_drake.rotations import quaternion_from_rotation, rot_y
from spherobot_drake.scenarios import CircleSpec, ControllerConfig, Scenario, named_scenario
from spherobot_drake.simulation import simulate

SMALL = RobotParams(radius=0.1, shell_mass=0.4, shell_inertia=(0.0027,) * 3, spar_mass=0.15,
                    spar_inertia=(0.0002, 0.0004, 0.0004), pendulum_mass=0.5,
                    pendulum_offset=0.06, pendulum_inertia=(0.0001,) * 3,
                    spar_torque_limit=0.62, pendulum_torque_limit=0.62)
HEAVY = RobotParams(radius=0.3, shell_mass=3.0, shell_inertia=(0.18,) * 3, spar_mass=1.0,
                    spar_inertia=(0.01, 0.02, 0.02), pendulum_mass=4.0, pendulum_offset=0.18,
                    pendulum_inertia=(0.005,) * 3,
                    spar_torque_limit=15.0, pendulum_torque_limit=15.0)


def _controller_for(params: RobotParams, mode: str = "robust") -> ControllerConfig:
    """Default gains and the robot's motor limits (the family's are scaled like the paper
    robot's: 5 N·m = 2.12 m_P g d)."""
    controller = ControllerConfig()
    controller.pfl = dataclasses.replace(controller.pfl,
                                         torque_limits=TorqueLimits(*params.torque_limits))
    controller.angle_mapper = dataclasses.replace(controller.angle_mapper, mode=mode)
    return controller


def _state(R_IS, omega, alpha, alpha_dot=(0.0, 0.0)):
    x = np.zeros(13)
    x[2:6] = quaternion_from_rotation(R_IS)
    x[6:8], x[8:11], x[11:13] = alpha, omega, alpha_dot
    return x


def test_robust_mapper_ports_state_and_feedthrough():
    mapper = PendulumAngleMapper()
    assert mapper.num_continuous_states() == 4
    context = mapper.CreateDefaultContext()
    context.SetContinuousState([0.3, -0.2, 1.0, -2.0])
    mapper.GetInputPort("tilt_vector").FixValue(context, tilt_vector(0.2, 0.4))
    mapper.GetInputPort("state").FixValue(context, _state(np.eye(3), [0.5, 0.1, 0.0],
                                                          [0.0, 0.0]))
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_desired").Eval(context),
                                  [0.3, -0.2])
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_rate_desired").Eval(context),
                                  [1.0, -2.0])
    # α_d and α̇_d are the state (no feedthrough); α̈_d is the state's own derivative.
    ports = {mapper.get_output_port(i).get_name(): i for i in range(4)}
    for name in ("alpha_desired", "alpha_rate_desired"):
        assert not any(mapper.HasDirectFeedthrough(j, ports[name]) for j in range(2))
    derivative = mapper.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_array_equal(derivative[2:4], mapper.GetOutputPort(
        "alpha_acceleration_desired").Eval(context))
    np.testing.assert_array_equal(derivative[0:2], [1.0, -2.0])


def test_pointing_law_is_exact_inverse_away_from_keyhole_and_bounded_at_it():
    config = resolved_config(AngleMapperConfig(), RobotParams(), (5.0, 5.0), 0.5)
    # Automatic limits of the paper robot: 0.8 (5 − 2.3544 sin 0.5) / 0.0299 rad/s², and the
    # spar-axis inertia ratio S_DD(0) / S_DD(π/2) = 0.02987 / 0.00279.
    assert config.acceleration_limit == pytest.approx(103.69, abs=0.01)
    assert config.keyhole_acceleration_gain == pytest.approx(10.70, abs=0.01)
    with pytest.raises(ValueError, match="resolved"):
        pointing_law(np.eye(3).tolist(), [0.0] * 3, [0.0, 0.0, 1.0], [0.0, 0.0], [0.0, 0.0],
                     AngleMapperConfig())
    # Away from the keyhole, with α_d on the target and α̇_d = α̇_ref: α̇_ref = J⁻¹ ṅ_d.
    R_IS, omega, z_d = np.eye(3), [0.0, 0.6, 0.0], [0.0, 0.0, 1.0]
    law = pointing_law(R_IS.tolist(), omega, z_d, [0.0, 0.0], [0.0, 0.0], config)
    assert law.pointing_error == pytest.approx(0.0, abs=1e-15)
    # Shell turning about y at 0.6 rad/s: the pendulum must turn at −0.6 rad/s about y.
    np.testing.assert_allclose(law.alpha_rate_reference, [0.0, -0.6], atol=1e-15)
    # At the keyhole (spar axis vertical) a sideways target motion would need an infinite αD
    # rate; the damped rate stays at most |w| / (2 λ0) and below the rate limit.
    R_IS = rot_y(-np.pi / 2)    # shell x axis points up
    law = pointing_law(R_IS.tolist(), [0.0, 0.0, 0.0], [0.0, 0.0, 1.0],
                       [0.0, np.pi / 2 - 1e-4], [0.0, 0.0], config)
    assert law.singular_value < 1e-3
    big = pointing_law(R_IS.tolist(), [5.0, 0.0, 0.0], [0.0, 0.0, 1.0],
                       [0.0, np.pi / 2 - 1e-4], [0.0, 0.0], config)
    assert np.all(np.abs(big.alpha_rate_reference) <= config.rate_limit)
    # |w| = |ṅ_d| = 5 rad/s: the damped αD rate is at most |w| / (2 λ0) (and clipped).
    assert abs(big.alpha_rate_reference[0]) <= 5.0 / (2 * config.damping) + 1e-9
    # At the keyhole the αD acceleration limit is b·A (the spar-axis inertia is b times less).
    assert abs(big.alpha_acceleration[0]) <= config.keyhole_acceleration_gain * (
        config.acceleration_limit) + 1e-9
    assert abs(big.alpha_acceleration[1]) <= config.acceleration_limit


@pytest.mark.parametrize("operating_point", ["rest", "tilt"])
def test_every_fast_closed_loop_mode_is_well_damped(operating_point):
    model = linearize_closed_loop(operating_point=operating_point)
    fast = [v for v in model.eigenvalues if abs(v) > 5.0]
    assert len(fast) >= 8
    assert min(-v.real / abs(v) for v in fast) >= 0.6
    paper = ControllerConfig()
    paper.angle_mapper = dataclasses.replace(paper.angle_mapper, mode="paper")
    old = linearize_closed_loop(controller=paper, operating_point=operating_point)
    # The paper's stateless extraction: ζ ≈ 0.23–0.30 at ~51 rad/s (issue 12).
    assert min(-v.real / abs(v) for v in old.eigenvalues if abs(v) > 5.0) < 0.35


@pytest.fixture(scope="module")
def gimbal_lock_run():
    """The ``gimbal_lock`` scenario for 60 s (shared by the tests below)."""
    return simulate("gimbal_lock", duration=60.0)


@pytest.mark.slow
def test_gimbal_lock_scenario_goes_through_the_keyhole(gimbal_lock_run):
    result = gimbal_lock_run
    m = keyhole_metrics(result, (0.15, 0.0))
    # About 9 m at 0.15 m/s: αP turns with the shell (r = 0.2 m) at 0.75 rad/s, a pass every
    # π / 0.75 = 4.2 s.
    assert result.position[-1, 0] == pytest.approx(0.15 * 60.0, abs=0.25)
    assert m.passes.count == 14
    assert m.speed_max_error <= 0.01 and m.cross_track_max_error <= 0.02
    assert m.peak_torque_ratio <= 2.0 and m.time_at_torque_limit <= 0.01
    assert m.passed


@pytest.mark.slow
def test_gimbal_lock_with_a_sideways_kick_goes_through_near_misses():
    """A lateral start velocity makes the passes near misses (the pendulum axis passes beside
    the spar axis): the mapper trades a pointing error for bounded rates."""
    scenario = named_scenario("gimbal_lock")
    scenario.duration = 30.0
    scenario.initial.gamma = [0.0] * 7
    scenario.initial.gamma_dot = [0.0, 0.05, -0.25, 0.0, 0.0, 0.0, 0.0]  # ẏ = −r ω_x
    result = simulate(scenario)
    m = keyhole_metrics(result, (0.15, 0.0))
    assert m.completed and m.passes.count >= 5
    # Speed within 1 cm/s of the command away from the passes; no tumble.
    assert m.speed_max_error <= 0.01 and m.peak_torque_ratio <= 2.0
    assert 0.01 < np.max(result.pointing_error[result.t > 5.0]) < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_random_drive_two_minutes(seed):
    trajectory = random_drive_trajectory(seed, 120.0)
    assert max_speed_of(trajectory) <= 0.3
    result = simulate(Scenario(name="drive", reference="trajectory", duration=120.0),
                      trajectory=trajectory)
    m = tracking_metrics(result)
    assert m.passes.count >= 1       # both seeds go through the keyhole within 2 minutes
    assert m.rms_error <= 0.01 and m.max_error <= 0.05
    assert m.time_at_torque_limit <= 0.005 and m.passed


@pytest.mark.slow
@pytest.mark.parametrize("name, params, scenario", [
    ("paper robot, 1.5 m waypoint square", RobotParams(), Scenario(
        name="square", reference="waypoints",
        waypoints=[[1.5, 0.0], [1.5, 1.5], [0.0, 1.5], [0.0, 0.0]], duration=30.0)),
    ("small robot, 0.5 m circle", SMALL, Scenario(
        name="circle", reference="circle",
        circle=CircleSpec(radius=0.5, frequency=0.1, centre=[-0.5, 0.0]), duration=60.0)),
    ("small robot, 1.5 m waypoint square", SMALL, Scenario(
        name="square", reference="waypoints",
        waypoints=[[1.5, 0.0], [1.5, 1.5], [0.0, 1.5], [0.0, 0.0]], duration=30.0)),
    ("heavy robot, 1.5 m waypoint square", HEAVY, Scenario(
        name="square", reference="waypoints",
        waypoints=[[1.5, 0.0], [1.5, 1.5], [0.0, 1.5], [0.0, 0.0]], duration=30.0)),
], ids=["paper-square", "small-circle", "small-square", "heavy-square"])
def test_robots_and_paths_go_through_the_keyhole_without_tumbling(name, params, scenario):
    """Each path through the keyhole without a tumble, inside the torque limit. The small
    robot's 0.5 m circle no longer reaches the keyhole since the mapper's rate feed-forward
    (its |α_P| drift came from the pointing lag; 9 passes with the former K_v = 200 1/s law):
    it keeps the other checks."""
    controller = _controller_for(params)
    result = simulate(scenario, params=params, controller=controller)
    limit = controller.pfl.torque_limits.spar
    passes = keyhole_passes(result)
    assert result.completed, name
    assert passes.count >= 1 if name != "small robot, 0.5 m circle" else passes.count == 0, name
    speed = np.linalg.norm(result.velocity, axis=1)
    assert np.max(speed) < 0.45, name            # no tumble (the paper mapper: 4.3 m/s)
    assert np.max(result.peak_torque_demanded) <= 1.0 * limit, name
    if scenario.reference == "circle":
        error = np.linalg.norm(result.position - result.p_ref, axis=1)[result.t >= 10.0]
        assert np.max(error) < 0.05, name
    else:
        assert np.linalg.norm(result.position[-1]) < 0.05, name   # back at the last corner


# --- damping across operating points and robots ----------------------------------------
@pytest.mark.parametrize("params", [RobotParams(), SMALL, HEAVY], ids=["paper", "small", "heavy"])
@pytest.mark.parametrize("velocity", [(0.0, 0.3), (0.3, 0.0)], ids=["along_y", "along_x"])
def test_fast_modes_well_damped_while_rolling(params, velocity):
    model = linearize_closed_loop(params, _controller_for(params), operating_point="rolling",
                                  rolling_velocity=velocity)
    assert not model.is_equilibrium and "FirstOrderTaylor" in model.method
    count, zeta, _ = fast_mode_damping(model)
    assert count >= 8 and zeta >= 0.6
    # (The slow modes of a Taylor model along a motion are no stability statement: the small
    # robot rolling along x at 0.3 m/s shows a 2.1 rad/s pair with Re s = +0.03 1/s.)


def test_steady_rolling_state_is_a_relative_equilibrium():
    params = RobotParams().replace(spar_viscous=0.0, pendulum_viscous=0.0)
    # Steady along the shell's own axes (the spar spins about a principal axis); a diagonal
    # direction is not steady (the spar would spin about a non-principal axis).
    for velocity in ((0.0, 0.3), (0.3, 0.0), (-0.2, 0.0)):
        state = steady_rolling_state(params, velocity)
        plant = SphericalRobotPlant(params)
        context = plant.CreateDefaultContext()
        context.SetContinuousState(state)
        plant.get_input_port(0).FixValue(context, [0.0, 0.0])
        rates = plant.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(rates[StateIndex.VELOCITIES], 0.0, atol=1e-12)
        np.testing.assert_allclose(rates[StateIndex.X:StateIndex.Y + 1], velocity, atol=1e-12)


# --- keyhole passes ---------------------------------------------------------------------
def test_keyhole_pass_counter_counts_each_pass_once():
    counter = KeyholePassCounter(0.05)
    t = np.linspace(0.0, 10.0, 10001)
    # αP turning steadily through two keyholes (π/2, 3π/2), with a wobble near the first.
    alpha_P = 0.7 * t + 0.03 * np.sin(40.0 * t)
    starts = [counter.update(a, b) for a, b in zip(t.tolist(), alpha_P.tolist())]
    assert counter.count == 2 == sum(starts)
    np.testing.assert_allclose(counter.times, [np.pi / 2 / 0.7, 1.5 * np.pi / 0.7], atol=0.05)
    assert max(counter.closest) < 1e-3


def test_keyhole_passes_metric_agrees_with_the_run_monitor(gimbal_lock_run):
    result = gimbal_lock_run
    passes = keyhole_passes(result)
    # 0.15 m/s on a 0.2 m shell: αP turns at 0.75 rad/s, a pass every π/0.75 = 4.19 s,
    # the first at (π/2)/0.75 = 2.09 s plus the start-up: 14 in 60 s.
    assert passes.count == len(result.keyhole_pass_times) == 14
    np.testing.assert_allclose(np.diff(passes.times), np.pi / 0.75, rtol=0.02)
    np.testing.assert_allclose(passes.times, result.keyhole_pass_times, atol=0.02)


def test_random_drives_benchmark_prints_a_row_per_drive(capsys):
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "random_drives.py"
    spec = importlib.util.spec_from_file_location("random_drives", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--seeds", "2", "--duration", "6", "--when"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in out if line.strip()[:1].isdigit() and "drives" not in line]
    assert [row[0] for row in rows] == ["0", "1"]
    assert all(row[-3] == "True" and row[-2] == "yes" for row in rows)
    # --when: a line per drive, the peak torque's and the max error's times inside the run
    # (no pass in 6 s).
    when = [line.split() for line in out if line.startswith("     seed ")]
    assert [w[1] for w in when] == ["0:", "1:"]
    assert all(0.0 <= float(w[5]) <= 6.0 and 0.0 <= float(w[10]) <= 6.0 for w in when)
    assert all(w[-2:] == ["passes:", "none"] for w in when)
