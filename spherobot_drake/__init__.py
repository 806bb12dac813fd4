"""spherobot_drake: pendulum-driven spherical robots on Drake's systems framework."""

from .params import RobotParams

__all__ = ["RobotParams"]
