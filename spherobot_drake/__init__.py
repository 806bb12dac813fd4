"""spherobot_drake: pendulum-driven spherical robots on Drake's systems framework.

The public API (see README.md): parameters, the plant, the controller blocks, references,
the closed-loop builder and ``simulate``.
"""

from .closed_loop import build_closed_loop
from .control.actuator_loop import TorqueLimits
from .control.angle_mapper import PendulumAngleMapper, actuator_angles_for_tilt
from .control.pfl import PflConfig, PflController
from .control.servo import ServoConfig, ServoController
from .control.task_space import TaskSpaceConfig, TaskSpaceController
from .control.tilt import tilt_acceleration, tilt_direction, tilt_for_acceleration
from .dynamics import RobotModel, StateIndex
from .paper_model import gamma_from_state, paper_accelerations, state_from_gamma
from .params import RobotParams
from .plant import SphericalRobotPlant
from .references import (
                         CircleReference,
                         ConstantVelocityReference,
                         TrajectoryReference,
                         WaypointReference,
)
from .scenarios import (
                         SCENARIO_NAMES,
                         CircleSpec,
                         ControllerConfig,
                         InitialState,
                         Scenario,
                         named_scenario,
)
from .simulation import SimulationResult, default_simulator_config, simulate
from .validation import NonFiniteSignalError, NonFiniteStateError

__version__ = "0.1.0"

__all__ = [
    "RobotParams", "RobotModel", "StateIndex", "SphericalRobotPlant", "NonFiniteSignalError",
    "NonFiniteStateError",
    "paper_accelerations", "gamma_from_state", "state_from_gamma",
    "TaskSpaceController", "TaskSpaceConfig", "PendulumAngleMapper", "actuator_angles_for_tilt",
    "PflController", "PflConfig", "ServoController", "ServoConfig", "TorqueLimits",
    "tilt_acceleration", "tilt_for_acceleration", "tilt_direction",
    "ConstantVelocityReference", "CircleReference", "TrajectoryReference", "WaypointReference",
    "build_closed_loop", "simulate", "SimulationResult", "default_simulator_config",
    "Scenario", "CircleSpec", "InitialState", "ControllerConfig", "SCENARIO_NAMES",
    "named_scenario",
]
