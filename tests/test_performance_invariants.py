"""The speed-ups must not change results: caches never return stale values."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.dynamics import (
    RobotModel,
    mass_matrix_and_forces,
    pfl_torque,
    shared_model,
    state_derivatives,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.rotations import quaternion_from_rotation, rotation_from_euler_xyz


def _states(count, seed=0):
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        state = np.zeros(13)
        state[0:2] = rng.uniform(-1, 1, 2)
        state[2:6] = quaternion_from_rotation(rotation_from_euler_xyz(*rng.uniform(-1, 1, 3)))
        state[6:8] = rng.uniform(-1, 1, 2)
        state[8:13] = rng.uniform(-2, 2, 5)
        states.append(state)
    return states


def test_mass_matrix_cache_is_bit_identical_and_never_stale():
    cached = RobotModel()
    for state in _states(20):
        cached.clear_equation_cache()
        fresh = mass_matrix_and_forces(cached, state)          # miss: computed
        again = mass_matrix_and_forces(cached, state)          # hit
        for a, b in zip(fresh, again):
            assert np.array_equal(a, b)
        # A changed state (even in the last bit) gives new values, not the cached ones.
        nudged = state.copy()
        nudged[12] = np.nextafter(nudged[12], np.inf)
        M_nudged, f_nudged = mass_matrix_and_forces(cached, nudged)
        reference = RobotModel()
        M_ref, f_ref = mass_matrix_and_forces(reference, nudged)
        assert np.array_equal(M_nudged, M_ref) and np.array_equal(f_nudged, f_ref)
        # The cache must not be corrupted by callers writing into returned arrays.
        M_nudged[:] = 0.0
        assert np.array_equal(mass_matrix_and_forces(cached, nudged)[0], M_ref)


def test_state_derivatives_and_pfl_agree_with_and_without_cache_in_any_order():
    shared = RobotModel()
    for state in _states(10, seed=1):
        torque, u = np.array([0.1, -0.2]), np.array([2.0, -1.0])
        tau_first = pfl_torque(shared, state, u)                # fills the cache
        x_dot = state_derivatives(shared, state, torque)         # served from it
        clean = RobotModel()
        assert np.array_equal(x_dot, state_derivatives(clean, state, torque))
        clean.clear_equation_cache()
        assert np.array_equal(tau_first, pfl_torque(clean, state, u))


def test_shared_model_is_per_parameter_value():
    assert shared_model(RobotParams()) is shared_model(RobotParams())
    assert shared_model(RobotParams(pendulum_mass=2.5)) is not shared_model(RobotParams())


def test_autodiff_cache_is_keyed_on_values_and_derivatives_and_matches_float():
    model = RobotModel()
    state = _states(1, seed=2)[0]
    x_ad = InitializeAutoDiff(state).ravel()
    torque = np.array([0.1, -0.2])
    first = state_derivatives(model, x_ad, torque)
    values = ExtractValue(first).ravel()
    np.testing.assert_allclose(values, state_derivatives(RobotModel(), state, list(torque)),
                               rtol=0, atol=1e-13)
    # The same AutoDiffXd state (a new array: the PFL block's input port) hits the cache:
    # the stored equations are the ones of the first call.
    key = model.cached_state_key
    assert key is not None and key != state.tobytes()
    hit = mass_matrix_and_forces(model, InitializeAutoDiff(state).ravel())
    assert model.cached_state_key == key
    fresh = mass_matrix_and_forces(RobotModel(), x_ad)
    for a, b in zip(hit, fresh):
        assert np.array_equal(ExtractValue(a), ExtractValue(b))
        assert np.array_equal(ExtractGradient(a), ExtractGradient(b))
    # Equal values but other derivatives (a scaled seed) are a new key and new gradients.
    scaled = InitializeAutoDiff(state, gradient=2.0 * np.eye(13)).ravel()
    M_scaled, _ = mass_matrix_and_forces(model, scaled)
    assert model.cached_state_key != key
    np.testing.assert_array_equal(ExtractValue(M_scaled), ExtractValue(hit[0]))
    np.testing.assert_allclose(ExtractGradient(M_scaled), 2.0 * ExtractGradient(hit[0]),
                               rtol=1e-14, atol=1e-14)
    # The float state after an AutoDiffXd one is computed afresh (its own key).
    M_float, _ = mass_matrix_and_forces(model, state)
    assert model.cached_state_key == state.tobytes()
    np.testing.assert_allclose(M_float, ExtractValue(hit[0]), rtol=0, atol=1e-15)


def test_angle_mapper_outputs_follow_changed_inputs():
    mapper = PendulumAngleMapper(mode="paper")
    context = mapper.CreateDefaultContext()
    states = _states(3, seed=3)
    results = []
    for state in states:
        mapper.GetInputPort("state").FixValue(context, state)
        mapper.GetInputPort("tilt_vector").FixValue(context, np.array([0.3, 0.5]))
        results.append((mapper.GetOutputPort("alpha_desired").Eval(context),
                        mapper.GetOutputPort("alpha_rate_desired").Eval(context)))
    for state, (alpha, rate) in zip(states, results):
        fresh = PendulumAngleMapper(mode="paper")
        c = fresh.CreateDefaultContext()
        fresh.GetInputPort("state").FixValue(c, state)
        fresh.GetInputPort("tilt_vector").FixValue(c, np.array([0.3, 0.5]))
        assert np.array_equal(alpha, fresh.GetOutputPort("alpha_desired").Eval(c))
        assert np.array_equal(rate, fresh.GetOutputPort("alpha_rate_desired").Eval(c))


def test_python_cache_entry_computes_once_per_context_and_follows_inputs():
    from pydrake.systems.framework import LeafSystem

    from spherobot_drake.caching import declare_python_cache_entry

    calls = []

    class Doubler(LeafSystem):
        def __init__(self):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", 2)
            entry = declare_python_cache_entry(
                self, "doubled", lambda c, v: (calls.append(1), v.set_value(2 * self.u.Eval(c))))
            self.DeclareVectorOutputPort("a", 2, lambda c, o: o.SetFromVector(entry.Eval(c)))
            self.DeclareVectorOutputPort("b", 2, lambda c, o: o.SetFromVector(-entry.Eval(c)))

    system = Doubler()
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [1.0, 2.0])
    a, b = (system.GetOutputPort(n).Eval(context) for n in ("a", "b"))
    assert len(calls) == 1 and a.tolist() == [2.0, 4.0] and b.tolist() == [-2.0, -4.0]
    system.get_input_port().FixValue(context, [3.0, 0.5])
    assert system.GetOutputPort("b").Eval(context).tolist() == [-6.0, -1.0]
    assert system.GetOutputPort("a").Eval(context).tolist() == [6.0, 1.0] and len(calls) == 2
