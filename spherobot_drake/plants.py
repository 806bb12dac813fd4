"""Which plant a run uses: the no-slip plant or the contact plant, and the terrain for both.

``PlantConfig`` is the ``plant:`` section of the YAML run config and what
``simulate(..., plant=...)`` and ``spherobot simulate --plant`` choose::

    plant:
      kind: contact            # or no_slip (default)
      terrain: {friction: 0.5, slope: 0.0873, downhill_direction: 0.0}
      contact: {time_step: 0.001, contact_model: point}
"""

# No `from __future__ import annotations`: yaml_load_typed needs real field types.
import dataclasses

from pydrake.systems.framework import System

from .contact_plant import ContactPlantConfig, ContactRobotPlant
from .params import RobotParams
from .plant import SphericalRobotPlant
from .terrain import Terrain

__all__ = ["PlantConfig", "PLANT_KINDS", "make_plant", "plant_config", "plant_time_step",
           "describe_steps", "samples_on_updates", "controller_sample_period"]

#: The plants: ``no_slip`` (exact rolling, numpy core) and ``contact`` (Drake's contact engine).
PLANT_KINDS = ("no_slip", "contact")


@dataclasses.dataclass
class PlantConfig:
    """The plant of a run.

    Fields:
        kind: ``"no_slip"`` (:class:`SphericalRobotPlant`) or ``"contact"``
            (:class:`ContactRobotPlant`).
        terrain: the ground: slope (both plants) and friction (the contact plant).
        contact: the contact plant's time step and contact model.
    """

    kind: str = "no_slip"
    terrain: Terrain = dataclasses.field(default_factory=Terrain)
    contact: ContactPlantConfig = dataclasses.field(default_factory=ContactPlantConfig)

    def validate(self) -> "PlantConfig":
        """Raise ``ValueError`` naming a bad field and the allowed values; return ``self``."""
        if self.kind not in PLANT_KINDS:
            raise ValueError(f"PlantConfig.kind = {self.kind!r} is unknown; allowed: "
                             f"{', '.join(PLANT_KINDS)}")
        self.terrain.validate()
        self.contact.validate()
        return self


def plant_config(plant: str | PlantConfig | None) -> PlantConfig:
    """A validated :class:`PlantConfig` from a kind name, a config or None (no-slip, flat)."""
    if plant is None:
        return PlantConfig()
    if isinstance(plant, str):
        return PlantConfig(kind=plant).validate()
    if isinstance(plant, PlantConfig):
        return plant.validate()
    raise ValueError(f"plant must be one of {', '.join(PLANT_KINDS)} or a PlantConfig; got "
                     f"{type(plant).__name__}")


def make_plant(params: RobotParams, plant: str | PlantConfig | None = None,
               torque_limits=None) -> System:
    """The plant a :class:`PlantConfig` describes, for ``build_closed_loop(..., plant=...)``.

    ``torque_limits``: the contact plant's actuator effort limits [N·m] (the model file's).
    """
    config = plant_config(plant)
    if config.kind == "contact":
        return ContactRobotPlant(params, config.contact, config.terrain, torque_limits)
    return SphericalRobotPlant(params, config.terrain)


def plant_time_step(plant: System) -> float:
    """The plant's discrete time step [s]: the contact plant's ``time_step``, 0 for the
    no-slip plant (continuous: integrated by the simulator's integrator)."""
    return float(plant.config.time_step) if isinstance(plant, ContactRobotPlant) else 0.0


def controller_sample_period(plant: System) -> float:
    """The period [s] at which the controller blocks' states are sampled in ``plant``'s loop:
    the contact plant's time step when its ``sample_controllers`` is on (the default), else
    0 (continuous states, integrated by the simulator; always for the no-slip plant)."""
    if isinstance(plant, ContactRobotPlant) and plant.config.sample_controllers:
        return float(plant.config.time_step)
    return 0.0


def samples_on_updates(plant: System, period: float) -> bool:
    """Whether ``period`` [s] is a whole number (>= 1) of a discrete plant's time steps (False
    for a continuous plant). Then samples every ``period`` fall on the plant's updates,
    where the integrator's steps end anyway, so periodic logging cuts no step: ``simulate``
    logs such a run periodically instead of logging every 1 ms update and resampling."""
    step = plant_time_step(plant)
    if step <= 0.0 or period < step:
        return False
    ratio = period / step
    return abs(ratio - round(ratio)) <= 1e-9 * ratio


def describe_steps(statistics: dict) -> str:
    """How a run advanced, from ``SimulationResult.statistics``: ``"N steps"`` of the
    integrator for a continuous plant. For a discrete one (``plant_time_step`` > 0) its
    updates (``plant_updates``, the plant's steps after initialisation):
    ``"N updates of the 1 ms contact plant, controllers sampled at its step"`` when the
    integrator had nothing to carry (the default), else ``"N updates of the 1 ms contact
    plant, M integrator steps between them"`` (continuous states left: the controllers'
    with ``sample_controllers`` off, a state predictor's)."""
    steps = statistics.get("steps", "?")
    step = statistics.get("plant_time_step", 0.0)
    if step > 0.0:
        updates = (f"{statistics.get('plant_updates', '?')} updates of the "
                   f"{1e3 * step:g} ms contact plant")
        if steps == 0:
            return f"{updates}, controllers sampled at its step"
        return f"{updates}, {steps} integrator steps between them"
    return f"{steps} steps"
