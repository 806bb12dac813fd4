"""A simulation monitor: stop a run with a clear reason, and record what happened on the way.

Used by ``simulation.simulate`` as Drake's ``Simulator.set_monitor`` callback, which runs
after every integrator step. It stops the run (``EventStatus.ReachedTermination``, so the
logs up to that point are kept) on

* a non-finite plant state;
* drift of the orientation's normalisation ``| |q| − 1 |`` beyond a tolerance (the one
  constraint the plant integrates rather than builds in: the no-slip constraint holds by
  construction, see ``dynamics.py``);
* a wall-clock limit;
* optionally, the mechanism reaching gimbal lock (``α_P → ±π/2``, MODEL.md).

It also records the first approach to gimbal lock (time and ``α_P``), which is reported even
when the run goes on, and counts the keyhole passes (:class:`KeyholePassCounter`).
"""

import dataclasses
import math
import time
from collections.abc import Callable
from functools import partial

import numpy as np
from pydrake.systems.framework import EventStatus, System

from .dynamics import StateIndex
from .plant import SphericalRobotPlant
from .signals import STATE
from .validation import all_finite, non_finite_entries, require_positive_finite

__all__ = ["MonitorConfig", "RunMonitor", "gimbal_distance", "KeyholePassCounter"]

_QUATERNION = StateIndex.QUATERNION
_ALPHA_P = int(StateIndex.ALPHA_P)


@dataclasses.dataclass
class MonitorConfig:
    """When a run is stopped early, and what is recorded.

    Fields:
        max_wall_time: wall-clock limit [s]; 0 means none.
        quaternion_norm_tolerance: largest allowed ``| |q| − 1 |`` [-], > 0. The plant pulls
            the norm back to 1 at ``dynamics.QUATERNION_STABILISATION``; with the default
            integrator (accuracy 1e-2) the norm error stays below about 1e-6 on the circle and
            6e-5 through the gimbal-lock tumble, so the default 1e-3 flags a real integration
            failure, not round-off.
        gimbal_lock_margin: ``α_P`` within this of ``±π/2 (mod π)`` counts as gimbal lock
            [rad], > 0.
        stop_at_gimbal_lock: stop the run there (default: record it and go on).
    """

    max_wall_time: float = 0.0
    quaternion_norm_tolerance: float = 1e-3
    gimbal_lock_margin: float = 0.05
    stop_at_gimbal_lock: bool = False

    def validate(self) -> "MonitorConfig":
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        require_positive_finite("MonitorConfig.max_wall_time", self.max_wall_time,
                                allow_zero=True)
        require_positive_finite("MonitorConfig.quaternion_norm_tolerance",
                                self.quaternion_norm_tolerance)
        margin = require_positive_finite("MonitorConfig.gimbal_lock_margin",
                                         self.gimbal_lock_margin)
        if margin >= math.pi / 2:
            raise ValueError(f"MonitorConfig.gimbal_lock_margin = {margin!r} is invalid; "
                             "allowed: 0 < margin < pi/2")
        return self


def gimbal_distance(alpha_P: float | np.ndarray) -> float | np.ndarray:
    """Distance [rad] of ``α_P`` from the nearest gimbal-lock angle ``π/2 + nπ``."""
    if isinstance(alpha_P, float):
        folded = (alpha_P - 0.5 * math.pi) % math.pi  # same as np.mod, without the array
        return min(folded, math.pi - folded)
    folded = np.mod(np.asarray(alpha_P) - np.pi / 2, np.pi)
    return np.minimum(folded, np.pi - folded)


class KeyholePassCounter:
    """Counts keyhole passes from a stream of ``(t, α_P)`` samples.

    A pass begins when ``gimbal_distance(α_P) < margin`` and ends once the distance exceeds
    ``release = 2 · margin`` (hysteresis: a wobble near the band counts once). Each pass is
    recorded by its time [s] and distance [rad] of closest approach. Used live by
    :class:`RunMonitor` and on logs by ``metrics.keyhole_passes`` (one definition).
    """

    def __init__(self, margin: float) -> None:
        self.margin = margin
        self.release = 2.0 * margin
        self.times: list[float] = []
        self.closest: list[float] = []
        #: Whether the last sample was in a pass (a sample outside it changes nothing
        #: unless it is within ``margin``).
        self.inside = False

    def update(self, t: float, alpha_P: float) -> bool:
        """Take one sample; True if it starts a new pass."""
        return self.take(t, gimbal_distance(float(alpha_P)))

    def take(self, t: float, distance: float) -> bool:
        """:meth:`update` from the sample's ``gimbal_distance`` [rad] (computed once by a
        caller that needs it too)."""
        if self.inside:
            if distance > self.release:
                self.inside = False
            elif distance < self.closest[-1]:
                self.times[-1], self.closest[-1] = t, distance
            return False
        if distance < self.margin:
            self.inside = True
            self.times.append(t)
            self.closest.append(distance)
            return True
        return False

    @property
    def count(self) -> int:
        """Number of passes so far."""
        return len(self.times)


class RunMonitor:
    """The callable given to ``Simulator.set_monitor`` (see the module docstring).

    Attributes after a run: ``reason`` (why it stopped, or ""), ``gimbal_lock_time`` [s] and
    ``gimbal_lock_alpha_P`` [rad] of the first approach (None if none), and ``keyhole``, a
    :class:`KeyholePassCounter` of every pass through the keyhole (within
    ``gimbal_lock_margin``), sampled at each integrator step. Going through the keyhole is
    normal with the robust angle mapper; ``stop_at_gimbal_lock`` is for studies of the paper's
    mapper.

    ``recorder``: a :class:`~spherobot_drake.step_log.StepRecorder` of the run's diagram,
    armed at every step's end. What the monitor records there (progress, keyhole sample,
    gimbal lock) waits until the recorder has taken that state's sample, and a stop takes
    the sample first: as with loggers, which publish before the monitor runs, nothing of a
    step is recorded when evaluating the loop at its end state raises.
    """

    def __init__(self, plant: System, config: MonitorConfig | None = None, *,
                 duration: float = math.inf,
                 progress: Callable[[float, float], None] | None = None,
                 recorder=None) -> None:
        self.plant = plant
        self.recorder = recorder
        self.state_port = plant.GetOutputPort("state")
        # The no-slip plant's state output is its continuous state (plant.py): read from the
        # context, no port evaluation (a Python callback when nothing has evaluated the port
        # at this state yet, as with the step recorder: no publish before the monitor).
        self._state_is_continuous = isinstance(plant, SphericalRobotPlant)
        self.config = (config or MonitorConfig()).validate()
        self.duration = duration
        self.progress = progress
        self.reason = ""
        self.gimbal_lock_time: float | None = None
        self.gimbal_lock_alpha_P: float | None = None
        self.keyhole = KeyholePassCounter(self.config.gimbal_lock_margin)
        self._start = time.perf_counter()
        # Read at every step: the config's numbers as attributes, one EventStatus (Drake
        # copies the returned status).
        self._norm_tolerance = self.config.quaternion_norm_tolerance
        self._margin = self.config.gimbal_lock_margin
        self._wall_limit = self.config.max_wall_time
        self._succeeded = EventStatus.Succeeded()
        self._root_context = self._plant_context = None
        # With a recorder of the same context: the plant's state as a slice of the root's
        # whole continuous state, which arm() takes too (one read of the state a step).
        self._plant_slice = None
        self._root_state = self._state_vector = None

    def restart_clock(self) -> None:
        """Start the wall-clock limit now."""
        self._start = time.perf_counter()

    def __call__(self, root_context) -> EventStatus:
        reason, effects = self._check(root_context)
        recorder = self.recorder
        if recorder is None:
            self._record(effects)
        elif reason:
            # The sample first: if the loop cannot be evaluated at this state, that error
            # ends the run, as the loggers' publish would have before this call.
            recorder.arm()
            recorder.take_now()
            self._record(effects)
        else:
            # Recorded once the step recorder has taken this state's sample (step_log.py).
            recorder.arm(None if effects is None else partial(self._record, effects),
                         self._root_state)
        return self._stop(reason) if reason else self._succeeded

    def _check(self, root_context) -> tuple[str, tuple | None]:
        """``(why to stop or "", what to record)`` at the step's end state: the record is
        None or ``(t, record progress, keyhole distance or None, α_P if gimbal lock is
        first reached)`` for :meth:`_record`."""
        progress = self.progress is not None
        t = root_context.get_time() if progress else None
        # The plant's state: its continuous state (no-slip plant) or its state output's 13
        # entries computed from the MultibodyPlant (contact plant). Its subcontext is looked
        # up once per root context (the simulator passes the same one at every step).
        if root_context is not self._root_context:
            self._root_context = root_context
            self._plant_context = self.plant.GetMyContextFromRoot(root_context)
            recorder = self.recorder
            self._plant_slice = (recorder.state_slice(self.plant)
                                 if recorder is not None and self._state_is_continuous
                                 and recorder.records_in(root_context) else None)
            # The state vector read below, the context's own object for its life (its
            # wrapper keeps the context's alive): not asked for again at every step.
            self._state_vector = (
                root_context.get_continuous_state_vector() if self._plant_slice is not None
                else self._plant_context.get_continuous_state_vector()
                if self._state_is_continuous else None)
        if self._plant_slice is not None:
            self._root_state = self._state_vector.CopyToVector()
            values = self._root_state[self._plant_slice].tolist()
        elif self._state_is_continuous:
            values = self._state_vector.CopyToVector().tolist()
        else:
            values = self.state_port.Eval(self._plant_context).tolist()  # Python floats
        effects = (t, True, None, None) if progress else None
        # A sum of finite floats is finite unless it overflows; only then look at each entry.
        if not math.isfinite(sum(values)) and not all_finite(np.array(values)):
            return (f"non-finite plant state at t = {root_context.get_time():.6g} "
                    f"s: {non_finite_entries(np.array(values), STATE.labels)}"), effects
        qw, qx, qy, qz = values[_QUATERNION]
        norm_error = abs(math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz) - 1.0)
        if norm_error > self._norm_tolerance:
            return (f"orientation normalisation drifted: | |q| - 1 | = "
                    f"{norm_error:.3g} > {self.config.quaternion_norm_tolerance:.3g}"
                    f" at t = {root_context.get_time():.4f} s"), effects
        alpha_P = values[_ALPHA_P]
        distance = gimbal_distance(alpha_P)
        # The time is read only where a sample is recorded (a call into Drake less at the
        # other steps): in a keyhole pass, or within the margin (which starts one).
        if distance < self._margin or self.keyhole.inside:
            t = root_context.get_time() if t is None else t
            first_lock = self.gimbal_lock_time is None and distance < self._margin
            effects = (t, progress, distance, alpha_P if first_lock else None)
            if first_lock and self.config.stop_at_gimbal_lock:
                return (f"gimbal lock: alpha_P = {alpha_P:.4f} rad is within "
                        f"{self.config.gimbal_lock_margin} rad of +-pi/2 at "
                        f"t = {t:.4f} s"), effects
        limit = self._wall_limit
        if limit > 0.0 and time.perf_counter() - self._start > limit:
            return (f"wall-clock limit of {limit:g} s reached at t = "
                    f"{root_context.get_time():.4f} s of {self.duration:g} s"), effects
        return "", effects

    def _record(self, effects: tuple | None) -> None:
        """Apply what :meth:`_check` found at a step's end: the progress callback, a keyhole
        sample, the first approach to gimbal lock."""
        if effects is None:
            return
        t, progress, distance, lock_alpha_P = effects
        if progress:
            self.progress(t, self.duration)
        if distance is not None:
            self.keyhole.take(t, distance)
        if lock_alpha_P is not None:
            self.gimbal_lock_time, self.gimbal_lock_alpha_P = t, lock_alpha_P

    def _stop(self, reason: str) -> EventStatus:
        self.reason = reason
        return EventStatus.ReachedTermination(self.plant, reason)
