"""The SDFormat model file (``model_file.py``) and ``spherobot export-model``.

Its dynamics are checked in ``test_multibody_energy.py``: the ``model_file`` variants load the
file with Drake's ``Parser`` and compare mass matrix, energies, forces and rates with the
numpy core at random states to 1e-12 relative, for three robots, on flat ground and a slope.
Here: what the file declares (actuators and their effort limits, damping, collision sphere,
friction, visuals), that it loads into a scene with other models, and the command.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry import Role, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from spherobot_drake.cli import main
from spherobot_drake.control.actuator_loop import TorqueLimits
from spherobot_drake.model_file import ContactProperties, add_robot_model, robot_sdf
from spherobot_drake.params import RobotParams

ROBOT = RobotParams(radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066),
                    spar_mass=0.7, spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3,
                    pendulum_offset=0.17, pendulum_inertia=(0.0011, 0.0029, 0.0034),
                    spar_viscous=0.03, pendulum_viscous=0.05)


def _scene(params=ROBOT, limits=None, contact=None, instances=("spherobot",)):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), builder)
    models = [add_robot_model(plant, params, limits, contact, model_name=name)
              for name in instances]
    return builder, plant, scene_graph, models


def test_actuators_carry_the_torque_limits_and_the_joints_the_damping():
    _, plant, _, (model,) = _scene(limits=TorqueLimits(spar=1.7, pendulum=3.2))
    plant.Finalize()
    assert plant.num_actuators() == 2
    actuators = {plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
                 for i in plant.GetJointActuatorIndices(model)}
    assert actuators["alpha_D"].effort_limit() == 1.7
    assert actuators["alpha_P"].effort_limit() == 3.2
    # The actuation input is (τ_D, τ_P) in this order (the no-slip plant's layout).
    assert [plant.get_joint_actuator(i).joint().name()
            for i in plant.GetJointActuatorIndices(model)] == ["alpha_D", "alpha_P"]
    for name, axis, damping in (("alpha_D", [1, 0, 0], 0.03), ("alpha_P", [0, 1, 0], 0.05)):
        joint = plant.GetJointByName(name, model)
        assert isinstance(joint, RevoluteJoint)
        np.testing.assert_array_equal(joint.revolute_axis(), axis)
        assert joint.default_damping() == damping
        assert joint.position_lower_limits()[0] == -np.inf  # continuous rotation
        assert joint.position_upper_limits()[0] == np.inf
    assert plant.GetBodyByName("pendulum", model).default_mass() == 1.3


def test_collision_sphere_friction_and_visuals():
    _, plant, scene_graph, (model,) = _scene(contact=ContactProperties(friction=0.3))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    shell = plant.GetBodyByName("shell", model)
    (collision,) = plant.GetCollisionGeometriesForBody(shell)
    shape = inspector.GetShape(collision)
    assert isinstance(shape, Sphere) and shape.radius() == 0.25
    props = inspector.GetProximityProperties(collision)
    friction = props.GetProperty("material", "coulomb_friction")
    assert friction.static_friction() == friction.dynamic_friction() == 0.3
    assert props.GetProperty("material", "point_contact_stiffness") == 1.0e5
    for body in ("spar", "pendulum"):  # the internal bodies never collide
        assert plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body, model)) == []
    visuals = [inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kIllustration)]
    assert len(visuals) == 5  # shell, stripe, spar, rod, bob


def test_two_robots_and_other_models_share_one_scene():
    builder, plant, _, models = _scene(instances=("robot_a", "robot_b"))
    box = Parser(plant).AddModelsFromString(
        '<?xml version="1.0"?><sdf version="1.9"><model name="box"><link name="b">'
        "<inertial><mass>1</mass></inertial><collision name='c'><geometry><box>"
        "<size>1 1 1</size></box></geometry></collision></link></model></sdf>", "sdf")[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("b", box),
                     RigidTransform([3.0, 0.0, 0.5]))
    plant.Finalize()
    assert plant.num_actuators() == 4
    assert plant.num_positions() == 2 * 9
    diagram = builder.Build()
    diagram.CreateDefaultContext()  # wires and allocates
    assert len(models) == 2


def test_coulomb_friction_is_refused_unless_dropped():
    params = ROBOT.replace(spar_coulomb=0.02)
    with pytest.raises(ValueError, match="spar_coulomb = 0.02.*allow_coulomb"):
        robot_sdf(params)
    assert "spherobot" in robot_sdf(params, allow_coulomb=True)


@pytest.mark.parametrize("field,value", [("friction", 0.0), ("point_stiffness", -1.0),
                                         ("relaxation_time", float("nan")),
                                         ("hydroelastic", "yes")])
def test_bad_contact_properties_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"ContactProperties.{field}"):
        robot_sdf(ROBOT, contact=ContactProperties(**{field: value}))


def test_export_model_command_writes_a_loadable_file(tmp_path):
    config = tmp_path / "run.yaml"
    config.write_text("robot: {radius: 0.3, pendulum_offset: 0.2, spar_torque_limit: 2.5, "
                      "pendulum_torque_limit: 4.0}\n", encoding="utf-8")
    out = tmp_path / "models" / "robot.sdf"
    assert main(["export-model", "--config", str(config), "--out", str(out)]) == 0
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
    (model,) = Parser(plant).AddModels(str(out))
    plant.Finalize()
    limits = [plant.get_joint_actuator(i).effort_limit()
              for i in plant.GetJointActuatorIndices(model)]
    assert limits == [2.5, 4.0]
    assert len(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("shell", model))) == 1
    context = plant.CreateDefaultContext()
    com = plant.CalcCenterOfMassPositionInWorld(context, [model])
    total = 1.5 + 0.5 + 2.0
    np.testing.assert_allclose(com, [0.0, 0.0, -2.0 * 0.2 / total], atol=1e-15)


@pytest.mark.parametrize("name", ["paper", "roboball2"])
def test_export_model_of_a_preset_robot(tmp_path, name):
    out = tmp_path / f"{name}.sdf"
    assert main(["export-model", "--robot", name, "--out", str(out)]) == 0
    params = RobotParams.preset(name)
    plant = MultibodyPlant(0.0)
    (model,) = Parser(plant).AddModels(str(out))
    plant.Finalize()
    assert [plant.get_joint_actuator(i).effort_limit()
            for i in plant.GetJointActuatorIndices(model)] == list(params.torque_limits)
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(
        params.total_mass, rel=1e-15)
