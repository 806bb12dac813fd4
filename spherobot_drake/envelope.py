"""What can this robot do? Its envelope, without simulating (pure numpy).

Everything follows from the parameters, the motors' torque limits and the 1-D relation between
tilt and acceleration (eq. 13–16, MODEL.md)::

    a(β) = r m_P g d sin β / (J + M r² − m_P r d cos β),

``J`` the inertia of what rolls with the shell about the rolling axis (``tilt.rolling_inertia``:
the shell alone along the shell's y, shell plus spar along its x). ``a(β)`` rises up to
``β*_axis = acos(m_P r d / (J + M r²))`` and falls beyond it.

* **Holding torque** at tilt β: ``m_P g d sin β`` [N·m], the static moment of the pendulum's
  weight about the sphere centre. In steady acceleration the motor needs
  ``m_P d (g sin β − a cos β)``, which is less; the static figure is what the motor needs to
  tilt the pendulum from rest, and it is compared with the weaker motor (the tilt can point
  anywhere, so either motor may carry it all).
* **Usable tilt**: the largest β whose holding torque is at most ``holding_fraction`` of the
  weaker motor's limit (the rest moves the pendulum: stage 2 needs ``S ωn₂² Δα`` for a step
  Δα, MODEL.md "Gains"), no larger than ``β*`` of the weaker axis or the controller's
  ``max_tilt``.
* **Largest steady acceleration** along each shell axis: ``a(β_usable)`` with that axis's J.
* **Fastest speed on a circle** of radius R: ``sqrt(R a_min)`` (the centripetal acceleration
  may point along either shell axis, so the weaker one counts), and no more than
  ``r · ω_max`` when a motor speed is rated (rolling about the spar axis the spar motor turns
  at ``v / r``).
* **Steepest slope** held at rest (:func:`steepest_slope`): on a slope ``s`` the sphere's
  centre is ``r sin s`` (horizontally) downhill of the contact point, so the weights balance
  about it when the pendulum's mass is ``m_P d sin β_w = M r sin s`` uphill of the centre,
  ``β_w`` its tilt from the vertical. The controller measures its tilt ``β`` from the ground's
  normal (it works in the ground frame), which is itself ``s`` from the vertical, so
  ``β_w = β + s`` and its tilt limit allows ``tan s = m_P d sin β / (M r − m_P d cos β)``;
  the weaker motor holds ``m_P g d sin β_w`` [N·m] at most its full limit τ (at rest holding
  is all it does), which allows ``sin s = min(τ, m_P g d) / (g M r)``. The smaller counts.
* **Distance to the keyhole** driving along the shell's x axis: ``r π / 2`` (MODEL.md,
  "Gimbal lock of the mechanism").

A scenario's demand and the verdict against this envelope are in ``feasibility.py``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from .control.tilt import rolling_inertia
from .params import RobotParams

__all__ = ["Envelope", "FeasibilityConfig", "robot_envelope", "holding_torque",
           "axis_acceleration", "steepest_slope", "axis_peak_tilt",
           "tilt_for_axis_acceleration", "SHELL_AXES", "envelope_lines"]

SHELL_AXES = ("x", "y")


@dataclasses.dataclass(frozen=True)
class FeasibilityConfig:
    """Settings of the check.

    Fields:
        holding_fraction: share of the weaker motor's torque limit that holding the pendulum
            may take, in (0, 1]; the rest is left for moving it (default 0.5).
        tracking_margin: extra acceleration, as a fraction of the peak reference acceleration,
            kept for the feedback that corrects tracking errors, >= 0 (default 0.5).
    """

    holding_fraction: float = 0.5
    tracking_margin: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.holding_fraction) and 0.0 < self.holding_fraction <= 1.0):
            raise ValueError(f"FeasibilityConfig.holding_fraction = {self.holding_fraction!r} "
                             "is invalid; allowed: 0 < holding_fraction <= 1")
        if not (math.isfinite(self.tracking_margin) and self.tracking_margin >= 0.0):
            raise ValueError(f"FeasibilityConfig.tracking_margin = {self.tracking_margin!r} "
                             "is invalid; allowed: a finite number >= 0")


def holding_torque(params: RobotParams, beta1: float) -> float:
    """``m_P g d sin β1`` [N·m]: the static torque that holds the pendulum at tilt β1 [rad]."""
    return params.pendulum_mass * params.gravity * params.pendulum_offset * math.sin(beta1)


def axis_peak_tilt(params: RobotParams, axis: str) -> float:
    """``β*_axis = acos(m_P r d / (J_axis + M r²))`` [rad]: the tilt of the largest
    acceleration along the shell's ``axis`` (``"x"`` or ``"y"``)."""
    r, m, d = params.radius, params.pendulum_mass, params.pendulum_offset
    inertia = rolling_inertia(params, axis) + params.total_mass * r * r
    return math.acos(m * r * d / inertia)


def axis_acceleration(params: RobotParams, beta1: float, axis: str) -> float:
    """``a(β1)`` [m/s²] of the exact 1-D relation (eq. 13–16) rolling along the shell's
    ``axis``."""
    r, m, d, g = params.radius, params.pendulum_mass, params.pendulum_offset, params.gravity
    inertia = rolling_inertia(params, axis) + params.total_mass * r * r
    return r * m * g * d * math.sin(beta1) / (inertia - m * r * d * math.cos(beta1))


def tilt_for_axis_acceleration(params: RobotParams, accel: float, axis: str) -> float:
    """The smallest tilt β1 [rad] with ``a(β1) = accel`` along ``axis``; ``nan`` if no tilt
    gives it (``accel > a(β*_axis)``). Closed form, see ``tilt.tilt_for_acceleration``."""
    if accel <= 0.0:
        return 0.0
    r, m, d, g = params.radius, params.pendulum_mass, params.pendulum_offset, params.gravity
    inertia = rolling_inertia(params, axis) + params.total_mass * r * r
    argument = accel * inertia / (r * m * d * math.hypot(g, accel))
    if argument > 1.0:
        return math.nan
    return math.asin(argument) - math.atan2(accel, g)


def steepest_slope(params: RobotParams, controller_tilt: float,
                   torque_limit: float | None = None) -> float:
    """The steepest slope [rad] the robot holds at rest (and climbs slowly).

    The moments of the weights about the contact point balance on a slope ``s`` when the
    pendulum's tilt from the vertical is ``β_w`` with ``m_P d sin β_w = M r sin s`` (the
    sphere's centre ``r sin s`` downhill of the contact point, the pendulum's mass ``d sin β_w``
    uphill of the centre; shell and spar centred at it). Two limits:

    * ``controller_tilt`` [rad], the largest tilt the controller commands, measured from the
      ground's normal (``β_w = β + s``): ``tan s = m_P d sin β / (M r − m_P d cos β)``;
    * ``torque_limit`` [N·m] (default: the weaker motor's), which must hold the pendulum's
      weight at ``β_w`` from the vertical: ``m_P g d sin β_w <= τ``, i.e.
      ``sin s <= min(τ, m_P g d) / (g M r)`` (no holding margin: at rest, holding is all the
      motor does).

    Returns the smaller of the two.
    """
    limit = min(params.torque_limits) if torque_limit is None else torque_limit
    moment = params.pendulum_mass * params.pendulum_offset
    lever = params.total_mass * params.radius
    by_controller = math.atan2(moment * math.sin(controller_tilt),
                               lever - moment * math.cos(controller_tilt))
    by_torque = math.asin(min(1.0, min(limit, moment * params.gravity)
                              / (params.gravity * lever)))
    return min(by_controller, by_torque)


@dataclasses.dataclass(frozen=True)
class Envelope:
    """What the robot can do (SI units), from :func:`robot_envelope`.

    Fields:
        torque_limit: the weaker motor's torque limit [N·m].
        max_tilt: the tilt the envelope is evaluated at: ``min(controller max tilt,
            torque-limited tilt, β*)`` [rad]; ``tilt_limited_by`` says which.
        holding_torque_at_max_tilt: ``m_P g d sin`` of the controller's max tilt [N·m].
        torque_limited_tilt: largest tilt whose holding torque is ``holding_fraction`` of
            ``torque_limit`` [rad] (π/2 when the motors can hold it horizontal).
        peak_tilt: ``β*`` of the weaker axis [rad].
        max_acceleration: largest steady acceleration along the shell's x and y axes at
            ``max_tilt`` [m/s²].
        max_slope: steepest slope held at rest [rad] (:func:`steepest_slope`).
        keyhole_distance: distance to the keyhole driving along the shell's x axis [m].
        max_rolling_speed: ``r ω_max`` of the spar motor [m/s] (inf if not rated).
    """

    torque_limit: float
    controller_max_tilt: float
    max_tilt: float
    tilt_limited_by: str
    holding_torque_at_max_tilt: float
    torque_limited_tilt: float
    peak_tilt: float
    max_acceleration: dict[str, float]
    max_slope: float
    keyhole_distance: float
    max_rolling_speed: float

    @property
    def weakest_acceleration(self) -> float:
        """``min`` of :attr:`max_acceleration` over the two axes [m/s²]."""
        return min(self.max_acceleration.values())

    def circle_speed(self, radius: float) -> float:
        """Fastest speed [m/s] on a circle of ``radius`` [m]: ``min(sqrt(R a_min), r ω_max)``."""
        return min(math.sqrt(radius * self.weakest_acceleration), self.max_rolling_speed)


def robot_envelope(params: RobotParams, max_tilt: float = 0.5 * math.pi,
                   config: FeasibilityConfig | None = None) -> Envelope:
    """The robot's :class:`Envelope` for a controller whose tilt limit is ``max_tilt`` [rad]."""
    config = config or FeasibilityConfig()
    limit = min(params.torque_limits)
    weight_moment = params.pendulum_mass * params.gravity * params.pendulum_offset
    ratio = config.holding_fraction * limit / weight_moment
    torque_tilt = math.asin(ratio) if ratio < 1.0 else 0.5 * math.pi
    peak = min(axis_peak_tilt(params, axis) for axis in SHELL_AXES)
    # On a tie the physical cause is named (a controller tilt set from the torque, as
    # ControllerConfig.for_robot does, is limited by the torque).
    candidates = {"torque limit": torque_tilt, "peak of the 1-D relation": peak,
                  "controller max tilt": max_tilt}
    priority = {name: i for i, name in enumerate(candidates)}
    limited_by = min(candidates, key=lambda name: (round(candidates[name], 12),
                                                   priority[name]))
    tilt = candidates[limited_by]
    acceleration = {axis: axis_acceleration(params, tilt, axis) for axis in SHELL_AXES}
    speed_limit = params.max_speeds[0]
    return Envelope(
        torque_limit=limit, controller_max_tilt=max_tilt, max_tilt=tilt,
        tilt_limited_by=limited_by,
        holding_torque_at_max_tilt=holding_torque(params, min(max_tilt, 0.5 * math.pi)),
        torque_limited_tilt=torque_tilt, peak_tilt=peak, max_acceleration=acceleration,
        max_slope=steepest_slope(params, min(max_tilt, peak), limit),
        keyhole_distance=params.radius * 0.5 * math.pi,
        max_rolling_speed=params.radius * speed_limit if speed_limit > 0 else math.inf)


def envelope_lines(envelope: Envelope, circle_radii: Sequence[float] = (0.5, 2.0)) -> list[str]:
    """Human-readable lines of an envelope (for ``spherobot check``)."""
    a = envelope.max_acceleration
    lines = [
        f"motor torque limit (weaker joint): {envelope.torque_limit:.3g} N*m",
        f"holding torque at the controller's max tilt {envelope.controller_max_tilt:.3g} rad: "
        f"{envelope.holding_torque_at_max_tilt:.3g} N*m",
        f"usable tilt: {envelope.max_tilt:.3g} rad (limited by the {envelope.tilt_limited_by};"
        f" torque allows {envelope.torque_limited_tilt:.3g} rad, 1-D peak at "
        f"{envelope.peak_tilt:.3g} rad)",
        f"largest steady acceleration: {a['x']:.3g} m/s^2 along shell x, {a['y']:.3g} m/s^2 "
        "along shell y",
    ]
    for radius in circle_radii:
        lines.append(f"fastest speed on a circle of radius {radius:g} m: "
                     f"{envelope.circle_speed(radius):.3g} m/s")
    lines += [f"steepest slope held at rest: {math.degrees(envelope.max_slope):.3g} deg",
              f"distance to the keyhole driving along shell x: "
              f"{envelope.keyhole_distance:.3g} m"]
    if math.isfinite(envelope.max_rolling_speed):
        lines.append(f"rolling speed limit of the spar motor: "
                     f"{envelope.max_rolling_speed:.3g} m/s")
    return lines
