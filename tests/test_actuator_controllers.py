"""Stage 2 blocks: exact PFL (eq. 29–33) and the model-free servo."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff
from test_plant_physics import ODD, random_gamma

from spherobot_drake.control.actuator_loop import TorqueLimits
from spherobot_drake.control.gains import second_order_gains
from spherobot_drake.control.pfl import PflConfig, PflController
from spherobot_drake.control.servo import ServoConfig, ServoController
from spherobot_drake.dynamics import RobotModel, velocity_derivatives
from spherobot_drake.paper_model import state_from_gamma
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import load_preset
from spherobot_drake.terrain import Terrain

UNLIMITED = PflConfig()  # limits: the robot's, made huge by unlimited() below


def unlimited(params: RobotParams) -> RobotParams:
    """``params`` with motors strong enough that no test torque is clipped."""
    return params.replace(spar_torque_limit=1e9, pendulum_torque_limit=1e9)


def evaluate(block, state, alpha_desired, alpha_rate_desired, port="actuation"):
    context = block.CreateDefaultContext()
    block.GetInputPort("alpha_desired").FixValue(context, alpha_desired)
    block.GetInputPort("alpha_rate_desired").FixValue(context, alpha_rate_desired)
    block.GetInputPort("state").FixValue(context, state)
    return block.GetOutputPort(port).Eval(context)


def matched_pfl_samples(params: RobotParams, count: int = 100, seed: int = 21,
                        terrain: Terrain | None = None, block_terrain: Terrain | None = None):
    """The PFL block with the plant's own model (motors unlimited) at ``count`` random states
    and targets: a list of ``(state, alpha_desired, alpha_rate_desired, u, alpha_ddot)``, ``u``
    the block's commanded ``α̈`` and ``alpha_ddot`` the core's under the block's torque
    [rad/s²] (also run by ``benchmarks/physics_checks.py``). ``terrain``: the plant's ground
    (flat if None); ``block_terrain``: the block's (default: the plant's)."""
    model = RobotModel(params, terrain)
    block = PflController(unlimited(params), UNLIMITED,
                          block_terrain if block_terrain is not None else terrain)
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(count):
        state = state_from_gamma(model, *random_gamma(rng, model))
        alpha_d = state[6:8] + rng.normal(scale=0.3, size=2)
        alpha_rate_d = rng.normal(size=2)
        u = evaluate(block, state, alpha_d, alpha_rate_d, "alpha_acceleration_command")
        tau = evaluate(block, state, alpha_d, alpha_rate_d)
        samples.append((state, alpha_d, alpha_rate_d, u,
                        velocity_derivatives(model, state, tau)[3:]))
    return samples


def pfl_miss(samples) -> float:
    """Largest ``|α̈ − u| / max(1, |u|)`` of :func:`matched_pfl_samples`' samples."""
    return max(np.max(np.abs(alpha_ddot - u)) / max(1.0, np.max(np.abs(u)))
               for *_, u, alpha_ddot in samples)


@pytest.mark.parametrize("params", [RobotParams(), ODD], ids=["default", "odd"])
def test_pfl_with_matched_model_gives_alpha_ddot_equal_u(params):
    kp, kd = second_order_gains(UNLIMITED.damping_ratio, UNLIMITED.natural_frequency)
    samples = matched_pfl_samples(params)
    for state, alpha_d, alpha_rate_d, u, _ in samples:
        np.testing.assert_allclose(u, kp * (alpha_d - state[6:8])
                                   + kd * (alpha_rate_d - state[11:13]), rtol=1e-14)
    worst = pfl_miss(samples)
    assert worst < 1e-8, worst


#: Slopes [rad] and downhill directions [rad] for the terrain-aware PFL tests.
SLOPES = (Terrain(slope=0.3, downhill_direction=0.7), Terrain(slope=0.9, downhill_direction=-2.4))


@pytest.mark.parametrize("terrain", SLOPES, ids=["17deg", "52deg"])
@pytest.mark.parametrize("name", ["paper", "odd", "rt_g", "desk_toy"])
def test_pfl_on_a_slope_with_the_slopes_model_gives_alpha_ddot_equal_u(name, terrain):
    """On a slope the block's model has the slope's gravity (``−g up_G``): α̈ = u exactly
    for any robot; the flat-ground model misses by the gravity mismatch, which is large."""
    params = {"paper": RobotParams(), "odd": ODD}.get(name) or load_preset(name).params
    samples = matched_pfl_samples(params, count=30, seed=5, terrain=terrain)
    assert pfl_miss(samples) < 1e-8
    flat = matched_pfl_samples(params, count=30, seed=5, terrain=terrain,
                               block_terrain=Terrain())
    # The flat model's α̈ error is its gravity-torque error through the inverse mass matrix:
    # for these robots and slopes more than 1 rad/s² at some sample (absolute, as u is large).
    assert max(np.max(np.abs(alpha_ddot - u)) for *_, u, alpha_ddot in flat) > 1.0


def test_the_closed_loop_gives_stage_2_and_the_predictor_the_plants_ground():
    from spherobot_drake.closed_loop import build_closed_loop, controller_with_mode, make_reference
    from spherobot_drake.control.state_predictor import predictor_for
    from spherobot_drake.plants import PlantConfig, make_plant
    from spherobot_drake.scenarios import named_scenario
    from spherobot_drake.sensors import SensorConfig

    terrain, controller = SLOPES[0], controller_with_mode(None, "velocity")
    for kind in ("no_slip", "contact"):
        plant = make_plant(RobotParams(), PlantConfig(kind=kind, terrain=terrain))
        diagram = build_closed_loop(RobotParams(), reference=make_reference(
            named_scenario("direction")), controller=controller, plant=plant, with_loggers=False)
        block = diagram.GetSubsystemByName("actuator_controller")
        assert block.terrain.key() == terrain.key()
        assert block.model.gravity_vector == pytest.approx(9.81 * terrain.up_in_ground(),
                                                           abs=1e-15)
        assert block.ToAutoDiffXd().terrain.key() == terrain.key()
    flat = build_closed_loop(RobotParams(), reference=make_reference(
        named_scenario("direction")), controller=controller,
        plant=make_plant(RobotParams(), PlantConfig(terrain=terrain)), terrain=Terrain(),
        with_loggers=False)
    assert flat.GetSubsystemByName("actuator_controller").terrain.is_flat
    predictor = predictor_for(RobotParams(), SensorConfig(delay=0.01), terrain=terrain)
    assert predictor.model.terrain.key() == terrain.key()
    assert predictor.ToAutoDiffXd().terrain.key() == terrain.key()


def test_pfl_with_a_mismatched_model_is_not_exact():
    plant_model = RobotModel(RobotParams())
    block = PflController(unlimited(RobotParams().scaled(1.2)), UNLIMITED)
    state = state_from_gamma(plant_model, *random_gamma(np.random.default_rng(1), plant_model))
    u = evaluate(block, state, state[6:8] + 0.2, np.zeros(2), "alpha_acceleration_command")
    tau = evaluate(block, state, state[6:8] + 0.2, np.zeros(2))
    alpha_ddot = velocity_derivatives(plant_model, state, tau)[3:]
    assert np.max(np.abs(alpha_ddot - u)) > 1e-3


def printed_eq32_miss(params: RobotParams | None = None, seed: int = 4):
    """``(model, state, miss)``: the paper's eq. 32 as printed (without A1ᵀλ), applied at a
    random state (``|θ| < 0.5``) for ``u = (1, −2)`` rad/s², misses ``α̈ = u`` in the core by
    ``miss`` [rad/s²] (also run by ``benchmarks/physics_checks.py``)."""
    from spherobot_drake.paper_model import paper_terms
    params = RobotParams() if params is None else params
    model = RobotModel(params)
    gamma, gamma_dot = random_gamma(np.random.default_rng(seed), model, max_theta=0.5)
    terms = paper_terms(params, gamma, gamma_dot)
    H, bias = terms.H, terms.bias
    u = np.array([1.0, -2.0])
    H11, H12, H21, H22 = H[:5, :5], H[:5, 5:], H[5:, :5], H[5:, 5:]
    gamma1_ddot = np.linalg.solve(H11, -H12 @ u - bias[:5])
    tau_printed = H21 @ gamma1_ddot + H22 @ u + bias[5:]
    state = state_from_gamma(model, gamma, gamma_dot)
    alpha_ddot = velocity_derivatives(model, state, tau_printed)[3:]
    return model, state, float(np.max(np.abs(alpha_ddot - u)))


def test_printed_eq32_without_the_constraint_force_is_not_exact():
    """Dropping A1ᵀλ (the paper's eq. 32 as printed) misses α̈ = u: why the exact form matters."""
    params = RobotParams()
    model, state, miss = printed_eq32_miss(params)
    assert miss > 1e-2
    exact = evaluate(PflController(unlimited(params), UNLIMITED), state, state[6:8], state[11:13])
    assert np.max(np.abs(velocity_derivatives(model, state, exact)[3:])) < 1e-12


def test_torque_saturation_in_pfl_and_servo():
    state = np.r_[0, 0, 1, np.zeros(10)]
    limits = TorqueLimits(spar=0.5, pendulum=0.25)
    pfl = PflController(RobotParams(), PflConfig(torque_limits=limits))
    servo = ServoController(ServoConfig(torque_limits=limits))
    for block in (pfl, servo):
        tau = evaluate(block, state, [3.0, -3.0], [0.0, 0.0])
        np.testing.assert_allclose(tau, [0.5, -0.25], rtol=0, atol=0)
        small = evaluate(block, state, [1e-4, -1e-4], [0.0, 0.0])
        assert np.all(np.abs(small) < [0.5, 0.25])


def test_servo_is_the_pd_law():
    config = ServoConfig(damping_ratio=0.7, natural_frequency=10.0, nominal_inertia=0.05)
    kp, kd = config.gains()
    assert (kp, kd) == pytest.approx((0.05 * 100.0, 0.05 * 2 * 0.7 * 10.0), rel=1e-15)
    state = np.r_[0, 0, 1, np.zeros(10)]
    state[6:8] = [0.1, -0.05]
    state[11:13] = [0.2, 0.3]
    tau = evaluate(ServoController(config), state, [0.12, -0.02], [0.0, 0.1])
    np.testing.assert_allclose(tau, kp * np.array([0.02, 0.03]) + kd * np.array([-0.2, -0.2]),
                               rtol=1e-14)


def test_blocks_convert_to_autodiff_and_agree():
    params = ODD
    model = RobotModel(params)
    state = state_from_gamma(model, *random_gamma(np.random.default_rng(9), model))
    for block in (PflController(params, PflConfig(natural_frequency=9.0)),
                  ServoController(ServoConfig(natural_frequency=7.0))):
        block_ad = block.ToAutoDiffXd()
        assert block_ad.kp == block.kp and block_ad.kd == block.kd
        expected = evaluate(block, state, state[6:8] + 0.01, [0.1, 0.0])
        context = block_ad.CreateDefaultContext()
        block_ad.GetInputPort("alpha_desired").FixValue(context, state[6:8] + 0.01)
        block_ad.GetInputPort("alpha_rate_desired").FixValue(context, [0.1, 0.0])
        block_ad.GetInputPort("state").FixValue(context, InitializeAutoDiff(state).ravel())
        values = [v.value() for v in block_ad.GetOutputPort("actuation").Eval(context)]
        np.testing.assert_allclose(values, expected, rtol=1e-13)


def test_bad_configuration_and_nan_commands_are_clear_errors():
    with pytest.raises(ValueError, match="natural_frequency"):
        PflController(RobotParams(), PflConfig(natural_frequency=-1.0))
    with pytest.raises(ValueError, match="torque_limits.spar"):
        TorqueLimits(spar=float("nan"))
    with pytest.raises(ValueError, match="nominal_inertia"):
        ServoController(ServoConfig(nominal_inertia=0.0))
    with pytest.raises(ValueError, match="alpha_desired"):
        evaluate(PflController(), np.r_[0, 0, 1, np.zeros(10)], [np.nan, 0.0], [0.0, 0.0])
