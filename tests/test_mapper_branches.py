"""The β → α stage's branches and the bounds their docstrings promise (issue 19, part 2).

* Paper mode (``angle_mapper.actuator_angles_for_axis``, eq. 27–28): the near-lock αD rate
  ``(n_y ṅ_z − n_z ṅ_y)/(ρ·guard)`` for ``ρ < guard`` — its exact value, its continuity at
  ``ρ = guard``, the bound ``|α̇D,d| <= |ṅ|/guard``, and the exact αP rate there.
* Robust mode (``pointing.pointing_law``, the default): exact inverse (least squares) where
  ``|cos αP,d| >= σ0``; the damped αD rate ``c_D·w/(σ² + λ²)`` with
  ``λ² = λ0² (1 − (cos αP/σ0)²)²`` below it, continuous at ``σ0`` and bounded by
  ``|w|/(2λ)``; ``|α̇_ref| <= rate_limit``, ``|α̈_d| <= acceleration_limit``, the sign rule
  that keeps ``|α̇_d| <= rate_limit`` invariant; the rate feed-forward ``F`` = the known part
  of ``d/dt α̇_ref`` (against central differences along the state's motion); the
  initialisation (α̇_d clipped); and the pointing error's documented linear dynamics (the
  cascade ``−K_v``, ``−K_e`` with the feed-forward, ``ë + K_v ė + K_v K_e e = 0`` without).

Every expected value is computed here from the docstrings' formulas, not by the code tested.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import LogVectorOutput

from spherobot_drake.control.angle_mapper import (
    GIMBAL_LOCK_GUARD,
    PendulumAngleMapper,
    actuator_angles_for_axis,
    pendulum_axis_desired,
)
from spherobot_drake.control.pointing import AngleMapperConfig, pointing_law, resolved_config
from spherobot_drake.control.tilt import tilt_vector
from spherobot_drake.params import RobotParams
from spherobot_drake.rotations import quaternion_from_rotation, rot_x, rot_y, rot_z, skew

RNG = np.random.default_rng(1919)
E_Z = np.array([0.0, 0.0, 1.0])


def random_rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def shell_for(alpha_D, alpha_P, beta1, beta2):
    """A shell orientation whose exact answer for the tilt (β1, β2) is (αD, αP)."""
    return rot_z(beta2) @ rot_x(beta1) @ rot_y(-alpha_P) @ rot_x(-alpha_D)


def target_and_rate(R_IS, omega, z_d):
    """``n_d = R_ISᵀ z_d`` and ``ṅ_d = −R_ISᵀ (ω × z_d)`` (eq. 24–25, tilt held)."""
    return R_IS.T @ z_d, -R_IS.T @ np.cross(omega, z_d)


# --- paper mode: the near-lock αD rate -----------------------------------------------------

def paper_rates(rho_target: float, omega, alpha_D=0.4, tilt=(0.2, 0.3), guard=GIMBAL_LOCK_GUARD):
    """Rates of the paper mode where ``ρ = |cos αP,d| = rho_target``, and ``(n, ṅ)``."""
    alpha_P = math.acos(rho_target)
    R_IS = shell_for(alpha_D, alpha_P, *tilt)
    z_d = pendulum_axis_desired(*tilt)
    alpha, rate = actuator_angles_for_axis(R_IS, omega, z_d, np.array([alpha_D, alpha_P]),
                                           guard)
    n, n_dot = target_and_rate(R_IS, np.asarray(omega, float), z_d)
    return alpha, rate, n, n_dot


OMEGA = np.array([0.3, -1.0, 2.0])


@pytest.mark.parametrize("rho", [0.9e-3, 5e-4, 1e-5, 1e-9])
def test_paper_near_lock_rate_is_the_documented_formula(rho):
    _, rate, n, n_dot = paper_rates(rho, OMEGA)
    rho_exact = math.hypot(n[1], n[2])
    assert rho_exact == pytest.approx(rho, rel=1e-6)
    cross = n[1] * n_dot[2] - n[2] * n_dot[1]
    # (n carries round-off of 1e-16, i.e. a relative 1e-16/ρ in ρ and in the cross term.)
    assert rate[0] == pytest.approx(cross / (rho_exact * GIMBAL_LOCK_GUARD),
                                    rel=1e-9 + 1e-14 / rho)
    # Above the guard the exact 1/ρ² formula.
    _, rate, n, n_dot = paper_rates(2e-3, OMEGA)
    rho_exact = math.hypot(n[1], n[2])
    cross = n[1] * n_dot[2] - n[2] * n_dot[1]
    assert rate[0] == pytest.approx(cross / rho_exact ** 2, rel=1e-6)


@pytest.mark.parametrize("guard", [GIMBAL_LOCK_GUARD, 0.05])
@pytest.mark.parametrize("alpha_D", [0.4, -2.0])
def test_paper_near_lock_rate_is_continuous_at_the_guard(guard, alpha_D):
    below = paper_rates(guard * (1 - 1e-7), OMEGA, alpha_D, guard=guard)[1]
    above = paper_rates(guard * (1 + 1e-7), OMEGA, alpha_D, guard=guard)[1]
    assert abs(above[0]) > 0.1   # a real rate [rad/s] at the guard
    np.testing.assert_allclose(below, above, rtol=1e-5)


def test_paper_near_lock_rate_bound_at_random_states():
    """``|α̇D,d| <= |ṅ| / guard`` and ``|α̇P,d| <= |ṅ|`` for ``ρ < guard``; the bound is
    nearly reached (so it is the tight one the docstring states)."""
    largest = 0.0
    for _ in range(300):
        rho = 10 ** RNG.uniform(-11, math.log10(GIMBAL_LOCK_GUARD))
        omega = RNG.normal(size=3) * 3.0
        tilt = (RNG.uniform(0, 0.6), RNG.uniform(-math.pi, math.pi))
        alpha, rate, n, n_dot = paper_rates(rho, omega, RNG.uniform(-3, 3), tilt)
        bound = np.linalg.norm(n_dot)
        assert np.all(np.isfinite(rate))
        assert abs(rate[0]) <= bound / GIMBAL_LOCK_GUARD * (1 + 1e-9)
        assert abs(rate[1]) <= bound * (1 + 1e-9)
        largest = max(largest, abs(rate[0]) * GIMBAL_LOCK_GUARD / bound)
    assert largest > 0.5


def test_paper_near_lock_alpha_P_rate_is_exact():
    """Below the guard only α̇D is floored: α̇P,d is still dαP,d/dt (central difference of
    the extraction while the shell turns)."""
    rho, h = 4e-4, 1e-9
    tilt = (0.2, 0.3)
    R_IS = shell_for(0.4, math.acos(rho), *tilt)
    z_d = pendulum_axis_desired(*tilt)
    omega = np.array([0.2, 0.5, -0.3])

    def turned(step):
        K = skew(omega / np.linalg.norm(omega))
        angle = np.linalg.norm(omega) * step
        return (np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K) @ R_IS

    alpha, rate = actuator_angles_for_axis(R_IS, omega, z_d, np.array([0.4, math.acos(rho)]))
    plus = actuator_angles_for_axis(turned(h), omega, z_d, alpha)[0]
    minus = actuator_angles_for_axis(turned(-h), omega, z_d, alpha)[0]
    assert rate[1] == pytest.approx((plus[1] - minus[1]) / (2 * h), rel=1e-5, abs=1e-7)


# --- robust mode: the pointing law -----------------------------------------------------

#: The default config with the paper robot's automatic limits (5 N·m, max tilt 0.5 rad).
CONFIG = resolved_config(AngleMapperConfig(), RobotParams(), (5.0, 5.0), 0.5)
#: Limits out of the way, to see the unclipped law.
UNCLIPPED = dataclasses.replace(CONFIG, rate_limit=1e9, acceleration_limit=1e12)


def columns(alpha_D, alpha_P):
    """The Jacobian's columns ``∂n/∂αD``, ``∂n/∂αP`` (pointing.py docstring)."""
    sD, cD, sP, cP = math.sin(alpha_D), math.cos(alpha_D), math.sin(alpha_P), math.cos(alpha_P)
    return np.array([0.0, -cD * cP, -sD * cP]), np.array([cP, sD * sP, -cD * sP])


def clik_target(R_IS, omega, z_d, alpha_d, config):
    """``w = ṅ_d + K_e (n_d − n(α_d))``."""
    n_d, n_dot = target_and_rate(R_IS, omega, z_d)
    aD, aP = alpha_d
    m = np.array([math.sin(aP), -math.sin(aD) * math.cos(aP), math.cos(aD) * math.cos(aP)])
    return n_dot + config.error_gain * (n_d - m)


def random_law_inputs(rng, cos_alpha_P):
    R_IS = random_rotation(rng)
    omega = rng.normal(size=3) * 2.0
    z_d = pendulum_axis_desired(rng.uniform(0, 0.6), rng.uniform(-math.pi, math.pi))
    sign = rng.choice([-1.0, 1.0])
    alpha_d = [rng.uniform(-6, 6), sign * math.acos(cos_alpha_P) + 2 * math.pi * rng.integers(
        -2, 3)]
    return R_IS, omega, z_d, alpha_d


@pytest.mark.parametrize("cos_alpha_P", [CONFIG.damping_threshold, 0.3, 0.6, 0.95])
def test_robust_law_is_the_exact_inverse_away_from_the_keyhole(cos_alpha_P):
    for _ in range(20):
        R_IS, omega, z_d, alpha_d = random_law_inputs(RNG, cos_alpha_P)
        law = pointing_law(R_IS.tolist(), omega.tolist(), z_d.tolist(), alpha_d, [0.0, 0.0],
                           UNCLIPPED)
        J = np.column_stack(columns(*alpha_d))
        w = clik_target(R_IS, omega, z_d, alpha_d, UNCLIPPED)
        expected, *_ = np.linalg.lstsq(J, w, rcond=None)
        np.testing.assert_allclose(law.alpha_rate_reference, expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("fraction", [0.8, 0.52, 0.2, 4e-3, 4e-6, 0.0])
def test_robust_law_damped_rate_near_the_keyhole_and_its_bound(fraction):
    lam0, sigma0 = UNCLIPPED.damping, UNCLIPPED.damping_threshold
    cos_alpha_P = fraction * sigma0
    for _ in range(20):
        R_IS, omega, z_d, alpha_d = random_law_inputs(RNG, cos_alpha_P)
        law = pointing_law(R_IS.tolist(), omega.tolist(), z_d.tolist(), alpha_d, [0.0, 0.0],
                           UNCLIPPED)
        c_D, c_P = columns(*alpha_d)
        w = clik_target(R_IS, omega, z_d, alpha_d, UNCLIPPED)
        cP = math.cos(alpha_d[1])
        lam_squared = lam0 ** 2 * (1 - (cP / sigma0) ** 2) ** 2
        expected_D = c_D @ w / (cP ** 2 + lam_squared)
        assert law.alpha_rate_reference[0] == pytest.approx(expected_D, rel=1e-10, abs=1e-13)
        assert law.alpha_rate_reference[1] == pytest.approx(c_P @ w, rel=1e-10, abs=1e-13)
        # The promised bound: |c_D·w| / (σ² + λ²) <= |w| σ / (σ² + λ²) <= |w| / (2 λ).
        sigma = abs(cP)
        assert abs(law.alpha_rate_reference[0]) <= (
            np.linalg.norm(w) * sigma / (sigma ** 2 + lam_squared) * (1 + 1e-12) + 1e-15)
        assert abs(law.alpha_rate_reference[0]) <= (
            np.linalg.norm(w) / (2 * math.sqrt(lam_squared)) * (1 + 1e-12))
        assert law.singular_value == pytest.approx(sigma, abs=1e-15)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_robust_law_damping_switches_on_continuously_at_the_threshold(sign):
    sigma0 = UNCLIPPED.damping_threshold
    R_IS, omega, z_d, _ = random_law_inputs(np.random.default_rng(5), 0.5)
    rates = []
    for cos_alpha_P in (sigma0 * (1 + 1e-8), sigma0 * (1 - 1e-8)):
        alpha_d = [0.7, sign * math.acos(cos_alpha_P)]
        rates.append(pointing_law(R_IS.tolist(), omega.tolist(), z_d.tolist(), alpha_d,
                                  [0.0, 0.0], UNCLIPPED).alpha_rate_reference)
    np.testing.assert_allclose(rates[0], rates[1], rtol=1e-6)


def test_robust_law_limits_and_sign_rule_at_random_states():
    """|α̇_ref|, |α̇_tgt| <= rate_limit, |α̈_P,d| <= A, |α̈_D,d| <= A_D(αP) = A / (1/b + (1 − 1/b)
    cos² αP), and α̈_d has the sign of α̇_tgt − α̇_d (so |α̇_d| <= rate_limit is invariant);
    each limit is reached."""
    hit_rate = hit_accel = 0
    for _ in range(400):
        cos_alpha_P = 10 ** RNG.uniform(-8, 0)
        R_IS, omega, z_d, alpha_d = random_law_inputs(RNG, cos_alpha_P)
        omega = omega * RNG.uniform(0.1, 10.0)
        rate_d = RNG.uniform(-CONFIG.rate_limit, CONFIG.rate_limit, 2)
        law = pointing_law(R_IS.tolist(), omega.tolist(), z_d.tolist(), alpha_d,
                           rate_d.tolist(), CONFIG)
        reference, accel = np.array(law.alpha_rate_target), np.array(law.alpha_acceleration)
        assert np.all(np.abs(law.alpha_rate_reference) <= CONFIG.rate_limit)
        inverse_gain = 1.0 / CONFIG.keyhole_acceleration_gain
        limits = np.array([CONFIG.acceleration_limit / (
            inverse_gain + (1.0 - inverse_gain) * math.cos(alpha_d[1]) ** 2),
            CONFIG.acceleration_limit])
        assert np.all(np.abs(reference) <= CONFIG.rate_limit)
        assert np.all(np.abs(accel) <= limits * (1 + 1e-12))
        assert np.all(np.sign(accel) == np.sign(reference - rate_d))
        hit_rate += np.any(np.abs(reference) == CONFIG.rate_limit)
        hit_accel += np.any(np.abs(accel) >= limits * (1 - 1e-12))
    assert hit_rate > 20 and hit_accel > 20


def rotated(R_IS, omega, h):
    """``exp([ω]× h) R_IS`` (Rodrigues; ω in I): the shell turned at ω for h seconds."""
    angle = np.linalg.norm(omega) * h
    K = skew(omega / np.linalg.norm(omega))
    return (np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K) @ R_IS


@pytest.mark.parametrize("cos_alpha_P", [0.9, 0.3, CONFIG.damping_threshold * 0.5, 0.01])
def test_rate_feed_forward_is_the_known_part_of_the_reference_rate_derivative(cos_alpha_P):
    """``K_v (α̇_tgt − α̇_ref) = F = d/dt α̇_ref`` with ``α_d`` moving at ``α̇_d`` and the shell
    at a fixed ``ω_S`` (z_d and ω_S held): central differences of the law's own ``α̇_ref``
    (step 1e-6 s), in and below the damped band; and ``F = 0`` without the feed-forward."""
    worst = 0.0
    for _ in range(25):
        R_IS, omega, z_d, alpha_d = random_law_inputs(RNG, cos_alpha_P)
        rate_d = RNG.normal(size=2)
        law = pointing_law(R_IS.tolist(), omega.tolist(), z_d.tolist(), alpha_d,
                           rate_d.tolist(), UNCLIPPED)
        feed = UNCLIPPED.rate_gain * (np.array(law.alpha_rate_target)
                                      - np.array(law.alpha_rate_reference))

        def reference_at(h, R_IS=R_IS, omega=omega, z_d=z_d, alpha_d=alpha_d, rate_d=rate_d):
            moved = (np.array(alpha_d) + rate_d * h).tolist()
            return np.array(pointing_law(rotated(R_IS, omega, h).tolist(), omega.tolist(),
                                         z_d.tolist(), moved, rate_d.tolist(),
                                         UNCLIPPED).alpha_rate_reference)

        h = 1e-6
        expected = (reference_at(h) - reference_at(-h)) / (2 * h)
        scale = max(1.0, float(np.max(np.abs(expected))))
        worst = max(worst, float(np.max(np.abs(feed - expected))) / scale)
        # The acceleration is K_v (α̇_ref − α̇_d) + F when nothing clips.
        np.testing.assert_allclose(law.alpha_acceleration,
                                   UNCLIPPED.rate_gain * (np.array(law.alpha_rate_reference)
                                                          - rate_d) + feed,
                                   rtol=1e-9, atol=1e-9 * scale)
        off = pointing_law(R_IS.tolist(), omega.tolist(), z_d.tolist(), alpha_d,
                           rate_d.tolist(), dataclasses.replace(UNCLIPPED,
                                                                rate_feed_forward=False))
        assert off.alpha_rate_target == off.alpha_rate_reference == law.alpha_rate_reference
    assert worst < 1e-6, worst  # central differences at 1e-6 s: achieved ~1e-8


def _mapper_run(config, alpha_d0, rate_d0, state, duration, accuracy=1e-10):
    mapper = PendulumAngleMapper(config=config)
    from pydrake.systems.framework import DiagramBuilder
    builder = DiagramBuilder()
    builder.AddSystem(mapper)
    builder.ExportInput(mapper.GetInputPort("tilt_vector"), "tilt")
    builder.ExportInput(mapper.GetInputPort("state"), "state")
    error_log = LogVectorOutput(mapper.GetOutputPort("pointing_error"), builder, 0.005)
    rate_log = LogVectorOutput(mapper.GetOutputPort("alpha_rate_desired"), builder, 0.005)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("tilt").FixValue(context, tilt_vector(0.3, 0.8))
    diagram.GetInputPort("state").FixValue(context, state)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    simulator.Initialize()
    mapper.GetMyMutableContextFromRoot(context).SetContinuousState(
        np.r_[alpha_d0, rate_d0])
    simulator.AdvanceTo(duration)
    return (error_log.FindLog(context), rate_log.FindLog(context))


def _plant_state(R_IS, omega, alpha, alpha_dot=(0.0, 0.0)):
    x = np.zeros(13)
    x[2:6] = quaternion_from_rotation(R_IS)
    x[6:8], x[8:11], x[11:13] = alpha, omega, alpha_dot
    return x


def test_robust_mapper_initialises_from_the_plant_with_clipped_rates():
    mapper = PendulumAngleMapper()
    simulator = Simulator(mapper)
    context = simulator.get_mutable_context()
    mapper.GetInputPort("tilt_vector").FixValue(context, tilt_vector(0.1, 0.2))
    mapper.GetInputPort("state").FixValue(
        context, _plant_state(np.eye(3), [0.0, 0.0, 0.0], [7.5, -0.4],
                              [CONFIG.rate_limit + 8.0, -3.0]))
    simulator.Initialize()
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(),
                                  [7.5, -0.4, CONFIG.rate_limit, -3.0])


@pytest.mark.parametrize("feed_forward", [True, False])
def test_robust_pointing_error_decays_with_the_documented_poles(feed_forward):
    """Shell at rest, tilt held, α_d started 0.01 rad off: after the fast pole the error
    decays at the slow one, ``K_e`` with the feed-forward (the cascade ``−K_v``, ``−K_e``;
    defaults K_e = 15, K_v = 60 1/s), and without it (the former defaults, K_v = 200 1/s) at
    the slow root ``(K_v − sqrt(K_v² − 4 K_v K_e)) / 2`` of ``ë + K_v ė + K_v K_e e = 0``."""
    config = CONFIG if feed_forward else dataclasses.replace(
        CONFIG, rate_gain=200.0, rate_feed_forward=False)
    tilt = (0.3, 0.8)
    R_IS = np.eye(3)
    exact = actuator_angles_for_axis(R_IS, np.zeros(3), pendulum_axis_desired(*tilt),
                                     np.zeros(2))[0]
    state = _plant_state(R_IS, [0.0, 0.0, 0.0], exact)
    errors, _ = _mapper_run(config, exact + [0.01, -0.006], [0.0, 0.0], state, 0.5)
    t, e = errors.sample_times(), errors.data()[0]
    kv, ke = config.rate_gain, config.error_gain
    slow = ke if feed_forward else (kv - math.sqrt(kv * kv - 4 * kv * ke)) / 2
    window = (t >= 0.15) & (t <= 0.45)
    measured = -np.polyfit(t[window], np.log(e[window]), 1)[0]
    assert measured == pytest.approx(slow, rel=1e-4), (measured, slow)
    # Real poles: no overshoot (the first sample is the initialisation's).
    assert np.all(np.diff(e[1:]) <= 1e-12)


def test_robust_rate_box_is_invariant_along_a_run():
    """A shell spinning fast, α̇_d started on the box's edges (∓limit). The former law (no
    feed-forward, K_v = 200 1/s, a 12 rad/s box): α̇D,d crosses the box, α̇P,d runs along its
    edge; the default law (a 4 rad/s box, which this spin keeps it on): both rates run along
    an edge for a while. Neither leaves the box."""
    state = _plant_state(random_rotation(np.random.default_rng(8)), [9.0, -14.0, 6.0],
                         [0.2, 1.2])
    limits = dict(acceleration_limit=150.0, keyhole_acceleration_gain=1.0,
                  damping_threshold=0.25, damping=0.1)
    former = dataclasses.replace(CONFIG, rate_limit=12.0, rate_gain=200.0,
                                 rate_feed_forward=False, **limits)
    _, rates = _mapper_run(former, [0.2, 1.2], [-12.0, 12.0], state, 0.3, 1e-6)
    values = rates.data()[:, 1:]   # (the first sample is the initialisation's)
    assert np.max(np.abs(values)) <= 12.0 * (1 + 1e-9)
    assert values[0, 0] == -12.0 and values[0, -1] > 0.0   # α̇D,d crossed the box
    assert np.max(np.abs(values[1])) > 0.999 * 12.0          # α̇P,d ran along its edge
    default = dataclasses.replace(CONFIG, rate_limit=4.0, **limits)
    _, rates = _mapper_run(default, [0.2, 1.2], [-4.0, 4.0], state, 0.3, 1e-6)
    values = rates.data()[:, 1:]
    assert np.max(np.abs(values)) <= 4.0 * (1 + 1e-9)
    on_edge = np.mean(np.abs(values) > 0.999 * 4.0, axis=1)
    assert on_edge[0] > 0.5 and on_edge[1] > 0.2, on_edge   # measured 0.72, 0.28
