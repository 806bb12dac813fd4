"""What a closed-loop run returns: :class:`SimulationResult`, and its assembly from the
diagram's loggers (:func:`collect_logs`), with logging at every integrator step resampled onto
the log grid (:func:`resample_logs`, ``simulate(log_scheme="resample")``, the default).

Split from ``simulation.py`` (which runs the loop and re-exports these names).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram

from . import signals
from .closed_loop import LOGGED_SIGNALS, LOOP_LOG_NAME, logged_layout
from .dynamics import RobotModel, StateIndex
from .feasibility import Verdict
from .outcome import Outcome
from .paper_model import gamma_from_state
from .params import RobotParams
from .step_log import RECORDER_NAME

__all__ = ["SimulationResult", "collect_logs", "resample_logs", "LOG_SCHEMES"]

@dataclasses.dataclass
class SimulationResult:
    """Logged signals of a closed-loop run; rows are samples at times ``t``.

    Arrays (SI units, inertial frame unless said otherwise):
        t (N,) [s]; state (N, 13) the plant state; gamma (N, 7), gamma_dot (N, 7) the paper's
        coordinates (eq. 1); beta (N, 2) tilt (β1, β2) [rad]; acceleration_desired (N, 2)
        [m/s²]; alpha_desired (N, 2) [rad]; torque (N, 2) [N·m]; p_ref, v_ref, a_ref (N, 2).
        torque_demanded (N, 2) [N·m]: stage 2's torque before saturation (None if the block
        has no ``actuation_demanded`` output).
        pointing_error (N,) [rad]: the angle mapper's pointing error (angle between the
        pendulum axis its α_d gives and the desired one; zero in the paper mode; None if the
        mapper has no such output).
    ``completed`` is False when the run stopped early or lost tracking; ``message`` then says
    why. ``outcome``: status and reason (``outcome.py``); ``verdict``: the feasibility check
    made before the run (``feasibility.py``).
    ``saturation``: seconds each limit was active (:func:`saturation_report`).
    ``step_samples``: with resampled logging, ``{"t", "beta", "torque"}`` as logged at every
    integrator step before resampling (what :func:`saturation_report` counts: a limit is
    reached or left between steps, and an interpolated sample there falls short of it);
    None with periodic logging.
    ``gimbal_lock_time``: first time α_P came near ±π/2 [s] (None if never).
    ``slip_velocity`` (N, 2) [m/s], ``normal_force`` (N,) [N]: the contact plant's slip and
    normal force (None on the no-slip plant).
    ``keyhole_pass_times``: time [s] of closest approach of every keyhole pass, counted by the
    run monitor at every integrator step (``monitor.KeyholePassCounter``; the logged samples
    give the same passes through ``metrics.keyhole_passes``).
    """

    scenario: str
    t: np.ndarray
    state: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    beta: np.ndarray
    acceleration_desired: np.ndarray
    alpha_desired: np.ndarray
    torque: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    torque_demanded: np.ndarray | None = None
    pointing_error: np.ndarray | None = None
    completed: bool = True
    message: str = ""
    statistics: dict[str, Any] = dataclasses.field(default_factory=dict)
    saturation: dict[str, float] = dataclasses.field(default_factory=dict)
    gimbal_lock_time: float | None = None
    slip_velocity: np.ndarray | None = None
    normal_force: np.ndarray | None = None
    keyhole_pass_times: list[float] = dataclasses.field(default_factory=list)
    outcome: Outcome | None = None
    verdict: Verdict | None = None
    step_samples: dict[str, np.ndarray] | None = None

    @property
    def status(self) -> str:
        """``"ok"``, ``"tracking lost"``, ``"diverged"`` or ``"stopped"`` (``outcome.py``)."""
        return self.outcome.status if self.outcome is not None else "ok"

    @property
    def position(self) -> np.ndarray:
        """(N, 2) sphere-centre position [m]."""
        return self.gamma[:, 0:2]

    @property
    def velocity(self) -> np.ndarray:
        """(N, 2) sphere-centre velocity [m/s]."""
        return self.gamma_dot[:, 0:2]

    @property
    def peak_torque_demanded(self) -> np.ndarray | None:
        """(2,) largest |τ_D|, |τ_P| [N·m] that stage 2 asked for (before saturation)."""
        if self.torque_demanded is None or len(self.t) == 0:
            return None
        return np.max(np.abs(self.torque_demanded), axis=0)

    @property
    def slip_speed(self) -> np.ndarray | None:
        """(N,) |slip velocity| [m/s] (None on the no-slip plant)."""
        if self.slip_velocity is None:
            return None
        return np.linalg.norm(self.slip_velocity, axis=1)

    @property
    def alpha(self) -> np.ndarray:
        """(N, 2) actuator angles (α_D, α_P) [rad]."""
        return self.gamma[:, 5:7]


def collect_logs(diagram: Diagram, simulator: Simulator, params: RobotParams, name: str,
                 completed: bool = True, message: str = "", *,
                 resample_period: float = 0.0) -> SimulationResult:
    """The :class:`SimulationResult` of a run of a :func:`~closed_loop.build_closed_loop`
    diagram: its ``"<signal>_log"`` loggers (:data:`~closed_loop.LOGGED_SIGNALS`) read from
    ``simulator``'s context (or its one ``loop_log`` logger, or its step recorder's samples,
    ``step_log.py``), γ and γ̇
    computed from the logged state with ``params``, the integrator's statistics;
    ``completed`` and ``message`` as the run ended. Logs a run that stopped early may leave
    one sample short are cut to their common samples. With
    ``resample_period`` > 0 [s] the logs (taken at every step) are resampled onto that grid
    (:func:`resample_logs`) before γ is computed.
    """
    context = simulator.get_context()
    logs = {}
    if diagram.HasSubsystemNamed(RECORDER_NAME):  # the loggers' samples, taken apart
        logs = diagram.GetSubsystemByName(RECORDER_NAME).logs()
    elif diagram.HasSubsystemNamed(LOOP_LOG_NAME):  # one logger of the stacked signals
        log = diagram.GetSubsystemByName(LOOP_LOG_NAME).FindLog(context)
        logs = signals.split_columns(log.sample_times(), log.data().T, logged_layout(diagram))
    for signal in LOGGED_SIGNALS:
        if not diagram.HasSubsystemNamed(f"{signal}_log"):
            continue
        log = diagram.GetSubsystemByName(f"{signal}_log").FindLog(context)
        logs[signal] = (log.sample_times(), log.data().T)
    # Loggers publish in one event, so they hold the same sample times; a run stopped by an
    # error inside that event can leave some a sample short: keep the common samples.
    common = min(len(times) for times, _ in logs.values())
    t = logs["state"][0][:common]
    aligned = {name: _aligned(log, t, signals.signal(name).size) for name, log in logs.items()}
    step_samples = None
    if resample_period > 0.0:
        step_samples = {"t": t, "beta": aligned["beta"], "torque": aligned["torque"]}
        t, aligned = resample_logs(t, aligned, resample_period)
    state = aligned["state"]
    model = RobotModel(params)
    gamma, gamma_dot = gamma_from_state(model, state.reshape(len(t), signals.STATE.size))
    reference = aligned["reference"]
    integrator = simulator.get_integrator()
    statistics = {"steps": integrator.get_num_steps_taken(),
                  "derivative_evaluations": integrator.get_num_derivative_evaluations(),
                  "final_time": context.get_time()}
    return SimulationResult(
        scenario=name, t=t, state=state, gamma=gamma, gamma_dot=gamma_dot,
        beta=aligned["beta"], acceleration_desired=aligned["acceleration_desired"],
        alpha_desired=aligned["alpha_desired"], torque=aligned["torque"],
        torque_demanded=aligned.get("torque_demanded"),
        pointing_error=(aligned["pointing_error"][:, 0] if "pointing_error" in aligned
                        else None), p_ref=reference[:, 0:2],
        v_ref=reference[:, 2:4], a_ref=reference[:, 4:6], completed=completed,
        message=message, statistics=statistics,
        slip_velocity=aligned.get("slip_velocity"),
        normal_force=(aligned["normal_force"][:, 0] if "normal_force" in aligned else None),
        step_samples=step_samples)


def _aligned(log: tuple[np.ndarray, np.ndarray], t: np.ndarray, width: int) -> np.ndarray:
    """A logger's samples at the times ``t`` (all loggers publish together; a run stopped by
    an error inside a publish event may leave one a sample behind: see :func:`collect_logs`)."""
    times, data = log
    return data[:len(t)].reshape(len(t), width)


#: ``simulate(log_scheme=...)``: log every step and resample, or Drake's periodic loggers.
LOG_SCHEMES = ("resample", "periodic")

#: Logged entries that are angles wrapped to (−π, π] (resampled unwrapped): the tilt
#: direction β2.
_WRAPPED_ANGLES = {"beta": (1,)}


def resample_logs(times: np.ndarray, logs: dict[str, np.ndarray],
                  period: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Logs taken at the integrator's steps (``times`` [s], rows of each array) linearly
    interpolated onto ``t_k = t_0 + k period`` up to the last step.

    Linear interpolation between steps of length ``h`` errs by at most ``h² |ẍ| / 8`` per
    signal (e.g. 2e-5 m of position on the paper's circle at h = 25 ms, far below the
    integrator's own error budget; README, "Performance"). The plant's quaternion is
    renormalised after interpolation (``|q| = 1`` in every sample) and wrapped angles (the
    tilt direction β2) are interpolated unwrapped and wrapped again.
    """
    increasing = np.concatenate(([True], np.diff(times) > 0.0))  # drop repeated samples
    times = times[increasing]
    count = int(np.floor((times[-1] - times[0]) / period + 1e-9)) + 1
    grid = times[0] + period * np.arange(count)
    resampled = {}
    for name, data in logs.items():
        data = data[increasing]
        wrapped = _WRAPPED_ANGLES.get(name, ())
        columns = []
        for j in range(data.shape[1]):
            column = np.unwrap(data[:, j]) if j in wrapped else data[:, j]
            value = np.interp(grid, times, column)
            columns.append(np.angle(np.exp(1j * value)) if j in wrapped else value)
        resampled[name] = np.column_stack(columns)
    quaternion = resampled["state"][:, StateIndex.QUATERNION]
    quaternion /= np.linalg.norm(quaternion, axis=1, keepdims=True)
    return grid, resampled
