"""How a run ended: ``ok``, ``tracking lost``, ``diverged`` or ``stopped``, with the reason.

Pure numpy on the logged signals of a run (``simulation.SimulationResult``):

* ``diverged``: the integration failed (a non-finite state or torque, the orientation's norm
  drifting away) — the physics can no longer be trusted;
* ``stopped``: the monitor stopped the run for another reason (wall-clock limit, gimbal lock
  when asked to stop there);
* ``tracking lost``: the pendulum went above the horizontal (the robot tumbled), or the
  tracking error stayed above ``OutcomeConfig``'s bound for its hold time. The error is
  ``|p − p_ref|`` [m] for a trajectory or circle, ``|v − v_ref|`` [m/s] for direction
  control; set-point (waypoint) runs have no reference path, so only the tumble counts there;
* ``ok`` otherwise.

The reason names the time and the causes seen in the seconds before: the keyhole (``α_P``
within ``keyhole_margin`` of ±π/2), torque saturation (a motor at its limit), tilt saturation
(β1 at the controller's max tilt), slip (contact-point slip faster than a bound; only the
contact plant, ``simulate(plant="contact")``, can slip). A tumble is never "completed".
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .monitor import gimbal_distance
from .rotations import rotation_rows
from .validation import require_positive_fields

__all__ = ["OutcomeConfig", "Outcome", "classify_outcome", "STATUSES",
           "pendulum_elevation"]

STATUSES = ("ok", "tracking lost", "diverged", "stopped")
_DIVERGED_MARKERS = ("non-finite", "normalisation drifted", "diverged")


@dataclasses.dataclass
class OutcomeConfig:
    """When tracking counts as lost.

    Fields:
        position_error_bound: |p − p_ref| [m] above which a trajectory is lost, > 0.
        velocity_error_bound: |v − v_ref| [m/s] above which direction control is lost, > 0.
        relative_error_bound: the bound is at most this fraction of the path's size (the
            largest distance of ``p_ref`` from its mean; for direction control the largest
            ``|v_ref|``), > 0, so that a small path has a small bound.
        error_hold_time: how long [s] the error must stay above the bound, > 0: tracking is
            lost at the start of the first window of this length in which the error is above
            the bound for ``error_hold_share`` of the time (an error oscillating about the
            bound counts, a passing excursion does not).
        error_hold_share: that share, in (0, 1].
        cause_window: how far back [s] before the loss the causes are looked for, > 0.
        keyhole_margin: ``α_P`` within this of ±π/2 counts as the keyhole [rad], > 0.
        slip_speed_bound: contact-point slip faster than this counts as slip [m/s], > 0
            (only the contact plant can slip).
    """

    position_error_bound: float = 0.25
    velocity_error_bound: float = 0.25
    relative_error_bound: float = 0.5
    error_hold_time: float = 2.0
    error_hold_share: float = 0.75
    cause_window: float = 3.0
    keyhole_margin: float = 0.05
    slip_speed_bound: float = 0.02

    def validate(self) -> OutcomeConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        require_positive_fields(self)
        if self.error_hold_share > 1.0:
            raise ValueError(f"OutcomeConfig.error_hold_share = {self.error_hold_share!r} is "
                             "invalid; allowed: 0 < share <= 1")
        return self


@dataclasses.dataclass(frozen=True)
class Outcome:
    """Status of a run (one of :data:`STATUSES`), the reason, and when [s] it went wrong."""

    status: str
    reason: str
    time: float | None = None
    causes: tuple[str, ...] = ()

    @property
    def line(self) -> str:
        """``"status: ok"`` or ``"status: tracking lost (reason)"`` for the CLI."""
        return f"status: {self.status}" + (f" ({self.reason})" if self.reason else "")


def pendulum_elevation(state: np.ndarray) -> np.ndarray:
    """(N,) height of the pendulum's unit direction in the inertial frame [-]: −1 hanging
    straight down, > 0 above the horizontal. ``state`` is (N, 13) (``dynamics.StateIndex``).

    The direction is ``n(α) = (−sin αP, sin αD cos αP, −cos αD cos αP)`` in S, its height the
    third row of ``R_IS`` times it; on Python scalars row by row (``rotations.rotation_rows``:
    no array per sample; a 60 s run has 3001 samples)."""
    from .dynamics import StateIndex
    state = np.atleast_2d(state)
    quaternions = state[:, StateIndex.QUATERNION].tolist()
    alphas = state[:, StateIndex.ALPHA].tolist()
    out = np.empty(len(state))
    for i, (quaternion, (alpha_D, alpha_P)) in enumerate(zip(quaternions, alphas)):
        r0, r1, r2 = rotation_rows(quaternion)[2]
        cos_P = math.cos(alpha_P)
        out[i] = (r0 * -math.sin(alpha_P) + r1 * (math.sin(alpha_D) * cos_P)
                  + r2 * (-math.cos(alpha_D) * cos_P))
    return out


def _first_persistent(t: np.ndarray, over: np.ndarray, hold: float,
                      share: float) -> float | None:
    """First ``over`` sample of the first window of length ``hold`` [s] in which ``over``
    holds for at least ``share`` of the time (each sample counts to the next one), or None."""
    if len(t) < 2:
        return None
    weights = np.diff(t, append=t[-1])
    cumulative = np.concatenate([[0.0], np.cumsum(weights * over)])
    ends = np.searchsorted(t, t + hold, side="left")
    for start, end in enumerate(ends):
        if end >= len(t):
            return None  # the window would run past the end of the run
        if cumulative[end] - cumulative[start] >= share * hold:
            return float(t[start + int(np.argmax(over[start:end + 1]))])  # first sample over
    return None


def _causes(result, since: float, until: float, torque_limits: np.ndarray, max_tilt: float,
            config: OutcomeConfig) -> list[tuple[float, str]]:
    """``(first time, text)`` of each cause seen in ``[since, until]``, earliest first."""
    window = (result.t >= since) & (result.t <= until)
    found = []

    def first(mask: np.ndarray, text: str) -> None:
        hits = np.flatnonzero(mask & window)
        if len(hits):
            found.append((float(result.t[hits[0]]), text.format(t=result.t[hits[0]])))

    alpha_P = result.alpha[:, 1]
    first(gimbal_distance(alpha_P) < config.keyhole_margin, "keyhole (alpha_P near pi/2) at "
          "t = {t:.2f} s")
    torque = np.abs(result.torque)
    for column, name in enumerate(("tau_D", "tau_P")):
        first(torque[:, column] >= torque_limits[column] * (1 - 1e-6),
              f"torque saturation ({name} at {torque_limits[column]:g} N*m) from t = {{t:.2f}} s")
    first(result.beta[:, 0] >= max_tilt * (1 - 1e-9),
          f"tilt saturation (beta1 at {max_tilt:g} rad) from t = {{t:.2f}} s")
    slip = getattr(result, "slip_speed", None)  # the contact plant logs it; None: no slip
    if slip is not None:
        first(np.asarray(slip) > config.slip_speed_bound,
              f"slip (faster than {config.slip_speed_bound:g} m/s) from t = {{t:.2f}} s")
    return sorted(found)


def classify_outcome(result, *, completed: bool, message: str, torque_limits,
                     max_tilt: float, mode: str,
                     config: OutcomeConfig | None = None) -> Outcome:
    """The :class:`Outcome` of a run.

    Args:
        result: the run's logged signals (``t``, ``state``, ``position``, ``velocity``,
            ``p_ref``, ``v_ref``, ``alpha``, ``torque``, ``beta``).
        completed, message: whether the simulator reached the end, and the monitor's reason.
        torque_limits: (2,) the limits the torques were clipped to [N·m].
        max_tilt: the controller's tilt limit [rad].
        mode: stage 1's mode (``"trajectory"``, ``"velocity"`` or ``"setpoint"``).
    """
    config = (config or OutcomeConfig()).validate()
    limits = np.asarray(torque_limits, float)
    if not completed:
        status = "diverged" if any(m in message for m in _DIVERGED_MARKERS) else "stopped"
        end = float(result.t[-1]) if len(result.t) else 0.0
        return Outcome(status, message, end)
    if len(result.t) == 0:
        return Outcome("ok", "")
    t = result.t
    events = []
    above = pendulum_elevation(result.state) > 0.0
    if above.any():
        events.append((float(t[np.argmax(above)]), "the pendulum went above the horizontal"))
    if mode in ("trajectory", "velocity"):
        if mode == "trajectory":
            error = np.linalg.norm(result.position - result.p_ref, axis=1)
            size = np.max(np.linalg.norm(result.p_ref - result.p_ref.mean(axis=0), axis=1))
            bound, unit, what = config.position_error_bound, "m", "position error"
        else:
            error = np.linalg.norm(result.velocity - result.v_ref, axis=1)
            size = np.max(np.linalg.norm(result.v_ref, axis=1))
            bound, unit, what = config.velocity_error_bound, "m/s", "velocity error"
        if size > 0.0:
            bound = min(bound, config.relative_error_bound * float(size))
        onset = _first_persistent(t, error > bound, config.error_hold_time,
                                  config.error_hold_share)
        if onset is not None:
            events.append((onset, f"{what} above {bound:.3g} {unit} for "
                                  f"{config.error_hold_time:g} s (max {error.max():.3g} {unit})"))
    if not events:
        return Outcome("ok", "")
    time, what = min(events)
    causes = _causes(result, time - config.cause_window, time + config.error_hold_time,
                     limits, max_tilt, config)
    texts = tuple(text for _, text in causes)
    reason = f"at t = {time:.2f} s {what}" + (f"; causes: {', '.join(texts)}" if texts
                                                 else "")
    return Outcome("tracking lost", reason, time, texts)
