"""Unit tests for each branch that exists for a reason (issue 19, part 2).

Task-space integrator anti-windup (tilt limit and gimbal guard), the gimbal guard's own
branches (off, below its band, in the band, at its barrier floor, side of the lock), the
torque clip (float and AutoDiff paths), the unwrapping of continuous-rotation joints
(``rotations.nearest_branch``) and the setpoint speed limit. Each test states the exact
value each branch must give.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from spherobot_drake.control.actuator_loop import (
    TorqueLimits,
    declare_actuation_outputs,
    saturate_torque,
)
from spherobot_drake.control.gimbal_guard import gimbal_guard_acceleration, spar_elevation
from spherobot_drake.control.task_space import (
    TaskSpaceConfig,
    TaskSpaceController,
    integration_weight,
    setpoint_acceleration,
    trajectory_acceleration,
)
from spherobot_drake.control.tilt import tilt_acceleration
from spherobot_drake.params import RobotParams
from spherobot_drake.rotations import nearest_branch, quaternion_from_rotation, rot_y, rot_z
from spherobot_drake.scalar import value_of

PARAMS = RobotParams()
R = PARAMS.radius
TWO_PI = 2.0 * math.pi


def plant_state(velocity=(0.0, 0.0), rotation=None):
    state = np.zeros(13)
    state[2:6] = [1.0, 0.0, 0.0, 0.0] if rotation is None else quaternion_from_rotation(
        rotation)
    state[8] = -velocity[1] / R   # ẏ = −r ω_x
    state[9] = velocity[0] / R    # ẋ = r ω_y
    return state


def integrator_rate(config, reference, state, integral):
    controller = TaskSpaceController(config, PARAMS)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("reference").FixValue(context, reference)
    controller.GetInputPort("state").FixValue(context, state)
    context.SetContinuousState(integral)
    law = controller.law_cache.Eval(context)
    return controller.EvalTimeDerivatives(context).CopyToVector(), law


# --- anti-windup at the tilt limit -------------------------------------------------------

PI = TaskSpaceConfig(mode="velocity", velocity_setpoint_weight=1.0, natural_frequency=1.0,
                     max_tilt=0.5)  # Kp = 2 1/s, Ki = 1 1/s²


@pytest.mark.parametrize("v_ref, integral, saturated, held", [
    ((0.2, 0.0), (0.0, 0.0), False, False),   # a_d = 0.4 m/s²: below the limit, integrate
    ((0.2, 0.0), (3.0, 0.0), True, True),     # a_d = 3.4 along e: saturated, pushing: hold
    ((-0.2, 0.0), (3.0, 0.0), True, False),   # a_d = 2.6 against e: saturated, unwinding
    ((0.0, 0.3), (3.0, 0.0), True, True),     # a_d = (3, 0.6), mostly across e: a_d·e > 0
])
def test_tilt_limit_anti_windup_branches(v_ref, integral, saturated, held):
    reference = np.r_[0.0, 0.0, v_ref, 0.0, 0.0]
    rate, law = integrator_rate(PI, reference, plant_state(), integral)
    error = np.array(v_ref)
    expected_accel = 2.0 * error + np.array(integral)
    np.testing.assert_allclose(law.acceleration, expected_accel, rtol=0, atol=1e-15)
    assert law.saturated == saturated
    assert saturated == (np.hypot(*expected_accel) > tilt_acceleration(PARAMS, 0.5))
    if held:
        np.testing.assert_array_equal(rate, [0.0, 0.0])
    else:
        np.testing.assert_allclose(rate, error, rtol=0, atol=1e-16)


def test_tilt_limit_anti_windup_holds_only_while_pushing_into_the_limit():
    """``a_d·e`` decides: the same saturated integral state holds for one error direction
    and integrates for the opposite one (whatever the error's size)."""
    for scale in (1e-3, 0.1, 0.5):
        pushing = np.r_[0.0, 0.0, scale, scale, 0.0, 0.0]
        rate, law = integrator_rate(PI, pushing, plant_state(), (3.0, 3.0))
        assert law.saturated and law.acceleration @ law.error > 0
        np.testing.assert_array_equal(rate, 0.0)
        opposing = np.r_[0.0, 0.0, -scale, -scale, 0.0, 0.0]
        rate, law = integrator_rate(PI, opposing, plant_state(), (3.0, 3.0))
        assert law.saturated and law.acceleration @ law.error < 0
        np.testing.assert_allclose(rate, [-scale, -scale], rtol=1e-15)


@pytest.mark.parametrize("ratio, weight", [
    (0.99, 1.0), (1.0, 1.0), (1.01, 0.8), (1.025, 0.5), (1.04, 0.2), (1.05, 0.0),
    (1.06, 0.0), (2.0, 0.0)])
def test_tilt_limit_integral_rate_fades_continuously(ratio, weight):
    """δ = 0.05 (default): pushing (a_d·e > 0), ``ξ̇ = w e`` with w falling linearly from 1 at
    ``|a_d| = a_max`` to 0 at ``1.05 a_max``; e = (0.1, 0), a_d = 2 e + ξ along x."""
    a_max = tilt_acceleration(PARAMS, 0.5)
    error = 0.1
    integral = (ratio * a_max - 2.0 * error, 0.0)
    rate, law = integrator_rate(PI, np.r_[0.0, 0.0, error, 0.0, 0.0, 0.0], plant_state(),
                                integral)
    np.testing.assert_allclose(law.acceleration, [ratio * a_max, 0.0], rtol=1e-15)
    np.testing.assert_allclose(rate, [weight * error, 0.0], rtol=0, atol=1e-14)


def test_tilt_limit_integral_rate_is_continuous_and_differentiable_in_the_band():
    a_max = tilt_acceleration(PARAMS, 0.5)
    error = np.array([0.1, 0.0])
    # Across both ends of the band the rate moves by no more than the step / δ.
    for edge in (1.0, 1.05):
        below, above = (integration_weight(np.array([(edge + s) * a_max, 0.0]), error,
                                           a_max, 0.05) for s in (-1e-9, 1e-9))
        assert abs(below - above) <= 2e-9 * a_max / (0.05 * a_max) + 1e-15
    # δ = 0: the plain switch, 1 -> 0 at the limit.
    assert integration_weight(np.array([a_max * (1 - 1e-9), 0.0]), error, a_max, 0.0) == 1.0
    assert integration_weight(np.array([a_max * (1 + 1e-9), 0.0]), error, a_max, 0.0) == 0.0
    # Opposing the limit (a_d·e < 0) or not pushing at all (e = 0): w = 1.
    assert integration_weight(np.array([2.0 * a_max, 0.0]), -error, a_max, 0.05) == 1.0
    assert integration_weight(np.array([2.0 * a_max, 0.0]), 0.0 * error, a_max, 0.05) == 1.0
    # In the band AutoDiff sees the fade: dw/da_x = −1/(δ a_max) along a_d.
    accel = np.array([AutoDiffXd(1.02 * a_max, [1.0, 0.0]), AutoDiffXd(0.0, [0.0, 1.0])])
    weight = integration_weight(accel, error, a_max, 0.05)
    assert weight.value() == pytest.approx(0.6, abs=1e-13)
    np.testing.assert_allclose(weight.derivatives(), [-1.0 / (0.05 * a_max), 0.0],
                               rtol=1e-13, atol=1e-15)
    # The controller's a_max is eq. 17's at max_tilt (0.5 rad is below the peak tilt β*).
    assert TaskSpaceController(PI, PARAMS).max_acceleration == a_max


# --- the gimbal guard --------------------------------------------------------------------

GAIN, MARGIN, WIDTH = 0.5, 0.25, 0.5
ETA_MAX = math.pi / 2 - MARGIN


def guard_quaternion(elevation: float, heading: float = 0.0):
    """A shell whose spar axis x_S has the given elevation below (elevation > 0: x_S points
    down, s < 0) the horizontal, its horizontal part along ``(cos heading, sin heading)``."""
    return quaternion_from_rotation(rot_z(heading) @ rot_y(elevation))


def test_guard_is_zero_when_off_and_below_its_band():
    for eta in (0.0, 0.3, ETA_MAX - WIDTH - 1e-9):
        np.testing.assert_array_equal(
            gimbal_guard_acceleration(guard_quaternion(eta), GAIN, MARGIN, WIDTH), 0.0)
    np.testing.assert_array_equal(
        gimbal_guard_acceleration(guard_quaternion(1.2), 0.0, MARGIN, WIDTH), 0.0)


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
@pytest.mark.parametrize("eta", [0.9, 1.1, 1.3])
def test_guard_in_its_band_is_the_barrier_along_the_horizontal_spar_axis(eta, heading):
    depth, gap = eta - (ETA_MAX - WIDTH), ETA_MAX - eta
    direction = np.array([math.cos(heading), math.sin(heading)])
    # x_S points down (s < 0): rolling along −x_S,h lifts it, so the term points that way.
    np.testing.assert_allclose(
        gimbal_guard_acceleration(guard_quaternion(eta, heading), GAIN, MARGIN, WIDTH),
        -GAIN * depth / gap * direction, rtol=1e-10, atol=1e-15)
    # The mirror image (x_S pointing up, s > 0) pushes the other way.
    np.testing.assert_allclose(
        gimbal_guard_acceleration(guard_quaternion(-eta, heading), GAIN, MARGIN, WIDTH),
        GAIN * depth / gap * direction, rtol=1e-10, atol=1e-15)
    elevation, s, _ = spar_elevation(guard_quaternion(eta, heading))
    assert elevation == pytest.approx(eta, abs=1e-12) and s < 0


def test_guard_starts_continuously_and_is_capped_at_its_floor():
    start = ETA_MAX - WIDTH
    small = gimbal_guard_acceleration(guard_quaternion(start + 1e-6), GAIN, MARGIN, WIDTH)
    assert 0.0 < np.linalg.norm(small) < GAIN * 1e-6 / (WIDTH - 1e-6) * (1 + 1e-6)
    # Within 1e-3 rad of the limit (and past it) the gap is floored: ψ = depth / 1e-3.
    for eta in (ETA_MAX - 5e-4, ETA_MAX, ETA_MAX + 0.05):
        depth = eta - start
        np.testing.assert_allclose(
            gimbal_guard_acceleration(guard_quaternion(eta), GAIN, MARGIN, WIDTH),
            [-GAIN * depth / 1e-3, 0.0], rtol=1e-9)


GUARDED = TaskSpaceConfig(mode="velocity", velocity_setpoint_weight=1.0, natural_frequency=1.0,
                          gimbal_guard_gain=GAIN, gimbal_guard_margin=MARGIN,
                          gimbal_guard_width=WIDTH)


@pytest.mark.parametrize("v_ref, held", [
    ((0.05, 0.0), True),     # e along +x, guard along −x (a_guard·e < 0): hold
    ((-0.05, 0.0), False),   # e along the guard: integrate
    ((0.0, 0.05), False),    # e across it (a_guard·e = 0): integrate
])
def test_gimbal_guard_anti_windup_branches(v_ref, held):
    state = plant_state(rotation=rot_y(1.1))
    guard = gimbal_guard_acceleration(state[2:6], GAIN, MARGIN, WIDTH)
    assert guard[0] < -0.1 and guard[1] == pytest.approx(0.0, abs=1e-15)
    reference = np.r_[0.0, 0.0, v_ref, 0.0, 0.0]
    rate, law = integrator_rate(GUARDED, reference, state, (0.0, 0.0))
    assert not law.saturated
    np.testing.assert_allclose(law.guard, guard, rtol=1e-15)
    np.testing.assert_allclose(law.acceleration, 2.0 * np.array(v_ref) + guard, rtol=1e-14)
    if held:
        np.testing.assert_array_equal(rate, [0.0, 0.0])
    else:
        np.testing.assert_allclose(rate, v_ref, rtol=0, atol=1e-16)
    # Without the guard the same state and error always integrate.
    unguarded = TaskSpaceConfig(mode="velocity", velocity_setpoint_weight=1.0,
                                natural_frequency=1.0)
    rate, law = integrator_rate(unguarded, reference, state, (0.0, 0.0))
    assert law.guard is None
    np.testing.assert_allclose(rate, v_ref, rtol=0, atol=1e-16)


# --- torque clip -------------------------------------------------------------------------

LIMITS = np.array([0.5, 0.25])


@pytest.mark.parametrize("torque, clipped", [
    ((0.3, -0.1), (0.3, -0.1)),       # inside: unchanged
    ((0.7, 0.4), (0.5, 0.25)),        # both above
    ((-0.7, -0.4), (-0.5, -0.25)),    # both below
    ((0.2, -0.3), (0.2, -0.25)),      # only τ_P, at its own limit (not the spar's)
    ((-0.6, 0.2), (-0.5, 0.2)),       # only τ_D
    ((0.5, -0.25), (0.5, -0.25)),     # exactly at the limits
])
def test_torque_clip_float_and_autodiff(torque, clipped):
    np.testing.assert_array_equal(saturate_torque(np.array(torque), LIMITS), clipped)
    ad = saturate_torque(np.array([AutoDiffXd(t, [1.0, 2.0]) for t in torque]), LIMITS)
    np.testing.assert_array_equal([value_of(v) for v in ad], clipped)
    # Derivatives pass where unclipped; a clipped entry is the (constant) limit.
    for value, original, limit in zip(ad, torque, LIMITS):
        if abs(original) < limit:
            np.testing.assert_array_equal(value.derivatives(), [1.0, 2.0])
        elif abs(original) > limit:
            assert not isinstance(value, AutoDiffXd) or not np.any(value.derivatives())


def test_actuation_output_is_clipped_and_demanded_is_not():
    from pydrake.systems.framework import LeafSystem

    class Fixed(LeafSystem):
        def __init__(self):
            super().__init__()
            declare_actuation_outputs(self, lambda context: np.array([-2.0, 0.1]),
                                      TorqueLimits(0.5, 0.25).as_array())

    system = Fixed()
    context = system.CreateDefaultContext()
    np.testing.assert_array_equal(system.GetOutputPort("actuation").Eval(context), [-0.5, 0.1])
    np.testing.assert_array_equal(system.GetOutputPort("actuation_demanded").Eval(context),
                                  [-2.0, 0.1])


@pytest.mark.parametrize("offset, saturated", [(0.002, False), (0.5, True)])
def test_pfl_demanded_torque_is_the_exact_demand_inside_and_beyond_the_limits(offset,
                                                                               saturated):
    """``actuation_demanded`` is read from ``actuation`` only strictly inside the limits
    (where the clip is the identity); beyond them it is the unclipped PFL torque."""
    from spherobot_drake.control.actuator_loop import TorqueLimits
    from spherobot_drake.control.pfl import PflConfig, PflController
    from spherobot_drake.dynamics import RobotModel, pfl_torque

    block = PflController(PARAMS, PflConfig(torque_limits=TorqueLimits(0.3, 0.3)))
    context = block.CreateDefaultContext()
    state = plant_state((0.1, 0.05))
    block.GetInputPort("alpha_desired").FixValue(context, state[6:8] + offset)
    block.GetInputPort("alpha_rate_desired").FixValue(context, [0.0, 0.0])
    block.GetInputPort("alpha_acceleration_desired").FixValue(context, [0.0, 0.0])
    block.GetInputPort("state").FixValue(context, state)
    kp, kd = block.kp, block.kd
    u = kp * offset + kd * (0.0 - state[11:13])
    expected = pfl_torque(RobotModel(PARAMS), state, u)
    applied = block.GetOutputPort("actuation").Eval(context)
    demanded = block.GetOutputPort("actuation_demanded").Eval(context)
    np.testing.assert_array_equal(demanded, expected)
    assert bool(np.any(np.abs(expected) > 0.3)) == saturated
    np.testing.assert_array_equal(applied, np.clip(expected, -0.3, 0.3))
    # Evaluated alone (no actuation cached first), the same demand.
    fresh = block.CreateDefaultContext()
    for name in ("alpha_desired", "alpha_rate_desired", "alpha_acceleration_desired", "state"):
        block.GetInputPort(name).FixValue(fresh, block.GetInputPort(name).Eval(context))
    np.testing.assert_array_equal(block.GetOutputPort("actuation_demanded").Eval(fresh),
                                  expected)


# --- unwrapping --------------------------------------------------------------------------

@pytest.mark.parametrize("reference", [0.0, 0.3, -4.0, 123.456, -TWO_PI * 50])
@pytest.mark.parametrize("offset", [-3.1, -1.0, 0.0, 0.5, 3.1])
@pytest.mark.parametrize("turns", [-7, -1, 0, 1, 3])
def test_nearest_branch_recovers_the_offset(reference, offset, turns):
    angle = reference + offset + TWO_PI * turns
    assert nearest_branch(angle, reference) == pytest.approx(reference + offset, abs=1e-9)


def test_nearest_branch_half_turn_ties_and_range():
    """The result lies in ``[reference − π, reference + π)``: the tie at +π goes down."""
    for reference in (0.0, 2.0, -9.0):
        assert nearest_branch(reference + math.pi, reference) == pytest.approx(
            reference - math.pi, abs=1e-12)
        assert nearest_branch(reference - math.pi, reference) == pytest.approx(
            reference - math.pi, abs=1e-12)
        assert nearest_branch(reference + math.pi - 1e-9, reference) == pytest.approx(
            reference + math.pi - 1e-9, abs=1e-12)


def test_nearest_branch_autodiff_has_unit_derivative():
    angle = AutoDiffXd(0.2 + 3 * TWO_PI, [1.0, 0.0])
    reference = AutoDiffXd(0.1, [0.0, 1.0])
    result = nearest_branch(angle, reference)
    assert result.value() == pytest.approx(0.2, abs=1e-12)
    np.testing.assert_array_equal(result.derivatives(), [1.0, 0.0])


# --- task-space laws: the setpoint speed limit and eq. 19 --------------------------------

def test_setpoint_speed_limit_branch():
    kp, kd, limit = 4.0, 4.0, 0.25
    velocity = np.array([0.05, -0.02])
    for target, limited in (((0.03, 0.04), False),     # Kp/Kd |e| = 0.05 m/s < 0.25
                            ((0.15, 0.2), False),      # 0.25 m/s exactly: not limited
                            ((3.0, -4.0), True)):      # 5 m/s: scaled down to 0.25
        e = np.array(target)
        command = e * (limit / np.linalg.norm(e)) if limited else (kp / kd) * e
        np.testing.assert_allclose(
            setpoint_acceleration(e, np.zeros(2), velocity, kp, kd, limit),
            kd * (command - velocity), rtol=1e-14)


def test_trajectory_law_eq19_each_term():
    reference = np.array([1.0, -2.0, 0.3, 0.4, 0.05, -0.07])
    position, velocity = np.array([0.9, -1.7]), np.array([0.2, 0.6])
    kp, kd = 2.25, 3.0
    np.testing.assert_allclose(
        trajectory_acceleration(reference, position, velocity, kp, kd),
        [0.05 + 3.0 * 0.1 + 2.25 * 0.1, -0.07 + 3.0 * (-0.2) + 2.25 * (-0.3)], rtol=1e-14)
