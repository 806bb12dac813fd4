"""An independent Drake ``MultibodyPlant`` of the robot, for checking the numpy dynamics core.

Nothing here uses the dynamics of ``spherobot_drake.dynamics`` (only its state layout, through
``multibody_state.RobotMultibody``): the three bodies are built from :class:`RobotParams` with
Drake's own multibody classes (MODEL.md, "Mechanism and frames"), or loaded from the SDFormat
model file (``model_file.py``) with Drake's ``Parser``:

* shell S: a free body (Drake gives it a ``QuaternionFloatingJoint`` to the world), COM at its
  origin, the sphere centre;
* spar D: a ``RevoluteJoint`` to the shell about the shell's x axis (angle α_D);
* pendulum P: a ``RevoluteJoint`` to the spar about the spar's y axis (angle α_P), COM at
  ``(0, 0, -pendulum_offset)`` in P.

Drake's free-body generalised velocities are ``(w_WS, v_WS)``: the shell's angular velocity and
its origin's translational velocity, both expressed in the world frame (QuaternionFloatingJoint
docs). The project's speeds are ``ν = [ω_S (world), α̇_D, α̇_P]`` with the no-slip constraint
``v_WS = r ω_S × e_z``, so ``v_MBP = N ν`` with a constant ``N`` (:attr:`MultibodyReference.N`).
Because ``N`` is constant, the constraint-reduced equations are ``Nᵀ M N ν̇ = Nᵀ (τ_app − C v)``;
the rolling constraint's force is annihilated by ``Nᵀ``.

The joints' ``damping`` (Drake's own force element) carries the viscous friction. Coulomb
friction ``c tanh(α̇/ε)`` (``RobotParams.spar_coulomb``, ``pendulum_coulomb``,
``coulomb_smoothing``) and the motor torques are applied as generalised forces on the joints'
velocities (``MultibodyForces.mutable_generalized_forces``), written here from the parameters
and not taken from ``spherobot_drake``.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces, RevoluteJoint, RotationalInertia, SpatialInertia

from spherobot_drake.model_file import add_robot_model
from spherobot_drake.multibody_state import RobotMultibody, quaternion_product
from spherobot_drake.params import RobotParams
from spherobot_drake.terrain import Terrain

__all__ = ["MultibodyReference", "random_state"]


def _spatial_inertia(mass: float, com: np.ndarray, principal) -> SpatialInertia:
    Ixx, Iyy, Izz = principal
    return SpatialInertia.MakeFromCentralInertia(mass, com, RotationalInertia(Ixx, Iyy, Izz))


class MultibodyReference:
    """The robot as a Drake ``MultibodyPlant`` (continuous, ``time_step=0``)."""

    def __init__(self, params: RobotParams, *, spar_axis=(1.0, 0.0, 0.0),
                 pendulum_axis=(0.0, 1.0, 0.0), terrain: Terrain | None = None,
                 from_model_file: bool = False) -> None:
        """Build and finalise the plant.

        ``spar_axis`` (in S) and ``pendulum_axis`` (in D) default to the robot's joint axes;
        other values exist only so that tests can show a wrong axis is detected. ``terrain``
        tilts the ground (gravity stays ``−g e_z`` in Drake's world; the project's state is in
        the ground frame). ``from_model_file`` loads the SDFormat file of ``model_file.py``
        with Drake's ``Parser`` instead of adding the bodies here.
        """
        self.params = params
        plant = MultibodyPlant(time_step=0.0)
        if from_model_file:
            instance = add_robot_model(plant, params)
        else:
            zero = np.zeros(3)
            shell = plant.AddRigidBody(
                "shell", _spatial_inertia(params.shell_mass, zero, params.shell_inertia))
            spar = plant.AddRigidBody(
                "spar", _spatial_inertia(params.spar_mass, zero, params.spar_inertia))
            pendulum = plant.AddRigidBody(
                "pendulum", _spatial_inertia(params.pendulum_mass,
                                             np.array([0.0, 0.0, -params.pendulum_offset]),
                                             params.pendulum_inertia))
            plant.AddJoint(RevoluteJoint(
                "alpha_D", shell.body_frame(), spar.body_frame(), list(spar_axis),
                params.spar_viscous))
            plant.AddJoint(RevoluteJoint(
                "alpha_P", spar.body_frame(), pendulum.body_frame(), list(pendulum_axis),
                params.pendulum_viscous))
            instance = shell.model_instance()
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -params.gravity])
        plant.Finalize()
        self.plant = plant
        self.robot = RobotMultibody.from_instance(plant, instance, params.radius, terrain)
        self.shell = self.robot.shell
        self.context = plant.CreateDefaultContext()
        self.N = self.robot.speed_map()

    def set_state(self, state) -> None:
        """Set the MBP context from the project's 13-element state (see ``dynamics.StateIndex``).

        The quaternion is stored as given (normalised), not via a rotation matrix, so that its
        sign and hence the quaternion rates are comparable with the project's.
        """
        self.robot.set_state(self.context, state)

    def energy(self) -> tuple[float, float]:
        """``(K, U)`` [J]; Drake's U is relative to the world origin, i.e. the ground z = 0."""
        return (self.plant.CalcKineticEnergy(self.context),
                self.plant.CalcPotentialEnergy(self.context))

    def reduced_mass_matrix(self) -> np.ndarray:
        """``Nᵀ M_MBP N`` (5×5), the mass matrix in the project's speeds ν."""
        return self.N.T @ self.plant.CalcMassMatrix(self.context) @ self.N

    def reduced_gravity_forces(self) -> np.ndarray:
        """``Nᵀ τ_g`` (5): gravity's generalised force in the project's speeds."""
        return self.N.T @ self.plant.CalcGravityGeneralizedForces(self.context)

    def joint_coulomb_torques(self) -> np.ndarray:
        """``(c_D tanh(α̇_D/ε), c_P tanh(α̇_P/ε))`` [N·m] at the context's joint rates."""
        p = self.params
        rates = np.array([self.robot.spar_joint.get_angular_rate(self.context),
                          self.robot.pendulum_joint.get_angular_rate(self.context)])
        return np.array([p.spar_coulomb, p.pendulum_coulomb]) * np.tanh(
            rates / p.coulomb_smoothing)

    def applied_forces(self, torque=(0.0, 0.0)) -> MultibodyForces:
        """Gravity and joint damping (Drake's force elements), plus the motor torques
        ``(τ_D, τ_P)`` [N·m] and Coulomb friction as generalised forces on the two joints."""
        forces = MultibodyForces(self.plant)
        self.plant.CalcForceElementsContribution(self.context, forces)
        generalized = forces.mutable_generalized_forces()  # a view: edited in place
        coulomb = self.joint_coulomb_torques()
        generalized[self.robot.spar_joint.velocity_start()] += torque[0] - coulomb[0]
        generalized[self.robot.pendulum_joint.velocity_start()] += torque[1] - coulomb[1]
        return forces

    def reduced_forces(self, torque=(0.0, 0.0)) -> np.ndarray:
        """``Nᵀ (τ_app − C(q, v) v)`` (5): gravity, joint damping and Coulomb friction,
        Coriolis and centripetal, and the motor torques ``(τ_D, τ_P)`` [N·m] if given."""
        forces = self.applied_forces(torque)
        nv = self.plant.num_velocities()
        # Inverse dynamics at zero acceleration: τ = C v − τ_app.
        tau = self.plant.CalcInverseDynamics(self.context, np.zeros(nv), forces)
        return -self.N.T @ tau

    def accelerations(self, torque=(0.0, 0.0)) -> np.ndarray:
        """``ν̇ = [ω̇_S, α̈_D, α̈_P]`` under the motor torques [N·m]: the constraint-reduced
        ``Nᵀ M N ν̇ = Nᵀ (τ_app − C v)`` (``N`` constant, so ``v̇ = N ν̇``), solved here."""
        return np.linalg.solve(self.reduced_mass_matrix(), self.reduced_forces(torque))

    def state_rates(self) -> np.ndarray:
        """``(ẋ, ẏ, q̇_w, q̇_x, q̇_y, q̇_z)`` of the shell from Drake's ``MapVelocityToQDot``."""
        qdot = self.plant.MapVelocityToQDot(self.context, self.plant.GetVelocities(self.context))
        start = self.shell.floating_positions_start()
        # Free-body positions are (q_wxyz, p_xyz); (ẋ, ẏ) in the ground frame.
        velocity = self.robot.R_WG.T @ qdot[start + 4:start + 7]
        quaternion_rate = qdot[start:start + 4]
        if not self.robot.terrain.is_flat:
            quaternion_rate = quaternion_product(self.robot.q_GW, quaternion_rate)
        return np.concatenate([velocity[:2], quaternion_rate])


def random_state(rng: np.random.Generator) -> np.ndarray:
    """A random 13-element state: unit quaternion, any position, angles in ±2π, rates ±5 rad/s."""
    quaternion = rng.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    return np.concatenate([rng.uniform(-3.0, 3.0, 2), quaternion,
                           rng.uniform(-2 * np.pi, 2 * np.pi, 2), rng.uniform(-5.0, 5.0, 5)])
