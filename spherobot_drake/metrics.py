"""The controller's target metrics, measured on a :class:`SimulationResult` (pure functions).

* Direction control (Fig. 4): each velocity component within 5 % of the 0.15 m/s command by
  t = 5 s, and within 1 mm/s of it from t = 10 s on.
* Circle tracking (Figs. 5–7): position error RMS <= 2 cm and max <= 5 cm over the 2nd and
  3rd periods (t in [20, 60] s for the 0.05 Hz circle), and max |α_P| < π/2 − 0.1 rad over
  the whole run (away from the mechanism's gimbal lock).

* Through the keyhole (issue 12): :func:`keyhole_passes` counts the passes of α_P through
  ±π/2 (one definition with the run monitor's live count); :func:`keyhole_metrics` measures
  the ``gimbal_lock`` scenario's targets (no tumble, speed within 1 cm/s of the command away
  from the passes, cross-track error <= 2 cm, peak torque demanded <= 2× the limit, time at a
  torque limit <= 1 %); :func:`tracking_metrics` the random drives' (position RMS <= 1 cm,
  max <= 5 cm, time at a torque limit <= 0.5 %).

A window that the run does not reach gives NaN values and a failed check.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .dynamics import StateIndex
from .monitor import KeyholePassCounter
from .rotations import rotation_from_quaternion
from .simulation import SimulationResult

__all__ = ["DirectionMetrics", "CircleMetrics", "direction_metrics", "circle_metrics",
           "summary_markdown", "ALPHA_P_LIMIT", "tumbled", "KeyholePasses", "keyhole_passes",
           "KeyholeMetrics", "keyhole_metrics", "TrackingMetrics", "tracking_metrics",
           "KEYHOLE_MARGIN"]

#: ``α_P`` within this of ``±π/2 (mod π)`` counts as a keyhole pass [rad] (the run monitor's
#: default ``gimbal_lock_margin``).
KEYHOLE_MARGIN = 0.05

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


# --------------------------------------------------------------------------------------
# Through the keyhole (issue 12)
# --------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class KeyholePasses:
    """Keyhole passes of a run: time [s] and distance [rad] of closest approach of each."""

    times: tuple[float, ...]
    closest: tuple[float, ...]
    margin: float

    @property
    def count(self) -> int:
        """Number of passes."""
        return len(self.times)


def keyhole_passes(result: SimulationResult, *, margin: float = KEYHOLE_MARGIN
                   ) -> KeyholePasses:
    """The passes of the logged ``α_P`` through the keyhole ``±π/2 (mod π)``.

    A pass starts when α_P comes within ``margin`` [rad] of it and ends once it is more than
    ``2 · margin`` away (``monitor.KeyholePassCounter``, the same rule the run monitor applies
    at every integrator step; the logged samples can miss a graze the monitor saw).
    """
    counter = KeyholePassCounter(margin)
    for t, alpha_P in zip(result.t.tolist(), result.alpha[:, 1].tolist()):
        counter.update(t, alpha_P)
    return KeyholePasses(tuple(counter.times), tuple(counter.closest), margin)


def _torque_use(result: SimulationResult, torque_limits) -> tuple[float, float]:
    """``(peak |τ demanded| / limit, fraction of time any torque is at its limit)``."""
    limits = np.asarray(torque_limits, dtype=float)
    demanded = result.torque_demanded if result.torque_demanded is not None else result.torque
    if len(result.t) < 2:
        return math.nan, math.nan
    peak = float(np.max(np.abs(demanded) / limits))
    at_limit = np.any(np.abs(result.torque) >= limits * (1.0 - 1e-9), axis=1)
    weights = np.diff(result.t, append=result.t[-1])
    return peak, float(weights[at_limit].sum() / (result.t[-1] - result.t[0]))


@dataclasses.dataclass(frozen=True)
class KeyholeMetrics:
    """Targets of the ``gimbal_lock`` scenario (a constant velocity command through many
    keyhole passes), SI units.

    Fields:
        completed: the run finished; tumbled: :func:`tumbled`; passes: its keyhole passes.
        speed_max_error: max |v − v_cmd| [m/s] from ``settle_time`` on, outside
            ``± exclusion`` s around each pass; speed_tolerance: its target (0.01).
        cross_track_max_error: max distance [m] from the commanded line through the start,
            over the whole run; cross_track_tolerance: its target (0.02).
        peak_torque_ratio: largest |τ demanded| / limit [-] (target <= 2).
        time_at_torque_limit: fraction of the run [-] with a torque at its limit (<= 0.01).
    """

    completed: bool
    tumbled: bool
    passes: KeyholePasses
    speed_max_error: float
    speed_tolerance: float
    cross_track_max_error: float
    cross_track_tolerance: float
    peak_torque_ratio: float
    peak_torque_ratio_limit: float
    time_at_torque_limit: float
    time_at_torque_limit_tolerance: float

    @property
    def passed(self) -> bool:
        """Every target met (finished, no tumble, speed, cross-track and torque bounds)."""
        return (self.completed and not self.tumbled and self.speed_max_error <= self.speed_tolerance
                and self.cross_track_max_error <= self.cross_track_tolerance
                and self.peak_torque_ratio <= self.peak_torque_ratio_limit
                and self.time_at_torque_limit <= self.time_at_torque_limit_tolerance)


def keyhole_metrics(result: SimulationResult, commanded: tuple[float, float] = (0.15, 0.0),
                    *, torque_limits=(5.0, 5.0), settle_time: float = 5.0,
                    exclusion: float = 1.0, margin: float = KEYHOLE_MARGIN) -> KeyholeMetrics:
    """Measure the ``gimbal_lock`` targets on ``result``.

    Args:
        commanded: the velocity command (vx, vy) [m/s], not zero.
        torque_limits: (τ_D, τ_P) limits [N·m].
        settle_time: start of the speed check [s] (the run starts from rest; 5 s is the
            direction target's settling time).
        exclusion: half-width [s] of the window around each pass left out of the speed check.
        margin: the keyhole band [rad] (:func:`keyhole_passes`).
    """
    command = np.asarray(commanded, dtype=float)
    passes = keyhole_passes(result, margin=margin)
    t = result.t
    mask = t >= settle_time
    for time in passes.times:
        mask &= np.abs(t - time) > exclusion
    speed_error = np.linalg.norm(result.velocity - command, axis=1)
    speed = float(np.max(speed_error[mask])) if np.any(mask) else math.nan
    direction = command / np.linalg.norm(command)
    offset = result.position - result.position[0]
    cross = np.abs(offset[:, 0] * direction[1] - offset[:, 1] * direction[0])
    peak, at_limit = _torque_use(result, torque_limits)
    return KeyholeMetrics(completed=result.completed, tumbled=tumbled(result), passes=passes,
                          speed_max_error=speed,
                          speed_tolerance=0.01,
                          cross_track_max_error=float(np.max(cross)) if cross.size else math.nan,
                          cross_track_tolerance=0.02, peak_torque_ratio=peak,
                          peak_torque_ratio_limit=2.0, time_at_torque_limit=at_limit,
                          time_at_torque_limit_tolerance=0.01)


@dataclasses.dataclass(frozen=True)
class TrackingMetrics:
    """Position tracking of a long drive (SI units).

    Fields:
        completed: the run finished; tumbled: :func:`tumbled`; passes: its keyhole passes.
        rms_error, max_error: RMS and max of |p − p_ref| [m] over the run; their targets
            rms_tolerance (0.01) and max_tolerance (0.05).
        peak_torque_ratio: largest |τ demanded| / limit [-].
        time_at_torque_limit: fraction [-] of the run with a torque at its limit; target
            time_at_torque_limit_tolerance (0.005).
        max_pointing_error: the angle mapper's largest pointing error [rad] (NaN if not
            logged).
    """

    completed: bool
    tumbled: bool
    passes: KeyholePasses
    rms_error: float
    max_error: float
    rms_tolerance: float
    max_tolerance: float
    peak_torque_ratio: float
    time_at_torque_limit: float
    time_at_torque_limit_tolerance: float
    max_pointing_error: float

    @property
    def passed(self) -> bool:
        """Finished, no tumble, RMS, max and time at the torque limits within targets."""
        return (self.completed and not self.tumbled and self.rms_error <= self.rms_tolerance
                and self.max_error <= self.max_tolerance
                and self.time_at_torque_limit <= self.time_at_torque_limit_tolerance)


def tracking_metrics(result: SimulationResult, *, torque_limits=(5.0, 5.0),
                     margin: float = KEYHOLE_MARGIN) -> TrackingMetrics:
    """Measure the random-drive targets on ``result`` (the whole run: a drive starts at rest
    on its reference)."""
    error = np.linalg.norm(result.position - result.p_ref, axis=1)
    peak, at_limit = _torque_use(result, torque_limits)
    pointing = result.pointing_error
    return TrackingMetrics(
        completed=result.completed, tumbled=tumbled(result),
        passes=keyhole_passes(result, margin=margin),
        rms_error=float(np.sqrt(np.mean(error ** 2))) if error.size else math.nan,
        max_error=float(np.max(error)) if error.size else math.nan, rms_tolerance=0.01,
        max_tolerance=0.05, peak_torque_ratio=peak, time_at_torque_limit=at_limit,
        time_at_torque_limit_tolerance=0.005,
        max_pointing_error=(float(np.max(pointing)) if pointing is not None and pointing.size
                            else math.nan))
