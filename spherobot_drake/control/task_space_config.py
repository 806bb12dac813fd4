"""Settings of controller stage 1, the task-space law (eq. 17–19): :class:`TaskSpaceConfig`.

Split from ``task_space.py`` (the block and its laws), which re-exports both names.
"""

import dataclasses
import math

from ..validation import require_positive_finite
from .gains import second_order_gains

__all__ = ["TaskSpaceConfig", "MODES"]

MODES = ("velocity", "trajectory", "setpoint")

# No `from __future__ import annotations` here: yaml_load_typed needs real (not string)
# field types.
@dataclasses.dataclass
class TaskSpaceConfig:
    """Settings of :class:`TaskSpaceController` (loadable with ``yaml_load_typed``).

    Fields:
        mode: ``"velocity"`` (direction control, PID on the velocity error), ``"trajectory"``
            (eq. 19) or ``"setpoint"`` (speed-limited PD to ``p_ref``).
        damping_ratio: ζ [-], > 0, of the designed task-space loop.
        natural_frequency: ωn [rad/s], > 0. Trajectory/setpoint: ``(Kp, Kd) = (ωn², 2ζωn)``;
            velocity: ``(Ki, Kp) = (ωn², 2ζωn)`` (loop ``s² + Kp s + Ki`` around ``v̇ ≈ a_d``).
            Keep ωn well below the actuator loop's (stage 2) natural frequency.
        max_tilt: largest pendulum tilt β1 [rad], 0 < max_tilt <= π/2. With the default
            robot, 0.5 rad gives about 1.4 m/s².
        max_speed: speed limit of setpoint mode [m/s], > 0.
        velocity_derivative_gain: Kd [-] on the velocity error's rate in velocity mode, >= 0
            (0: PI only, the default).
        velocity_setpoint_weight: b [-] in [0, 1], velocity mode: the proportional term acts on
            ``b v_ref − v`` (two-degree-of-freedom PI, Åström & Hägglund). b = 1 is PI on the
            error, whose zero at ``−Ki/Kp`` overshoots a step by 13.5 % for ζ = 1; b = 0 (the
            default) is I-P: the step response is the designed second order, no overshoot.
        gimbal_guard_gain: k [m/s²] >= 0 of the potential-field term that keeps
            ``|α_P| <= π/2 − margin`` (``gimbal_guard.py``); 0 (default) disables it.
        gimbal_guard_margin: distance [rad] kept from gimbal lock, in (0, π/2).
        gimbal_guard_width: width [rad] of the band below the limit where the term acts, > 0.
        wobble_damping: c [-] >= 0 of the opt-in term that turns the rolling axis toward the
            spar axis at fast rolling (``wobble_damping.py``; experimental); 0 (default)
            disables it.
        derivative_filter_time_constant: τ [s], > 0, of the first-order filter that estimates
            the robot's acceleration for the derivative term (used only when Kd > 0).
        anti_windup_band: δ [-] in [0, 1], velocity mode: while the error pushes into the
            tilt limit, the integral's rate fades linearly from ``e`` at ``|a_d| = a_max`` to 0
            at ``(1 + δ) a_max`` (:func:`integration_weight`), so it is continuous in the state
            and an error-controlled integrator converges on a saturated run (issue 17).
            δ = 0 is the old switch (hold as soon as saturated), kept for reproduction: it
            makes the loop slide on the limit (Filippov), the step size chatters.

    The defaults (ζ = 1, ωn = 2 rad/s) suit the paper's experiments: a step to
    (0.15, 0.15) m/s in velocity mode (I-P with Kp = 4 1/s, Ki = 4 1/s²), and the 2 m,
    0.05 Hz circle in trajectory mode (Kp = 4 1/s², Kd = 4 1/s; the reference starts at
    0.63 m/s with the robot at rest, so the tilt saturates for about half a second). A faster
    loop rejects better the ripple that the rolling mechanism feeds back at the rolling
    frequency v/r; it must stay well below the actuator loop's ωn₂ (50 rad/s).
    """

    mode: str = "trajectory"
    damping_ratio: float = 1.0
    natural_frequency: float = 2.0
    max_tilt: float = 0.5
    max_speed: float = 0.3
    velocity_derivative_gain: float = 0.0
    derivative_filter_time_constant: float = 0.05
    velocity_setpoint_weight: float = 0.0
    gimbal_guard_gain: float = 0.0
    gimbal_guard_margin: float = 0.25
    gimbal_guard_width: float = 0.5
    anti_windup_band: float = 0.05
    wobble_damping: float = 0.0

    def validate(self) -> "TaskSpaceConfig":
        """Raise ``ValueError`` naming the first invalid field; return ``self``."""
        if self.mode not in MODES:
            raise ValueError(f"TaskSpaceConfig.mode = {self.mode!r} is invalid; allowed: "
                             f"one of {MODES}")
        second_order_gains(self.damping_ratio, self.natural_frequency)
        tilt = require_positive_finite("TaskSpaceConfig.max_tilt", self.max_tilt)
        if tilt > 0.5 * math.pi:
            raise ValueError(f"TaskSpaceConfig.max_tilt = {self.max_tilt!r} is invalid; "
                             "allowed: 0 < max_tilt <= pi/2")
        require_positive_finite("TaskSpaceConfig.max_speed", self.max_speed)
        require_positive_finite("TaskSpaceConfig.velocity_derivative_gain",
                                self.velocity_derivative_gain, allow_zero=True)
        require_positive_finite("TaskSpaceConfig.derivative_filter_time_constant",
                                self.derivative_filter_time_constant)
        require_positive_finite("TaskSpaceConfig.gimbal_guard_gain", self.gimbal_guard_gain,
                                allow_zero=True)
        margin = require_positive_finite("TaskSpaceConfig.gimbal_guard_margin",
                                         self.gimbal_guard_margin)
        width = require_positive_finite("TaskSpaceConfig.gimbal_guard_width",
                                        self.gimbal_guard_width)
        if margin + width >= 0.5 * math.pi:
            raise ValueError(f"TaskSpaceConfig.gimbal_guard_margin + gimbal_guard_width = "
                             f"{margin + width!r} is invalid; allowed: < pi/2")
        require_positive_finite("TaskSpaceConfig.wobble_damping", self.wobble_damping,
                                allow_zero=True)
        weight = require_positive_finite("TaskSpaceConfig.velocity_setpoint_weight",
                                         self.velocity_setpoint_weight, allow_zero=True)
        if weight > 1.0:
            raise ValueError(f"TaskSpaceConfig.velocity_setpoint_weight = {weight!r} is "
                             "invalid; allowed: 0 <= weight <= 1")
        band = require_positive_finite("TaskSpaceConfig.anti_windup_band",
                                       self.anti_windup_band, allow_zero=True)
        if band > 1.0:
            raise ValueError(f"TaskSpaceConfig.anti_windup_band = {band!r} is invalid; "
                             "allowed: 0 <= anti_windup_band <= 1")
        return self
