"""The robot on Drake's contact engine: a ``MultibodyPlant`` + ``SceneGraph`` diagram that swaps
in for :class:`~spherobot_drake.plant.SphericalRobotPlant`.

Inside (subsystem names in quotes)::

    actuation --> "multibody_plant" (discrete, SAP) --state, contact_results-->
        "state_outputs" --> state, gamma, gamma_dot, slip_velocity, normal_force
                 "scene_graph" <--> "multibody_plant";  query (for MeshcatVisualizer)

The robot is the model file (``model_file.py``: shell, spar, pendulum, joints with damping,
actuators with the torque limits as effort limits, a collision sphere) parsed into the plant;
the ground is a half-space through the world origin, tilted by the terrain's slope
(``terrain.py``), with the terrain's friction coefficient. Nothing enforces rolling: the shell
rolls, slips or bounces as the contact forces say.

Ports (the no-slip plant's, plus two):
    input ``actuation`` (2): ``(τ_D, τ_P)`` [N·m], clamped by Drake to the effort limits.
    output ``state`` (13): ``dynamics.StateIndex`` layout in the ground frame G: sphere centre
        (x, y), quaternion of ``R_GS``, actuator angles, ``ω_S`` in G, actuator rates.
    output ``gamma`` (7), ``gamma_dot`` (7): the paper's coordinates (eq. 1) of that state.
    output ``slip_velocity`` (2) [m/s]: the velocity, in the ground plane (G's x, y), of the
        shell's material point at the contact point (zero when rolling without slip).
    output ``normal_force`` (1) [N]: the ground's normal force on the shell (0 in the air).
    output ``query``: SceneGraph's query object (for ``MeshcatVisualizer``).
The ``MultibodyPlant``'s step is a periodic discrete update (its output ports are live, not
sampled: ``use_sampled_output_ports=False``), the event kind of the controllers' sampled states
(``control/sampled_state.py``): plant and controllers advance together from one evaluation
of the loop. ``state``, ``gamma`` and ``gamma_dot`` depend on the discrete state only (no
direct feedthrough). ``slip_velocity`` and ``normal_force`` come from the contact results of
the step that starts at the present state, under the present actuation (direct feedthrough
from ``actuation``): Drake caches that solve, and the next update uses the same one, so
logging them costs no extra contact solve.
"""

# No `from __future__ import annotations`: yaml_load_typed needs real field types.
import dataclasses
import logging
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    HalfSpace,
    ProximityProperties,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ContactResults,
    CoulombFriction,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem, ValueProducer

from .control.actuator_loop import TorqueLimits
from .dynamics import STATE_SIZE, RobotModel
from .model_file import ContactProperties, add_robot_model
from .multibody_state import RobotMultibody
from .paper_model import gamma_from_state, state_from_gamma
from .params import RobotParams
from .signals import STATE
from .terrain import Terrain
from .validation import check_finite, require_plant_state, require_positive_finite

__all__ = ["ContactPlantConfig", "ContactRobotPlant", "CONTACT_MODELS"]

class _NoDeformableHalfSpaceWarning(logging.Filter):
    """Drop Drake's warning that deformable bodies cannot touch a half-space (there are none
    here; SceneGraph prints it whenever a context of the contact plant is made)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "half spaces are not currently supported for deformable" not in record.getMessage()


logging.getLogger("drake").addFilter(_NoDeformableHalfSpaceWarning())

#: Contact models: Drake's point contact, or hydroelastic (compliant sphere, rigid ground).
CONTACT_MODELS = ("point", "hydroelastic")


@dataclasses.dataclass
class ContactPlantConfig:
    """Settings of the contact plant (SI units).

    Fields:
        time_step: the discrete plant's period [s], 0 < time_step <= 0.01.
        contact_model: ``"point"`` or ``"hydroelastic"``.
        point_stiffness: point-contact stiffness [N/m], > 0 (sinkage ``M g / k``: 0.4 mm
            for the default robot).
        hydroelastic_modulus: the shell's hydroelastic modulus [Pa], > 0.
        relaxation_time: SAP's dissipation time scale [s], >= 0.
        sample_controllers: True (default): the controller blocks' own states (stage 1's
            integral, the mapper's ``(α_d, α̇_d)``) are sampled at the plant's step, one
            evaluation of the loop per update (``control/sampled_state.py``); False: they
            are continuous, integrated by the simulator's integrator between the updates.
    """

    time_step: float = 1e-3
    contact_model: str = "point"
    point_stiffness: float = 1.0e5
    hydroelastic_modulus: float = 5.0e7
    relaxation_time: float = 0.01
    sample_controllers: bool = True

    def validate(self) -> "ContactPlantConfig":
        """Raise ``ValueError`` naming a bad field and its allowed range; return ``self``."""
        step = require_positive_finite("ContactPlantConfig.time_step", self.time_step)
        if step > 0.01:
            raise ValueError(f"ContactPlantConfig.time_step = {self.time_step!r} is invalid; "
                             "allowed: 0 < time_step <= 0.01 s")
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(f"ContactPlantConfig.contact_model = {self.contact_model!r} is "
                             f"unknown; allowed: {', '.join(CONTACT_MODELS)}")
        require_positive_finite("ContactPlantConfig.point_stiffness", self.point_stiffness)
        require_positive_finite("ContactPlantConfig.hydroelastic_modulus",
                                self.hydroelastic_modulus)
        require_positive_finite("ContactPlantConfig.relaxation_time", self.relaxation_time,
                                allow_zero=True)
        if not isinstance(self.sample_controllers, bool):
            raise ValueError(f"ContactPlantConfig.sample_controllers = "
                             f"{self.sample_controllers!r} is invalid; allowed: true or false")
        return self

    def contact_properties(self, friction: float) -> ContactProperties:
        """The collision sphere's properties with friction coefficient ``friction``; the
        hydroelastic ones only for hydroelastic contact (point contact never reads them)."""
        return ContactProperties(friction=friction, point_stiffness=self.point_stiffness,
                                 hydroelastic_modulus=self.hydroelastic_modulus,
                                 relaxation_time=self.relaxation_time,
                                 hydroelastic=self.contact_model == "hydroelastic")


class _StateOutputs(LeafSystem):
    """Drake's ``[q; v]`` and contact results -> the project's outputs (module docstring).

    ``state`` is computed once per plant update (every block and the run monitor read it);
    ``gamma`` and ``gamma_dot`` share one ``gamma_from_state`` of it, ``slip_velocity`` and
    ``normal_force`` one reading of the contact results (cache entries)."""

    def __init__(self, robot: RobotMultibody, model: RobotModel) -> None:
        super().__init__()
        self.robot, self.model = robot, model
        n = robot.plant.num_positions() + robot.plant.num_velocities()
        self.state_in = self.DeclareVectorInputPort("multibody_state", n)
        self.contact_in = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        on_state = {self.input_port_ticket(self.state_in.get_index())}
        on_both = on_state | {self.input_port_ticket(self.contact_in.get_index())}
        self.state_out = self.DeclareVectorOutputPort("state", STATE_SIZE, self._calc_state,
                                                      prerequisites_of_calc=on_state)
        self.gamma_cache = self.DeclareCacheEntry(
            "(gamma, gamma_dot)", ValueProducer(allocate=AbstractValue.Make(None).Clone,
                                                calc=self._calc_gammas), on_state)
        self.contact_cache = self.DeclareCacheEntry(
            "(contact point, normal force)", ValueProducer(
                allocate=AbstractValue.Make(None).Clone, calc=self._calc_contact), on_both)
        self.DeclareVectorOutputPort("gamma", 7, self._calc_gamma,
                                     prerequisites_of_calc={self.gamma_cache.ticket()})
        self.DeclareVectorOutputPort("gamma_dot", 7, self._calc_gamma_dot,
                                     prerequisites_of_calc={self.gamma_cache.ticket()})
        self.DeclareVectorOutputPort("slip_velocity", 2, self._calc_slip,
                                     prerequisites_of_calc={self.contact_cache.ticket()})
        self.DeclareVectorOutputPort("normal_force", 1, self._calc_normal_force,
                                     prerequisites_of_calc={self.contact_cache.ticket()})

    def _calc_state(self, context, output) -> None:
        x = self.state_in.Eval(context)
        values = x.tolist()
        state = self.robot.state_from_multibody(x, values)
        # The state is finite when [q; v] is; a sum of finite floats is finite unless it
        # overflows (check_finite then looks at each entry of the state).
        if not math.isfinite(sum(values)):
            check_finite("contact plant state", state, context, STATE.labels)
        output.SetFromVector(state)

    def _calc_gammas(self, context, value) -> None:
        value.set_value(gamma_from_state(self.model, self.state_out.Eval(context)))

    def _calc_gamma(self, context, output) -> None:
        output.SetFromVector(self.gamma_cache.Eval(context)[0])

    def _calc_gamma_dot(self, context, output) -> None:
        output.SetFromVector(self.gamma_cache.Eval(context)[1])

    def contact(self, context) -> tuple[np.ndarray, float]:
        """``(contact point in W [m], normal force [N])``; the lowest point of the sphere and
        0 when nothing touches. Several contacts (hydroelastic patches, pairs) are combined:
        forces summed, points weighted by their normal force."""
        return self.contact_cache.Eval(context)

    def _calc_contact(self, context, value) -> None:
        results = self.contact_in.Eval(context)
        normal = self.robot.normal_W
        points, forces = [], []
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            points.append(info.contact_point())
            forces.append(abs(float(normal @ info.contact_force())))
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            points.append(info.contact_surface().centroid())
            forces.append(abs(float(normal @ info.F_Ac_W().translational())))
        if len(forces) == 1 and forces[0] > 0.0:  # one contact (point contact on the ground)
            value.set_value((points[0], forces[0]))
            return
        total = float(sum(forces))
        if total > 0.0:
            value.set_value((sum(f * p for f, p in zip(forces, points)) / total, total))
            return
        x = self.state_in.Eval(context)
        q0 = self.robot.q_start
        value.set_value((x[q0 + 4:q0 + 7] - self.robot.radius * normal, 0.0))

    def _calc_slip(self, context, output) -> None:
        point, _ = self.contact(context)
        output.SetFromVector(
            self.robot.material_point_velocity(self.state_in.Eval(context), point)[:2])

    def _calc_normal_force(self, context, output) -> None:
        output.SetFromVector([self.contact(context)[1]])


class ContactRobotPlant(Diagram):
    """The contact plant (module docstring). Swaps in for ``SphericalRobotPlant``: the same
    ports and the same ``set_state`` / ``set_state_from_gamma`` / ``get_state`` helpers.

    Args:
        params: the robot.
        config: time step, contact model and contact stiffness (:class:`ContactPlantConfig`).
        terrain: slope and friction (flat, μ = 1 if None).
        torque_limits: the actuators' effort limits [N·m] (default :class:`TorqueLimits`).

    Attributes: ``multibody_plant``, ``scene_graph``, ``robot`` (:class:`RobotMultibody`),
    ``model`` (the numpy model, for γ), ``params``, ``terrain``, ``config``.
    """

    def __init__(self, params: RobotParams | None = None,
                 config: ContactPlantConfig | None = None, terrain: Terrain | None = None,
                 torque_limits: TorqueLimits | None = None) -> None:
        super().__init__()
        self.params = params if params is not None else RobotParams()
        self.config = (config if config is not None else ContactPlantConfig()).validate()
        self.terrain = (terrain if terrain is not None else Terrain()).validate()
        self.model = RobotModel(self.params, self.terrain)
        hydroelastic = self.config.contact_model == "hydroelastic"
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(
            time_step=self.config.time_step, discrete_contact_approximation="sap",
            use_sampled_output_ports=False,
            contact_model="hydroelastic_with_fallback" if hydroelastic else "point"), builder)
        plant.set_name("multibody_plant")
        scene_graph.set_name("scene_graph")
        friction = float(self.terrain.friction)
        instance = add_robot_model(plant, self.params, torque_limits,
                                   self.config.contact_properties(friction))
        self._add_ground(plant, friction, hydroelastic)
        # Default: at rest at the origin, upright, pendulum down, resting on the ground.
        X_WG = RigidTransform(RotationMatrix(self.terrain.ground_rotation()), [0.0, 0.0, 0.0])
        resting = RigidTransform([0.0, 0.0, self.params.radius - self.static_sinkage()])
        plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName("shell", instance), X_WG @ resting)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -self.params.gravity])
        plant.Finalize()
        self.multibody_plant, self.scene_graph = plant, scene_graph
        self.robot = RobotMultibody.from_instance(plant, instance, self.params.radius,
                                                  self.terrain)
        outputs = builder.AddNamedSystem("state_outputs", _StateOutputs(self.robot, self.model))
        self.state_outputs = outputs
        builder.Connect(plant.get_state_output_port(), outputs.GetInputPort("multibody_state"))
        builder.Connect(plant.get_contact_results_output_port(),
                        outputs.GetInputPort("contact_results"))
        builder.ExportInput(plant.get_actuation_input_port(), "actuation")
        for name in ("state", "gamma", "gamma_dot", "slip_velocity", "normal_force"):
            builder.ExportOutput(outputs.GetOutputPort(name), name)
        builder.ExportOutput(scene_graph.get_query_output_port(), "query")
        builder.BuildInto(self)
        self.set_name("contact_plant")

    def _add_ground(self, plant, friction: float, hydroelastic: bool) -> None:
        X_WG = RigidTransform(RotationMatrix(self.terrain.ground_rotation()), [0.0, 0.0, 0.0])
        properties = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(friction, friction),
                           properties=properties)
        if hydroelastic:
            # Rigid ground: the compliant sphere sets the contact patch.
            AddRigidHydroelasticProperties(properties)
        plant.RegisterCollisionGeometry(plant.world_body(), X_WG, HalfSpace(), "ground",
                                        properties)
        thickness = 0.02
        plant.RegisterVisualGeometry(
            plant.world_body(), X_WG @ RigidTransform([0.0, 0.0, -thickness / 2]),
            Box(40.0, 40.0, thickness), "ground_visual", np.array([0.75, 0.75, 0.7, 1.0]))

    # --- the no-slip plant's helpers ------------------------------------------------------
    def static_sinkage(self) -> float:
        """``M g cos(s) / k`` [m]: how far the point-contact sphere sinks at rest (0 for
        hydroelastic contact, whose patch forms from the first step)."""
        if self.config.contact_model != "point":
            return 0.0
        weight = self.params.total_mass * self.params.gravity
        return weight * self.terrain.up_in_ground()[2] / self.config.point_stiffness

    def set_state(self, context, state_vector) -> None:
        """Set the robot from the 13-entry state (ground frame), the shell resting on the
        ground (sunk by :meth:`static_sinkage`) and rolling without slip."""
        vector = require_plant_state(state_vector, context.get_time())
        plant_context = self.multibody_plant.GetMyMutableContextFromRoot(context)
        self.robot.set_state(plant_context, vector,
                             height=self.params.radius - self.static_sinkage())

    def set_state_from_gamma(self, context, gamma, gamma_dot) -> None:
        """Set the state from the paper's ``(γ, γ̇)`` (eq. 1); ``ValueError`` if ``(ẋ, ẏ)``
        violate the rolling constraint (eq. 9)."""
        self.set_state(context, state_from_gamma(self.model, gamma, gamma_dot))

    def get_state(self, context) -> np.ndarray:
        """The 13-entry state (ground frame)."""
        return self.GetOutputPort("state").Eval(context)
