"""Physical parameters of the pendulum-driven spherical robot.

One place for every number of the model. SI units throughout: metres, kilograms, kg·m²,
seconds, radians. Each inertia is three principal moments about the body's own centre of mass,
expressed in the body's own frame, whose axes are aligned with the joint axes (MODEL.md,
"Mechanism and frames"). The shell's and the spar's centres of mass are at the sphere centre O;
the pendulum's is at ``(0, 0, -pendulum_offset)`` in its frame P.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence, Set
from typing import Any

from .validation import require, require_finite, require_positive_fields, to_float

__all__ = ["RobotParams"]

_INERTIA_FIELDS = ("shell_inertia", "spar_inertia", "pendulum_inertia")
_MASS_FIELDS = ("shell_mass", "spar_mass", "pendulum_mass")
_FRICTION_FIELDS = ("spar_viscous", "pendulum_viscous", "spar_coulomb", "pendulum_coulomb")
_TORQUE_LIMIT_FIELDS = ("spar_torque_limit", "pendulum_torque_limit")
_MAX_SPEED_FIELDS = ("spar_max_speed", "pendulum_max_speed")


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Parameters of the robot (SI units); validated on construction.

    Fields:
        radius: shell radius r [m], > 0.
        shell_mass, spar_mass, pendulum_mass: masses [kg], > 0.
        shell_inertia, spar_inertia, pendulum_inertia: principal moments (Ixx, Iyy, Izz)
            [kg·m²] about each body's centre of mass, in the body's frame. Each > 0 and
            physically realisable (triangle inequality Ixx <= Iyy + Izz, etc.).
        pendulum_offset: d, distance from the sphere centre to the pendulum's centre of mass [m],
            0 < d < radius.
        gravity: g [m/s²], > 0.
        spar_viscous, pendulum_viscous: viscous joint friction b [N·m·s/rad], >= 0.
        spar_coulomb, pendulum_coulomb: Coulomb joint friction c [N·m], >= 0.
        coulomb_smoothing: ε [rad/s], > 0. The Coulomb torque is ``c·tanh(α̇/ε)``, a smooth
            stand-in for ``c·sign(α̇)`` that keeps the ODE non-stiff (MODEL.md, Dynamics).
        spar_torque_limit, pendulum_torque_limit: the motors' peak torques [N·m], > 0. The
            plant applies at most these (a real motor cannot give more), and stage 2 clips
            its command to them unless told a lower limit.
        spar_max_speed, pendulum_max_speed: the motors' rated no-load speeds [rad/s], >= 0
            (0: not rated). Used by ``spherobot check`` (rolling about the spar axis turns
            the spar motor at v / r); not enforced by the plant.

    Raises:
        ValueError: naming the field, its value and the allowed range.
    """

    radius: float = 0.2
    shell_mass: float = 1.5
    shell_inertia: tuple[float, float, float] = (0.04, 0.04, 0.04)
    spar_mass: float = 0.5
    spar_inertia: tuple[float, float, float] = (0.002, 0.004, 0.004)
    pendulum_mass: float = 2.0
    pendulum_offset: float = 0.12
    pendulum_inertia: tuple[float, float, float] = (0.001, 0.001, 0.001)
    gravity: float = 9.81
    spar_viscous: float = 0.01
    pendulum_viscous: float = 0.01
    spar_coulomb: float = 0.0
    pendulum_coulomb: float = 0.0
    coulomb_smoothing: float = 0.01
    spar_torque_limit: float = 5.0
    pendulum_torque_limit: float = 5.0
    spar_max_speed: float = 0.0
    pendulum_max_speed: float = 0.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name in _INERTIA_FIELDS:
                object.__setattr__(self, field.name, _as_inertia(field.name, value))
            else:
                object.__setattr__(self, field.name, _as_finite_float(field.name, value))
        require_positive_fields(self, ("radius", "gravity", "coulomb_smoothing", *_MASS_FIELDS,
                                       *_TORQUE_LIMIT_FIELDS))
        require_positive_fields(self, (*_FRICTION_FIELDS, *_MAX_SPEED_FIELDS), allow_zero=True)
        d = self.pendulum_offset
        _require("pendulum_offset", 0.0 < d < self.radius, d,
                 f"0 < pendulum_offset < radius = {self.radius}")

    @property
    def total_mass(self) -> float:
        """M = m_S + m_D + m_P [kg]."""
        return self.shell_mass + self.spar_mass + self.pendulum_mass

    @property
    def torque_limits(self) -> tuple[float, float]:
        """``(spar_torque_limit, pendulum_torque_limit)`` [N·m]."""
        return (self.spar_torque_limit, self.pendulum_torque_limit)

    @property
    def max_speeds(self) -> tuple[float, float]:
        """``(spar_max_speed, pendulum_max_speed)`` [rad/s]; 0 means not rated."""
        return (self.spar_max_speed, self.pendulum_max_speed)

    @classmethod
    def preset(cls, name: str) -> RobotParams:
        """A packaged robot by name (``spherobot robots`` lists them; see ``presets.py``)."""
        from .presets import load_preset
        return load_preset(name).params

    def replace(self, **changes: Any) -> RobotParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def scaled(self, factor: float) -> RobotParams:
        """A copy with every mass and inertia multiplied by ``factor`` (for mismatch studies)."""
        changes: dict[str, Any] = {name: getattr(self, name) * factor for name in _MASS_FIELDS}
        changes.update({name: tuple(v * factor for v in getattr(self, name))
                        for name in _INERTIA_FIELDS})
        return self.replace(**changes)

    def to_yaml(self) -> str:
        """YAML text of these parameters (Drake's ``yaml_dump_typed``)."""
        from pydrake.common.yaml import yaml_dump_typed
        return yaml_dump_typed(_yaml_schema()(**_as_plain_dict(self)))

    @classmethod
    def from_yaml(cls, text: str | None = None, *, filename: str | None = None,
                  child_name: str | None = None) -> RobotParams:
        """Load from YAML text or a file (the project's loader,
        :func:`~spherobot_drake.yaml_loader.load_typed`, on Drake's ``yaml_load_typed``).

        Missing keys keep their defaults; ``child_name`` loads one top-level key's sub-document.

        Raises:
            ConfigError: (a ``ValueError``) an empty document, an unknown key, a wrong type or
                an invalid value, naming it; ``ConfigFileError`` (also an ``OSError``) for a
                file that cannot be read.
        """
        from .yaml_loader import ConfigError, load_typed
        source = "robot parameters YAML" + ("" if filename is None else f" {filename}")
        loaded = load_typed(_yaml_schema(), text=text, filename=filename,
                            child_name=child_name, source=source)
        try:
            return cls(**dataclasses.asdict(loaded))
        except ValueError as error:
            raise ConfigError(f"{source}: {error}") from None


def load_params_yaml(*, text: str | None = None, filename: str | None = None,
                     child_name: str | None = None) -> RobotParams:
    """Old name of :meth:`RobotParams.from_yaml` (kept for callers of today)."""
    return RobotParams.from_yaml(text, filename=filename, child_name=child_name)


def params_yaml_schema() -> type:
    """The mutable dataclass mirror of :class:`RobotParams` used for YAML (lists, not tuples)."""
    return _yaml_schema()


_SCHEMA_CACHE: list[type] = []


def _yaml_schema() -> type:
    if not _SCHEMA_CACHE:
        defaults = RobotParams()
        fields = []
        for field in dataclasses.fields(RobotParams):
            value = getattr(defaults, field.name)
            if field.name in _INERTIA_FIELDS:
                fields.append((field.name, list[float],
                               dataclasses.field(default_factory=lambda v=value: list(v))))
            else:
                fields.append((field.name, float, dataclasses.field(default=value)))
        _SCHEMA_CACHE.append(dataclasses.make_dataclass("RobotParamsYaml", fields))
    return _SCHEMA_CACHE[0]


def _as_plain_dict(params: RobotParams) -> dict[str, Any]:
    return {field.name: (list(getattr(params, field.name)) if field.name in _INERTIA_FIELDS
                         else getattr(params, field.name))
            for field in dataclasses.fields(params)}


def _require(name: str, ok: bool, value: Any, allowed: str) -> None:
    require(ok, f"RobotParams.{name}", value, allowed)


def _as_finite_float(name: str, value: Any) -> float:
    return require_finite(f"RobotParams.{name}", value)


def _as_inertia(name: str, value: Any) -> tuple[float, float, float]:
    allowed = "three finite principal moments > 0 with each <= the sum of the other two"
    # Sets and mappings have no order (or the wrong elements), so they cannot name Ixx, Iyy, Izz.
    if isinstance(value, (str, bytes, Mapping, Set)) or not isinstance(
            value, Sequence) and not hasattr(value, "__len__"):
        _require(name, False, value, allowed)
    try:
        moments = [to_float(m) for m in value]
    except TypeError:  # e.g. a 0-d numpy array
        moments = []
    _require(name, len(moments) == 3 and None not in moments, value, allowed)
    _require(name, all(math.isfinite(m) and m > 0.0 for m in moments), value, allowed)
    a, b, c = moments
    tolerance = 1e-12 * (a + b + c)
    _require(name, a <= b + c + tolerance and b <= a + c + tolerance and c <= a + b + tolerance,
             value, allowed + " (triangle inequality)")
    return (a, b, c)
