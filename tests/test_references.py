"""Reference sources: values and derivatives against closed forms, ports, conversion."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.analysis import Simulator, Simulator_
from pydrake.trajectories import PiecewisePolynomial

from spherobot_drake.references import (
    CircleReference,
    ConstantVelocityReference,
    TrajectoryReference,
    WaypointReference,
)
from spherobot_drake.validation import NonFiniteStateError

TIMES = (0.0, 0.3, 1.7, 5.0, 13.2)


def reference_at(system, t, state=None):
    context = system.CreateDefaultContext()
    if state is not None:
        system.GetInputPort("state").FixValue(context, state)
    context.SetTime(t)
    return system.GetOutputPort("reference").Eval(context)


def robot_at(x, y):
    state = np.zeros(13)
    state[0:2] = (x, y)
    state[2] = 1.0
    return state


@pytest.mark.parametrize("system", [ConstantVelocityReference((0.15, 0.15)),
                                    CircleReference(2.0, 0.05),
                                    TrajectoryReference(PiecewisePolynomial(np.ones((2, 1)))),
                                    WaypointReference([[1.0, 2.0]], 0.1)])
def test_ports_no_feedthrough_and_autodiff(system):
    output = system.GetOutputPort("reference")
    assert output.size() == 6
    assert not system.HasAnyDirectFeedthrough()
    converted = system.ToAutoDiffXd()
    context = system.CreateDefaultContext()
    context_ad = converted.CreateDefaultContext()
    if system.num_input_ports():
        system.GetInputPort("state").FixValue(context, robot_at(0.0, 0.0))
        converted.GetInputPort("state").FixValue(context_ad,
                                                 [AutoDiffXd(v) for v in robot_at(0.0, 0.0)])
    context.SetTime(0.7)
    context_ad.SetTime(0.7)
    np.testing.assert_allclose(
        [v.value() for v in converted.GetOutputPort("reference").Eval(context_ad)],
        output.Eval(context), atol=1e-15)


def test_constant_velocity_step():
    system = ConstantVelocityReference((0.15, -0.05), start_position=(1.0, 2.0), start_time=1.0)
    np.testing.assert_array_equal(reference_at(system, 0.5), [1.0, 2.0, 0.0, 0.0, 0.0, 0.0])
    for t in (1.0, 2.5, 10.0):
        np.testing.assert_allclose(
            reference_at(system, t),
            [1.0 + 0.15 * (t - 1.0), 2.0 - 0.05 * (t - 1.0), 0.15, -0.05, 0.0, 0.0], atol=1e-15)
    default = ConstantVelocityReference()
    np.testing.assert_allclose(reference_at(default, 2.0), [0.3, 0.3, 0.15, 0.15, 0, 0])
    assert default.ToAutoDiffXd().start_time == 0.0
    converted = system.ToAutoDiffXd()
    assert (converted.velocity, converted.start_position, converted.start_time) == (
        (0.15, -0.05), (1.0, 2.0), 1.0)


@pytest.mark.parametrize("t", TIMES)
def test_circle_closed_form(t):
    radius, frequency, centre, phase = 2.0, 0.05, (0.5, -1.0), 0.3
    system = CircleReference(radius, frequency, centre, phase)
    w = 2 * np.pi * frequency
    angle = w * t + phase
    expected = [0.5 + 2.0 * np.cos(angle), -1.0 + 2.0 * np.sin(angle),
                -2.0 * w * np.sin(angle), 2.0 * w * np.cos(angle),
                -2.0 * w * w * np.cos(angle), -2.0 * w * w * np.sin(angle)]
    np.testing.assert_allclose(reference_at(system, t), expected, rtol=0, atol=1e-15)


def test_circle_derivatives_consistent_and_paper_speed():
    system = CircleReference()      # the paper's 2 m, 0.05 Hz circle
    h = 1e-5
    for t in TIMES:
        plus, minus, now = (reference_at(system, t + h), reference_at(system, t - h),
                            reference_at(system, t))
        np.testing.assert_allclose((plus[0:4] - minus[0:4]) / (2 * h), now[2:6], atol=1e-10)
        assert np.hypot(now[2], now[3]) == pytest.approx(2 * np.pi * 0.05 * 2.0, rel=1e-14)
    np.testing.assert_allclose(reference_at(system, 0.0)[0:2], [2.0, 0.0], atol=1e-15)


def test_trajectory_reference_matches_polynomial_derivatives():
    times = np.linspace(0.0, 4.0, 9)
    knots = np.vstack([np.sin(times), times ** 2])
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, knots, np.array([[1.0], [0.0]]), np.array([[np.cos(4.0)], [8.0]]))
    system = TrajectoryReference(spline)
    velocity, acceleration = spline.derivative(1), spline.derivative(2)
    for t in (0.0, 0.45, 1.0, 2.3, 3.99, 4.0):
        np.testing.assert_allclose(
            reference_at(system, t),
            np.concatenate([spline.value(t).ravel(), velocity.value(t).ravel(),
                            acceleration.value(t).ravel()]), rtol=0, atol=1e-13)
    # The second coordinate t² is reproduced exactly by the cubic spline.
    np.testing.assert_allclose(reference_at(system, 2.3)[[1, 3, 5]], [2.3 ** 2, 4.6, 2.0],
                               atol=1e-12)
    # Outside the time range: hold the end point, zero derivatives.
    np.testing.assert_allclose(reference_at(system, 6.0),
                               [np.sin(4.0), 16.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(reference_at(system, -1.0), [0, 0, 0, 0, 0, 0], atol=1e-15)
    assert system.ToAutoDiffXd().trajectory is spline


def test_waypoints_advance_when_reached():
    waypoints = [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    system = WaypointReference(waypoints, tolerance=0.1, update_period=0.01)
    assert system.GetOutputPort("waypoint_index").size() == 1
    assert system.GetInputPort("state").size() == 13
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    port = system.GetInputPort("state")
    port.FixValue(context, robot_at(0.0, 0.0))          # far from waypoint 0
    simulator.AdvanceTo(0.5)
    assert system.GetOutputPort("waypoint_index").Eval(context)[0] == 0.0
    np.testing.assert_array_equal(system.GetOutputPort("reference").Eval(context),
                                  [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    port.FixValue(context, robot_at(0.95, 0.05))         # within 0.1 m of waypoint 0
    simulator.AdvanceTo(0.505)
    assert system.active_index(context) == 1          # one step per update, not two
    np.testing.assert_array_equal(system.GetOutputPort("reference").Eval(context),
                                  [1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    simulator.AdvanceTo(1.0)
    assert system.active_index(context) == 1          # waypoint 1 is 0.95 m away
    port.FixValue(context, robot_at(1.0, 0.92))
    simulator.AdvanceTo(1.5)
    assert system.active_index(context) == 2
    port.FixValue(context, robot_at(0.0, 1.0))          # the last one is held for good
    simulator.AdvanceTo(2.0)
    assert system.active_index(context) == 2
    np.testing.assert_array_equal(system.GetOutputPort("reference").Eval(context),
                                  [0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def test_waypoints_autodiff_simulation_and_nan():
    system = WaypointReference([[0.0, 0.0], [2.0, 0.0]], tolerance=0.05).ToAutoDiffXd()
    simulator = Simulator_[AutoDiffXd](system)
    context = simulator.get_mutable_context()
    system.GetInputPort("state").FixValue(context, [AutoDiffXd(v) for v in robot_at(0.01, 0.0)])
    simulator.AdvanceTo(0.05)
    assert system.active_index(context) == 1
    float_system = WaypointReference([[0.0, 0.0], [2.0, 0.0]], tolerance=0.05)
    simulator = Simulator(float_system)
    state = robot_at(0.0, 0.0)
    state[1] = np.nan
    float_system.GetInputPort("state").FixValue(simulator.get_mutable_context(), state)
    with pytest.raises(NonFiniteStateError, match="state"):
        simulator.AdvanceTo(0.05)


def test_validation():
    for kwargs, field in [({"radius": 0.0}, "radius"), ({"radius": -1.0}, "radius"),
                          ({"frequency": 0.0}, "frequency"), ({"frequency": np.nan}, "frequency"),
                          ({"centre": (0.0, np.inf)}, "centre"), ({"centre": (1.0,)}, "centre"),
                          ({"phase": np.nan}, "phase")]:
        with pytest.raises(ValueError, match=field):
            CircleReference(**kwargs)
    with pytest.raises(ValueError, match="velocity"):
        ConstantVelocityReference((np.nan, 0.0))
    with pytest.raises(ValueError, match="start_time"):
        ConstantVelocityReference((0.1, 0.0), start_time=np.inf)
    for bad in ([], [[1.0, 2.0, 3.0]], [1.0, 2.0], [[np.nan, 0.0]], "abc"):
        with pytest.raises(ValueError, match="waypoints"):
            WaypointReference(bad, 0.1)
    with pytest.raises(ValueError, match="tolerance"):
        WaypointReference([[0.0, 0.0]], 0.0)
    with pytest.raises(ValueError, match="rows == 2"):
        TrajectoryReference(PiecewisePolynomial(np.ones((3, 1))))
    with pytest.raises(ValueError, match="Trajectory"):
        TrajectoryReference(np.ones(2))
