"""The controller's target metrics, measured on a :class:`SimulationResult` (pure functions).

* Direction control (Fig. 4): each velocity component within 5 % of the 0.15 m/s command by
  t = 5 s, and within 1 mm/s of it from t = 10 s on.
* Circle tracking (Figs. 5–7): position error RMS <= 2 cm and max <= 5 cm over the 2nd and
  3rd periods (t in [20, 60] s for the 0.05 Hz circle), and max |α_P| < π/2 − 0.1 rad over
  the whole run (away from the mechanism's gimbal lock).

A window that the run does not reach gives NaN values and a failed check.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .dynamics import StateIndex
from .rotations import rotation_from_quaternion
from .simulation import SimulationResult

__all__ = ["DirectionMetrics", "CircleMetrics", "direction_metrics", "circle_metrics",
           "summary_markdown", "ALPHA_P_LIMIT", "tumbled"]

#: Largest allowed |α_P| [rad] (π/2 − 0.1: margin to the gimbal lock at α_P = ±π/2).
ALPHA_P_LIMIT = 0.5 * math.pi - 0.1


@dataclasses.dataclass(frozen=True)
class DirectionMetrics:
    """Direction-control metrics (SI units).

    Fields:
        commanded: commanded velocity (vx, vy) [m/s].
        check_time: time of the 5 % check [s]; velocity_at_check: (vx, vy) there [m/s].
        relative_error_at_check: |v − v_cmd| / |v_cmd| per component [-].
        tolerance: allowed relative error at ``check_time`` [-] (0.05).
        steady_from: start of the steady-state window [s];
        steady_max_error: max |v − v_cmd| over both components from then on [m/s].
        steady_tolerance: its target [m/s] (0.001).
    """

    commanded: tuple[float, float]
    check_time: float
    velocity_at_check: tuple[float, float]
    relative_error_at_check: tuple[float, float]
    tolerance: float
    steady_from: float
    steady_max_error: float
    steady_tolerance: float

    @property
    def settled_in_time(self) -> bool:
        """Both components within ``tolerance`` at ``check_time``."""
        return all(e <= self.tolerance for e in self.relative_error_at_check)

    @property
    def steady(self) -> bool:
        """Max steady-state error within ``steady_tolerance``."""
        return self.steady_max_error <= self.steady_tolerance

    @property
    def passed(self) -> bool:
        """Both direction targets met."""
        return self.settled_in_time and self.steady


@dataclasses.dataclass(frozen=True)
class CircleMetrics:
    """Circle-tracking metrics (SI units).

    Fields:
        window: (start, end) of the evaluation window [s].
        rms_error, max_error: RMS and max of |p − p_ref| over the window [m].
        rms_tolerance, max_tolerance: their targets [m] (0.02, 0.05).
        max_abs_alpha_p: max |α_P| over the whole run [rad]; alpha_p_limit: its bound [rad].
    """

    window: tuple[float, float]
    rms_error: float
    max_error: float
    rms_tolerance: float
    max_tolerance: float
    max_abs_alpha_p: float
    alpha_p_limit: float

    @property
    def tracking(self) -> bool:
        """RMS and max error within their targets."""
        return self.rms_error <= self.rms_tolerance and self.max_error <= self.max_tolerance

    @property
    def alpha_p_ok(self) -> bool:
        """max |α_P| below the limit."""
        return self.max_abs_alpha_p < self.alpha_p_limit

    @property
    def passed(self) -> bool:
        """All circle targets met."""
        return self.tracking and self.alpha_p_ok


def direction_metrics(result: SimulationResult, commanded: tuple[float, float] = (0.15, 0.15),
                      *, check_time: float = 5.0, tolerance: float = 0.05,
                      steady_from: float = 10.0,
                      steady_tolerance: float = 1e-3) -> DirectionMetrics:
    """Measure the direction targets on ``result`` (velocity interpolated at ``check_time``).

    Args:
        result: a run of the ``"direction"`` scenario (or any velocity command).
        commanded: the command (vx, vy) [m/s], each non-zero.
        check_time [s], tolerance [-]: the "within 5 % by 5 s" check.
        steady_from [s], steady_tolerance [m/s]: the "within 1 mm/s from 10 s" check.
    """
    t, velocity = result.t, result.velocity
    command = np.asarray(commanded, dtype=float)
    if t.size and t[0] <= check_time <= t[-1]:
        at_check = np.array([np.interp(check_time, t, velocity[:, i]) for i in range(2)])
    else:
        at_check = np.full(2, np.nan)
    relative = np.abs(at_check - command) / np.abs(command)
    window = t >= steady_from
    steady = (float(np.max(np.abs(velocity[window] - command))) if np.any(window)
              else math.nan)
    return DirectionMetrics(commanded=tuple(map(float, command)), check_time=check_time,
                            velocity_at_check=tuple(map(float, at_check)),
                            relative_error_at_check=tuple(map(float, relative)),
                            tolerance=tolerance, steady_from=steady_from,
                            steady_max_error=steady, steady_tolerance=steady_tolerance)


def circle_metrics(result: SimulationResult, *, window: tuple[float, float] = (20.0, 60.0),
                   rms_tolerance: float = 0.02, max_tolerance: float = 0.05,
                   alpha_p_limit: float = ALPHA_P_LIMIT) -> CircleMetrics:
    """Measure the circle targets on ``result``.

    Args:
        result: a run of the ``"circle"`` scenario (or any position reference).
        window: (start, end) [s] of the error statistics, both ends included (default: the
            2nd and 3rd periods of the 0.05 Hz circle). The samples are the logged ones
            (uniform in time), so the RMS is over samples.
        rms_tolerance, max_tolerance [m]; alpha_p_limit [rad]: the targets.
    """
    t = result.t
    inside = (t >= window[0]) & (t <= window[1])
    error = np.linalg.norm(result.position[inside] - result.p_ref[inside], axis=1)
    rms = float(np.sqrt(np.mean(error ** 2))) if error.size else math.nan
    largest = float(np.max(error)) if error.size else math.nan
    alpha_p = np.abs(result.alpha[:, 1])
    return CircleMetrics(window=(float(window[0]), float(window[1])), rms_error=rms,
                         max_error=largest, rms_tolerance=rms_tolerance,
                         max_tolerance=max_tolerance,
                         max_abs_alpha_p=float(np.max(alpha_p)) if alpha_p.size else math.nan,
                         alpha_p_limit=alpha_p_limit)


def summary_markdown(direction: DirectionMetrics | None, circle: CircleMetrics | None) -> str:
    """A markdown table of the measured metrics against their targets."""
    rows = ["| scenario | metric | measured | target | met |", "|---|---|---|---|---|"]

    def row(scenario: str, metric: str, measured: str, target: str, ok: bool) -> None:
        rows.append(f"| {scenario} | {metric} | {measured} | {target} | "
                    f"{'yes' if ok else '**no**'} |")

    if direction is not None:
        d = direction
        for i, axis in enumerate("xy"):
            row("direction", f"v{axis} at t = {d.check_time:g} s",
                f"{d.velocity_at_check[i]:.4f} m/s ({100 * d.relative_error_at_check[i]:.2f} %"
                " off)", f"within {100 * d.tolerance:g} % of {d.commanded[i]:g} m/s",
                d.relative_error_at_check[i] <= d.tolerance)
        row("direction", f"max \\|v − v_cmd\\| for t ≥ {d.steady_from:g} s",
            f"{1e3 * d.steady_max_error:.3f} mm/s", f"≤ {1e3 * d.steady_tolerance:g} mm/s",
            d.steady)
    if circle is not None:
        c = circle
        span = f"t in [{c.window[0]:g}, {c.window[1]:g}] s"
        row("circle", f"position error RMS, {span}", f"{100 * c.rms_error:.2f} cm",
            f"≤ {100 * c.rms_tolerance:g} cm", c.rms_error <= c.rms_tolerance)
        row("circle", f"position error max, {span}", f"{100 * c.max_error:.2f} cm",
            f"≤ {100 * c.max_tolerance:g} cm", c.max_error <= c.max_tolerance)
        row("circle", "max \\|α_P\\|", f"{c.max_abs_alpha_p:.3f} rad",
            f"< π/2 − 0.1 = {c.alpha_p_limit:.3f} rad", c.alpha_p_ok)
    return "\n".join(rows) + "\n"


def tumbled(result: SimulationResult) -> bool:
    """Whether the robot tumbled: the run stopped early, or at some logged sample the
    pendulum's axis pointed above the horizontal (its centre of mass above the sphere centre
    O, ``(R_IP e_z)_z < 0``; the pendulum hangs along ``−z_P``, eq. 2)."""
    if not result.completed:
        return True
    for row in result.state:
        R_IS = rotation_from_quaternion(row[StateIndex.QUATERNION])
        alpha_D, alpha_P = row[StateIndex.ALPHA]
        # (R_IS Rx(αD) Ry(αP) e_z)_z = R_IS[2] · (sin αP, −sin αD cos αP, cos αD cos αP)
        axis = np.array([math.sin(alpha_P), -math.sin(alpha_D) * math.cos(alpha_P),
                         math.cos(alpha_D) * math.cos(alpha_P)])
        if float(R_IS[2] @ axis) < 0.0:
            return True
    return False
