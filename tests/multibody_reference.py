"""An independent Drake ``MultibodyPlant`` of the robot, for checking the numpy dynamics core.

Nothing here uses ``spherobot_drake.dynamics``: the three bodies are built from
:class:`RobotParams` with Drake's own multibody classes (MODEL.md, "Mechanism and frames"):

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

The joints' ``damping`` carries the viscous friction; Coulomb friction is not modelled here.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces, RevoluteJoint, RotationalInertia, SpatialInertia

from spherobot_drake.params import RobotParams

__all__ = ["MultibodyReference", "random_state"]


def _spatial_inertia(mass: float, com: np.ndarray, principal) -> SpatialInertia:
    Ixx, Iyy, Izz = principal
    return SpatialInertia.MakeFromCentralInertia(mass, com, RotationalInertia(Ixx, Iyy, Izz))


class MultibodyReference:
    """The robot as a Drake ``MultibodyPlant`` (continuous, ``time_step=0``)."""

    def __init__(self, params: RobotParams, *, spar_axis=(1.0, 0.0, 0.0),
                 pendulum_axis=(0.0, 1.0, 0.0)) -> None:
        """Build and finalise the plant.

        ``spar_axis`` (in S) and ``pendulum_axis`` (in D) default to the robot's joint axes;
        other values exist only so that tests can show a wrong axis is detected.
        """
        self.params = params
        plant = MultibodyPlant(time_step=0.0)
        zero = np.zeros(3)
        self.shell = plant.AddRigidBody(
            "shell", _spatial_inertia(params.shell_mass, zero, params.shell_inertia))
        self.spar = plant.AddRigidBody(
            "spar", _spatial_inertia(params.spar_mass, zero, params.spar_inertia))
        self.pendulum = plant.AddRigidBody(
            "pendulum", _spatial_inertia(params.pendulum_mass,
                                         np.array([0.0, 0.0, -params.pendulum_offset]),
                                         params.pendulum_inertia))
        self.spar_joint = plant.AddJoint(RevoluteJoint(
            "alpha_D", self.shell.body_frame(), self.spar.body_frame(), list(spar_axis),
            params.spar_viscous))
        self.pendulum_joint = plant.AddJoint(RevoluteJoint(
            "alpha_P", self.spar.body_frame(), self.pendulum.body_frame(), list(pendulum_axis),
            params.pendulum_viscous))
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -params.gravity])
        plant.Finalize()
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.N = self._speed_map()

    def _speed_map(self) -> np.ndarray:
        """``N`` with ``v_MBP = N ν``, from the documented free-body layout ``(w_WS, v_WS)``."""
        nv = self.plant.num_velocities()
        r = self.params.radius
        rolling = np.array([[0.0, r, 0.0], [-r, 0.0, 0.0], [0.0, 0.0, 0.0]])  # v = r ω × e_z
        start = self.shell.floating_velocities_start_in_v()
        N = np.zeros((nv, 5))
        N[start:start + 3, 0:3] = np.eye(3)
        N[start + 3:start + 6, 0:3] = rolling
        N[self.spar_joint.velocity_start(), 3] = 1.0
        N[self.pendulum_joint.velocity_start(), 4] = 1.0
        return N

    def set_state(self, state) -> None:
        """Set the MBP context from the project's 13-element state (see ``dynamics.StateIndex``)."""
        state = np.asarray(state, dtype=float)
        x, y = state[0:2]
        quaternion = state[2:6] / np.linalg.norm(state[2:6])
        omega = state[8:11]
        r = self.params.radius
        pose = RigidTransform(Quaternion(quaternion), [x, y, r])
        self.plant.SetFreeBodyPose(self.context, self.shell, pose)
        # The pose stores a rotation matrix, which loses q's sign; keep q itself so that the
        # quaternion rates are comparable with the project's.
        positions = self.plant.GetPositions(self.context)
        start = self.shell.floating_positions_start()
        positions[start:start + 4] = quaternion
        self.plant.SetPositions(self.context, positions)
        self.plant.SetFreeBodySpatialVelocity(
            self.context, self.shell, SpatialVelocity(omega, r * np.cross(omega, [0, 0, 1.0])))
        self.spar_joint.set_angle(self.context, state[6])
        self.pendulum_joint.set_angle(self.context, state[7])
        self.spar_joint.set_angular_rate(self.context, state[11])
        self.pendulum_joint.set_angular_rate(self.context, state[12])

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

    def reduced_forces(self) -> np.ndarray:
        """``Nᵀ (τ_app − C(q, v) v)`` (5): gravity, joint damping, Coriolis and centripetal."""
        forces = MultibodyForces(self.plant)
        self.plant.CalcForceElementsContribution(self.context, forces)
        nv = self.plant.num_velocities()
        # Inverse dynamics at zero acceleration: τ = C v − τ_app.
        tau = self.plant.CalcInverseDynamics(self.context, np.zeros(nv), forces)
        return -self.N.T @ tau

    def state_rates(self) -> np.ndarray:
        """``(ẋ, ẏ, q̇_w, q̇_x, q̇_y, q̇_z)`` of the shell from Drake's ``MapVelocityToQDot``."""
        qdot = self.plant.MapVelocityToQDot(self.context, self.plant.GetVelocities(self.context))
        start = self.shell.floating_positions_start()
        # Free-body positions are (q_wxyz, p_xyz).
        return np.concatenate([qdot[start + 4:start + 6], qdot[start:start + 4]])


def random_state(rng: np.random.Generator) -> np.ndarray:
    """A random 13-element state: unit quaternion, any position, angles in ±2π, rates ±5 rad/s."""
    quaternion = rng.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    return np.concatenate([rng.uniform(-3.0, 3.0, 2), quaternion,
                           rng.uniform(-2 * np.pi, 2 * np.pi, 2), rng.uniform(-5.0, 5.0, 5)])
