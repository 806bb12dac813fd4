"""Tilt of the pendulum versus acceleration of the robot (eq. 13–18), pure numpy.

The 1-D relation (MODEL.md, "1-D relation between tilt and acceleration"): rolling straight
with the pendulum held at a fixed angle ``β1`` from the vertical,

    a = r m_P g d sin β1 / (J + M r² − m_P r d cos β1),

``M`` the total mass, ``J`` the moment of inertia about the rolling axis of what rolls with
the shell. The robot accelerates toward the side the pendulum's mass is moved to.

Every function accepts floats and Drake ``AutoDiffXd`` scalars (elementary functions from
``scalar.scalar_math`` or numpy, and arithmetic; branches test values).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..params import RobotParams
from ..rotations import wrap_to_pi
from ..scalar import scalar_math, value_of
from ..validation import require_finite

__all__ = ["tilt_acceleration", "tilt_for_acceleration", "TiltSolution", "tilt_direction",
           "tilt_vector_for_acceleration", "tilt_vector", "tilt_from_vector",
           "rolling_inertia", "peak_acceleration_tilt", "tilt_slope", "planar_magnitude",
           "TiltConstants", "tilt_constants", "tilt_vector_pair"]

_AXES = ("x", "y")
#: numpy's names for the per-evaluation functions, read once (a read of numpy's module
#: attributes costs about 4 times one of ``math``'s in CPython 3.11).
_NDARRAY, _array = np.ndarray, np.array


def rolling_inertia(params: RobotParams, axis: str = "y") -> float:
    """``J`` [kg·m²] of what rolls with the shell when the robot rolls along the shell's ``axis``.

    ``axis="y"``: rolling about the spar axis (shell x), the spar stays with the pendulum, so
    ``J = shell_inertia[0]``. ``axis="x"``: rolling about the shell's y axis, the spar turns
    with the shell, so ``J = shell_inertia[1] + spar_inertia[1]``.
    """
    if axis == "y":
        return params.shell_inertia[0]
    if axis == "x":
        return params.shell_inertia[1] + params.spar_inertia[1]
    raise ValueError(f"axis = {axis!r} is invalid; allowed: one of {_AXES}")


def tilt_acceleration(params: RobotParams, beta1: Any, axis: str = "y") -> Any:
    """Acceleration ``a`` [m/s²] of the robot for a pendulum tilt ``beta1`` [rad] (eq. 13–16).

    ``a = r m_P g d sin β1 / (J + M r² − m_P r d cos β1)`` with ``J = rolling_inertia(axis)``;
    ``a`` points toward the side the pendulum's mass is lifted to.
    """
    J = rolling_inertia(params, axis)
    r, m, d, g = params.radius, params.pendulum_mass, params.pendulum_offset, params.gravity
    inertia = J + params.total_mass * r * r
    return r * m * g * d * np.sin(beta1) / (inertia - m * r * d * np.cos(beta1))


def tilt_slope(params: RobotParams, axis: str = "y") -> float:
    """Small-tilt slope ``k = da/dβ1`` at 0 [m/s² per rad]: ``a ≈ k β1`` (the paper's eq. 17)."""
    J = rolling_inertia(params, axis)
    r, m, d, g = params.radius, params.pendulum_mass, params.pendulum_offset, params.gravity
    return r * m * g * d / (J + params.total_mass * r * r - m * r * d)


def peak_acceleration_tilt(params: RobotParams) -> float:
    """Tilt ``β* = acos(m_P r d / (J + M r²))`` [rad] of the largest reachable acceleration.

    ``J = shell_inertia[0]``. ``a(β1)`` rises on ``[0, β*]`` and falls beyond it.
    """
    r, m, d = params.radius, params.pendulum_mass, params.pendulum_offset
    return float(np.arccos(m * r * d / (params.shell_inertia[0] + params.total_mass * r * r)))


class TiltSolution(NamedTuple):
    """Result of :func:`tilt_for_acceleration`."""

    beta1: Any        #: tilt [rad], in ``[0, max_tilt]``
    saturated: bool   #: True when the demand needed more than the allowed tilt


class TiltConstants(NamedTuple):
    """The robot's numbers in :func:`tilt_for_acceleration` (:func:`tilt_constants`)."""

    inertia: float          #: ``J + M r²`` [kg·m²], ``J = shell_inertia[0]``
    lever: float            #: ``r m_P d`` [kg·m²]
    gravity: float          #: ``g`` [m/s²]
    gravity_squared: float  #: ``g²`` [m²/s⁴]


def tilt_constants(params: RobotParams) -> TiltConstants:
    """:class:`TiltConstants` of ``params``: a controller computes them once, not at every
    evaluation of eq. 17's inverse (the same products, so the same result bit for bit)."""
    r, m, d, g = params.radius, params.pendulum_mass, params.pendulum_offset, params.gravity
    return TiltConstants(params.shell_inertia[0] + params.total_mass * r * r, r * m * d, g,
                         g * g)


def tilt_for_acceleration(params: RobotParams, accel: Any, max_tilt: float,
                          constants: TiltConstants | None = None) -> TiltSolution:
    """Tilt ``β1`` [rad] that gives the acceleration magnitude ``accel`` [m/s²] (eq. 17, exact).

    Exact inverse of :func:`tilt_acceleration` with ``axis="y"``, i.e. with
    ``J = shell_inertia[0]`` (rolling along the shell's y, about the spar axis); for other
    directions it is an approximation (the paper uses one relation for all directions).
    From ``r m_P d (g sin β + a cos β) = a (J + M r²)``::

        β1 = asin(a (J + M r²) / (r m_P d sqrt(g² + a²))) − atan2(a, g),

    the smaller root (``a(β)`` rises up to ``β* = peak_acceleration_tilt``). The result is
    clipped to ``[0, max_tilt]``; ``accel <= 0`` gives 0. A demand beyond what any tilt can
    give (asin argument > 1) returns ``min(max_tilt, β*)``, saturated.

    Args:
        accel: desired acceleration magnitude [m/s²] (float or AutoDiffXd).
        max_tilt: largest allowed tilt [rad], > 0.
        constants: :func:`tilt_constants` of ``params`` (computed here if None).

    Returns:
        ``TiltSolution(beta1, saturated)``.
    """
    return TiltSolution(*_tilt_pair(params, constants or tilt_constants(params), accel,
                                    max_tilt))


def _tilt_pair(params: RobotParams, constants: TiltConstants, accel: Any,
               max_tilt: float) -> tuple:
    """:func:`tilt_for_acceleration` as a plain pair ``(β1, saturated)`` (a NamedTuple costs
    a Python call to build)."""
    inertia, lever, g, g_squared = constants
    a_value = accel if type(accel) is float else value_of(accel)
    if not math.isfinite(a_value):
        require_finite("accel", a_value)
    if a_value <= 0.0:
        return 0.0 * accel, False
    ops = math if type(accel) is float else scalar_math(accel)
    argument = accel * inertia / (lever * ops.sqrt(g_squared + accel * accel))
    if (argument if type(argument) is float else value_of(argument)) >= 1.0:
        return 0.0 * accel + min(max_tilt, peak_acceleration_tilt(params)), True
    beta1 = ops.asin(argument) - ops.atan2(accel, g)
    if (beta1 if type(beta1) is float else value_of(beta1)) > max_tilt:
        return 0.0 * accel + max_tilt, True
    return beta1, False


def tilt_vector_for_acceleration(params: RobotParams, accel: Any, max_tilt: float,
                                 constants: TiltConstants | None = None) -> TiltSolution:
    """The tilt as a horizontal vector ``t = β1 â`` [rad], ``â = a_d / |a_d|`` (frame I).

    ``accel`` is the desired acceleration ``(u_d, v_d)`` [m/s²]; ``β1`` is
    :func:`tilt_for_acceleration` of ``|a_d|``. ``t`` points where the pendulum's mass is moved
    to (the robot accelerates that way). Unlike the polar pair ``(β1, β2)``, ``t`` is a smooth
    function of ``a_d`` through zero (``t ≈ a_d / k`` there, ``k = tilt_slope``), so Drake's
    AutoDiff ``Linearize`` sees the outer loop at rest. Returned in ``TiltSolution.beta1``.
    ``constants``: :func:`tilt_constants` of ``params`` (computed here if None).
    """
    return TiltSolution(*tilt_vector_pair(params, accel, max_tilt,
                                          constants or tilt_constants(params)))


def tilt_vector_pair(params: RobotParams, accel: Any, max_tilt: float,
                     constants: TiltConstants) -> tuple:
    """:func:`tilt_vector_for_acceleration` as a plain pair ``(t, saturated)``, for a
    controller's hot path (no NamedTuple to build); ``accel`` an array or a pair of
    scalars."""
    # On Python scalars (numpy's per-call cost dominates on a 2-vector); same operations.
    a_x, a_y = accel.tolist() if type(accel) is _NDARRAY else accel
    magnitude = planar_magnitude(a_x, a_y)
    if (magnitude if type(magnitude) is float else value_of(magnitude)) < 1e-12:
        slope = tilt_slope(params)
        return np.array([a_x / slope, a_y / slope]), False
    beta1, saturated = _tilt_pair(params, constants, magnitude, max_tilt)
    scale = beta1 / magnitude
    return _array([a_x * scale, a_y * scale]), saturated


def tilt_vector(beta1: Any, beta2: Any) -> np.ndarray:
    """``t = β1 (−sin β2, cos β2)`` [rad]: the polar tilt (eq. 20) as a horizontal vector."""
    return np.array([-beta1 * np.sin(beta2), beta1 * np.cos(beta2)])


def tilt_from_vector(vector: Any) -> np.ndarray:
    """``(β1, β2)`` [rad] of a tilt vector (inverse of :func:`tilt_vector`)."""
    t_x, t_y = vector.tolist() if type(vector) is _NDARRAY else (vector[0], vector[1])
    return _array([planar_magnitude(t_x, t_y), tilt_direction(t_x, t_y)])


def tilt_direction(u_d: Any, v_d: Any) -> Any:
    """Tilt direction ``β2`` [rad] for a desired acceleration ``(u_d, v_d)`` [m/s²], frame I.

    **Convention (differs from the printed eq. 18 by −π/2).** With ``R_IP,d = Rz(β2) Rx(β1)``
    (eq. 20) the pendulum's mass, at ``−d R_IP,d e_z``, lies horizontally along
    ``(−sin β2, cos β2)``. The robot accelerates toward the mass, so for it to accelerate along
    ``(u_d, v_d)``::

        β2 = atan2(v_d, u_d) − π/2          (wrapped to [−π, π))

    The printed ``β2 = atan2(v_d, u_d)`` would send the robot 90° off the command
    (MODEL.md, Controller stage 1). For ``(u_d, v_d) = (0, 0)`` (no tilt, β2 irrelevant) the
    result is ``−π/2`` with zero derivatives.
    """
    if type(u_d) is float and type(v_d) is float:  # floats: no value_of or scalar_math call
        at_origin, ops = u_d == 0.0 and v_d == 0.0, math
    else:
        at_origin, ops = value_of(u_d) == 0.0 and value_of(v_d) == 0.0, scalar_math(u_d)
    if at_origin:
        return 0.0 * u_d - 0.5 * math.pi
    return wrap_to_pi(ops.atan2(v_d, u_d) - 0.5 * math.pi)


def planar_magnitude(u: Any, v: Any) -> Any:
    """``sqrt(u² + v²)``, with value 0 and zero derivatives at the origin (AutoDiff-safe)."""
    if type(u) is float and type(v) is float:  # the float path: no calls
        return 0.0 * u if u == 0.0 and v == 0.0 else math.sqrt(u * u + v * v)
    if value_of(u) == 0.0 and value_of(v) == 0.0:
        return 0.0 * u
    return scalar_math(u).sqrt(u * u + v * v)
