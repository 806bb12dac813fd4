"""The integrator chosen per robot from its time scales (issue 17, integrator_choice.py)."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.primitives import LinearSystem

from spherobot_drake.closed_loop import (
    build_closed_loop,
    controller_with_mode,
    make_reference,
    task_space_mode_for,
)
from spherobot_drake.config import load_run_config
from spherobot_drake.dynamics import RobotModel, StateIndex, mass_matrix_and_forces
from spherobot_drake.integrator_choice import (
    LOOSEST_ACCURACY,
    MAX_STEP,
    REMEASURE_PERIOD,
    RK3_STABILITY_LIMIT,
    STEP_FRACTION,
    STIFF_RATE,
    RateWatch,
    accuracy_in_use,
    closed_loop_rate,
    friction_rate,
    given_integrator,
    integrator_for_rate,
    stable_max_step,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig, Scenario, named_scenario
from spherobot_drake.simulation import default_simulator_config, integrator_for_run, simulate

PAPER = RobotParams()


def scaled_robot(radius: float) -> RobotParams:
    """The paper's robot scaled geometrically to ``radius``: masses ~ L³, inertias ~ L⁵,
    the default joint friction kept."""
    s = radius / PAPER.radius
    return PAPER.replace(
        radius=radius, pendulum_offset=PAPER.pendulum_offset * s,
        shell_mass=PAPER.shell_mass * s**3, spar_mass=PAPER.spar_mass * s**3,
        pendulum_mass=PAPER.pendulum_mass * s**3,
        shell_inertia=tuple(v * s**5 for v in PAPER.shell_inertia),
        spar_inertia=tuple(v * s**5 for v in PAPER.spar_inertia),
        pendulum_inertia=tuple(v * s**5 for v in PAPER.pendulum_inertia))


#: An 8 cm robot with tiny joint inertias and the default friction.
TINY = PAPER.replace(radius=0.08, pendulum_offset=0.04, shell_mass=0.1, spar_mass=0.03,
                     pendulum_mass=0.15, shell_inertia=(4e-4,) * 3,
                     spar_inertia=(1e-7, 2e-6, 2e-6), pendulum_inertia=(1e-7,) * 3)


def servo() -> ControllerConfig:
    controller = ControllerConfig()
    controller.stage2 = "servo"
    return controller


def mode_for(scenario: Scenario) -> str:
    return task_space_mode_for(scenario.reference)


def choice_for(params, controller=None, scenario="circle"):
    scenario = named_scenario(scenario) if isinstance(scenario, str) else scenario
    return integrator_for_run(params, scenario, None,
                              controller_with_mode(controller, mode_for(scenario)))


def test_rule_threshold():
    assert integrator_for_rate(STIFF_RATE)[0].integration_scheme == "runge_kutta3"
    assert integrator_for_rate(STIFF_RATE * 1.01)[0].integration_scheme == "radau3"
    assert integrator_for_rate(math.nan)[0].integration_scheme == "runge_kutta3"
    explicit = integrator_for_rate(10.0)[0]
    default = default_simulator_config()
    assert (explicit.integration_scheme, explicit.accuracy, explicit.max_step_size) == (
        default.integration_scheme, default.accuracy, default.max_step_size)


@pytest.mark.parametrize("params", [*(RobotParams.preset(name) for name in PRESET_NAMES),
                                    scaled_robot(0.08), TINY],
                         ids=[*PRESET_NAMES, "8cm-scaled", "8cm-tiny-inertia"])
def test_pfl_robots_are_explicit(params):
    """Exact PFL cancels the friction, so the loop's fastest modes are the designed ones
    (PFL, angle mapper): well within RK3's reach for every robot."""
    choice = choice_for(params)
    assert choice.config.integration_scheme == "runge_kutta3"
    assert 50.0 <= choice.closed_loop_rate <= STIFF_RATE
    assert "explicit RK3" in choice.reason


def test_stiff_robot_gets_radau3_and_the_rate_is_real():
    """A servo (PD) stage 2 on tiny joint inertias: its gain over the inertia is a mode of
    thousands of 1/s. RK3's steps on that loop are set by exactly that rate."""
    choice = choice_for(TINY, servo())
    assert choice.config.integration_scheme == "radau3"
    assert choice.closed_loop_rate > 2.0 * STIFF_RATE
    # RK3 with error control, 0.2 s: its typical step is the stability bound 2.51/|λ|.
    scenario = named_scenario("circle")
    diagram = build_closed_loop(TINY, reference=make_reference(scenario),
                                controller=controller_with_mode(servo(), "trajectory"),
                                with_loggers=False)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    simulator.Initialize()
    simulator.AdvanceTo(0.2)
    steps = simulator.get_integrator().get_num_steps_taken()
    mean_step = 0.2 / steps
    assert mean_step == pytest.approx(RK3_STABILITY_LIMIT / choice.closed_loop_rate, rel=0.25)


@pytest.mark.slow
def test_stiff_robot_radau3_run_matches_tight_reference():
    """The radau3 run of the stiff robot follows a tight explicit reference (RK3, accuracy
    1e-5) to 0.5 mm over 1 s, with far fewer derivative evaluations."""
    result = simulate("circle", duration=1.0, params=TINY, controller=servo())
    assert result.completed and result.statistics["integrator"] == "radau3"
    reference = simulate("circle", duration=1.0, params=TINY, controller=servo(),
                         simulator_config=SimulatorConfig(integration_scheme="runge_kutta3",
                                                          max_step_size=0.001,
                                                          accuracy=1e-5))
    gap = np.max(np.linalg.norm(result.position - reference.position, axis=1))
    assert gap < 5e-4
    assert (result.statistics["derivative_evaluations"]
            < reference.statistics["derivative_evaluations"] / 3)


def test_friction_rate_is_b_over_effective_inertia():
    """``S⁻¹ B`` against the Schur complement of the mass matrix from the dynamics core; the
    rate scales with b and inversely with the inertias."""
    state = np.zeros(13)
    state[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    state[StateIndex.ALPHA] = [0.3, -0.4]
    M, _ = mass_matrix_and_forces(RobotModel(PAPER), state)
    S = M[3:, 3:] - M[3:, :3] @ np.linalg.solve(M[:3, :3], M[:3, 3:])
    B = np.diag([PAPER.spar_viscous, PAPER.pendulum_viscous])
    expected = np.max(np.abs(np.linalg.eigvals(np.linalg.solve(S, B))))
    assert friction_rate(PAPER, state) == pytest.approx(expected, rel=1e-12)
    doubled = PAPER.replace(spar_viscous=0.02, pendulum_viscous=0.02)
    assert friction_rate(doubled, state) == pytest.approx(2.0 * expected, rel=1e-12)
    assert friction_rate(PAPER.scaled(0.5), state) == pytest.approx(2.0 * expected, rel=1e-12)
    coulomb = PAPER.replace(spar_viscous=0.0, pendulum_viscous=0.0, spar_coulomb=1e-4,
                            pendulum_coulomb=1e-4)
    # tanh(α̇/ε) has slope 1/ε at rest: c/ε = 1e-4/0.01 = the viscous 0.01.
    assert friction_rate(coulomb, state) == pytest.approx(expected, rel=1e-12)


def test_statistics_name_the_integrator():
    result = simulate("direction", duration=0.5)
    stats = result.statistics
    assert stats["integrator"] == "runge_kutta3"
    # The direction run starts unsaturated; its loop's fastest modes at rest are stage 2's
    # (the mapper's, K_v = 60 1/s with the rate feed-forward, are slower: about 27 1/s).
    assert stats["closed_loop_rate"] == pytest.approx(50.0, rel=1e-6)
    assert stats["accuracy"] == stats["accuracy_in_use"] == 1e-2
    assert stats["max_step_size"] == stable_max_step(stats["closed_loop_rate"])
    assert stats["closed_loop_rate"] > 0.0 and stats["friction_rate"] > 0.0
    assert stats["integrator_reason"].startswith("explicit RK3")
    assert stats["rate_watch"]["times"] == []      # shorter than one re-measuring period
    assert stats["max_step_follows_rate"] is True
    given = simulate("direction", duration=0.5, simulator_config=SimulatorConfig(
        integration_scheme="runge_kutta5", max_step_size=0.01, accuracy=1e-4))
    assert given.statistics["integrator"] == "runge_kutta5"
    assert given.statistics["accuracy_in_use"] == 1e-4
    assert given.statistics["integrator_reason"] == "given by the caller"
    assert given.statistics["max_step_follows_rate"] is False
    assert given.statistics["rate_watch"]["note"] == "max step fixed: given by the caller"
    assert math.isnan(given.statistics["closed_loop_rate"])


def _oscillator_end(scheme: str, accuracy: float) -> tuple[int, float]:
    """``(evaluations, x(10))`` of ``x'' = -x``, ``x(0) = 1``, max step 1 s, at ``accuracy``."""
    oscillator = LinearSystem(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.zeros((2, 0)),
                              np.zeros((0, 2)), np.zeros((0, 0)))
    simulator = Simulator(oscillator)
    simulator.get_mutable_context().SetContinuousState([1.0, 0.0])
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=scheme, accuracy=accuracy,
                                         max_step_size=1.0), simulator)
    simulator.AdvanceTo(10.0)
    return (simulator.get_integrator().get_num_derivative_evaluations(),
            simulator.get_context().get_continuous_state_vector()[0])


@pytest.mark.parametrize("scheme", sorted(LOOSEST_ACCURACY))
def test_drake_works_at_no_accuracy_looser_than_the_schemes_loosest(scheme):
    """Drake replaces a target accuracy looser than ``LOOSEST_ACCURACY`` by it: 10x and
    1.0001x of it give the very run of it, 0.9999x another (RK5 asked for 1e-2 runs at 1e-3:
    91 evaluations at 1e-1, 1e-2 and 1e-3); the statistics say so."""
    loosest = LOOSEST_ACCURACY[scheme]
    run = _oscillator_end(scheme, loosest)
    assert _oscillator_end(scheme, 10.0 * loosest) == run
    assert _oscillator_end(scheme, 1.0001 * loosest) == run
    assert _oscillator_end(scheme, 0.9999 * loosest)[1] != run[1]
    if scheme == "runge_kutta5":
        assert run[0] == 91 and _oscillator_end(scheme, 1e-4)[0] > 91
    config = SimulatorConfig(integration_scheme=scheme, accuracy=10.0 * loosest)
    assert given_integrator(config).statistics()["accuracy_in_use"] == loosest
    assert accuracy_in_use(SimulatorConfig(integration_scheme=scheme, accuracy=1e-6)) == 1e-6
    assert math.isnan(accuracy_in_use(SimulatorConfig(integration_scheme=scheme,
                                                      use_error_control=False)))


def test_discrete_loop_is_not_linearised():
    """A waypoint reference holds discrete state: Drake linearises only purely continuous
    systems, so the friction rate alone decides, and the reason says so."""
    scenario = Scenario(name="wp", reference="waypoints", waypoints=[[0.3, 0.0]], duration=0.3)
    choice = choice_for(PAPER, scenario=scenario)
    assert math.isnan(choice.closed_loop_rate)
    assert "discrete state" in choice.reason
    assert not choice.follows_rate
    assert choice.config.integration_scheme == "runge_kutta3"


def test_run_config_simulator_is_chosen_unless_given():
    assert load_run_config(text="").simulator is None
    partial = load_run_config(text="simulator: {integration_scheme: runge_kutta5}").simulator
    default = default_simulator_config()
    assert partial.integration_scheme == "runge_kutta5"
    assert (partial.accuracy, partial.max_step_size) == (default.accuracy,
                                                         default.max_step_size)


def test_stable_max_step_is_a_share_of_rk3s_bound():
    assert stable_max_step(100.0) == pytest.approx(STEP_FRACTION * 2.51 / 100.0, rel=1e-15)
    assert stable_max_step(100.0) == pytest.approx(0.0138, abs=1e-4)
    assert stable_max_step(50.0) == MAX_STEP == 0.022       # stage 2's rate: the cap
    assert stable_max_step(math.nan) == stable_max_step(0.0) == MAX_STEP
    assert integrator_for_rate(100.0)[0].max_step_size == stable_max_step(100.0)


def _running_circle_loop():
    """``(diagram, simulator)``: the paper robot's circle loop (no loggers) run to 1.5 s."""
    scenario = named_scenario("circle")
    diagram = build_closed_loop(PAPER, reference=make_reference(scenario),
                                controller=controller_with_mode(None, "trajectory"),
                                with_loggers=False)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    simulator.Initialize()
    simulator.AdvanceTo(1.5)
    return diagram, simulator


def test_rate_watch_is_the_taylor_linearisation():
    diagram, simulator = _running_circle_loop()
    context = simulator.get_context()
    assert RateWatch(diagram)(context) == pytest.approx(closed_loop_rate(diagram, context),
                                                        rel=1e-12)


def test_rate_watch_computes_m_f_once_per_measurement(monkeypatch):
    """The plant and the PFL block share ``M, f`` on AutoDiffXd as on float
    (``dynamics._equations_at`` keys AutoDiffXd states by values and derivatives;
    ``tests/test_performance_invariants.py`` checks the shared values and gradients): one
    ``reduced_equations`` per re-measurement, and the same rate as the Taylor
    linearisation's."""
    from spherobot_drake import dynamics
    diagram, simulator = _running_circle_loop()
    context = simulator.get_context()
    watch = RateWatch(diagram)
    calls = []
    counted = dynamics.reduced_equations
    monkeypatch.setattr(dynamics, "reduced_equations",
                        lambda *args: calls.append(1) or counted(*args))
    rate = watch(context)
    assert len(calls) == 1
    assert rate == pytest.approx(closed_loop_rate(diagram, context), rel=1e-12)


def test_circle_max_step_follows_the_running_loop():
    """The loop's fastest rate is stage 2's 50 1/s at the start and rolling (the mapper's
    modes, K_v = 60 1/s with its rate feed-forward, are slower), so the max step is the cap
    at every re-measurement. (With the former K_v = 200 1/s it rolled at about 98 1/s.)"""
    result = simulate("circle", duration=2 * REMEASURE_PERIOD + 0.5)
    stats = result.statistics
    assert stats["closed_loop_rate"] == pytest.approx(50.0, rel=1e-6)
    assert stats["max_step_size"] == MAX_STEP
    watch = stats["rate_watch"]
    assert watch["times"] == [REMEASURE_PERIOD, 2 * REMEASURE_PERIOD]
    np.testing.assert_allclose(watch["rates"], 50.0, rtol=1e-6)
    assert watch["max_steps"] == [MAX_STEP, MAX_STEP]
    np.testing.assert_allclose(watch["max_steps"], [stable_max_step(r) for r in watch["rates"]],
                               rtol=1e-15)
    assert stats["max_step_size_final"] == watch["max_steps"][-1]


@pytest.mark.slow
def test_direction_ripple_within_two_percent_of_the_reference():
    """Issue 17's bound on the direction run at the chosen integrator: every target metric
    within 2 % of an RK5 accuracy-1e-8 run's, the path within 0.5 mm. The ripple
    (steady_max_error, 0.694 mm/s) is the tightest: 1.55 % off at the 22 ms max step (2.36 %
    at 25 ms; with the former K_v = 200 1/s, 0.80 mm/s: 4.0 % at 20 ms, 1.3 % at 13.7 ms)."""
    from spherobot_drake.metrics import direction_metrics
    result = simulate("direction", duration=20.0)
    reference = simulate("direction", duration=20.0, log_scheme="periodic",
                         simulator_config=SimulatorConfig(integration_scheme="runge_kutta5",
                                                          max_step_size=0.005, accuracy=1e-8))
    np.testing.assert_array_equal(result.t, reference.t)
    assert np.max(np.linalg.norm(result.position - reference.position, axis=1)) < 5e-4
    ours, theirs = direction_metrics(result), direction_metrics(reference)
    assert theirs.steady_max_error == pytest.approx(6.943e-4, abs=1e-6)
    assert ours.steady_max_error == pytest.approx(theirs.steady_max_error, rel=0.02)
    for ours_v, theirs_v in zip(ours.velocity_at_check, theirs.velocity_at_check):
        assert ours_v == pytest.approx(theirs_v, rel=0.02)


def test_a_run_with_discrete_state_keeps_its_start_max_step():
    """A sampled sensor makes the run's loop discrete: as the choice at the start, the watch
    does not linearise it, and the statistics say so."""
    from spherobot_drake.sensors import SensorConfig
    result = simulate("circle", duration=REMEASURE_PERIOD + 0.5,
                      sensor=SensorConfig(sample_period=0.01, delay=0.01))
    stats = result.statistics
    assert stats["rate_watch"]["times"] == []
    assert stats["rate_watch"]["note"] == "max step fixed: the run's loop has discrete state"
    assert stats["max_step_follows_rate"] is False
    assert stats["max_step_size"] == stable_max_step(stats["closed_loop_rate"])


@pytest.mark.parametrize("band, converges", [
    (0.05, True), pytest.param(0.0, False, marks=pytest.mark.slow)])  # δ = 0: ~10-20 s
def test_saturated_run_converges_with_the_faded_anti_windup(band, converges):
    """Issue 17 on the 3 m/s command (tilt saturated from t ≈ 0.1 s), 2 s: with the default
    fade (``TaskSpaceConfig.anti_windup_band`` δ = 0.05) the chosen integrator's path is
    within 150 µm (the issue's bound: 0.5 mm) of RK3 at 1e-4 (measured 118 µm at the 22 ms
    max step; 12 µm with the former mapper gains' 13.8 ms) and both spend the same time at
    the tilt limit; the old switch (δ = 0) slides on the limit and
    misses (3.6 mm; 0.32 against 0.10 s at the limit)."""
    controller = ControllerConfig()
    controller.task_space.anti_windup_band = band
    scenario = Scenario(name="3 m/s", reference="velocity", velocity=[2.1213, 2.1213],
                        duration=2.0)
    chosen, tight = (simulate(scenario, controller=controller, simulator_config=config,
                              log_scheme="periodic")
                     for config in (None, SimulatorConfig(integration_scheme="runge_kutta3",
                                                          accuracy=1e-4,
                                                          max_step_size=0.005)))
    assert len(chosen.t) == len(tight.t) == 101
    gap = np.max(np.linalg.norm(chosen.position - tight.position, axis=1))
    if converges:
        assert gap < 1.5e-4
        assert chosen.saturation["tilt"] == pytest.approx(tight.saturation["tilt"], abs=1e-9)
        assert tight.saturation["tilt"] == pytest.approx(1.26, abs=0.021)
    else:
        assert gap > 5e-4
