"""Joint friction and exact PFL, checked by routes that share no code with the plant.

Issue 19: the plant, the γ-form and the PFL block all call ``joint_friction_scalar`` and
``actuator_reduction``, so a wrong friction term or a scaled term of the reduction is
invisible to tests that compare those routes with each other. Here:

* the accelerations under torque, with viscous **and** Coulomb friction, are compared with an
  independent Drake ``MultibodyPlant`` (``multibody_reference``: viscous friction is the
  revolute joints' own damping, Coulomb friction and the torques are generalised forces
  written there from the parameters);
* ``α̈ = u`` under the PFL block's torque is checked in that ``MultibodyPlant``, not in the
  plant that shares the block's ``actuator_reduction``;
* along a simulated run with a varying torque, the energy balance
  ``E(t) − E(0) = ∫ τ·α̇ dt − ∫ Σ_j (b_j α̇_j² + c_j α̇_j tanh(α̇_j/ε)) dt`` holds, with the
  work integrated by Drake alongside the plant (a meter written from the parameters).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from multibody_reference import MultibodyReference, random_state
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput, Sine

from spherobot_drake.control.actuator_loop import TorqueLimits
from spherobot_drake.control.pfl import PflConfig, PflController
from spherobot_drake.dynamics import RobotModel, StateIndex, energy, velocity_derivatives
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant

#: Robots with both frictions. ε is comparable with the random rates (±5 rad/s), so that
#: ``tanh(α̇/ε)`` is neither saturated nor linear and a wrong rate in it shows.
FRICTION_SETS = {
    "default_with_coulomb": RobotParams(spar_coulomb=0.08, pendulum_coulomb=0.05,
                                        coulomb_smoothing=1.5),
    "asymmetric": RobotParams(
        radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066), spar_mass=0.7,
        spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3, pendulum_offset=0.17,
        pendulum_inertia=(0.0011, 0.0029, 0.0034), gravity=9.7, spar_viscous=0.03,
        pendulum_viscous=0.05, spar_coulomb=0.11, pendulum_coulomb=0.07,
        coulomb_smoothing=2.0),
    "heavy_pendulum_sharp_coulomb": RobotParams(
        radius=0.15, shell_mass=0.4, shell_inertia=(0.009, 0.006, 0.004), spar_mass=0.25,
        spar_inertia=(0.0008, 0.0003, 0.0006), pendulum_mass=3.5, pendulum_offset=0.145,
        pendulum_inertia=(0.004, 0.0015, 0.0031), gravity=3.72, spar_viscous=0.0,
        pendulum_viscous=0.2, spar_coulomb=0.3, pendulum_coulomb=0.2, coulomb_smoothing=0.4),
}
NUM_STATES = 40
#: Achieved ≈ 1e-14 (see the asserts); a wrong friction rate moves the result by > 1e-3.
RELATIVE_TOLERANCE = 1e-11
UNLIMITED = PflConfig(torque_limits=TorqueLimits(1e9, 1e9))
BIG_MOTORS = {"spar_torque_limit": 1e9, "pendulum_torque_limit": 1e9}  # stage 2: robot's limits


def _relative_error(actual, expected) -> float:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    return float(np.max(np.abs(actual - expected)) / max(np.max(np.abs(expected)), 1e-300))


@pytest.fixture(params=sorted(FRICTION_SETS), scope="module")
def case(request):
    params = FRICTION_SETS[request.param]
    return params, RobotModel(params), MultibodyReference(params)


def test_reference_applies_coulomb_friction_from_the_parameters(case):
    """The reference's Coulomb torques are ``c tanh(α̇/ε)`` of its own joint rates."""
    params, _, reference = case
    state = random_state(np.random.default_rng(30))
    state[StateIndex.ALPHA_DOT] = [0.7, -1.9]
    reference.set_state(state)
    np.testing.assert_allclose(
        reference.joint_coulomb_torques(),
        [params.spar_coulomb * np.tanh(0.7 / params.coulomb_smoothing),
         -params.pendulum_coulomb * np.tanh(1.9 / params.coulomb_smoothing)], rtol=1e-15)


def friction_acceleration_errors(params: RobotParams,
                                 reference: MultibodyReference) -> tuple[float, float]:
    """``(worst, smallest_friction_effect)`` over ``NUM_STATES`` random states and torques:
    the largest relative error of the core's ``ν̇`` against the MultibodyPlant's, and the
    smallest relative change that dropping both frictions makes (also run by
    ``benchmarks/physics_checks.py``)."""
    model = RobotModel(params)
    frictionless = RobotModel(params.replace(spar_viscous=0.0, pendulum_viscous=0.0,
                                             spar_coulomb=0.0, pendulum_coulomb=0.0))
    rng = np.random.default_rng(31)
    worst, smallest_friction_effect = 0.0, np.inf
    for _ in range(NUM_STATES):
        state = random_state(rng)
        torque = rng.normal(scale=0.5, size=2)
        reference.set_state(state)
        expected = reference.accelerations(torque)
        worst = max(worst, _relative_error(velocity_derivatives(model, state, torque),
                                           expected))
        smallest_friction_effect = min(smallest_friction_effect, _relative_error(
            velocity_derivatives(frictionless, state, torque), expected))
    return worst, smallest_friction_effect


def test_accelerations_with_friction_and_torque_match_multibody_plant(case):
    """``ν̇`` of the plant's core = the MultibodyPlant's, with both frictions and torque."""
    params, _, reference = case
    worst, smallest_friction_effect = friction_acceleration_errors(params, reference)
    assert worst < RELATIVE_TOLERANCE, worst
    # Friction is a visible part of every one of these accelerations (so the check is real).
    assert smallest_friction_effect > 1e-4, smallest_friction_effect


def test_coulomb_friction_alone_matches_multibody_plant(case):
    """The Coulomb part of ``f`` (with and without it, same state) equals the reference's."""
    params, model, reference = case
    no_coulomb = RobotModel(params.replace(spar_coulomb=0.0, pendulum_coulomb=0.0))
    rng = np.random.default_rng(32)
    for _ in range(10):
        state = random_state(rng)
        reference.set_state(state)
        difference = (velocity_derivatives(model, state, [0.0, 0.0])
                      - velocity_derivatives(no_coulomb, state, [0.0, 0.0]))
        coulomb = reference.joint_coulomb_torques()
        # ν̇ changes by M⁻¹ [0; −c tanh(α̇/ε)].
        expected = np.linalg.solve(reference.reduced_mass_matrix(), np.r_[0, 0, 0, -coulomb])
        assert _relative_error(difference, expected) < 1e-9


def pfl_reference_error(params: RobotParams, reference: MultibodyReference) -> float:
    """Largest ``|α̈ − u| / max(1, |u|)`` over ``NUM_STATES`` random states when the PFL
    block's torque (eq. 29–33, motors unlimited) drives the MultibodyPlant ``reference``
    (also run by ``benchmarks/physics_checks.py``)."""
    block = PflController(params.replace(**BIG_MOTORS), UNLIMITED)
    context = block.CreateDefaultContext()
    rng = np.random.default_rng(33)
    worst = 0.0
    for _ in range(NUM_STATES):
        state = random_state(rng)
        block.GetInputPort("alpha_desired").FixValue(
            context, state[StateIndex.ALPHA] + rng.normal(scale=0.3, size=2))
        block.GetInputPort("alpha_rate_desired").FixValue(context, rng.normal(size=2))
        block.GetInputPort("state").FixValue(context, state)
        u = block.GetOutputPort("alpha_acceleration_command").Eval(context)
        torque = block.GetOutputPort("actuation").Eval(context)
        reference.set_state(state)
        alpha_ddot = reference.accelerations(torque)[3:]
        worst = max(worst, np.max(np.abs(alpha_ddot - u)) / max(1.0, np.max(np.abs(u))))
    return worst


def test_pfl_torque_gives_alpha_ddot_equal_u_in_the_multibody_plant(case):
    """Exact PFL (eq. 29–33) without the shared ``actuator_reduction``: the block's torque,
    applied to the independent MultibodyPlant, gives ``α̈ = u``."""
    params, _, reference = case
    worst = pfl_reference_error(params, reference)
    assert worst < 1e-10, worst


def test_pfl_reference_check_detects_a_mismatched_model():
    """The same check fails for a PFL block whose model is 1 % off (the check can fail)."""
    params = FRICTION_SETS["asymmetric"]
    reference = MultibodyReference(params)
    block = PflController(params.scaled(1.01).replace(**BIG_MOTORS), UNLIMITED)
    context = block.CreateDefaultContext()
    state = random_state(np.random.default_rng(34))
    block.GetInputPort("alpha_desired").FixValue(context, state[StateIndex.ALPHA] + 0.2)
    block.GetInputPort("alpha_rate_desired").FixValue(context, [0.0, 0.0])
    block.GetInputPort("state").FixValue(context, state)
    u = block.GetOutputPort("alpha_acceleration_command").Eval(context)
    reference.set_state(state)
    alpha_ddot = reference.accelerations(block.GetOutputPort("actuation").Eval(context))[3:]
    assert np.max(np.abs(alpha_ddot - u)) / np.max(np.abs(u)) > 1e-3


# --- energy balance along a run --------------------------------------------------------

class WorkMeter(LeafSystem):
    """Integrates the motors' power ``τ·α̇`` and the joints' viscous and Coulomb dissipation
    ``Σ b α̇²``, ``Σ c α̇ tanh(α̇/ε)`` [W], written from :class:`RobotParams` (not from
    ``spherobot_drake``). Continuous state: ``[W_motor, D_viscous, D_coulomb]`` [J]."""

    def __init__(self, params: RobotParams) -> None:
        super().__init__()
        self.viscous = np.array([params.spar_viscous, params.pendulum_viscous])
        self.coulomb = np.array([params.spar_coulomb, params.pendulum_coulomb])
        self.smoothing = params.coulomb_smoothing
        self.state_port = self.DeclareVectorInputPort("state", 13)
        self.torque_port = self.DeclareVectorInputPort("torque", 2)
        self.DeclareContinuousState(3)
        self.DeclareVectorOutputPort(
            "work", 3, lambda context, output: output.SetFromVector(
                context.get_continuous_state_vector().CopyToVector()))

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802
        rates = self.state_port.Eval(context)[11:13]
        torque = self.torque_port.Eval(context)
        derivatives.get_mutable_vector().SetFromVector([
            torque @ rates, self.viscous @ rates ** 2,
            self.coulomb @ (rates * np.tanh(rates / self.smoothing))])


@functools.cache
def energy_balance_run(params: RobotParams, duration: float):
    """A plant run under joint-reversing torques: its logged states and the work done;
    read-only, made once per process for each ``(params, duration)`` (also used by
    ``benchmarks/physics_checks.py``)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(SphericalRobotPlant(params))
    # Torques that reverse the joints' rates several times (Coulomb friction changes sign).
    torque = builder.AddSystem(Sine(amplitudes=[0.4, 0.6], frequencies=[2.1, 3.3],
                                    phases=[0.0, 1.0], is_time_based=True))
    meter = builder.AddSystem(WorkMeter(params))
    builder.Connect(torque.get_output_port(0), plant.GetInputPort("actuation"))
    builder.Connect(torque.get_output_port(0), meter.torque_port)
    builder.Connect(plant.GetOutputPort("state"), meter.state_port)
    state_log = LogVectorOutput(plant.GetOutputPort("state"), builder, 0.01)
    work_log = LogVectorOutput(meter.get_output_port(), builder, 0.01)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    state0 = np.zeros(13)
    state0[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    state0[StateIndex.OMEGA] = [0.3, -0.5, 0.2]
    state0[StateIndex.ALPHA_DOT] = [1.0, -2.0]
    plant.set_state(plant.GetMyMutableContextFromRoot(context), state0)
    integrator = ResetIntegratorFromFlags(simulator, "runge_kutta5", 0.01)
    integrator.set_target_accuracy(1e-11)
    simulator.AdvanceTo(duration)
    states = state_log.FindLog(context).data().T
    work = work_log.FindLog(context).data().T
    states.setflags(write=False)
    work.setflags(write=False)
    return states, work


#: The energy-balance run's robot: both frictions, a sharp Coulomb smoothing.
BALANCE_PARAMS = FRICTION_SETS["default_with_coulomb"].replace(
    spar_viscous=0.02, pendulum_viscous=0.015, coulomb_smoothing=0.3)


def energy_balance(duration: float = 4.0):
    """``(states, work, balance)`` of :func:`energy_balance_run` for ``BALANCE_PARAMS``:
    ``balance = E(t) − E(0) − (W_motor − D_viscous − D_coulomb)`` [J] at each sample (also
    run by ``benchmarks/physics_checks.py``)."""
    model = RobotModel(BALANCE_PARAMS)
    states, work = energy_balance_run(BALANCE_PARAMS, duration)
    energies = np.array([sum(energy(model, s)) for s in states])
    motor, viscous, coulomb = work.T
    return states, work, energies - energies[0] - (motor - viscous - coulomb)


def test_energy_balance_with_viscous_and_coulomb_friction_along_a_run():
    states, work, balance = energy_balance()
    _, viscous, coulomb = work.T
    dissipated = viscous[-1] + coulomb[-1]
    # The run is a real test: both dissipations are large and the rates change sign.
    assert viscous[-1] > 0.05 and coulomb[-1] > 0.2, (viscous[-1], coulomb[-1])
    assert np.any(np.diff(np.sign(states[:, 11])) != 0)
    assert np.any(np.diff(np.sign(states[:, 12])) != 0)
    # 1e-10: the work meter reads the plant's state port; with a state-only port, stale
    # after RK5's rejected steps (state_tickets.py), the balance was off by 2.5e-8.
    assert np.max(np.abs(balance)) / dissipated < 1e-10, np.max(np.abs(balance)) / dissipated
