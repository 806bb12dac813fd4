"""Tests of spherobot_drake.analysis: designed poles, step metrics, nonlinear vs linear steps."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.primitives import Linearize

from spherobot_drake import ConstantVelocityReference, RobotParams, analysis, build_closed_loop
from spherobot_drake.control.pfl import PflConfig
from spherobot_drake.control.task_space import TaskSpaceConfig
from spherobot_drake.dynamics import QUATERNION_STABILISATION, StateIndex
from spherobot_drake.scenarios import ControllerConfig


def _controller(zeta2: float = 1.0) -> ControllerConfig:
    return ControllerConfig(task_space=TaskSpaceConfig(mode="velocity"),
                            pfl=PflConfig(damping_ratio=zeta2))


# --- inner loop: designed poles ---------------------------------------------------------
def test_alpha_loop_poles_equal_designed_underdamped():
    model = analysis.linearize_actuator_loop(controller=_controller(0.7))
    designed = analysis.designed_poles(0.7, 50.0)
    assert designed[1] == pytest.approx(complex(-35.0, 50.0 * math.sqrt(1 - 0.49)))
    errors = analysis.report.designed_pole_errors(model, designed)
    assert len(errors) == 4 and max(errors) < 1e-6


def test_alpha_loop_critically_damped_structure():
    """ζ₂ = 1: a defective double root, eigenvalues split ~ sqrt(eps)·ωn₂ (~1e-6); check the
    α rows of A exactly (block triangular with the companion block), and the cluster's mean
    and the pair's characteristic-polynomial coefficients tightly."""
    model = analysis.linearize_actuator_loop(controller=_controller(1.0))
    kp, kd = 2500.0, 100.0
    rows = list(range(StateIndex.ALPHA_D_DOT, StateIndex.ALPHA_P_DOT + 1))
    expected = np.zeros((2, 13))
    expected[:, StateIndex.ALPHA] = -kp * np.eye(2)
    expected[:, StateIndex.ALPHA_DOT] = -kd * np.eye(2)
    np.testing.assert_allclose(model.A[rows], expected, atol=1e-8 * kp)
    cluster = sorted(model.eigenvalues, key=lambda v: abs(v + 50.0))[:4]
    assert abs(np.mean(cluster) + 50.0) < 1e-9
    # Sensitivity of a defective double root: |δλ| <= sqrt(|δA| · |λ|) with |δA| ~ eps·Kp.
    assert max(abs(v + 50.0) for v in cluster) < math.sqrt(1e-15 * kp * 50.0) * 10
    pair = np.poly(cluster[:2] if abs(cluster[0] - np.conj(cluster[1])) < 1e-12 else
                   [cluster[0], np.conj(cluster[0])])
    np.testing.assert_allclose(pair.real, [1.0, kd, kp], rtol=1e-9)


def test_zero_and_norm_modes_explained():
    model = analysis.linearize_actuator_loop(controller=_controller(0.7))
    norm_modes = [m for m in model.modes
                  if abs(m.eigenvalue + 2 * QUATERNION_STABILISATION) < 1e-9]
    assert len(norm_modes) == 1 and norm_modes[0].states[0] == "qw"
    for mode in model.modes:
        assert mode.explanation, mode.describe()


# --- closed loop -----------------------------------------------------------------------
def test_closed_loop_rest_is_equilibrium_and_outer_loop_present():
    model = analysis.linearize_closed_loop(controller=_controller())
    # 13 plant states, the integrator ξ (2) and the robust mapper's (α_d, α̇_d) (4).
    assert model.is_equilibrium and model.A.shape == (19, 19) and model.B.shape == (19, 6)
    ev = model.eigenvalues
    assert np.all(ev.real < 1e-9)
    outer = [v for v in ev if 1.0 < -v.real < 4.0 and abs(v.imag) < 1e-9 and
             abs(v + 2.0) > 1e-6]
    # Two axes × I-P second order, designed double pole at −2, split by the inner loops'
    # finite bandwidth (measured −1.53, −1.58, −3.33, −3.63).
    assert len(outer) == 4
    # Drake's AutoDiff Linearize (the Cartesian tilt vector is smooth through zero demand)
    # agrees with central differences of the same diagram.
    assert "Linearize" in model.method
    check = analysis.linearize_closed_loop(controller=_controller(),
                                           jacobian="central_difference")
    np.testing.assert_allclose(model.A, check.A, atol=1e-7 * np.abs(model.A).max())
    np.testing.assert_allclose(model.B, check.B, atol=1e-7 * np.abs(model.B).max())
    for mode in model.modes:
        assert mode.explanation, mode.describe()


def test_analysis_diagram_matches_build_closed_loop():
    """The analysis diagram (reference exported) has the same A as build_closed_loop's."""
    controller = _controller()
    params = RobotParams()
    command = (0.0, 0.05)
    diagram = build_closed_loop(params, reference=ConstantVelocityReference(command),
                                controller=controller, with_loggers=False)
    context = diagram.CreateDefaultContext()
    context.SetTime(1.0)
    x0 = context.get_continuous_state_vector().CopyToVector()
    x0[14] = 0.01   # nonzero ξ_y (after the plant's 13 and ξ_x): a_d != 0, AutoDiff valid
    context.SetContinuousState(x0)
    reference = diagram.GetSubsystemByName("reference")
    u0 = reference.get_output_port().Eval(reference.GetMyContextFromRoot(context))
    expected = Linearize(diagram, context, equilibrium_check_tolerance=np.inf).A()
    mine = analysis.make_analysis_closed_loop(params, controller)
    ctx = mine.CreateDefaultContext()
    ctx.SetContinuousState(x0)
    mine.get_input_port(0).FixValue(ctx, u0)
    np.testing.assert_allclose(Linearize(mine, ctx, equilibrium_check_tolerance=np.inf).A(),
                               expected, atol=1e-9)


def test_tilt_point_is_taylor_and_central_differences_agree():
    model = analysis.linearize_closed_loop(controller=_controller(), operating_point="tilt")
    assert not model.is_equilibrium and "FirstOrderTaylor" in model.method
    assert np.linalg.norm(model.f0) > 0.1
    check = analysis.linearize_closed_loop(controller=_controller(), operating_point="tilt",
                                           jacobian="central_difference")
    np.testing.assert_allclose(check.A, model.A, atol=1e-6 * np.abs(model.A).max())


# --- controllability -------------------------------------------------------------------
def test_plant_controllability_at_rest():
    model = analysis.linearize_plant(operating_point="rest")
    full = analysis.controllability(model.A, model.B, model.state_names)
    assert full.rank == 8
    T, T_plus = analysis.tangent_space_projection(model.x0[StateIndex.QUATERNION])
    np.testing.assert_allclose(T_plus @ T, np.eye(12), atol=1e-15)
    tangent = analysis.controllability(T_plus @ model.A @ T, T_plus @ model.B,
                                       analysis.TANGENT_STATE_NAMES)
    assert tangent.rank == 8
    # Gap: kept singular values >= 1e-6, dropped ones <= 1e-18.
    assert tangent.singular_values[7] > 1e-6 and tangent.singular_values[8] < 1e-18
    basis = analysis.controllability_rank.sparse_basis(tangent.uncontrollable)
    r = RobotParams().radius
    expected = np.zeros((12, 4))
    expected[[0, 3], 0] = [1.0, -r]      # x − r θ_y
    expected[[1, 2], 1] = [1.0, r]       # y + r θ_x
    expected[4, 2] = 1.0                 # heading θ_z
    expected[9, 3] = 1.0                 # yaw rate ω_z
    np.testing.assert_allclose(basis, expected, atol=1e-9)


# --- step metrics on a known second-order system ------------------------------------------
@pytest.mark.parametrize("zeta", [0.3, 0.7, 1.0, 1.5])
def test_step_metrics_of_analytic_second_order(zeta):
    wn = 3.0
    exact = analysis.second_order_step_metrics(zeta, wn)
    t = np.linspace(0.0, 60.0 / (zeta * wn), 400001)
    y = 2.5 * analysis.second_order_step(t, zeta, wn)
    m = analysis.step_metrics(t, y, target=2.5, initial=0.0)
    dt = t[1] - t[0]
    assert m.rise_time == pytest.approx(exact.rise_time, abs=dt ** 2 * 50 + 1e-9)
    assert m.settling_time == pytest.approx(exact.settling_time, abs=1e-6)
    expected_error = 2.5 * (1.0 - analysis.second_order_step(t[-1:], zeta, wn)[0])
    assert m.steady_state_error == pytest.approx(expected_error, abs=1e-12)
    if zeta < 1.0:
        assert m.overshoot == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)),
                                            abs=1e-9)
        assert m.peak_time == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta ** 2)), abs=1e-7)
    else:
        assert m.overshoot == 0.0
    if zeta == 1.0:   # closed forms: y = 1 − (1 + ωn t) e^{−ωn t}
        assert exact.rise_time * wn == pytest.approx(3.357908, abs=1e-6)
        assert exact.settling_time * wn == pytest.approx(5.833922, abs=1e-6)


def test_second_order_step_is_exact():
    t = np.linspace(0.0, 5.0, 101)
    for zeta in (0.5, 1.0, 2.0):
        y = analysis.second_order_step(t, zeta, 2.0)
        # ÿ + 2ζωn ẏ + ωn² y = ωn², y(0) = ẏ(0) = 0: check by finite differences.
        h = 1e-4
        yp = analysis.second_order_step(t + h, zeta, 2.0)
        ym = analysis.second_order_step(np.abs(t - h), zeta, 2.0)
        residual = (yp - 2 * y + ym) / h ** 2 + 2 * zeta * 2.0 * (yp - ym) / (2 * h) + 4 * y - 4
        assert np.max(np.abs(residual[1:])) < 1e-4
        assert y[0] == pytest.approx(0.0, abs=1e-15)


# --- nonlinear α step vs linear prediction ------------------------------------------------
def test_nonlinear_alpha_step_matches_linear_model():
    response = analysis.alpha_step(controller=_controller(0.7), step=0.01, duration=0.25)
    assert response.max_relative_difference < 3e-4
    formula = response.metrics_formula
    assert response.metrics_nonlinear.overshoot == pytest.approx(formula.overshoot, abs=1e-3)
    assert response.metrics_nonlinear.rise_time == pytest.approx(formula.rise_time, rel=1e-3)


def test_report_states_the_attitude_loop_damping_it_measures():
    """The report's sentence on the full loop's fast poles is computed from the model it
    describes (issue 19: no fixed "ζ about 0.23–0.30")."""
    from spherobot_drake.analysis.report import attitude_loop_note, attitude_loop_poles
    controller = _controller()
    model = analysis.linearize_closed_loop(RobotParams(), controller, operating_point="rest")
    poles = attitude_loop_poles(model, controller.pfl)
    assert poles.size >= 2 and np.all(np.abs(poles) >= 25.0)
    zeta = -poles.real / np.abs(poles)
    note = attitude_loop_note(model, controller.pfl)
    assert f"zeta = {zeta.min():.2f}-{zeta.max():.2f}" in note
    assert f"|s| = {np.abs(poles).min():.3g}-{np.abs(poles).max():.3g} rad/s" in note
    # A model with exactly the designed double pole reads as "close to the design".
    designed = dataclasses.replace(model, modes=[
        dataclasses.replace(model.modes[0], eigenvalue=complex(-50.0, 0.0))] * 4)
    assert "close to the design" in attitude_loop_note(designed, controller.pfl)
