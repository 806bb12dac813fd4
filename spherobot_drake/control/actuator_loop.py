"""What the two stage-2 blocks (PFL and servo) share: ports, PD error and torque limits."""

import dataclasses

import numpy as np

from .gains import require_positive_finite

__all__ = ["TorqueLimits", "declare_actuator_loop_ports", "actuator_errors", "saturate_torque"]


@dataclasses.dataclass
class TorqueLimits:
    """Symmetric actuator torque limits [N·m]: ``|τ_D| <= spar``, ``|τ_P| <= pendulum``."""

    spar: float = 5.0
    pendulum: float = 5.0

    def __post_init__(self) -> None:
        require_positive_finite("torque_limits.spar", self.spar)
        require_positive_finite("torque_limits.pendulum", self.pendulum)

    def as_array(self) -> np.ndarray:
        return np.array([self.spar, self.pendulum])


def declare_actuator_loop_ports(system, state_size: int = 13):
    """Declare inputs ``alpha_desired`` (2) [rad], ``alpha_rate_desired`` (2) [rad/s] and
    ``state`` (13, the plant state) on ``system``; return the three ports."""
    return (system.DeclareVectorInputPort("alpha_desired", 2),
            system.DeclareVectorInputPort("alpha_rate_desired", 2),
            system.DeclareVectorInputPort("state", state_size))


def actuator_errors(alpha_desired, alpha_rate_desired, state):
    """``(α_d − α, α̇_d − α̇)`` from the plant state [rad, rad/s] (eq. 33)."""
    return alpha_desired - state[6:8], alpha_rate_desired - state[11:13]


def saturate_torque(torque, limits: np.ndarray):
    """``clip(τ, −limit, +limit)`` per actuator [N·m] (AutoDiffXd-safe)."""
    return np.clip(torque, -limits, limits)


def check_finite_inputs(name: str, values, time: float) -> None:
    """Raise ``ValueError`` naming the input port if a float input holds NaN or ±inf."""
    values = np.asarray(values)
    if values.dtype != object and not np.isfinite(values).all():
        raise ValueError(f"non-finite input '{name}' at t = {time:.6g} s: {values.tolist()}")
