"""Rotation helpers shared by the dynamics core and the controller blocks (pure numpy).

Every function works on float arrays and on numpy object arrays of Drake ``AutoDiffXd``
scalars (only ``np.sin``, ``np.cos``, ``np.sqrt``, ``np.arctan2`` and arithmetic are used), so the
same code serves the plant, the controllers and their scalar-converted copies.

Conventions (MODEL.md, "Mechanism and frames"): ``rot_x``, ``rot_y``, ``rot_z`` are the active
elementary rotations; quaternions are ``(w, x, y, z)`` with ``w`` the scalar part; the paper's
XYZ Euler angles give ``R_IS = Rx(φ) Ry(θ) Rz(ψ)`` (eq. 2, eq. 21).
"""

from __future__ import annotations

import math

import numpy as np

from .scalar import value_of

__all__ = [
    "rot_x", "rot_y", "rot_z", "cross3", "skew", "rotation_from_quaternion", "rotation_rows",
    "quaternion_from_rotation",
    "euler_xyz_from_rotation", "rotation_from_euler_xyz", "wrap_to_pi", "nearest_branch",
]

TWO_PI = 2.0 * np.pi
#: numpy's array type read once (a read of numpy's module attributes costs about 4 times
#: one of ``math``'s in CPython 3.11).
_NDARRAY = np.ndarray


def _matrix(rows) -> np.ndarray:
    array = np.array(rows)
    return array if array.dtype != object else np.array(rows, dtype=object)


def rot_x(angle) -> np.ndarray:
    """Rotation about x by ``angle`` [rad]: ``[[1,0,0],[0,c,-s],[0,s,c]]``."""
    c, s = np.cos(angle), np.sin(angle)
    return _matrix([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle) -> np.ndarray:
    """Rotation about y by ``angle`` [rad]: ``[[c,0,s],[0,1,0],[-s,0,c]]``."""
    c, s = np.cos(angle), np.sin(angle)
    return _matrix([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle) -> np.ndarray:
    """Rotation about z by ``angle`` [rad]: ``[[c,-s,0],[s,c,0],[0,0,1]]``."""
    c, s = np.cos(angle), np.sin(angle)
    return _matrix([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cross3(a, b) -> np.ndarray:
    """``a × b`` for 3-vectors (faster than ``np.cross`` on small arrays; AutoDiffXd-safe)."""
    a0, a1, a2 = a.tolist() if isinstance(a, np.ndarray) else a  # Python scalars: fast
    b0, b1, b2 = b.tolist() if isinstance(b, np.ndarray) else b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew(v) -> np.ndarray:
    """The matrix ``[v]×`` with ``[v]× w = v × w``."""
    return _matrix([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_from_quaternion(q) -> np.ndarray:
    """Rotation matrix of the quaternion ``q = (w, x, y, z)``; ``q`` need not be unit length.

    The quaternion is normalised here, so a slightly drifted integrator state still gives an
    exact rotation.
    """
    return _matrix(rotation_rows(q))


def rotation_rows(q) -> tuple[tuple, tuple, tuple]:
    """The rows of :func:`rotation_from_quaternion` as tuples of Python scalars (no array)."""
    w, x, y, z = q.tolist() if isinstance(q, _NDARRAY) else q  # Python scalars: fast
    # Each product once (each is used twice below; the same operations in the same order,
    # so the same values bit for bit).
    xx, yy, zz = x * x, y * y, z * z
    n2 = w * w + xx + yy + zz
    if not (n2 if type(n2) is float else value_of(n2)) > 0.0:
        raise ValueError(f"quaternion {(value_of(w), value_of(x), value_of(y), value_of(z))} "
                         "has no rotation; allowed: a non-zero, finite quaternion")
    s = 2.0 / n2
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return ((1.0 - s * (yy + zz), s * (xy - wz), s * (xz + wy)),
            (s * (xy + wz), 1.0 - s * (xx + zz), s * (yz - wx)),
            (s * (xz - wy), s * (yz + wx), 1.0 - s * (xx + yy)))


def quaternion_from_rotation(R) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix (float only)."""
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q


def rotation_from_euler_xyz(phi, theta, psi) -> np.ndarray:
    """``R_IS = Rx(φ) Ry(θ) Rz(ψ)`` (eq. 21)."""
    return rot_x(phi) @ rot_y(theta) @ rot_z(psi)


def euler_xyz_from_rotation(R) -> np.ndarray:
    """XYZ Euler angles ``(φ, θ, ψ)`` with ``R = Rx(φ) Ry(θ) Rz(ψ)``, ``θ ∈ [-π/2, π/2]``.

    ``φ, ψ ∈ (-π, π]``. At ``cos θ = 0`` (gimbal lock of the paper's coordinates) only
    ``φ ± ψ`` is defined; the result is still finite.
    """
    sin_theta = R[0, 2]
    cos_theta = np.sqrt(R[0, 0] * R[0, 0] + R[0, 1] * R[0, 1])
    return np.array([np.arctan2(-R[1, 2], R[2, 2]), np.arctan2(sin_theta, cos_theta),
                     np.arctan2(-R[0, 1], R[0, 0])])


def wrap_to_pi(angle):
    """``angle`` wrapped to ``[-π, π)`` [rad] (float or AutoDiffXd; derivative 1)."""
    if type(angle) is float and -_FLOOR_EXACT < angle < _FLOOR_EXACT:
        # A finite float: math.floor, a builtin call instead of value_of and numpy's ufunc
        # (the same whole number of turns, so the same result bit for bit, as a float).
        return angle - TWO_PI * math.floor((angle + math.pi) / TWO_PI)
    turns = np.floor((value_of(angle) + np.pi) / TWO_PI)
    return angle - TWO_PI * turns


#: Angles [rad] below this magnitude take wrap_to_pi's float path (NaN and ±inf do not:
#: math.floor raises on them where np.floor returns them).
_FLOOR_EXACT = 1e300


def nearest_branch(angle, reference):
    """``angle + 2πk`` with the integer ``k`` that brings it nearest to ``reference`` [rad].

    Used to unwrap extracted actuator angles onto the branch of a continuous-rotation joint
    (MODEL.md, Controller stage 1): the result differs from ``reference`` by at most π.
    """
    turns = math.floor((value_of(angle) - value_of(reference) + math.pi) / TWO_PI)
    return angle - TWO_PI * turns
