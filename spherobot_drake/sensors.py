"""A measurement model between the plant and the controllers: sampling, noise and delay.

The controllers normally read the plant's true state. ``NoisySensor`` instead samples it every
``sample_period``, adds Gaussian noise and hands the controllers the sample taken ``delay``
earlier (zero-order hold in between). Loggers and the run monitor keep reading the true state.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .dynamics import STATE_SIZE, StateIndex
from .rotations import cross3
from .validation import require_positive_finite

__all__ = ["SensorConfig", "NoisySensor"]


@dataclasses.dataclass
class SensorConfig:
    """Standard deviations of the measurement noise, sampling and delay (SI units).

    Fields:
        position_noise: on (x, y) [m], >= 0.
        orientation_noise: on the shell's orientation, a random rotation vector [rad], >= 0.
        shell_rate_noise: on ω_S [rad/s], >= 0.
        actuator_angle_noise: on (α_D, α_P) [rad], >= 0.
        actuator_rate_noise: on (α̇_D, α̇_P) [rad/s], >= 0.
        sample_period: sampling period [s], > 0.
        delay: measurement delay [s], >= 0, a whole number of sample periods.
        seed: seed of the noise; the same seed gives the same run.
    """

    position_noise: float = 0.0
    orientation_noise: float = 0.0
    shell_rate_noise: float = 0.0
    actuator_angle_noise: float = 0.0
    actuator_rate_noise: float = 0.0
    sample_period: float = 0.01
    delay: float = 0.0
    seed: int = 0

    def validate(self) -> "SensorConfig":
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        for name in ("position_noise", "orientation_noise", "shell_rate_noise",
                     "actuator_angle_noise", "actuator_rate_noise", "delay"):
            require_positive_finite(f"SensorConfig.{name}", getattr(self, name),
                                    allow_zero=True)
        period = require_positive_finite("SensorConfig.sample_period", self.sample_period)
        steps = self.delay / period
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ValueError(f"SensorConfig.delay = {self.delay!r} is invalid; allowed: a whole "
                             f"number of sample periods ({period} s)")
        return self

    @property
    def delay_steps(self) -> int:
        """The delay in sample periods."""
        return int(round(self.delay / self.sample_period))


class NoisySensor(LeafSystem):
    """Sampled, noisy, delayed measurement of the plant state.

    Ports: input ``state`` (13, the plant's true state); output ``measured_state`` (13, same
    layout, the quaternion kept unit length). The output depends on the discrete state only
    (no direct feedthrough). Noise sample k is drawn from ``numpy.random.default_rng((seed,
    k))``, so a run is reproducible and independent of how often outputs are evaluated.

    float only (not templated): leave it out of diagrams that are scalar-converted.
    """

    def __init__(self, config: SensorConfig) -> None:
        super().__init__()
        self.config = config.validate()
        self._sigma = np.zeros(STATE_SIZE)
        self._sigma[0:2] = config.position_noise
        self._sigma[StateIndex.OMEGA] = config.shell_rate_noise
        self._sigma[StateIndex.ALPHA] = config.actuator_angle_noise
        self._sigma[StateIndex.ALPHA_DOT] = config.actuator_rate_noise
        slots = config.delay_steps + 1
        self._slots = slots
        # Discrete state: the sample counter, then `slots` samples, oldest first.
        self._buffer_index = self.DeclareDiscreteState(BasicVector(np.zeros(1 + slots *
                                                                           STATE_SIZE)))
        self.state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
        self.DeclareVectorOutputPort("measured_state", STATE_SIZE, self._calc_output,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationDiscreteUpdateEvent(self._initialise)
        self.DeclarePeriodicDiscreteUpdateEvent(config.sample_period, 0.0, self._sample)

    def _measure(self, state: np.ndarray, k: int) -> np.ndarray:
        rng = np.random.default_rng((self.config.seed, k))
        measured = state + self._sigma * rng.standard_normal(STATE_SIZE)
        if self.config.orientation_noise > 0.0:
            rotation = self.config.orientation_noise * rng.standard_normal(3)
            measured[StateIndex.QUATERNION] = _perturb(state[StateIndex.QUATERNION], rotation)
        return measured

    def _initialise(self, context, discrete_state) -> None:
        # Until the first delayed sample exists, the controllers see the initial state.
        state = self.state_port.Eval(context)
        discrete_state.set_value(np.concatenate([[0.0], np.tile(state, self._slots)]))

    def _sample(self, context, discrete_state) -> None:
        values = context.get_discrete_state_vector().CopyToVector()
        k = int(values[0])
        samples = values[1:].reshape(self._slots, STATE_SIZE)
        samples = np.vstack([samples[1:], self._measure(self.state_port.Eval(context), k)])
        discrete_state.set_value(np.concatenate([[k + 1.0], samples.reshape(-1)]))

    def _calc_output(self, context, output) -> None:
        values = context.get_discrete_state_vector().CopyToVector()
        output.SetFromVector(values[1:1 + STATE_SIZE])


def _perturb(quaternion: np.ndarray, rotation_vector: np.ndarray) -> np.ndarray:
    """``q ⊗ exp(δθ/2)`` (a small rotation in the shell frame), normalised."""
    angle = float(np.linalg.norm(rotation_vector))
    axis = rotation_vector / angle if angle > 0.0 else np.zeros(3)
    delta_w, delta_v = np.cos(angle / 2.0), np.sin(angle / 2.0) * axis
    w, v = quaternion[0], quaternion[1:]
    product = np.concatenate([[w * delta_w - v @ delta_v],
                              w * delta_v + delta_w * v + cross3(v, delta_v)])
    return product / np.linalg.norm(product)
