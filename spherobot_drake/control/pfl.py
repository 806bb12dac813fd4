"""Stage 2 of the controller: partial feedback linearisation of the actuated angles.

Implements eq. 29–33 of the paper exactly: the printed eq. 32 drops the rolling constraint's
force from the unactuated equations; here the split is done on the constraint-reduced
dynamics ``M ν̇ = f + [0; τ]`` of ``dynamics.py`` (MODEL.md, "Controller, stage 2"), so with
a matched model ``α̈ = u`` holds exactly and the α loop has exactly the designed poles
``s = −ζ₂ ωn₂ ± j ωn₂ sqrt(1 − ζ₂²)``.

The model includes the ground the robot is on (``terrain.py``): on a slope ``s`` gravity is
``−g up_G`` in the ground frame, and holding the pendulum at tilt β from the ground's normal
costs ``m_P g d sin(β + s)``, not the flat ground's ``m_P g d sin β``. A block whose model
assumes flat ground on a slope cancels the wrong gravity and leaves a steady tilt error of
about ``m_P g d (sin(β + s) − sin β) / (S ωn₂²)``.
"""

import dataclasses
import sys

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..dynamics import pfl_torque, shared_model
from ..params import RobotParams
from ..scalar_types import SCALAR_TYPES
from ..terrain import Terrain
from .actuator_loop import (
    TorqueLimits,
    declare_actuation_outputs,
    declare_actuator_loop_ports,
    effective_torque_limits,
    pd_command,
)
from .gains import second_order_gains

__all__ = ["PflConfig", "PflController", "PflController_"]


@dataclasses.dataclass
class PflConfig:
    """Gains and limits of the PFL block.

    Fields:
        damping_ratio: ζ₂ [-] of the actuator-angle loop, > 0.
        natural_frequency: ωn₂ [rad/s], > 0. ``Kp2 = ωn₂²``, ``Kd2 = 2 ζ₂ ωn₂`` (eq. 33).
        torque_limits: actuator torque limits [N·m]; None (default): the robot's
            (``RobotParams.torque_limits``); given: the lower of these and the robot's.
    """

    damping_ratio: float = 1.0
    natural_frequency: float = 50.0
    torque_limits: TorqueLimits | None = None  # noqa: UP007 (Drake's YAML)

    def gains(self) -> tuple[float, float]:
        """``(Kp2 [1/s²], Kd2 [1/s])``."""
        return second_order_gains(self.damping_ratio, self.natural_frequency)


@TemplateSystem.define("PflController_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def PflController_(T):
    """Templated PFL block; use :data:`PflController` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Partial feedback linearisation of the actuator angles (eq. 29–33, exact form).

        ``u = α̈_d + Kp2 (α_d − α) + Kd2 (α̇_d − α̇)`` (eq. 33 plus the feed-forward of the
        desired acceleration, which the paper's constant-α_d law lacks), then the torques
        that give ``α̈ = u`` for the block's own model (``params`` on ``terrain``, which may
        differ from the plant's to study mismatch): ``τ = M21 ω̇_S + M22 u − f2`` with
        ``ω̇_S = M11⁻¹ (f1 − M12 u)``, clipped to the torque limits. ``terrain``: the ground
        the model assumes (its slope and downhill direction; flat if None).

        Ports:
            input ``alpha_desired`` (2): (α_D,d, α_P,d) [rad], on the actuators' branch.
            input ``alpha_rate_desired`` (2): their rates [rad/s].
            input ``alpha_acceleration_desired`` (2): their accelerations [rad/s²], optional
                (unconnected: zero, the paper's eq. 33).
            input ``state`` (13): the plant state.
            output ``actuation`` (2): (τ_D, τ_P) [N·m], saturated.
            output ``actuation_demanded`` (2): the same before saturation [N·m].
            output ``alpha_acceleration_command`` (2): ``u`` [rad/s²].
        """

        def _construct(self, params: RobotParams | None = None,
                       config: PflConfig | None = None, terrain: Terrain | None = None,
                       converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.params = params if params is not None else RobotParams()
            self.config = config if config is not None else PflConfig()
            self.terrain = (terrain if terrain is not None else Terrain()).validate()
            # Shares M, f with a matched plant (same parameters and slope).
            self.model = shared_model(self.params, self.terrain)
            self.kp, self.kd = self.config.gains()
            self.limits = effective_torque_limits(self.params.torque_limits,
                                                  self.config.torque_limits)
            self.alpha_desired_port, self.alpha_rate_port, self.state_port = (
                declare_actuator_loop_ports(self))
            self.alpha_acceleration_port = self.DeclareVectorInputPort(
                "alpha_acceleration_desired", 2)
            declare_actuation_outputs(self, self._demanded, self.limits, pass_inputs=True,
                                      uses_time=False)  # eq. 33 and the model: no time
            self.DeclareVectorOutputPort("alpha_acceleration_command", 2, self._calc_command)

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.params, other.config, other.terrain,
                            converter=converter)

        def _calc_command(self, context, output) -> None:
            output.SetFromVector(np.array(pd_command(self, context)[0]))

        def _demanded(self, context, inputs):
            u, state, entries = pd_command(self, context, inputs)
            return pfl_torque(self.model, state, u, entries=entries)

    return Impl


PflController = PflController_[None]
