"""Tilt <-> acceleration relation (eq. 13–17) and the β2 convention (eq. 18, 20)."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from spherobot_drake.control.tilt import (
    peak_acceleration_tilt,
    planar_magnitude,
    rolling_inertia,
    tilt_acceleration,
    tilt_direction,
    tilt_for_acceleration,
    tilt_slope,
)
from spherobot_drake.dynamics import RobotModel, mass_matrix_and_forces
from spherobot_drake.params import RobotParams
from spherobot_drake.rotations import rot_x, rot_z

PARAMS = RobotParams()
E_Z = np.array([0.0, 0.0, 1.0])


def test_acceleration_closed_form_default_robot():
    # r m g d = 0.2*2*9.81*0.12 = 0.47088; J + M r² = 0.04 + 4*0.04 = 0.2; m r d = 0.048.
    beta = 0.3
    expected = 0.47088 * np.sin(beta) / (0.2 - 0.048 * np.cos(beta))
    assert tilt_acceleration(PARAMS, beta) == pytest.approx(expected, rel=1e-14)
    expected_x = 0.47088 * np.sin(beta) / (0.2 + 0.004 - 0.048 * np.cos(beta))
    assert tilt_acceleration(PARAMS, beta, axis="x") == pytest.approx(expected_x, rel=1e-14)
    assert rolling_inertia(PARAMS, "y") == 0.04
    assert rolling_inertia(PARAMS, "x") == pytest.approx(0.044, abs=1e-15)
    with pytest.raises(ValueError, match="axis"):
        tilt_acceleration(PARAMS, beta, axis="z")


@pytest.mark.parametrize("axis", ["y", "x"])
@pytest.mark.parametrize("beta1", [0.05, 0.3, 0.5, 1.0])
def test_relation_matches_full_dynamics(axis, beta1):
    """Hold the pendulum fixed in I (from rest): the unactuated rows of M ν̇ = f give a."""
    model = RobotModel(PARAMS)
    state = np.zeros(13)
    state[2] = 1.0
    if axis == "y":     # mass toward +y: αD = β1; shell rolls about x, spar stays put
        state[6] = beta1
        M, f = mass_matrix_and_forces(model, state)
        rate = f[0] / (M[0, 0] - M[0, 3])
        nu_dot = np.array([rate, 0.0, 0.0, -rate, 0.0])
        accel = -PARAMS.radius * rate
    else:               # mass toward +x: αP = −β1; shell and spar roll about y
        state[7] = -beta1
        M, f = mass_matrix_and_forces(model, state)
        rate = f[1] / (M[1, 1] - M[1, 4])
        nu_dot = np.array([0.0, rate, 0.0, 0.0, -rate])
        accel = PARAMS.radius * rate
    np.testing.assert_allclose((M @ nu_dot - f)[:3], 0.0, atol=1e-14)
    assert accel > 0.0  # toward the mass
    assert tilt_acceleration(PARAMS, beta1, axis=axis) == pytest.approx(accel, rel=1e-13)


def test_inverse_round_trips_on_grid():
    betas = np.linspace(0.0, 1.25, 251)
    errors = [abs(tilt_for_acceleration(PARAMS, tilt_acceleration(PARAMS, b), np.pi / 2).beta1
                  - b) for b in betas]
    assert max(errors) < 1e-12
    for b in betas[betas <= 0.5]:
        solution = tilt_for_acceleration(PARAMS, tilt_acceleration(PARAMS, b), 0.5)
        assert abs(solution.beta1 - b) < 1e-12


def test_inverse_round_trips_other_robot():
    params = PARAMS.replace(radius=0.3, pendulum_offset=0.2, pendulum_mass=3.0)
    for b in np.linspace(0.01, 1.0, 50):
        a = tilt_acceleration(params, b)
        assert abs(tilt_for_acceleration(params, a, 1.5).beta1 - b) < 1e-12


def test_saturation():
    a_max = tilt_acceleration(PARAMS, 0.5)
    inside = tilt_for_acceleration(PARAMS, 0.999 * a_max, 0.5)
    assert not inside.saturated and inside.beta1 < 0.5
    at_limit = tilt_for_acceleration(PARAMS, 1.001 * a_max, 0.5)
    assert at_limit.saturated and at_limit.beta1 == 0.5
    unreachable = tilt_for_acceleration(PARAMS, 100.0, 0.5)
    assert unreachable.saturated and unreachable.beta1 == 0.5
    # Beyond the tilt of peak acceleration a larger tilt gives less: stop at β*.
    beta_star = peak_acceleration_tilt(PARAMS)
    assert beta_star == pytest.approx(np.arccos(0.048 / 0.2), rel=1e-15)
    peak = tilt_for_acceleration(PARAMS, 100.0, np.pi / 2)
    assert peak.saturated and peak.beta1 == beta_star
    for accel in (0.0, -1.0):
        zero = tilt_for_acceleration(PARAMS, accel, 0.5)
        assert zero.beta1 == 0.0 and not zero.saturated
    with pytest.raises(ValueError, match="accel"):
        tilt_for_acceleration(PARAMS, float("nan"), 0.5)


def test_small_angle_slope():
    k = tilt_slope(PARAMS)
    assert k == pytest.approx(0.47088 / 0.152, rel=1e-14)
    for beta in (1e-4, 1e-3):
        assert tilt_acceleration(PARAMS, beta) / beta == pytest.approx(k, rel=beta ** 2)
    assert tilt_for_acceleration(PARAMS, k * 1e-5, 0.5).beta1 == pytest.approx(1e-5, rel=1e-9)


def test_inverse_autodiff_derivative_is_reciprocal_slope():
    beta = 0.37
    a = tilt_acceleration(PARAMS, AutoDiffXd(beta, [1.0]))
    slope = a.derivatives()[0]
    solution = tilt_for_acceleration(PARAMS, AutoDiffXd(a.value(), [1.0]), 0.5)
    assert solution.beta1.value() == pytest.approx(beta, abs=1e-12)
    assert solution.beta1.derivatives()[0] == pytest.approx(1.0 / slope, rel=1e-12)
    saturated = tilt_for_acceleration(PARAMS, AutoDiffXd(5.0, [1.0]), 0.5)
    assert saturated.beta1.value() == 0.5 and saturated.beta1.derivatives()[0] == 0.0


@pytest.mark.parametrize("heading", np.arange(8) * np.pi / 4)
def test_beta2_convention_mass_and_acceleration_along_command(heading):
    u_d, v_d = 0.7 * np.cos(heading), 0.7 * np.sin(heading)
    beta1 = 0.3
    beta2 = tilt_direction(u_d, v_d)
    assert -np.pi <= beta2 < np.pi
    mass = -PARAMS.pendulum_offset * (rot_z(beta2) @ rot_x(beta1) @ E_Z)
    horizontal = mass[:2]
    cos_angle = horizontal @ [u_d, v_d] / (np.linalg.norm(horizontal) * 0.7)
    assert cos_angle > 1.0 - 1e-12
    assert np.sin(beta2) == pytest.approx(-np.cos(heading), abs=1e-15)
    assert np.cos(beta2) == pytest.approx(np.sin(heading), abs=1e-15)


def test_beta2_at_zero_and_autodiff():
    assert tilt_direction(0.0, 0.0) == -np.pi / 2
    zero = tilt_direction(AutoDiffXd(0.0, [1.0, 0.0]), AutoDiffXd(0.0, [0.0, 1.0]))
    assert zero.value() == -np.pi / 2 and np.all(zero.derivatives() == 0.0)
    beta2 = tilt_direction(AutoDiffXd(1.0, [1.0, 0.0]), AutoDiffXd(1.0, [0.0, 1.0]))
    assert beta2.value() == pytest.approx(np.pi / 4 - np.pi / 2, abs=1e-15)
    np.testing.assert_allclose(beta2.derivatives(), [-0.5, 0.5], atol=1e-15)


def test_planar_magnitude():
    assert planar_magnitude(3.0, 4.0) == 5.0
    zero = planar_magnitude(AutoDiffXd(0.0, [1.0]), AutoDiffXd(0.0, [1.0]))
    assert zero.value() == 0.0 and np.all(np.isfinite(zero.derivatives()))


def test_tilt_vector_is_the_polar_tilt_and_smooth_through_zero_demand():
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    from spherobot_drake.control.tilt import (
        tilt_from_vector,
        tilt_slope,
        tilt_vector,
        tilt_vector_for_acceleration,
    )
    for accel in ([0.3, -0.4], [-1.0, 0.2], [2.0, 2.0]):
        vector, saturated = tilt_vector_for_acceleration(PARAMS, np.array(accel), 0.5)
        beta1, beta2 = tilt_from_vector(vector)
        expected = tilt_for_acceleration(PARAMS, np.hypot(*accel), 0.5)
        assert beta1 == pytest.approx(expected.beta1, abs=1e-15)
        assert saturated == expected.saturated
        assert beta2 == pytest.approx(tilt_direction(*accel), abs=1e-15)
        np.testing.assert_allclose(tilt_vector(beta1, beta2), vector, atol=1e-15)
    # At zero demand the derivative exists and is 1/k (the polar pair has none).
    vector, _ = tilt_vector_for_acceleration(
        PARAMS, InitializeAutoDiff(np.zeros(2)).reshape(-1), 0.5)
    np.testing.assert_allclose(ExtractGradient(vector), np.eye(2) / tilt_slope(PARAMS),
                               rtol=1e-15)
    small, _ = tilt_vector_for_acceleration(PARAMS, np.array([1e-7, 0.0]), 0.5)
    assert small[0] == pytest.approx(1e-7 / tilt_slope(PARAMS), rel=1e-6)
