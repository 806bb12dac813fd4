"""Body poses of the robot from first principles, for the visualisation and geometry tests."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from spherobot_drake import RobotParams
from spherobot_drake.dynamics import STATE_SIZE, StateIndex


def random_state(rng: np.random.Generator) -> np.ndarray:
    """A random 13-entry state whose quaternion is not unit length."""
    state = rng.normal(size=STATE_SIZE)
    state[StateIndex.QUATERNION] *= 1.7  # not unit length: the view must normalise it
    return state


def expected_poses(state: np.ndarray, params: RobotParams):
    """Shell rotation, spar rotation, centre and bob position from first principles (Drake's
    Quaternion and elementary rotations; independent of rotations.py and dynamics.py)."""
    q = state[StateIndex.QUATERNION]
    R_IS = RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()
    R_ID = R_IS @ RotationMatrix.MakeXRotation(state[StateIndex.ALPHA_D]).matrix()
    R_IP = R_ID @ RotationMatrix.MakeYRotation(state[StateIndex.ALPHA_P]).matrix()
    centre = np.array([state[StateIndex.X], state[StateIndex.Y], params.radius])
    bob = centre + R_IP @ np.array([0.0, 0.0, -params.pendulum_offset])
    return R_IS, R_ID, R_IP, centre, bob
