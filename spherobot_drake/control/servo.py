"""Model-free alternative to PFL for stage 2: a PD servo on each actuator angle.

The paper notes (Sec. III-B, V) that the second stage "can be replaced with a controller
without knowledge of the dynamic parameters", e.g. the internal loop of a servo motor.
"""

import dataclasses
import sys

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..scalar_types import SCALAR_TYPES
from ..validation import require_positive_finite
from .actuator_loop import (
    TorqueLimits,
    declare_actuation_outputs,
    declare_actuator_loop_ports,
    pd_command,
)
from .gains import second_order_gains

__all__ = ["ServoConfig", "ServoController", "ServoController_"]


@dataclasses.dataclass
class ServoConfig:
    """PD servo gains designed for a nominal inertia, and torque limits.

    Fields:
        damping_ratio: ζ [-], > 0; natural_frequency: ωn [rad/s], > 0.
        nominal_inertia: J [kg·m²] the gains are scaled by (the pendulum's inertia about its
            joint, m_P d² + I_P ≈ 0.03 for the defaults): ``Kp = J ωn²`` [N·m/rad],
            ``Kd = 2 ζ ωn J`` [N·m·s/rad]. No other model knowledge is used.
        torque_limits: actuator torque limits [N·m]; None (default): the robot's. The block
            itself knows no robot: ``closed_loop.make_actuator_controller`` fills in the
            lower of these and the robot's (a bare block with None uses the default robot's).
    """

    damping_ratio: float = 1.0
    natural_frequency: float = 15.0
    nominal_inertia: float = 0.03
    torque_limits: TorqueLimits | None = None  # noqa: UP007 (Drake's YAML)

    def gains(self) -> tuple[float, float]:
        """``(Kp [N·m/rad], Kd [N·m·s/rad])``."""
        inertia = require_positive_finite("nominal_inertia", self.nominal_inertia)
        kp, kd = second_order_gains(self.damping_ratio, self.natural_frequency)
        return inertia * kp, inertia * kd


@TemplateSystem.define("ServoController_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def ServoController_(T):
    """Templated servo block; use :data:`ServoController` for ``float``."""

    class Impl(LeafSystem_[T]):
        """PD servo: ``τ = Kp (α_d − α) + Kd (α̇_d − α̇)``, clipped to the torque limits.

        Same ports as :class:`PflController` (a drop-in replacement in the closed loop):
        inputs ``alpha_desired`` (2) [rad], ``alpha_rate_desired`` (2) [rad/s], ``state`` (13);
        outputs ``actuation`` (2) [N·m] and ``actuation_demanded`` (2, before saturation).
        """

        def _construct(self, config: ServoConfig | None = None, converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.config = config if config is not None else ServoConfig()
            self.kp, self.kd = self.config.gains()
            self.limits = (self.config.torque_limits or TorqueLimits()).as_array()
            self.alpha_desired_port, self.alpha_rate_port, self.state_port = (
                declare_actuator_loop_ports(self))
            declare_actuation_outputs(
                self, lambda context, inputs: np.array(pd_command(self, context, inputs)[0]),
                self.limits, pass_inputs=True, uses_time=False)  # eq. 33: no time

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.config, converter=converter)

    return Impl


ServoController = ServoController_[None]
