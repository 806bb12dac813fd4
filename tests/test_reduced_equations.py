"""The closed-form ``M, f`` and the actuator reduction against independent routes.

The general body-Jacobian assembly (``dynamics.assemble_equations``, which also serves the
paper's γ-form) and numpy's LU solve are the references; the MultibodyPlant comparison of the
same quantities is in ``test_multibody_energy.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from multibody_reference import random_state
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff

from spherobot_drake.dynamics import (
    RobotModel,
    assemble_equations,
    body_kinematics,
    mass_matrix_and_forces,
    pfl_torque,
    split_state,
    velocity_derivatives,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import presets
from spherobot_drake.reduced_equations import (
    actuator_reduction,
    body_load,
    euler_load,
    reduced_equations,
)
from spherobot_drake.terrain import Terrain

#: Unequal principal moments on every body and both friction kinds, so no term can hide
#: behind a symmetry of the default robot (isotropic shell and pendulum).
ASYMMETRIC = RobotParams(shell_inertia=(0.03, 0.04, 0.05), spar_inertia=(0.002, 0.003, 0.0045),
                         pendulum_inertia=(0.001, 0.0017, 0.0023), spar_viscous=0.003,
                         pendulum_viscous=0.004, spar_coulomb=0.01, pendulum_coulomb=0.02)


#: Bodies with two equal moments about each of their axes in turn (a rod, a disc), so that
#: every branch of the short symmetric-body form is compared with the general route.
SYMMETRIC_ABOUT = {
    "x": RobotParams(shell_inertia=(0.05, 0.04, 0.04), spar_inertia=(0.002, 0.004, 0.004),
                     pendulum_inertia=(0.0018, 0.001, 0.001)),
    "y": RobotParams(shell_inertia=(0.04, 0.05, 0.04), spar_inertia=(0.004, 0.002, 0.004),
                     pendulum_inertia=(0.001, 0.0018, 0.001)),
    "z": RobotParams(shell_inertia=(0.04, 0.04, 0.03), spar_inertia=(0.004, 0.004, 0.002),
                     pendulum_inertia=(0.001, 0.001, 0.0018)),
}


def general_route(model: RobotModel, state: np.ndarray):
    """``(M, f)`` by the general body-Jacobian assembly (``dynamics.assemble_equations``), the
    reference for the closed form (also used by ``benchmarks/physics_checks.py``)."""
    R_IS, alpha_D, alpha_P, omega, alpha_dot = split_state(state)
    kin = body_kinematics(model, R_IS, alpha_D, alpha_P)
    return assemble_equations(model, kin, omega, alpha_dot, model.shell_angular_jacobian,
                              model.zero_vector, model.centre_jacobian, model.zero_vector,
                              (3, 4))


@pytest.mark.parametrize("slope", [0.0, 0.2], ids=["flat", "slope"])
@pytest.mark.parametrize("params", [RobotParams(), ASYMMETRIC]
                         + [preset.params for preset in presets()]
                         + list(SYMMETRIC_ABOUT.values()),
                         ids=["default", "asymmetric"] + [preset.name for preset in presets()]
                         + [f"symmetric_about_{axis}" for axis in SYMMETRIC_ABOUT])
def test_closed_form_equals_general_body_jacobian_assembly(params, slope):
    """The presets (isotropic shell and pendulum, a spar symmetric about its joint axis) and
    bodies symmetric about each axis take the short forms of ``reduced_equations``, the
    asymmetric robot the general ones; the general body-Jacobian assembly (no shortcut) must
    agree to 1e-13 of M's and f's largest entries, on flat ground and on a slope."""
    model = RobotModel(params, Terrain(slope=slope, downhill_direction=0.4))
    rng = np.random.default_rng(7)
    worst_M = worst_f = 0.0
    for _ in range(200):
        state = random_state(rng)
        M_ref, f_ref = general_route(model, state)
        M, f = mass_matrix_and_forces(model, state)
        worst_M = max(worst_M, np.max(np.abs(M - M_ref)) / np.max(np.abs(M_ref)))
        worst_f = max(worst_f, np.max(np.abs(f - f_ref)) / np.max(np.abs(f_ref)))
        assert np.array_equal(M, M.T)
    assert worst_M < 1e-13 and worst_f < 1e-13, (worst_M, worst_f)


@pytest.mark.parametrize("moments", [(0.3, 0.3, 0.3), (0.5, 0.2, 0.2), (0.2, 0.5, 0.2),
                                     (0.2, 0.2, 0.5)],
                         ids=["sphere", "about_x", "about_y", "about_z"])
def test_symmetric_body_load_equals_eulers_equations(moments):
    """``h = I b + ω × I ω`` of a body with two equal moments: the short form against Euler's
    equations in body components, at random orientations, rates and biases."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        axes, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        axes *= np.sign(np.linalg.det(axes))  # right-handed
        X, Y, Z = (tuple(axes[:, i].tolist()) for i in range(3))
        omega, bias = rng.normal(scale=5.0, size=3).tolist(), rng.normal(size=3).tolist()
        for b in (bias, None):
            expected = np.array(euler_load(moments, X, Y, Z, *omega, b))
            actual = np.array(body_load(moments, X, Y, Z, *omega, b))
            scale = max(np.max(np.abs(expected)), np.linalg.norm(omega) ** 2 * max(moments))
            np.testing.assert_allclose(actual, expected, rtol=0.0, atol=1e-15 * scale)


def test_the_comparison_detects_a_missing_term():
    """Mutation check: drop the spar's inertia from the closed form only; M and f then differ
    from the general route far beyond the tolerance above."""
    model = RobotModel(ASYMMETRIC)
    state = random_state(np.random.default_rng(1))
    M_ref, f_ref = general_route(model, state)
    model.spar_inertia_moments = (0.0, 0.0, 0.0)
    M, f = reduced_equations(model, state.tolist())
    assert np.max(np.abs(np.array(M) - M_ref)) / np.max(np.abs(M_ref)) > 1e-3
    assert np.max(np.abs(np.array(f) - f_ref)) / np.max(np.abs(f_ref)) > 1e-4


def test_accelerations_and_pfl_from_the_reduction_match_a_dense_solve():
    model = RobotModel(ASYMMETRIC)
    rng = np.random.default_rng(3)
    for _ in range(50):
        state = random_state(rng)
        torque = rng.uniform(-1.0, 1.0, 2)
        M_ref, f_ref = general_route(model, state)
        expected = np.linalg.solve(M_ref, f_ref + np.r_[0.0, 0.0, 0.0, torque])
        np.testing.assert_allclose(velocity_derivatives(model, state, torque), expected,
                                   rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))
        u = rng.uniform(-20.0, 20.0, 2)
        omega_dot = np.linalg.solve(M_ref[:3, :3], f_ref[:3] - M_ref[:3, 3:] @ u)
        tau = M_ref[3:, :3] @ omega_dot + M_ref[3:, 3:] @ u - f_ref[3:]
        np.testing.assert_allclose(pfl_torque(model, state, u), tau, rtol=1e-11,
                                   atol=1e-12 * np.max(np.abs(tau)))


@pytest.mark.parametrize("params", [ASYMMETRIC, RobotParams()], ids=["asymmetric", "default"])
def test_autodiff_closed_form_matches_values_and_central_differences(params):
    """Also for the default robot, whose symmetric bodies take the short forms and some of
    whose entries are constants (``M_DP = 0``, ``M_PP``): still AutoDiffXd, same values."""
    model = RobotModel(params)
    state = random_state(np.random.default_rng(11))
    ad_state = InitializeAutoDiff(state).reshape(-1)
    M_ad, f_ad = reduced_equations(model, ad_state.tolist())
    f_ad = np.array(f_ad, dtype=object)
    M_value, f_value = reduced_equations(model, state.tolist())
    np.testing.assert_array_equal(ExtractValue(f_ad).reshape(-1), f_value)
    assert all(isinstance(entry, AutoDiffXd) for row in M_ad for entry in row)
    np.testing.assert_array_equal(
        ExtractValue(np.array(M_ad, dtype=object).reshape(-1)).reshape(5, 5), M_value)
    gradient = ExtractGradient(f_ad)
    step = 1e-6
    for i in range(13):
        up, down = state.copy(), state.copy()
        up[i] += step
        down[i] -= step
        numeric = (np.array(reduced_equations(model, up.tolist())[1])
                   - np.array(reduced_equations(model, down.tolist())[1])) / (2 * step)
        np.testing.assert_allclose(gradient[:, i], numeric, rtol=1e-6, atol=1e-7)


def test_actuator_reduction_equals_the_schur_complement():
    model = RobotModel(ASYMMETRIC)
    rng = np.random.default_rng(9)
    for _ in range(50):
        M, f = reduced_equations(model, random_state(rng).tolist())
        reduction = actuator_reduction(M, f)
        M, f = np.array(M), np.array(f)
        G = np.linalg.inv(M[:3, :3])
        S = M[3:, 3:] - M[3:, :3] @ G @ M[:3, 3:]
        np.testing.assert_allclose(reduction.S, S, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.array(reduction.S_inverse) @ S, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(reduction.h, M[3:, :3] @ G @ f[:3] - f[3:], rtol=1e-12,
                                   atol=1e-14)
        np.testing.assert_allclose(reduction.g, G @ f[:3], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(reduction.K, G @ M[:3, 3:], rtol=1e-12, atol=1e-14)


def test_actuator_reduction_rejects_a_matrix_that_is_not_positive_definite():
    M = np.eye(5)
    M[1, 1] = -1.0
    with pytest.raises(ValueError, match="M11 is not positive definite"):
        actuator_reduction(M.tolist(), [0.0] * 5)
    M = np.eye(5)
    M[3:, :3] = M[:3, 3:].T
    M[4, 4] = -2.0
    with pytest.raises(ValueError, match="S is not positive definite"):
        actuator_reduction(M.tolist(), [0.0] * 5)
    with pytest.raises(ValueError, match="M11"):
        actuator_reduction(np.full((5, 5), np.nan).tolist(), [0.0] * 5)


@pytest.mark.parametrize("module", ["dynamics", "reduced_equations", "scalar", "rotations",
                                    "paper_model"])
def test_numerical_core_modules_do_not_import_drake(module):
    """The core is numpy and plain Python; Drake systems live in plant.py and the blocks."""
    import ast
    import pathlib

    import spherobot_drake

    source = pathlib.Path(spherobot_drake.__file__).with_name(f"{module}.py").read_text()
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module)
    assert not [name for name in imported if name.startswith("pydrake")], imported


def test_a_zero_or_nan_quaternion_is_a_clear_error():
    state = np.zeros(13)
    with pytest.raises(ValueError, match=r"quaternion \(0.0, 0.0, 0.0, 0.0\) has no rotation"):
        reduced_equations(RobotModel(), state.tolist())
    state[2] = np.nan
    with pytest.raises(ValueError, match="non-zero, finite quaternion"):
        reduced_equations(RobotModel(), state.tolist())
