"""Reference sources for the task-space controller, as templated Drake ``LeafSystem`` s.

Each block has an output ``reference`` (6) = ``[p_ref (2) m, v_ref (2) m/s, a_ref (2) m/s²]``
in the inertial frame, the input of ``control.task_space.TaskSpaceController``. None is direct
feedthrough: the time-only sources depend on time alone, ``WaypointReference`` on its own
discrete state.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem
from pydrake.trajectories import Trajectory

from .dynamics import STATE_SIZE, StateIndex
from .scalar import scalar_math, value_of, values_of
from .scalar_types import SCALAR_TYPES
from .signals import REFERENCE, STATE
from .validation import (
    check_finite,
    require_finite,
    require_finite_vector,
    require_positive_finite,
)

__all__ = ["ConstantVelocityReference", "ConstantVelocityReference_", "CircleReference",
           "CircleReference_", "TrajectoryReference", "TrajectoryReference_",
           "WaypointReference", "WaypointReference_", "REFERENCE_SIZE"]

REFERENCE_SIZE = REFERENCE.size


@TemplateSystem.define("ConstantVelocityReference_", T_list=SCALAR_TYPES,
                       scope=sys.modules[__name__])
def ConstantVelocityReference_(T):
    """Templated step-velocity source; use :data:`ConstantVelocityReference` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Step to a constant velocity command (the paper's direction-control test, Fig. 4).

        For ``t < start_time``: ``p_ref = start_position``, ``v_ref = a_ref = 0``. From
        ``start_time`` on: ``v_ref = velocity``, ``p_ref = start_position + velocity
        (t − start_time)``, ``a_ref = 0`` (the step itself is not an impulse in ``a_ref``).

        Args:
            velocity: ``(ẋ, ẏ)`` command [m/s], frame I, finite.
            start_position: ``p_ref`` before the step [m], frame I.
            start_time: time of the step [s], finite.

        Ports: output ``reference`` (6), time only.
        """

        def _construct(self, velocity=(0.15, 0.15), start_position=(0.0, 0.0),
                       start_time: float = 0.0, converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.velocity = require_finite_vector("ConstantVelocityReference.velocity", velocity,
                                                  2, flatten=True)
            self.start_position = require_finite_vector(
                "ConstantVelocityReference.start_position", start_position, 2, flatten=True)
            self.start_time = require_finite("ConstantVelocityReference.start_time", start_time)
            self.DeclareVectorOutputPort("reference", REFERENCE_SIZE, self._calc,
                                         prerequisites_of_calc={self.time_ticket()})

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.velocity, other.start_position, other.start_time,
                            converter=converter)

        def _calc(self, context, output) -> None:
            t = context.get_time()
            p0, v = np.array(self.start_position), np.array(self.velocity)
            if value_of(t) < self.start_time:
                output.SetFromVector(np.concatenate([p0 + 0.0 * t, np.zeros(4) + 0.0 * t]))
                return
            output.SetFromVector(np.concatenate([p0 + v * (t - self.start_time),
                                                 v + 0.0 * t, np.zeros(2) + 0.0 * t]))

    return Impl


@TemplateSystem.define("CircleReference_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def CircleReference_(T):
    """Templated circle source; use :data:`CircleReference` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Circle ``p = c + R (cos φ, sin φ)``, ``φ = 2π f t + phase``, exact derivatives.

        ``v = R ω (−sin φ, cos φ)``, ``a = −R ω² (cos φ, sin φ)`` with ``ω = 2π f``
        (counter-clockwise for f > 0). The paper's tracking test (Fig. 5–6): R = 2 m,
        f = 0.05 Hz (the defaults).

        Args:
            radius: R [m], > 0.
            frequency: f [Hz], > 0.
            centre: c [m], frame I.
            phase: phase at t = 0 [rad], finite.

        Ports: output ``reference`` (6), time only.
        """

        def _construct(self, radius: float = 2.0, frequency: float = 0.05,
                       centre=(0.0, 0.0), phase: float = 0.0, converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.radius = require_positive_finite("CircleReference.radius", radius)
            self.frequency = require_positive_finite("CircleReference.frequency", frequency)
            self.centre = require_finite_vector("CircleReference.centre", centre, 2, flatten=True)
            self.phase = require_finite("CircleReference.phase", phase)
            omega = 2.0 * np.pi * self.frequency  # ω = 2π f [rad/s]
            R, phase = self.radius, self.phase
            # c_x, c_y [m], R ω [m/s], R ω² [m/s²]: -R ω s = -(R ω) s exactly, and so on.
            centre_x, centre_y = float(self.centre[0]), float(self.centre[1])
            speed, acceleration = R * omega, R * omega * omega

            def calc(context, output) -> None:
                # Its numbers from the closure (no attribute look-ups at every evaluation).
                angle = omega * context.get_time() + phase
                ops = math if type(angle) is float else scalar_math(angle)
                c, s = ops.cos(angle), ops.sin(angle)
                output.SetFromVector(np.array([
                    centre_x + R * c, centre_y + R * s,
                    -speed * s, speed * c,
                    -acceleration * c, -acceleration * s]))

            self.DeclareVectorOutputPort("reference", REFERENCE_SIZE, calc,
                                         prerequisites_of_calc={self.time_ticket()})

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.radius, other.frequency, other.centre, other.phase,
                            converter=converter)

    return Impl


@TemplateSystem.define("TrajectoryReference_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def TrajectoryReference_(T):
    """Templated trajectory source; use :data:`TrajectoryReference` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Any Drake ``Trajectory`` of the 2-D position, with its first two derivatives.

        ``p_ref = trajectory.value(t)``, ``v_ref``, ``a_ref`` from
        ``trajectory.EvalDerivative(t, 1 / 2)``. Outside ``[start_time, end_time]`` the
        position is held at the nearest end and ``v_ref = a_ref = 0`` (like Drake's
        ``TrajectorySource``). In an AutoDiffXd context the float value of time is used, so the
        output carries no time derivative.

        Args:
            trajectory: a ``pydrake.trajectories.Trajectory`` with ``rows() == 2``,
                ``cols() == 1`` [m], frame I, differentiable twice (e.g. a PiecewisePolynomial).
                Shared, not copied: do not change it after building the block.

        Ports: output ``reference`` (6), time only.
        """

        def _construct(self, trajectory: Trajectory, converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            if not isinstance(trajectory, Trajectory):
                raise ValueError(f"TrajectoryReference.trajectory = {trajectory!r} is invalid; "
                                 "allowed: a pydrake.trajectories.Trajectory")
            if trajectory.rows() != 2 or trajectory.cols() != 1:
                raise ValueError(
                    "TrajectoryReference.trajectory has shape "
                    f"({trajectory.rows()}, {trajectory.cols()}); allowed: rows == 2, cols == 1 "
                    "(the x-y position)")
            self.trajectory = trajectory
            self.DeclareVectorOutputPort("reference", REFERENCE_SIZE, self._calc,
                                         prerequisites_of_calc={self.time_ticket()})

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.trajectory, converter=converter)

        def _calc(self, context, output) -> None:
            t = value_of(context.get_time())
            traj = self.trajectory
            start, end = traj.start_time(), traj.end_time()
            if t < start or t > end:
                position = traj.value(min(max(t, start), end)).reshape(-1)
                output.SetFromVector(np.concatenate([position, np.zeros(4)]))
                return
            output.SetFromVector(np.concatenate([
                traj.value(t).reshape(-1), traj.EvalDerivative(t, 1).reshape(-1),
                traj.EvalDerivative(t, 2).reshape(-1)]))

    return Impl


@TemplateSystem.define("WaypointReference_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def WaypointReference_(T):
    """Templated waypoint sequencer; use :data:`WaypointReference` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Set-point sequence: hold the active waypoint, advance when the robot reaches it.

        ``reference = [w_k, 0, 0, 0, 0]`` with ``w_k`` the active waypoint [m], frame I (for
        ``TaskSpaceConfig(mode="setpoint")``). A periodic discrete update every
        ``update_period`` s reads the ``state`` input and advances ``k`` by one when
        ``|p − w_k| <= tolerance`` and ``k < N − 1``; the last waypoint is held for good.

        Args:
            waypoints: array-like of shape (N, 2), N >= 1, finite [m].
            tolerance: arrival radius [m], > 0.
            update_period: period of the check [s], > 0.

        Ports:
            input ``state`` (13): plant state (only ``x, y`` are used).
            output ``reference`` (6): depends on the discrete state only (no feedthrough).
            output ``waypoint_index`` (1): the active index ``k`` (a float).

        Discrete state: ``[k]`` (starts at 0). A non-finite ``state`` input at an update raises
        ``validation.NonFiniteSignalError``.
        """

        def _construct(self, waypoints, tolerance: float = 0.05, update_period: float = 0.01,
                       converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            try:
                array = np.array(waypoints, dtype=float)
            except (TypeError, ValueError):
                array = None
            if (array is None or array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 1
                    or not np.all(np.isfinite(array))):
                raise ValueError(f"WaypointReference.waypoints = {waypoints!r} is invalid; "
                                 "allowed: finite array of shape (N, 2), N >= 1")
            self.waypoints = array
            self.waypoints.setflags(write=False)
            self.tolerance = require_positive_finite("WaypointReference.tolerance", tolerance)
            self.update_period = require_positive_finite("WaypointReference.update_period",
                                                         update_period)
            self.state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
            self.DeclareDiscreteState(1)
            self.DeclarePeriodicDiscreteUpdateEvent(self.update_period, 0.0, self._update)
            self.DeclareVectorOutputPort("reference", REFERENCE_SIZE, self._calc_reference,
                                         prerequisites_of_calc={self.xd_ticket()})
            self.DeclareVectorOutputPort("waypoint_index", 1, self._calc_index,
                                         prerequisites_of_calc={self.xd_ticket()})

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.waypoints, other.tolerance, other.update_period,
                            converter=converter)

        def active_index(self, context) -> int:
            """The active waypoint's index ``k``."""
            return int(round(value_of(context.get_discrete_state_vector().GetAtIndex(0))))

        def _update(self, context, discrete_state) -> None:
            index = self.active_index(context)
            if index >= len(self.waypoints) - 1:
                return
            state = self.state_port.Eval(context)
            check_finite("state input", values_of(state), value_of(context.get_time()),
                         STATE.labels)
            offset = values_of(state[StateIndex.X:StateIndex.Y + 1]) - self.waypoints[index]
            if float(np.hypot(offset[0], offset[1])) <= self.tolerance:
                current = context.get_discrete_state_vector().GetAtIndex(0)
                discrete_state.get_mutable_vector().SetAtIndex(0, current + 1.0)

        def _calc_reference(self, context, output) -> None:
            waypoint = self.waypoints[self.active_index(context)]
            zero = 0.0 * context.get_discrete_state_vector().GetAtIndex(0)
            output.SetFromVector(np.concatenate([waypoint + zero, np.zeros(4) + zero]))

        def _calc_index(self, context, output) -> None:
            output.SetFromVector(context.get_discrete_state_vector().CopyToVector())

    return Impl


ConstantVelocityReference = ConstantVelocityReference_[None]
CircleReference = CircleReference_[None]
TrajectoryReference = TrajectoryReference_[None]
WaypointReference = WaypointReference_[None]
