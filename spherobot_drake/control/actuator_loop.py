"""What the two stage-2 blocks (PFL and servo) share: ports, PD error and torque limits."""

import dataclasses

import numpy as np

from ..caching import InputMemo
from ..signals import ALPHA_DESIRED, ALPHA_RATE_DESIRED, STATE
from ..validation import require_positive_finite
from .port_values import finite_scalars, shared_finite_scalars

__all__ = ["TorqueLimits", "declare_actuator_loop_ports", "declare_actuation_outputs",
           "pd_command", "saturate_torque", "effective_torque_limits"]

#: numpy's names read once (a read of numpy's module attributes costs about 4 times one of
#: ``math``'s in CPython 3.11).
_NDARRAY, _FLOAT64 = np.ndarray, np.dtype(np.float64)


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


def effective_torque_limits(robot_limits, told: TorqueLimits | None = None) -> np.ndarray:
    """Stage 2's limits [N·m]: the robot's motors' (``RobotParams.torque_limits``), or the
    lower of those and ``told`` per joint (a controller may be told less, never more)."""
    limits = np.asarray(robot_limits, dtype=float)
    return limits if told is None else np.minimum(limits, told.as_array())


def declare_actuator_loop_ports(system, state_size: int = 13):
    """Declare inputs ``alpha_desired`` (2) [rad], ``alpha_rate_desired`` (2) [rad/s] and
    ``state`` (13, the plant state) on ``system``; return the three ports."""
    return (system.DeclareVectorInputPort("alpha_desired", 2),
            system.DeclareVectorInputPort("alpha_rate_desired", 2),
            system.DeclareVectorInputPort("state", state_size))


def saturate_torque(torque, limits):
    """``clip(τ, −limit, +limit)`` per actuator [N·m] (AutoDiffXd-safe); ``limits`` an
    array or a tuple of the two limits."""
    if not (type(torque) is _NDARRAY and torque.dtype is _FLOAT64):  # (floats: no calls)
        torque = np.asarray(torque)
        if torque.dtype == object:
            limits = np.asarray(limits)
            return np.clip(torque, -limits, limits)
    tau_D, tau_P = torque.tolist()
    limit_D, limit_P = limits if type(limits) is tuple else limits.tolist()
    if -limit_D <= tau_D <= limit_D and -limit_P <= tau_P <= limit_P:
        return torque  # within the limits: the torque itself (callers copy, never modify)
    return np.array([min(max(tau_D, -limit_D), limit_D), min(max(tau_P, -limit_P), limit_P)])


def declare_actuation_outputs(system, demanded, limits: np.ndarray, *,
                              pass_inputs: bool = False, uses_time: bool = True) -> InputMemo:
    """Declare outputs ``actuation`` (2, ``demanded(context)`` clipped to ``±limits``) and
    ``actuation_demanded`` (2, before the clip) [N·m] on ``system``; ``demanded`` runs once
    per distinct inputs however many of the two are evaluated (a ``caching.InputMemo``, which
    is returned; AutoDiffXd contexts compute for each output).

    ``pass_inputs``: call ``demanded(context, inputs)`` with the values of the system's input
    ports (by port index, as ``caching.InputMemo`` passes them; for :func:`pd_command`).
    ``uses_time=False``: ``demanded`` reads no time (:func:`pd_command` does not), so the
    memo's key leaves it out."""
    torque = InputMemo(system, demanded, pass_inputs, uses_time=uses_time)
    limit_values = tuple(np.asarray(limits, dtype=float).tolist())
    limit_D, limit_P = limit_values
    actuation = system.DeclareVectorOutputPort(
        "actuation", 2,
        lambda context, output: output.SetFromVector(saturate_torque(torque.Eval(context),
                                                                     limit_values)))

    def calc_demanded(context, output) -> None:
        if torque.served_in_pass():  # the step recorder's pass: no call into Drake
            output.SetFromVector(torque.Eval(context))
            return
        # Strictly inside the limits the clip is the identity: the demand is the actuation,
        # whose value Drake caches per context (a logger of both reads it from there; the
        # memo would evaluate every input port again to find the same demand).
        applied = actuation.Eval(context)
        if applied.dtype != object:
            tau_D, tau_P = applied.tolist()
            if -limit_D < tau_D < limit_D and -limit_P < tau_P < limit_P:
                output.SetFromVector(applied)
                return
        output.SetFromVector(torque.Eval(context))

    system.DeclareVectorOutputPort("actuation_demanded", 2, calc_demanded)
    return torque


# The inputs' entry names (for the finiteness messages), looked up once.
_ALPHA_DESIRED_LABELS = ALPHA_DESIRED.labels
_ALPHA_RATE_LABELS = ALPHA_RATE_DESIRED.labels
_STATE_LABELS = STATE.labels


def _loop_constants(system) -> tuple:
    """Port indices of ``α_d``, ``α̇_d``, the state and ``α̈_d`` (-1 if the system has no such
    port) and the gains ``(Kp, Kd)``, read once per system (kept as
    ``system._actuator_loop_constants``: each attribute read of a Drake system goes through
    pybind, about 6 times a plain object's read)."""
    constants = system.__dict__.get("_actuator_loop_constants")
    if constants is None:  # (the first call)
        feedforward = getattr(system, "alpha_acceleration_port", None)
        ports = (system.alpha_desired_port, system.alpha_rate_port, system.state_port)
        constants = tuple(int(port.get_index()) for port in ports) + (
            int(feedforward.get_index()) if feedforward is not None else -1,
            system.kp, system.kd)
        system._actuator_loop_constants = constants
    return constants


def pd_command(system, context, inputs: tuple | None = None
               ) -> tuple[tuple, np.ndarray, list]:
    """``(u, state, entries)``: ``u = Kp (α_d − α) + Kd (α̇_d − α̇) [+ α̈_d]`` [rad/s²]
    (eq. 33) as a pair of scalars ``(u_D, u_P)``, from the ports of
    :func:`declare_actuator_loop_ports` and the gains ``system.kp``, ``system.kd``; ``state``
    the state input's value and ``entries`` its ``tolist()`` (checked finite).

    If ``system.alpha_acceleration_port`` exists and is connected (or fixed), its value
    ``α̈_d`` [rad/s²] is added: ``u = α̈_d + Kd ė + Kp e``, so that ``α̈ = u`` gives the error
    dynamics ``ë + Kd ė + Kp e = 0`` exactly (not merely for a constant ``α_d``).

    ``inputs``: the input ports' values by port index (None for a port without a value), as
    ``caching`` passes them; None: the ports are evaluated here."""
    try:  # (an attribute read: no call; try costs nothing unless it raises)
        i, j, k, m, kp, kd = system._actuator_loop_constants
    except AttributeError:
        i, j, k, m, kp, kd = _loop_constants(system)
    if inputs is None:
        feedforward = getattr(system, "alpha_acceleration_port", None)
        alpha_desired = system.alpha_desired_port.Eval(context)
        alpha_rate = system.alpha_rate_port.Eval(context)
        state = system.state_port.Eval(context)
        acceleration = (feedforward.Eval(context) if feedforward is not None
                        and feedforward.HasValue(context) else None)
    else:
        alpha_desired, alpha_rate, state = inputs[i], inputs[j], inputs[k]
        acceleration = inputs[m] if m >= 0 else None  # m < 0: the block has no such port
    # On Python scalars (floats or AutoDiffXd): numpy's per-call cost dominates on 2-vectors.
    desired_D, desired_P = finite_scalars("alpha_desired input", alpha_desired, context,
                                          _ALPHA_DESIRED_LABELS)
    rate_D, rate_P = finite_scalars("alpha_rate_desired input", alpha_rate, context,
                                    _ALPHA_RATE_LABELS)
    x = shared_finite_scalars("state input", state, context, _STATE_LABELS)
    # Unpacked (dynamics.StateIndex order): cheaper than two slices of the list.
    _, _, _, _, _, _, alpha_D, alpha_P, _, _, _, alpha_D_dot, alpha_P_dot = x
    command_D = kp * (desired_D - alpha_D) + kd * (rate_D - alpha_D_dot)
    command_P = kp * (desired_P - alpha_P) + kd * (rate_P - alpha_P_dot)
    if acceleration is not None:
        accel_D, accel_P = acceleration.tolist()
        command_D, command_P = command_D + accel_D, command_P + accel_P
    return (command_D, command_P), state, x
