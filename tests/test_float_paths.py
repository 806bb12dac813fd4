"""The float fast paths of the blocks' arithmetic are the generic (AutoDiffXd) path's formula.

The hot functions test ``type(x) is float`` and then skip a ``value_of``/``scalar_math`` call,
a clip or numpy's ufunc; on AutoDiffXd they take the generic path. AutoDiffXd's value is
computed with the same double operations (and the same libm functions), so the float result
must equal the AutoDiffXd value **bit for bit**, over random states on every preset.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from multibody_reference import random_state
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff

from spherobot_drake.control.pointing import AngleMapperConfig, pointing_law, resolved_config
from spherobot_drake.control.tilt import (
    tilt_constants,
    tilt_direction,
    tilt_from_vector,
    tilt_vector_pair,
)
from spherobot_drake.dynamics import RobotModel, pfl_torque, state_derivatives
from spherobot_drake.presets import presets
from spherobot_drake.rotations import rotation_rows, wrap_to_pi

PRESETS = {preset.name: preset.params for preset in presets()}


def autodiff(values) -> list:
    """``values`` as AutoDiffXd scalars with independent unit derivatives."""
    return InitializeAutoDiff(np.asarray(values, dtype=float)).reshape(-1).tolist()


def value(x) -> float:
    return x.value() if isinstance(x, AutoDiffXd) else x


def flat_values(nested) -> list:
    """Every scalar of a nest of tuples/lists/arrays, as float values."""
    if isinstance(nested, (tuple, list, np.ndarray)):
        return [v for item in nested for v in flat_values(item)]
    return [value(nested)]


def test_wrap_to_pi_float_path_is_the_numpy_path_bit_for_bit():
    rng = np.random.default_rng(5)
    angles = np.concatenate([rng.uniform(-50.0, 50.0, 2000), rng.normal(0.0, 1e6, 200),
                             [math.pi, -math.pi, 3 * math.pi, 0.0, -0.0, 1e299, -1e299]])
    for angle in angles.tolist():
        fast = wrap_to_pi(angle)
        assert type(fast) is float
        generic = wrap_to_pi(AutoDiffXd(angle, [1.0]))
        assert fast == generic.value()
        assert fast == angle - 2.0 * np.pi * np.floor((angle + np.pi) / (2.0 * np.pi))
        if abs(angle) < 1e6:
            assert -math.pi <= fast < math.pi
    # Not finite: numpy's path (math.floor would raise).
    with np.errstate(invalid="ignore"):
        assert math.isnan(wrap_to_pi(math.nan)) and math.isnan(wrap_to_pi(math.inf))


def test_tilt_direction_and_tilt_from_vector_floats_are_the_autodiff_values():
    rng = np.random.default_rng(6)
    pairs = [*rng.normal(0.0, 2.0, (500, 2)).tolist(), [0.0, 0.0], [0.0, 1.0], [-1.0, 0.0],
             [0.0, -0.0]]
    for u_d, v_d in pairs:
        ad_u, ad_v = autodiff([u_d, v_d])
        assert tilt_direction(u_d, v_d) == tilt_direction(ad_u, ad_v).value()
        fast = tilt_from_vector(np.array([u_d, v_d]))
        generic = tilt_from_vector(np.array([ad_u, ad_v], dtype=object))
        assert fast.tolist() == flat_values(generic)


@pytest.mark.parametrize("name", PRESETS)
def test_dynamics_floats_are_the_autodiff_values_on_every_preset(name):
    """Plant derivative, PFL torque and the tilt law: float path == AutoDiffXd values."""
    params = PRESETS[name]
    model = RobotModel(params)
    rng = np.random.default_rng(7)
    constants = tilt_constants(params)
    for _ in range(40):
        state = random_state(rng)
        torque = rng.uniform(-5.0, 5.0, 2).tolist()
        u = rng.normal(0.0, 50.0, 2).tolist()
        ad_state = np.array(autodiff(state), dtype=object)
        fast = state_derivatives(model, state, torque).tolist()
        assert fast == flat_values(state_derivatives(model, ad_state, autodiff(torque)))
        assert (pfl_torque(model, state, u).tolist()
                == flat_values(pfl_torque(model, ad_state, autodiff(u))))
        accel = rng.normal(0.0, 3.0, 2)
        tilt, saturated = tilt_vector_pair(params, accel, 0.5, constants)
        ad_tilt, ad_saturated = tilt_vector_pair(params, np.array(autodiff(accel)), 0.5,
                                                 constants)
        assert tilt.tolist() == flat_values(ad_tilt) and saturated == ad_saturated


@pytest.mark.parametrize("name", PRESETS)
def test_pointing_law_floats_are_the_autodiff_values_on_every_preset(name):
    """Including states whose rates and targets leave the rate box (the clip's path) and
    states in the damped band near the keyhole."""
    params = PRESETS[name]
    config = resolved_config(AngleMapperConfig(), params, params.torque_limits, 0.5)
    rng = np.random.default_rng(8)
    clipped = 0
    for k in range(200):
        quaternion = rng.normal(size=4)
        R_IS = rotation_rows(quaternion / np.linalg.norm(quaternion))
        omega = rng.normal(0.0, 2.0 if k % 2 else 20.0, 3).tolist()
        z_d = rng.normal(size=3)
        z_d = (z_d / np.linalg.norm(z_d)).tolist()
        alpha_P = (math.acos(10 ** rng.uniform(-4, 0)) * rng.choice([-1.0, 1.0])
                   if k % 3 == 0 else rng.uniform(-7.0, 7.0))
        alpha = [rng.uniform(-7.0, 7.0), alpha_P]
        rates = rng.uniform(-1.2, 1.2, 2) * config.rate_limit
        fast = pointing_law(R_IS, omega, z_d, alpha, rates.tolist(), config)
        ad_R = [autodiff(row) for row in R_IS]
        generic = pointing_law(ad_R, autodiff(omega), autodiff(z_d), autodiff(alpha),
                               autodiff(rates), config)
        assert flat_values(fast) == flat_values(generic)
        clipped += max(abs(x) for x in fast.alpha_rate_target) == config.rate_limit
    assert clipped > 10  # the clip's path is exercised
