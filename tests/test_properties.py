"""Property tests (hypothesis) on the pure functions of the controller and the core."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.autodiffutils import ExtractValue, InitializeAutoDiff

from spherobot_drake import RobotParams
from spherobot_drake.control.angle_mapper import (
    actuator_angles_for_axis,
    actuator_angles_for_tilt,
    pendulum_axis_desired,
    pendulum_axis_from_tilt_vector,
)
from spherobot_drake.control.tilt import (
    peak_acceleration_tilt,
    tilt_acceleration,
    tilt_direction,
    tilt_for_acceleration,
)
from spherobot_drake.monitor import gimbal_distance
from spherobot_drake.rotations import (
    euler_xyz_from_rotation,
    nearest_branch,
    quaternion_from_rotation,
    rot_x,
    rot_y,
    rotation_from_euler_xyz,
    rotation_from_quaternion,
)

PARAMS = RobotParams()
finite = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
unit_quaternion = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: np.linalg.norm(q) > 0.1).map(lambda q: np.array(q) / np.linalg.norm(q))


@settings(max_examples=200, deadline=None)
@given(q=unit_quaternion, beta1=st.floats(0.0, 1.2), beta2=st.floats(-np.pi, np.pi),
       alpha_now=st.tuples(finite, finite))
def test_extraction_reproduces_the_commanded_pendulum_axis(q, beta1, beta2, alpha_now):
    R_IS = rotation_from_quaternion(q)
    alpha_d, _ = actuator_angles_for_tilt(R_IS, np.zeros(3), beta1, beta2, np.array(alpha_now))
    axis = R_IS @ rot_x(alpha_d[0]) @ rot_y(alpha_d[1]) @ np.array([0.0, 0.0, 1.0])
    n = R_IS.T @ pendulum_axis_desired(beta1, beta2)
    if np.hypot(n[1], n[2]) > 1e-6:          # αD is undefined only at the gimbal lock itself
        np.testing.assert_allclose(axis, pendulum_axis_desired(beta1, beta2), atol=1e-10)
    # Both angles are on the branch nearest the present ones (continuous rotation).
    assert np.all(np.abs(alpha_d - np.array(alpha_now)) <= np.pi + 1e-9)


@settings(max_examples=300, deadline=None)
@given(angle=finite, reference=finite)
def test_nearest_branch_is_within_pi_and_differs_by_whole_turns(angle, reference):
    moved = nearest_branch(angle, reference)
    assert abs(moved - reference) <= np.pi + 1e-9
    turns = (moved - angle) / (2 * np.pi)
    assert abs(turns - round(turns)) < 1e-9


@settings(max_examples=300, deadline=None)
@given(beta=st.floats(0.0, 1.3))
def test_tilt_from_acceleration_inverts_the_tilt_relation(beta):
    accel = tilt_acceleration(PARAMS, beta)
    solution = tilt_for_acceleration(PARAMS, accel, max_tilt=np.pi / 2)
    if beta <= peak_acceleration_tilt(PARAMS):
        assert abs(solution.beta1 - beta) < 1e-9
    assert 0.0 <= solution.beta1 <= np.pi / 2
    limited = tilt_for_acceleration(PARAMS, accel, max_tilt=0.3)
    assert limited.beta1 == min(solution.beta1, 0.3)


@settings(max_examples=300, deadline=None)
@given(u=finite, v=finite)
def test_tilt_direction_puts_the_mass_toward_the_demand(u, v):
    if np.hypot(u, v) < 1e-6:
        return
    beta2 = tilt_direction(u, v)
    mass = -pendulum_axis_desired(0.3, beta2)[:2]     # horizontal part of the COM direction
    cosine = mass @ np.array([u, v]) / (np.linalg.norm(mass) * np.hypot(u, v))
    assert cosine > 1 - 1e-12


@settings(max_examples=200, deadline=None)
@given(phi=st.floats(-3.1, 3.1), theta=st.floats(-1.5, 1.5), psi=st.floats(-3.1, 3.1))
def test_euler_and_quaternion_round_trips(phi, theta, psi):
    R = rotation_from_euler_xyz(phi, theta, psi)
    np.testing.assert_allclose(rotation_from_euler_xyz(*euler_xyz_from_rotation(R)), R,
                               atol=1e-12)
    np.testing.assert_allclose(rotation_from_quaternion(quaternion_from_rotation(R)), R,
                               atol=1e-12)


@given(alpha_P=finite)
def test_gimbal_distance_float_path_equals_the_array_path(alpha_P):
    scalar = gimbal_distance(alpha_P)
    assert isinstance(scalar, float) and 0.0 <= scalar <= np.pi / 2
    assert abs(scalar - float(gimbal_distance(np.array([alpha_P]))[0])) < 1e-12


@given(q=unit_quaternion, omega=st.tuples(finite, finite, finite),
       tilt=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
       alpha_now=st.tuples(finite, finite))
@settings(max_examples=200)
def test_mapper_scalar_path_equals_the_autodiff_path(q, omega, tilt, alpha_now):
    """The float path (math module) and the AutoDiffXd path (pydrake.math) of the mapper are
    one code; their values agree."""
    R_IS = rotation_from_quaternion(q)
    z_d = pendulum_axis_from_tilt_vector(np.array(tilt))
    alpha, rate = actuator_angles_for_axis(R_IS, np.array(omega), z_d, np.array(alpha_now))
    as_ad = [InitializeAutoDiff(np.asarray(a, dtype=float)).reshape(np.shape(a))
             for a in (R_IS, np.array(omega), z_d, np.array(alpha_now))]
    alpha_ad, rate_ad = actuator_angles_for_axis(*as_ad)
    np.testing.assert_allclose(ExtractValue(alpha_ad).ravel(), alpha, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ExtractValue(rate_ad).ravel(), rate, rtol=1e-12, atol=1e-12)
