"""The numpy dynamics core against an independent Drake MultibodyPlant of the same robot.

``multibody_reference.MultibodyReference`` builds shell, spar and pendulum with Drake's own
bodies and revolute joints; nothing in it calls ``spherobot_drake.dynamics``. At random states
(random unit quaternion, position, actuator angles, shell angular velocity and actuator rates;
the shell's translational velocity from the no-slip constraint) the core's energies, mass
matrix, generalised forces and quaternion rates must match Drake's to ~1e-12 relative.
The parameter sets have distinct, asymmetric inertias and unusual masses and offsets, so a
wrong joint axis, a swapped inertia or a misplaced centre of mass would show; the last tests
check that such mistakes are indeed detected.
"""

from __future__ import annotations

import numpy as np
import pytest
from multibody_reference import MultibodyReference, random_state

from spherobot_drake.dynamics import (
    RobotModel,
    StateIndex,
    energy,
    mass_matrix_and_forces,
    state_derivatives,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.terrain import Terrain

NUM_STATES = 60
RELATIVE_TOLERANCE = 1e-12

PARAMETER_SETS = {
    "defaults": RobotParams(),
    "asymmetric": RobotParams(
        radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066), spar_mass=0.7,
        spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3, pendulum_offset=0.17,
        pendulum_inertia=(0.0011, 0.0029, 0.0034), gravity=9.7, spar_viscous=0.03,
        pendulum_viscous=0.05),
    "heavy_long_pendulum": RobotParams(
        radius=0.15, shell_mass=0.4, shell_inertia=(0.009, 0.006, 0.004), spar_mass=0.25,
        spar_inertia=(0.0008, 0.0003, 0.0006), pendulum_mass=3.5, pendulum_offset=0.145,
        pendulum_inertia=(0.004, 0.0015, 0.0031), gravity=3.72, spar_viscous=0.0,
        pendulum_viscous=0.2),
}


def _relative_error(actual, expected) -> float:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    return float(np.max(np.abs(actual - expected)) / max(np.max(np.abs(expected)), 1e-300))


def sample_states(seed: int, count: int = NUM_STATES) -> list[np.ndarray]:
    """``count`` random plant states from ``seed`` (also used by
    ``benchmarks/physics_checks.py``)."""
    rng = np.random.default_rng(seed)
    return [random_state(rng) for _ in range(count)]


#: The seed of each check's sample states (``sample_states``), for :func:`multibody_error`.
CHECK_SEEDS = {"energy": 2, "mass": 3, "gravity": 4, "forces": 5, "rates": 6}


def multibody_error(check: str, model: RobotModel, reference: MultibodyReference) -> float:
    """The largest relative error, over the check's sample states, of one quantity of the core
    against the MultibodyPlant: ``"energy"`` (K and U, each relative to its own size),
    ``"mass"`` (M), ``"gravity"`` (f at rest: gravity alone, friction vanishes there),
    ``"forces"`` (f: gravity, Coriolis/centripetal, viscous friction) or ``"rates"``
    (``ẋ, ẏ, q̇``). Also run by ``benchmarks/physics_checks.py``."""
    worst = 0.0
    for state in sample_states(CHECK_SEEDS[check]):
        if check == "gravity":
            state[StateIndex.VELOCITIES] = 0.0
        reference.set_state(state)
        if check == "energy":
            pairs = zip(energy(model, state), reference.energy())
        elif check == "mass":
            pairs = [(mass_matrix_and_forces(model, state)[0], reference.reduced_mass_matrix())]
        elif check == "gravity":
            pairs = [(mass_matrix_and_forces(model, state)[1],
                      reference.reduced_gravity_forces())]
        elif check == "forces":
            pairs = [(mass_matrix_and_forces(model, state)[1], reference.reduced_forces())]
        else:
            pairs = [(state_derivatives(model, state, [0.0, 0.0])[:6], reference.state_rates())]
        worst = max(worst, *(_relative_error(actual, expected) for actual, expected in pairs))
    return worst


#: How the Drake plant is made: body by body here, from the SDFormat model file (model_file.py,
#: via Drake's Parser), or body by body on a tilted ground (the core's gravity is then tilted
#: against the ground normal, terrain.py; Drake's world keeps gravity vertical).
VARIANTS = {
    "bodies": {},
    "model_file": {"from_model_file": True},
    "bodies_on_slope": {"terrain": Terrain(slope=0.3, downhill_direction=2.1)},
    "model_file_on_slope": {"from_model_file": True,
                            "terrain": Terrain(slope=0.11, downhill_direction=-0.7)},
}


@pytest.fixture(params=[(p, v) for p in sorted(PARAMETER_SETS) for v in VARIANTS],
                ids=lambda pv: f"{pv[0]}-{pv[1]}", scope="module")
def case(request):
    name, variant = request.param
    params = PARAMETER_SETS[name]
    options = VARIANTS[variant]
    return (params, RobotModel(params, options.get("terrain")),
            MultibodyReference(params, **options))


def test_reference_plant_layout(case):
    params, _, reference = case
    plant = reference.plant
    assert plant.num_positions() == 9     # quaternion, position, two joint angles
    assert plant.num_velocities() == 8    # w_WS, v_WS, two joint rates
    for state in sample_states(1, 5):
        reference.set_state(state)
        # The documented free-body layout (w_WS, v_WS in world) is what N assumes.
        np.testing.assert_allclose(plant.GetVelocities(reference.context),
                                   reference.N @ state[StateIndex.VELOCITIES], rtol=0,
                                   atol=1e-14)
        pose = plant.EvalBodyPoseInWorld(reference.context, reference.shell)
        centre_in_ground = reference.robot.R_WG.T @ pose.translation()
        np.testing.assert_allclose(centre_in_ground,
                                   [state[StateIndex.X], state[StateIndex.Y], params.radius],
                                   rtol=0, atol=1e-14)


def test_kinetic_and_potential_energy_match_multibody_plant(case):
    _, model, reference = case
    assert all(energy(model, state)[0] > 0.0 for state in sample_states(CHECK_SEEDS["energy"]))
    assert multibody_error("energy", model, reference) < RELATIVE_TOLERANCE


def test_potential_energy_reference_is_the_ground(case):
    params, model, reference = case
    state = np.zeros(13)
    state[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    reference.set_state(state)
    # On a slope only the normal component g cos(s) lifts the upright robot at the origin.
    normal_gravity = params.gravity * np.cos(model.terrain.slope)
    upright = normal_gravity * (params.total_mass * params.radius
                                - params.pendulum_mass * params.pendulum_offset)
    assert energy(model, state)[1] == pytest.approx(upright, rel=1e-14)
    assert reference.energy()[1] == pytest.approx(upright, rel=1e-14)


def test_mass_matrix_matches_multibody_plant(case):
    _, model, reference = case
    assert multibody_error("mass", model, reference) < RELATIVE_TOLERANCE


def test_gravity_forces_match_multibody_plant(case):
    _, model, reference = case
    assert multibody_error("gravity", model, reference) < RELATIVE_TOLERANCE


def test_velocity_dependent_forces_match_multibody_plant(case):
    """Gravity, Coriolis/centripetal and viscous friction: ``f = Nᵀ (τ_app − C v)``."""
    params, model, reference = case
    assert params.spar_coulomb == params.pendulum_coulomb == 0.0  # not modelled in the MBP
    assert multibody_error("forces", model, reference) < RELATIVE_TOLERANCE


def test_position_rates_match_multibody_plant(case):
    """``(ẋ, ẏ)`` from rolling and ``q̇`` from ω in the world frame agree with Drake's."""
    _, model, reference = case
    assert multibody_error("rates", model, reference) < RELATIVE_TOLERANCE


# --- The comparison detects the mistakes it is meant to catch. -----------------------------

def _worst_mismatch(params: RobotParams, reference: MultibodyReference) -> float:
    model = RobotModel(params)
    worst = 0.0
    for state in sample_states(7, 20):
        reference.set_state(state)
        mass_matrix, _ = mass_matrix_and_forces(model, state)
        worst = max(worst, _relative_error(energy(model, state)[0], reference.energy()[0]),
                    _relative_error(mass_matrix, reference.reduced_mass_matrix()))
    return worst


@pytest.mark.parametrize("wrong", [
    {"spar_axis": (0.0, 1.0, 0.0)},
    {"spar_axis": (0.0, 0.0, 1.0)},
    {"pendulum_axis": (1.0, 0.0, 0.0)},
    {"pendulum_axis": (0.0, 0.0, 1.0)},
])
def test_wrong_joint_axis_is_detected(wrong):
    params = PARAMETER_SETS["asymmetric"]
    assert _worst_mismatch(params, MultibodyReference(params, **wrong)) > 1e-3


@pytest.mark.parametrize("body", ["shell_inertia", "spar_inertia", "pendulum_inertia"])
def test_swapped_inertia_is_detected(body):
    params = PARAMETER_SETS["asymmetric"]
    Ixx, Iyy, Izz = getattr(params, body)
    swapped = params.replace(**{body: (Iyy, Ixx, Izz)})
    assert _worst_mismatch(params, MultibodyReference(swapped)) > 1e-4


def test_wrong_pendulum_offset_is_detected():
    params = PARAMETER_SETS["asymmetric"]
    shifted = params.replace(pendulum_offset=params.pendulum_offset * (1 + 1e-6))
    assert _worst_mismatch(params, MultibodyReference(shifted)) > 1e-7
