"""The project's 13-entry state on a Drake ``MultibodyPlant`` of the robot, both ways.

A ``MultibodyPlant`` of the robot (the model file's, or one built body by body) has a free shell
(``QuaternionFloatingJoint``: positions ``(q_WS as w, x, y, z; p_WS)``, velocities
``(w_WS, v_WS)`` in the world W) and the two revolute joints ``alpha_D``, ``alpha_P``. The
project's state (``dynamics.StateIndex``) is expressed in the ground frame G instead
(``terrain.py``; G = W on flat ground): ``(x, y)`` of the sphere centre, ``q`` of ``R_GS``,
``α``, ``ω_S`` in G and ``α̇``. :class:`RobotMultibody` maps between the two; with the no-slip
constraint ``v_WS = ω_S × (r n)`` (``n`` the ground normal) the project's speeds
``ν = [ω_S, α̇]`` give Drake's as ``v = N ν`` (:meth:`RobotMultibody.speed_map`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .dynamics import STATE_SIZE, StateIndex
from .rotations import cross3, quaternion_from_rotation
from .terrain import Terrain

__all__ = ["RobotMultibody", "quaternion_product"]


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of ``(w, x, y, z)`` quaternions (``R(a ⊗ b) = R(a) R(b)``)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


@dataclasses.dataclass
class RobotMultibody:
    """Handles of one robot in a finalised ``MultibodyPlant`` and the ground it stands on.

    Attributes: ``plant``, ``shell`` (body), ``spar_joint``, ``pendulum_joint`` (revolute),
    ``radius`` [m], ``terrain``. Index attributes are filled in by ``__post_init__``.
    """

    plant: object
    shell: object
    spar_joint: object
    pendulum_joint: object
    radius: float
    terrain: Terrain = dataclasses.field(default_factory=Terrain)

    def __post_init__(self) -> None:
        self.R_WG = self.terrain.ground_rotation()
        self.normal_W = self.R_WG[:, 2].copy()
        # q_WG of R_WG; exactly (1, 0, 0, 0) on flat ground, so the quaternion is copied as is.
        self.q_WG = (np.array([1.0, 0.0, 0.0, 0.0]) if self.terrain.is_flat
                     else quaternion_from_rotation(self.R_WG))
        self.q_GW = self.q_WG * np.array([1.0, -1.0, -1.0, -1.0])
        self.q_start = self.shell.floating_positions_start()
        self.v_start = self.shell.floating_velocities_start_in_v()
        nq = self.plant.num_positions()
        # Indices into Drake's [q; v] of the entries the 13-entry state reads.
        self.joint_q = [self.spar_joint.position_start(), self.pendulum_joint.position_start()]
        self.joint_v = [nq + self.spar_joint.velocity_start(),
                        nq + self.pendulum_joint.velocity_start()]
        self._flat = self.terrain.is_flat
        self._shell_v = nq + self.v_start  # ω_WS in [q; v]
        # On flat ground, the [q; v] entries of the 13-entry state in its order (the
        # quaternion's are then normalised).
        q0, v0 = self.q_start, self._shell_v
        self._flat_take = np.array([q0 + 4, q0 + 5, q0, q0 + 1, q0 + 2, q0 + 3, *self.joint_q,
                                    v0, v0 + 1, v0 + 2, *self.joint_v])

    @classmethod
    def from_instance(cls, plant, instance, radius: float,
                      terrain: Terrain | None = None) -> RobotMultibody:
        """The handles of a model-file instance (bodies ``shell``, joints ``alpha_D``,
        ``alpha_P``) in a finalised plant."""
        return cls(plant, plant.GetBodyByName("shell", instance),
                   plant.GetJointByName("alpha_D", instance),
                   plant.GetJointByName("alpha_P", instance), radius,
                   terrain if terrain is not None else Terrain())

    # --- project state -> Drake -------------------------------------------------------------
    def multibody_state(self, state, height: float | None = None) -> np.ndarray:
        """Drake's full ``[q; v]`` of the whole plant's default positions with this robot set
        from the project's 13-entry state, the centre at ``height`` above the ground (default
        r) and the no-slip velocity ``v_WS = ω_S × (height n)`` (the shell's point on the
        ground at rest)."""
        state = np.asarray(state, dtype=float)
        if state.shape != (STATE_SIZE,):
            raise ValueError(f"state must have {STATE_SIZE} entries; got {state.shape}")
        plant = self.plant
        nq = plant.num_positions()
        x = np.concatenate([plant.GetDefaultPositions(), np.zeros(plant.num_velocities())])
        quaternion = state[StateIndex.QUATERNION] / np.linalg.norm(state[StateIndex.QUATERNION])
        if not self.terrain.is_flat:
            quaternion = quaternion_product(self.q_WG, quaternion)
        z = self.radius if height is None else height
        centre = self.R_WG @ np.array([state[StateIndex.X], state[StateIndex.Y], z])
        omega = self.R_WG @ state[StateIndex.OMEGA]
        q0, v0 = self.q_start, nq + self.v_start
        x[q0:q0 + 4] = quaternion
        x[q0 + 4:q0 + 7] = centre
        x[v0:v0 + 3] = omega
        x[v0 + 3:v0 + 6] = np.cross(omega, z * self.normal_W)  # the ground point at rest
        x[self.joint_q] = state[StateIndex.ALPHA]
        x[self.joint_v] = state[StateIndex.ALPHA_DOT]
        return x

    def set_state(self, context, state, height: float | None = None) -> None:
        """Set the plant's context from the 13-entry state (see :meth:`multibody_state`)."""
        self.plant.SetPositionsAndVelocities(context, self.multibody_state(state, height))

    # --- Drake -> project state -------------------------------------------------------------
    def state_from_multibody(self, x: np.ndarray, values: list[float] | None = None
                             ) -> np.ndarray:
        """The 13-entry state (ground frame, unit quaternion) from Drake's ``[q; v]``;
        ``values``: ``x.tolist()`` when the caller has it (the contact plant's state output
        checks its sum)."""
        q0, v0 = self.q_start, self._shell_v
        if values is None:
            values = x.tolist()  # Python floats: faster than numpy on 3- and 4-vectors
        w, qx, qy, qz = values[q0:q0 + 4]
        # Drake's discrete update lets |q| drift (it uses q/|q| for the pose): report q/|q|.
        scale = 1.0 / math.sqrt(w * w + qx * qx + qy * qy + qz * qz)
        if self._flat:
            # The entries picked from [q; v] in one numpy call, the quaternion's four set
            # (cheaper than a numpy array of 13 Python floats, or numpy arithmetic on them).
            state = x[self._flat_take]
            state[2], state[3], state[4], state[5] = (w * scale, qx * scale, qy * scale,
                                                      qz * scale)
            return state
        cx, cy, cz = values[q0 + 4:q0 + 7]
        (iD, iP), (jD, jP) = self.joint_q, self.joint_v
        quaternion = quaternion_product(self.q_GW, [w * scale, qx * scale, qy * scale,
                                                    qz * scale]).tolist()
        centre = (self.R_WG.T @ [cx, cy, cz]).tolist()
        omega = (self.R_WG.T @ values[v0:v0 + 3]).tolist()
        return np.array([centre[0], centre[1], *quaternion, values[iD], values[iP], *omega,
                         values[jD], values[jP]])

    def material_point_velocity(self, x: np.ndarray, point_W) -> np.ndarray:
        """Velocity in G [m/s] of the shell's material point at ``point_W`` (world frame):
        ``v_O + ω × (p − p_O)``. At the contact point its in-plane part is the slip velocity."""
        q0, v0 = self.q_start, self._shell_v
        values = x.tolist()  # Python floats: faster than numpy on 3-vectors
        px, py, pz = point_W.tolist() if isinstance(point_W, np.ndarray) else point_W
        cx, cy, cz = values[q0 + 4:q0 + 7]
        w_cross_r = cross3(values[v0:v0 + 3], (px - cx, py - cy, pz - cz)).tolist()
        velocity = [v + w for v, w in zip(values[v0 + 3:v0 + 6], w_cross_r)]
        if self._flat:
            return np.array(velocity)
        return self.R_WG.T @ velocity

    def height(self, x: np.ndarray) -> float:
        """Height of the sphere centre above the ground plane [m] (r minus the sinkage)."""
        q0 = self.q_start
        return float(self.normal_W @ x[q0 + 4:q0 + 7])

    # --- no-slip speeds ---------------------------------------------------------------------
    def speed_map(self) -> np.ndarray:
        """``N`` (nv × 5) with ``v = N ν`` for the no-slip speeds ``ν = [ω_S (in G), α̇]``."""
        nv = self.plant.num_velocities()
        start = self.v_start
        N = np.zeros((nv, 5))
        rolling = -self.radius * np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        # ω_W = R_WG ω_G;  v = ω_W × (r n) = −r [n]× ω_W;  [n]× R_WG = R_WG [e_z]×.
        N[start:start + 3, 0:3] = self.R_WG
        N[start + 3:start + 6, 0:3] = self.R_WG @ rolling
        N[self.spar_joint.velocity_start(), 3] = 1.0
        N[self.pendulum_joint.velocity_start(), 4] = 1.0
        return N
