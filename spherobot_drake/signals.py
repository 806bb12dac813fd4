"""Every signal of the closed loop, described once: its entries' names and units.

Pure Python (no numpy, no Drake), so the numerical core, the blocks, the logs, the CSV writer
and the analysis all read their names from here (in the spirit of Drake's
``named_vector`` with ``doc_units``). Derived from these descriptions:

* ``dynamics.StateIndex`` and ``dynamics.STATE_SIZE`` (entry positions in :data:`STATE`);
* ``plant.STATE_NAMES`` (``STATE.labels``: ``"x [m]"``, ``"qw"``, ...);
* the CSV columns of ``cli.signal_columns`` (``Signal.column_labels``, ``"qw [-]"``);
* the analysis models' input names (``analysis.models``);
* the labels the blocks put in a non-finite-signal error (``validation.check_finite``);
* which block and port each logged signal comes from (:data:`LOGGED`, the loggers of
  ``closed_loop.build_closed_loop`` and the arrays of ``SimulationResult``).

One spelling of units throughout: ``m``, ``m/s``, ``m/s^2``, ``rad``, ``rad/s``,
``rad/s^2``, ``N*m``, ``N``, ``s``; ``""`` for a dimensionless entry (shown as ``[-]`` in the CSV
header). Frames: positions, velocities, accelerations and the tilt vector in the inertial
frame I; ``omega_*`` is the shell's angular velocity expressed in I (README, "Conventions").
"""

from __future__ import annotations

import dataclasses
import functools

__all__ = ["Entry", "Signal", "TIME", "STATE", "GAMMA", "GAMMA_DOT", "REFERENCE", "TILT",
           "TILT_VECTOR", "ACCELERATION_DESIRED", "ALPHA_DESIRED", "ALPHA_RATE_DESIRED",
           "ALPHA_ACCELERATION_DESIRED", "POINTING_ERROR", "ANGLE_MAPPER_STATE", "ACTUATION",
           "ACTUATION_DEMANDED", "TASK_SPACE_STATE", "SLIP_VELOCITY", "NORMAL_FORCE", "LOGGED",
           "SIGNALS", "signal", "split_columns"]


@dataclasses.dataclass(frozen=True)
class Entry:
    """One entry of a vector signal: its name and unit (``""`` when dimensionless)."""

    name: str
    unit: str = ""

    @property
    def label(self) -> str:
        """``"name [unit]"``, or the bare name when dimensionless (``"qw"``)."""
        return f"{self.name} [{self.unit}]" if self.unit else self.name

    @property
    def column_label(self) -> str:
        """``"name [unit]"`` with ``[-]`` for a dimensionless entry (CSV headers)."""
        return f"{self.name} [{self.unit or '-'}]"


@dataclasses.dataclass(frozen=True)
class Signal:
    """A vector signal of the loop: ``name`` (its port or log name), its entries and what it
    is. ``source``: ``(subsystem, output port)`` in ``closed_loop.build_closed_loop`` for the
    signals that are logged, else None."""

    name: str
    entries: tuple[Entry, ...]
    description: str
    source: tuple[str, str] | None = None

    @property
    def size(self) -> int:
        """Number of entries."""
        return len(self.entries)

    @property
    def names(self) -> tuple[str, ...]:
        """The entries' names without units (``"x"``, ``"qw"``, ...)."""
        return tuple(entry.name for entry in self.entries)

    @functools.cached_property  # read by the blocks' finiteness checks at every evaluation
    def labels(self) -> tuple[str, ...]:
        """``"name [unit]"`` per entry (bare name when dimensionless)."""
        return tuple(entry.label for entry in self.entries)

    @property
    def column_labels(self) -> tuple[str, ...]:
        """``"name [unit]"`` per entry, ``[-]`` when dimensionless (CSV headers)."""
        return tuple(entry.column_label for entry in self.entries)

    def index(self, name: str) -> int:
        """Position of the entry called ``name``; ``KeyError`` naming the valid ones."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"signal {self.name!r} has no entry {name!r}; entries: "
                           f"{', '.join(self.names)}") from None

    def span(self, first: str, last: str) -> slice:
        """The slice from entry ``first`` to entry ``last``, both included."""
        return slice(self.index(first), self.index(last) + 1)


def _entries(*pairs: tuple[str, str]) -> tuple[Entry, ...]:
    return tuple(Entry(name, unit) for name, unit in pairs)


def _rates(entries: tuple[Entry, ...], suffix: str = "_dot") -> tuple[Entry, ...]:
    """The time derivatives of ``entries``: ``name + suffix``, unit divided by seconds."""
    return tuple(Entry(e.name + suffix, f"{e.unit}/s" if e.unit else "1/s") for e in entries)


#: Simulated time.
TIME = Signal("t", _entries(("t", "s")), "simulated time")

#: The plant's continuous state (13), ``dynamics.StateIndex``; output ``state`` of the plant.
STATE = Signal(
    "state",
    _entries(("x", "m"), ("y", "m"), ("qw", ""), ("qx", ""), ("qy", ""), ("qz", ""),
             ("alpha_D", "rad"), ("alpha_P", "rad"), ("omega_x", "rad/s"),
             ("omega_y", "rad/s"), ("omega_z", "rad/s"), ("alpha_D_dot", "rad/s"),
             ("alpha_P_dot", "rad/s")),
    "plant state: sphere centre (x, y) in I, unit quaternion of R_IS, actuator angles, the "
    "shell's angular velocity expressed in I, actuator rates",
    source=("plant", "state"))

#: The paper's generalised coordinates γ (eq. 1); output ``gamma`` of the plant.
GAMMA = Signal(
    "gamma",
    _entries(("x", "m"), ("y", "m"), ("phi", "rad"), ("theta", "rad"), ("psi", "rad"),
             ("alpha_D", "rad"), ("alpha_P", "rad")),
    "the paper's γ = [x, y, φ, θ, ψ, α_D, α_P] (eq. 1), XYZ Euler angles of R_IS")

#: γ̇ (eq. 1); output ``gamma_dot`` of the plant (singular at cos θ = 0).
GAMMA_DOT = Signal("gamma_dot", _rates(GAMMA.entries), "the rate of γ")

#: Reference (6) from the reference source to the task-space block.
REFERENCE = Signal(
    "reference",
    _entries(("p_ref_x", "m"), ("p_ref_y", "m"), ("v_ref_x", "m/s"), ("v_ref_y", "m/s"),
             ("a_ref_x", "m/s^2"), ("a_ref_y", "m/s^2")),
    "reference position, velocity and acceleration in I",
    source=("reference", "reference"))

#: The polar tilt (β1, β2) (eq. 17–18); task space output ``tilt``, logged as ``beta``.
TILT = Signal("beta", _entries(("beta1", "rad"), ("beta2", "rad")),
              "pendulum tilt: magnitude β1 and direction β2 (eq. 17–18)",
              source=("task_space", "tilt"))

#: The tilt as a horizontal vector β1 (−sin β2, cos β2); task space output ``tilt_vector``.
TILT_VECTOR = Signal("tilt_vector", _entries(("t_x", "rad"), ("t_y", "rad")),
                     "tilt vector β1 (−sin β2, cos β2) in I, along a_d")

#: Desired acceleration a_d = (u_d, v_d) before the tilt limit; task space output.
ACCELERATION_DESIRED = Signal(
    "acceleration_desired", _entries(("a_desired_x", "m/s^2"), ("a_desired_y", "m/s^2")),
    "desired acceleration a_d in I (eq. 19), before the tilt limit",
    source=("task_space", "acceleration_desired"))

#: Desired actuator angles (eq. 20–28); angle mapper output, stage-2 input.
ALPHA_DESIRED = Signal(
    "alpha_desired", _entries(("alpha_D_desired", "rad"), ("alpha_P_desired", "rad")),
    "desired actuator angles (α_D,d, α_P,d) (eq. 20–28)",
    source=("angle_mapper", "alpha_desired"))

#: Desired actuator rates; angle mapper output, stage-2 input.
ALPHA_RATE_DESIRED = Signal(
    "alpha_rate_desired",
    _entries(("alpha_D_dot_desired", "rad/s"), ("alpha_P_dot_desired", "rad/s")),
    "desired actuator rates (α̇_D,d, α̇_P,d)")

#: Desired actuator accelerations; robust angle mapper output, fed forward by stage 2 (PFL).
ALPHA_ACCELERATION_DESIRED = Signal(
    "alpha_acceleration_desired",
    _entries(("alpha_D_ddot_desired", "rad/s^2"), ("alpha_P_ddot_desired", "rad/s^2")),
    "desired actuator accelerations (α̈_D,d, α̈_P,d), the robust mapper's state derivative")

#: The angle mapper's pointing error: the angle between the pendulum axis its α_d gives and
#: the desired one (zero in the paper mode).
POINTING_ERROR = Signal("pointing_error", _entries(("pointing_error", "rad"),),
                        "angle between the pendulum axis of α_d and the desired axis",
                        source=("angle_mapper", "pointing_error"))

#: The robust angle mapper's continuous state (α_d, α̇_d).
ANGLE_MAPPER_STATE = Signal(
    "angle_mapper_state",
    _entries(("alpha_D_d", "rad"), ("alpha_P_d", "rad"), ("alpha_D_d_dot", "rad/s"),
             ("alpha_P_d_dot", "rad/s")),
    "the robust angle mapper's state: desired actuator angles and rates")

#: Motor torques after saturation; stage-2 output ``actuation``, plant input, logged as
#: ``torque``.
ACTUATION = Signal("torque", _entries(("tau_D", "N*m"), ("tau_P", "N*m")),
                   "motor torques (τ_D, τ_P) on the relative joint angles, after saturation",
                   source=("actuator_controller", "actuation"))

#: Motor torques before saturation; stage-2 output ``actuation_demanded``.
ACTUATION_DEMANDED = Signal(
    "torque_demanded", _entries(("tau_D_demanded", "N*m"), ("tau_P_demanded", "N*m")),
    "motor torques stage 2 asks for, before saturation",
    source=("actuator_controller", "actuation_demanded"))

#: The task-space block's continuous state in velocity mode: the integral ξ, then the
#: derivative filter's state z (only when its Kd > 0).
TASK_SPACE_STATE = Signal(
    "task_space_state",
    _entries(("xi_x", "m"), ("xi_y", "m"), ("z_vx", "m/s"), ("z_vy", "m/s")),
    "velocity-mode integral of the velocity error and the derivative filter's state")

#: The contact plant's slip: in-plane velocity of the shell's material point at the contact.
SLIP_VELOCITY = Signal(
    "slip_velocity", _entries(("slip_x", "m/s"), ("slip_y", "m/s")),
    "contact plant: velocity of the shell's material point at the contact point, in the "
    "ground plane (zero when rolling without slip)", source=("plant", "slip_velocity"))

#: The contact plant's normal force on the shell.
NORMAL_FORCE = Signal("normal_force", _entries(("f_normal", "N"),),
                      "contact plant: the ground's normal force on the shell",
                      source=("plant", "normal_force"))

#: Every signal, by name.
SIGNALS: dict[str, Signal] = {s.name: s for s in (
    TIME, STATE, GAMMA, GAMMA_DOT, REFERENCE, TILT, TILT_VECTOR, ACCELERATION_DESIRED,
    ALPHA_DESIRED, ALPHA_RATE_DESIRED, ALPHA_ACCELERATION_DESIRED, POINTING_ERROR,
    ANGLE_MAPPER_STATE, ACTUATION, ACTUATION_DEMANDED, TASK_SPACE_STATE, SLIP_VELOCITY,
    NORMAL_FORCE)}

#: The logged signals, in logging order: name -> (subsystem, output port). A signal whose
#: port a block lacks is not logged (slip and normal force exist on the contact plant only).
LOGGED: dict[str, tuple[str, str]] = {
    s.name: s.source for s in (STATE, REFERENCE, TILT, ACCELERATION_DESIRED, ALPHA_DESIRED,
                               POINTING_ERROR, ACTUATION, ACTUATION_DEMANDED, SLIP_VELOCITY,
                               NORMAL_FORCE)}


def signal(name: str) -> Signal:
    """The signal called ``name``; ``KeyError`` naming the valid names."""
    try:
        return SIGNALS[name]
    except KeyError:
        raise KeyError(f"unknown signal {name!r}; signals: {', '.join(SIGNALS)}") from None


def split_columns(times, data, layout: tuple[tuple[str, int], ...]) -> dict:
    """Signal name -> ``(times (N,) [s], values (N, size))`` from samples of the logged signals
    stacked side by side: ``data`` (N, Σ size) holds the signals of ``layout`` (``(name,
    size)`` pairs) in that order, as a ``Multiplexer`` of their ports gives them (the step
    recorder's samples, ``simulate``'s one logger)."""
    logs, start = {}, 0
    for name, size in layout:
        logs[name] = (times, data[:, start:start + size])
        start += size
    return logs
