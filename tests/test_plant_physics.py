"""The plant's physics, checked against independent routes (issue: the constrained plant)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from spherobot_drake.dynamics import (
    RobotModel,
    StateIndex,
    energy,
    mass_matrix_and_forces,
    planar_velocity,
    state_derivatives,
    velocity_derivatives,
)
from spherobot_drake.paper_model import (
    euler_rate_matrix,
    gamma_from_state,
    paper_accelerations,
    state_from_gamma,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant
from spherobot_drake.rotations import cross3, rot_x, rot_y, rotation_from_quaternion
from spherobot_drake.validation import NonFiniteStateError

FRICTIONLESS = RobotParams(spar_viscous=0.0, pendulum_viscous=0.0)
#: Non-default, asymmetric parameters (with Coulomb friction) so that swapped axes would show.
ODD = RobotParams(radius=0.25, shell_mass=1.1, shell_inertia=(0.05, 0.045, 0.04),
                  spar_mass=0.7, spar_inertia=(0.003, 0.005, 0.006), pendulum_mass=2.6,
                  pendulum_offset=0.15, pendulum_inertia=(0.002, 0.003, 0.004),
                  spar_viscous=0.02, pendulum_viscous=0.03, spar_coulomb=0.05,
                  pendulum_coulomb=0.04, coulomb_smoothing=0.2)


def random_gamma(rng: np.random.Generator, model: RobotModel, max_theta: float = 1.2):
    """A random constraint-consistent (γ, γ̇) with |θ| < max_theta."""
    gamma = np.r_[rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi),
                  rng.uniform(-max_theta, max_theta), rng.uniform(-np.pi, np.pi),
                  rng.uniform(-4, 4, 2)]
    euler_rates = rng.normal(size=3)
    omega = euler_rate_matrix(gamma[2], gamma[3]) @ euler_rates
    gamma_dot = np.r_[planar_velocity(model, omega), euler_rates, rng.normal(size=2)]
    return gamma, gamma_dot


def make_plant_diagram(params: RobotParams, torque=(0.0, 0.0), log_period: float = 0.05):
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", SphericalRobotPlant(params))
    source = builder.AddNamedSystem("torque", ConstantVectorSource(np.asarray(torque, float)))
    builder.Connect(source.get_output_port(), plant.GetInputPort("actuation"))
    logger = LogVectorOutput(plant.GetOutputPort("state"), builder, log_period)
    return builder.Build(), plant, logger


def simulate_plant(params, state0, duration, accuracy=1e-10, torque=(0.0, 0.0)):
    diagram, plant, logger = make_plant_diagram(params, torque)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.set_state(plant.GetMyMutableContextFromRoot(context), state0)
    integrator = ResetIntegratorFromFlags(simulator, "runge_kutta5", 0.05)
    integrator.set_target_accuracy(accuracy)
    simulator.AdvanceTo(duration)
    log = logger.FindLog(context)
    return log.sample_times(), log.data().T


def _read_only(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for array in arrays:
        array.setflags(write=False)
    return arrays


@functools.cache
def energy_run() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(state0, times, states)`` of a 20 s frictionless, torque-free run (RK5, accuracy
    1e-11) from a random state (seed 7, ``|θ| < 0.8``); read-only, made once per process
    (also used by ``benchmarks/physics_checks.py``)."""
    model = RobotModel(FRICTIONLESS)
    gamma, gamma_dot = random_gamma(np.random.default_rng(7), model, max_theta=0.8)
    state0 = state_from_gamma(model, gamma, gamma_dot)
    return _read_only(state0, *simulate_plant(FRICTIONLESS, state0, 20.0, accuracy=1e-11))


@functools.cache
def rolling_run() -> tuple[np.ndarray, np.ndarray]:
    """``(times, states)`` of 60 s of frictionless rolling along +x at 0.15 m/s with the
    pendulum swinging (``α_P(0) = 0.3`` rad), RK5 at accuracy 1e-10; read-only, made once per
    process (also used by ``benchmarks/physics_checks.py``)."""
    params = FRICTIONLESS
    state0 = np.zeros(13)
    state0[StateIndex.QUATERNION] = [1, 0, 0, 0]
    state0[StateIndex.OMEGA] = [0.0, 0.15 / params.radius, 0.0]   # 0.15 m/s along +x
    state0[StateIndex.ALPHA_P] = 0.3                              # and a swinging pendulum
    return _read_only(*simulate_plant(params, state0, 60.0, accuracy=1e-10))


def test_energy_is_conserved_without_friction_or_torque():
    model = RobotModel(FRICTIONLESS)
    state0, times, states = energy_run()
    assert times[-1] == pytest.approx(20.0)
    totals = np.array([sum(energy(model, s)) for s in states])
    kinetic0 = energy(model, state0)[0]
    assert kinetic0 > 0.1  # a real motion, not a state at rest
    drift = np.max(np.abs(totals - totals[0])) / abs(totals[0])
    # 7.7e-13 measured; a derivative evaluated at a stale state after RK5's rejected steps
    # (the plant reading its own state port) gave 4.7e-9.
    assert drift < 1e-11, drift
    # Relative to the kinetic energy too (U dominates |K + U|).
    assert np.max(np.abs(totals - totals[0])) / kinetic0 < 1e-9
    # Quaternion stays unit length.
    norms = np.linalg.norm(states[:, StateIndex.QUATERNION], axis=1)
    assert np.max(np.abs(norms - 1.0)) < 1e-9
    # Rolling constraint along the run: the contact point's velocity ṗ + ω × (−r e_z) = 0.
    residual = 0.0
    for s in states:
        xdot = state_derivatives(model, s, np.zeros(2))
        contact = np.r_[xdot[0:2], 0.0] + cross3(s[StateIndex.OMEGA], [0, 0, -model.radius])
        residual = max(residual, np.max(np.abs(contact)))
    assert residual < 1e-9, residual


def test_rolling_constraint_residual_and_contact_point_at_rest():
    """ẋ, ẏ the plant integrates equal r ω × e_z, i.e. the contact point has zero velocity."""
    model = RobotModel(ODD)
    rng = np.random.default_rng(3)
    for _ in range(20):
        gamma, gamma_dot = random_gamma(rng, model)
        state = state_from_gamma(model, gamma, gamma_dot)
        xdot = state_derivatives(model, state, rng.normal(size=2))
        omega = state[StateIndex.OMEGA]
        centre_velocity = np.r_[xdot[0:2], 0.0]
        contact_velocity = centre_velocity + cross3(omega, [0.0, 0.0, -model.radius])
        assert np.max(np.abs(contact_velocity)) < 1e-15
        # The paper's Pfaffian form A(γ) γ̇ = 0 on the plant's output (eq. 8).
        g, gd = gamma_from_state(model, state)
        E = euler_rate_matrix(g[2], g[3])
        residual = np.r_[gd[0] - model.radius * (E @ gd[2:5])[1],
                         gd[1] + model.radius * (E @ gd[2:5])[0]]
        assert np.max(np.abs(residual)) < 1e-12


def gamma_form_error(params: RobotParams, count: int = 100, seed: int = 11) -> float:
    """Largest relative difference between the plant's accelerations, mapped to γ̈, and the
    paper's γ-form (eq. 11, ``paper_accelerations``) at ``count`` random states (|θ| < 1.2)
    and torques (also run by ``benchmarks/physics_checks.py``)."""
    model = RobotModel(params)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(count):
        gamma, gamma_dot = random_gamma(rng, model, max_theta=1.2)
        tau = rng.normal(scale=0.5, size=2)
        expected = paper_accelerations(params, gamma, gamma_dot, tau)
        state = state_from_gamma(model, gamma, gamma_dot)
        nu_dot = velocity_derivatives(model, state, tau)
        # Map ω̇_S back to Euler accelerations: ω̇ = E η̈ + Ė η̇.
        E = euler_rate_matrix(gamma[2], gamma[3])
        u1, u2, u3 = E.T
        phi_dot, theta_dot, psi_dot = gamma_dot[2:5]
        shell_bias = (theta_dot * cross3(phi_dot * u1, u2)
                      + psi_dot * cross3(phi_dot * u1 + theta_dot * u2, u3))
        euler_acc = np.linalg.solve(E, nu_dot[:3] - shell_bias)
        actual = np.r_[model.radius * nu_dot[1], -model.radius * nu_dot[0], euler_acc,
                       nu_dot[3:]]
        worst = max(worst, np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))
    return worst


@pytest.mark.parametrize("params", [RobotParams(), ODD], ids=["default", "odd"])
def test_plant_accelerations_equal_the_papers_gamma_form(params):
    worst = gamma_form_error(params)
    assert worst < 1e-9, worst


def test_paper_form_refuses_the_euler_singularity():
    gamma = np.array([0, 0, 0.3, np.pi / 2, 0.1, 0, 0])
    with pytest.raises(ValueError, match="cos\\(theta\\)"):
        paper_accelerations(RobotParams(), gamma, np.zeros(7), np.zeros(2))


@pytest.mark.parametrize("axis", ["y", "x"])
@pytest.mark.parametrize("beta1", [0.02, 0.1, 0.4])
def test_tilt_relation_matches_full_model(axis, beta1):
    """At rest, pendulum held at β1 from the vertical (ω̇_P = 0): a = r m g d sin β1 / (...)."""
    from spherobot_drake.control.tilt import tilt_acceleration
    params = RobotParams()
    model = RobotModel(params)
    state = np.zeros(13)
    state[StateIndex.QUATERNION] = [1, 0, 0, 0]
    if axis == "y":   # mass toward +y: αD = β1 about the shell's x axis, rolling along y
        state[StateIndex.ALPHA_D] = beta1
    else:             # mass toward +x: αP = -β1 about the spar's y axis, rolling along x
        state[StateIndex.ALPHA_P] = -beta1
    M, f = mass_matrix_and_forces(model, state)
    R_ID = rot_x(state[6])
    spar_axis, pendulum_axis = np.array([1.0, 0, 0]), R_ID[:, 1]
    # Unknowns [ν̇ (5), τ (2)]: M ν̇ − [0; τ] = f and ω̇_P = ω̇_S + α̈D x_S + α̈P y_D = 0.
    lhs = np.zeros((8, 7))
    lhs[:5, :5] = M
    lhs[3, 5] = lhs[4, 6] = -1.0
    lhs[5:, :3] = np.eye(3)
    lhs[5:, 3] = spar_axis
    lhs[5:, 4] = pendulum_axis
    solution, *_ = np.linalg.lstsq(lhs, np.r_[f, 0, 0, 0], rcond=None)
    assert np.max(np.abs(lhs @ solution - np.r_[f, 0, 0, 0])) < 1e-12  # consistent
    acceleration = planar_velocity(model, solution[:3])
    along = acceleration[1] if axis == "y" else acceleration[0]
    across = acceleration[0] if axis == "y" else acceleration[1]
    expected = tilt_acceleration(params, beta1, axis=axis)
    assert along == pytest.approx(expected, rel=1e-12)
    assert abs(across) < 1e-14
    assert along > 0  # toward the side the mass is moved to


def test_rolls_straight_along_x_for_60_seconds_through_the_euler_singularity():
    """Several full turns about y: the paper's Euler angles would fail after a quarter turn."""
    params = FRICTIONLESS
    model = RobotModel(params)
    times, states = rolling_run()
    assert times[-1] == pytest.approx(60.0)
    x = states[:, 0]
    turns = (x[-1] - x[0]) / (2 * np.pi * params.radius)
    assert turns > 5
    assert np.max(np.abs(states[:, 1])) < 1e-12            # no sideways drift
    # No-slip kinematics: the shell has turned about y by exactly (x − x0) / r.
    worst = 0.0
    for xi, s in zip(x, states):
        R = rotation_from_quaternion(s[StateIndex.QUATERNION])
        worst = max(worst, np.max(np.abs(R - rot_y((xi - x[0]) / params.radius))))
    assert worst < 1e-8, worst
    norms = np.linalg.norm(states[:, StateIndex.QUATERNION], axis=1)
    assert np.max(np.abs(norms - 1.0)) < 1e-9
    totals = np.array([sum(energy(model, s)) for s in states])
    assert np.max(np.abs(totals - totals[0])) / abs(totals[0]) < 1e-7


@dataclasses.dataclass(frozen=True)
class AutoDiffCheck:
    """The float and AutoDiffXd plants' ``ẋ`` at one state, and the Jacobian ``∂ẋ/∂x``
    from AutoDiff and from central differences (step 1e-6, test only) of the float core."""

    plant_ad: object
    xdot: np.ndarray
    xdot_ad_values: np.ndarray
    jacobian: np.ndarray
    numeric_jacobian: np.ndarray


def autodiff_check(params: RobotParams = ODD, seed: int = 5,
                   tau=(0.2, -0.1)) -> AutoDiffCheck:
    """Both plants at a random state (``random_gamma`` with ``seed``) under torque ``tau``
    [N·m] (also run by ``benchmarks/physics_checks.py``)."""
    plant = SphericalRobotPlant(params)
    plant_ad = plant.ToAutoDiffXd()
    model = RobotModel(params)
    gamma, gamma_dot = random_gamma(np.random.default_rng(seed), model)
    state = state_from_gamma(model, gamma, gamma_dot)
    tau = np.asarray(tau, dtype=float)
    context = plant.CreateDefaultContext()
    context.SetContinuousState(state)
    plant.GetInputPort("actuation").FixValue(context, tau)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    context_ad = plant_ad.CreateDefaultContext()
    context_ad.SetContinuousState(InitializeAutoDiff(state).ravel())
    plant_ad.GetInputPort("actuation").FixValue(context_ad, tau)
    xdot_ad = plant_ad.EvalTimeDerivatives(context_ad).CopyToVector()
    step = 1e-6
    numeric = np.zeros((13, 13))
    for i in range(13):
        delta = np.zeros(13)
        delta[i] = step
        numeric[:, i] = (state_derivatives(model, state + delta, tau)
                         - state_derivatives(model, state - delta, tau)) / (2 * step)
    return AutoDiffCheck(plant_ad, xdot, np.array([v.value() for v in xdot_ad]),
                         ExtractGradient(xdot_ad), numeric)


def test_autodiff_plant_matches_float_plant():
    check = autodiff_check(ODD)
    assert check.plant_ad.params is ODD
    np.testing.assert_allclose(check.xdot_ad_values, check.xdot, rtol=1e-14, atol=1e-14)
    numeric = check.numeric_jacobian
    np.testing.assert_allclose(check.jacobian, numeric,
                               atol=1e-8 * max(1, np.abs(numeric).max()))


def test_ports_have_no_direct_feedthrough_and_named_sizes():
    plant = SphericalRobotPlant()
    assert not plant.HasAnyDirectFeedthrough()
    assert plant.GetInputPort("actuation").size() == 2
    assert plant.GetOutputPort("state").size() == 13
    assert plant.GetOutputPort("gamma").size() == 7
    assert plant.GetOutputPort("gamma_dot").size() == 7
    context = plant.CreateDefaultContext()
    np.testing.assert_array_equal(plant.GetOutputPort("state").Eval(context),
                                  np.r_[0, 0, 1, np.zeros(10)])


def test_set_state_from_gamma_round_trips_and_rejects_slip():
    plant = SphericalRobotPlant(ODD)
    model = RobotModel(ODD)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(2)
    gamma, gamma_dot = random_gamma(rng, model)
    plant.set_state_from_gamma(context, gamma, gamma_dot)
    np.testing.assert_allclose(plant.GetOutputPort("gamma").Eval(context), gamma, atol=1e-12)
    np.testing.assert_allclose(plant.GetOutputPort("gamma_dot").Eval(context), gamma_dot,
                               atol=1e-12)
    slipping = gamma_dot.copy()
    slipping[0] += 1e-3
    with pytest.raises(ValueError, match="rolling constraint"):
        plant.set_state_from_gamma(context, gamma, slipping)
    with pytest.raises(ValueError, match="finite"):
        plant.set_state_from_gamma(context, gamma * np.nan, gamma_dot)


def test_non_finite_state_or_torque_stops_the_simulation_with_a_clear_error():
    diagram, plant, _ = make_plant_diagram(RobotParams(), torque=(0.0, np.nan))
    simulator = Simulator(diagram)
    with pytest.raises(Exception, match="non-finite actuation.*tau_P"):
        simulator.AdvanceTo(0.1)
    diagram, plant, _ = make_plant_diagram(RobotParams())
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    state = np.r_[0, 0, 1, np.zeros(10)]
    state[StateIndex.ALPHA_P_DOT] = np.inf
    context.SetContinuousState(state)
    with pytest.raises(Exception, match="alpha_P_dot"):
        simulator.AdvanceTo(0.1)
    with pytest.raises(NonFiniteStateError):
        plant.set_state(context, state)
