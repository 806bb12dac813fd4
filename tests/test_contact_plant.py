"""The contact plant (``contact_plant.py``): ports, state mapping, contact forces, and its
agreement with the no-slip plant, open loop, on flat ground and on slopes.

The two plants share nothing but the robot's parameters: the no-slip plant integrates the numpy
core with the rolling constraint built in; the contact plant is Drake's MultibodyPlant of the
model file with a compliant sphere on a half-space and SAP's friction. Where the robot does not
slip they must move alike; the remaining difference is the contact's compliance (the sphere
sinks ``M g / k`` = 0.4 mm, so it rolls on a slightly smaller radius).
"""

from __future__ import annotations

import numpy as np
import pytest
from multibody_reference import random_state
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from spherobot_drake.cli import main
from spherobot_drake.closed_loop import build_closed_loop
from spherobot_drake.config import dump_run_config, load_run_config
from spherobot_drake.contact_plant import ContactPlantConfig, ContactRobotPlant
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.model_file import robot_sdf
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant
from spherobot_drake.plants import (
    PlantConfig,
    describe_steps,
    make_plant,
    plant_config,
    samples_on_updates,
)
from spherobot_drake.references import CircleReference
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.simulation import simulate
from spherobot_drake.terrain import Terrain
from spherobot_drake.validation import NonFiniteSignalError

ROBOTS = {
    "defaults": RobotParams(),
    "asymmetric": RobotParams(
        radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066), spar_mass=0.7,
        spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3, pendulum_offset=0.17,
        pendulum_inertia=(0.0011, 0.0029, 0.0034), spar_viscous=0.03, pendulum_viscous=0.05),
}


def _open_loop(plant, torque, duration: float, initial=None) -> tuple[np.ndarray, object]:
    """Run ``plant`` under constant ``torque`` [N·m]; return its final state and context."""
    builder = DiagramBuilder()
    builder.AddNamedSystem("plant", plant)
    source = builder.AddSystem(ConstantVectorSource(np.asarray(torque, float)))
    builder.Connect(source.get_output_port(), plant.GetInputPort("actuation"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if isinstance(plant, SphericalRobotPlant):
        simulator.get_mutable_integrator().set_target_accuracy(1e-9)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    if initial is not None:
        plant.set_state(context, initial)
    simulator.AdvanceTo(duration)
    return plant.get_state(context), context


def test_ports_match_the_no_slip_plant():
    no_slip, contact = SphericalRobotPlant(), ContactRobotPlant()
    for name in ("actuation",):
        assert contact.GetInputPort(name).size() == no_slip.GetInputPort(name).size() == 2
    for name in ("state", "gamma", "gamma_dot"):
        assert contact.GetOutputPort(name).size() == no_slip.GetOutputPort(name).size()
    assert contact.GetOutputPort("slip_velocity").size() == 2
    assert contact.GetOutputPort("normal_force").size() == 1
    # The state outputs do not read the actuation: the loop has no algebraic loop. Slip and
    # normal force are the contact results of the step under the present actuation.
    actuation = contact.GetInputPort("actuation").get_index()
    for name, feedthrough in (("state", False), ("gamma", False), ("gamma_dot", False),
                              ("slip_velocity", True), ("normal_force", True)):
        output = contact.GetOutputPort(name).get_index()
        assert contact.HasDirectFeedthrough(actuation, output) is feedthrough, name


@pytest.mark.parametrize("terrain", [Terrain(), Terrain(slope=0.2, downhill_direction=2.5)],
                         ids=["flat", "slope"])
def test_state_round_trip(terrain):
    plant = ContactRobotPlant(ROBOTS["asymmetric"], terrain=terrain)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    for _ in range(10):
        state = random_state(rng)
        plant.set_state(context, state)
        np.testing.assert_allclose(plant.get_state(context), state, rtol=0, atol=1e-14)
        x = plant.multibody_plant.GetPositionsAndVelocities(
            plant.multibody_plant.GetMyContextFromRoot(context))
        # Set resting on the ground (sunk by M g cos(s) / k) and rolling without slip.
        assert plant.robot.height(x) == pytest.approx(
            plant.params.radius - plant.static_sinkage(), abs=1e-14)
        bottom = x[4:7] - (plant.params.radius - plant.static_sinkage()) * plant.robot.normal_W
        np.testing.assert_allclose(plant.robot.material_point_velocity(x, bottom),
                                   np.zeros(3), atol=1e-13)


def test_a_non_finite_multibody_state_is_named_in_the_state_output():
    plant = ContactRobotPlant()
    context = plant.CreateDefaultContext()
    # Drake's SetVelocities refuses NaN: write [q; v] (the plant's discrete state) directly.
    mbp_context = plant.multibody_plant.GetMyMutableContextFromRoot(context)
    mbp_context.get_mutable_discrete_state(0).SetAtIndex(plant.robot.joint_v[0], np.nan)
    message = r"non-finite contact plant state at t = 0 s: alpha_D_dot \[rad/s\] = nan$"
    with pytest.raises(NonFiniteSignalError, match=message):
        plant.get_state(context)


def test_default_context_is_at_rest_upright_on_the_ground():
    plant = ContactRobotPlant()
    expected = np.zeros(13)
    expected[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(plant.get_state(plant.CreateDefaultContext()), expected,
                               atol=1e-15)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_resting_robot_weighs_its_weight_and_stays_put(robot):
    params = ROBOTS[robot]
    plant = ContactRobotPlant(params)
    state, context = _open_loop(plant, [0.0, 0.0], 0.5)
    weight = params.total_mass * params.gravity
    assert plant.GetOutputPort("normal_force").Eval(context)[0] == pytest.approx(weight,
                                                                                 rel=1e-5)
    np.testing.assert_allclose(state[:2], [0.0, 0.0], atol=1e-9)
    assert np.linalg.norm(plant.GetOutputPort("slip_velocity").Eval(context)) < 1e-9


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("terrain,torque", [
    (Terrain(), [0.15, 0.3]),
    (Terrain(slope=np.radians(5.0), downhill_direction=0.7), [0.0, 0.0]),
    (Terrain(slope=np.radians(5.0), downhill_direction=-2.0), [0.2, -0.1]),
], ids=["flat_driven", "slope_free", "slope_driven"])
def test_open_loop_motion_matches_the_no_slip_plant(robot, terrain, torque):
    """2 s under constant torque (or rolling freely downhill): the two plants' centres agree
    to ≤ 3 mm after travelling up to ~0.6 m, and the contact plant does not slip."""
    params = ROBOTS[robot]
    duration = 2.0
    no_slip, _ = _open_loop(SphericalRobotPlant(params, terrain), torque, duration)
    contact_plant = ContactRobotPlant(params, terrain=terrain)
    contact, context = _open_loop(contact_plant, torque, duration)
    travelled = np.linalg.norm(no_slip[:2])
    assert travelled > 0.1  # it did move
    assert np.linalg.norm(contact[:2] - no_slip[:2]) < 3e-3 + 0.005 * travelled
    np.testing.assert_allclose(contact[StateIndex.ALPHA], no_slip[StateIndex.ALPHA], atol=0.02)
    # SAP's regularised friction lets the contact creep in proportion to the friction force:
    # measured ≤ 0.2 % of the rolling speed here.
    speed = params.radius * np.linalg.norm(contact[StateIndex.OMEGA][:2])
    slip = np.linalg.norm(contact_plant.GetOutputPort("slip_velocity").Eval(context))
    print(f"{robot}: speed {speed:.3f} m/s, slip {slip:.2e} m/s, centres "
          f"{np.linalg.norm(contact[:2] - no_slip[:2]):.2e} m apart after {travelled:.2f} m")
    assert slip < 5e-3 * speed


def test_free_rolling_downhill_follows_the_slope():
    """Zero torque on a 5° slope: both plants roll along the downhill direction."""
    terrain = Terrain(slope=np.radians(5.0), downhill_direction=0.7)
    for plant in (SphericalRobotPlant(RobotParams(), terrain),
                  ContactRobotPlant(terrain=terrain)):
        state, _ = _open_loop(plant, [0.0, 0.0], 1.0)
        direction = state[:2] / np.linalg.norm(state[:2])
        np.testing.assert_allclose(direction, terrain.downhill(), atol=0.02)


def test_low_friction_slips_under_a_hard_drive():
    """μ = 0.03 and a large spar torque: the shell spins in place more than it rolls."""
    plant = ContactRobotPlant(terrain=Terrain(friction=0.03))
    state, context = _open_loop(plant, [0.0, 3.0], 0.5)
    slip = np.linalg.norm(plant.GetOutputPort("slip_velocity").Eval(context))
    rolling_speed = plant.params.radius * np.linalg.norm(state[StateIndex.OMEGA][:2])
    assert slip > 0.3 * rolling_speed > 0.0


def test_hydroelastic_contact_carries_the_weight():
    plant = ContactRobotPlant(config=ContactPlantConfig(contact_model="hydroelastic"))
    _, context = _open_loop(plant, [0.0, 0.0], 0.3)
    weight = plant.params.total_mass * plant.params.gravity
    assert plant.GetOutputPort("normal_force").Eval(context)[0] == pytest.approx(weight,
                                                                                 rel=1e-3)


@pytest.mark.parametrize("contact_model", ["point", "hydroelastic"])
def test_the_sphere_is_hydroelastic_only_for_hydroelastic_contact(contact_model):
    """Point contact never reads the hydroelastic properties; without them Drake builds no
    tetrahedral mesh of the sphere (per plant and per context)."""
    plant = ContactRobotPlant(config=ContactPlantConfig(contact_model=contact_model))
    inspector = plant.scene_graph.model_inspector()
    (collision,) = plant.multibody_plant.GetCollisionGeometriesForBody(
        plant.multibody_plant.GetBodyByName("shell"))
    properties = inspector.GetProximityProperties(collision)
    hydroelastic = contact_model == "hydroelastic"
    assert properties.HasGroup("hydroelastic") == hydroelastic
    assert properties.HasProperty("material", "point_contact_stiffness")
    assert ("compliant_hydroelastic" in robot_sdf(
        plant.params, contact=plant.config.contact_properties(1.0))) == hydroelastic


def test_every_controller_block_drives_the_contact_plant():
    params = RobotParams()
    controller = ControllerConfig()
    controller.task_space.mode = "trajectory"
    diagram = build_closed_loop(params, reference=CircleReference(2.0, 0.05, centre=[-2, 0]),
                                controller=controller, plant=make_plant(params, "contact"))
    plant = diagram.GetSubsystemByName("plant")
    assert isinstance(plant, ContactRobotPlant)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    state = plant.get_state(plant.GetMyContextFromRoot(simulator.get_context()))
    assert np.linalg.norm(state[:2]) > 0.05  # it set off along the circle


@pytest.mark.parametrize("field,value,match", [
    ("time_step", 0.0, "ContactPlantConfig.time_step"),
    ("time_step", 0.1, "ContactPlantConfig.time_step = 0.1.*<= 0.01"),
    ("contact_model", "soft", "contact_model = 'soft'.*point, hydroelastic"),
    ("point_stiffness", -1.0, "ContactPlantConfig.point_stiffness"),
])
def test_bad_contact_config_names_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        ContactPlantConfig(**{field: value}).validate()


@pytest.mark.parametrize("terrain,match", [
    (Terrain(friction=0.0), "Terrain.friction = 0.0"),
    (Terrain(slope=-0.1), "Terrain.slope = -0.1.*60 degrees"),
    (Terrain(slope=1.2), "Terrain.slope"),
    (Terrain(downhill_direction=float("inf")), "Terrain.downhill_direction"),
])
def test_bad_terrain_names_the_field(terrain, match):
    with pytest.raises(ValueError, match=match):
        terrain.validate()


def test_plant_choice():
    assert plant_config(None).kind == "no_slip"
    assert plant_config("contact").kind == "contact"
    with pytest.raises(ValueError, match="PlantConfig.kind = 'rigid'.*no_slip, contact"):
        plant_config("rigid")
    with pytest.raises(ValueError, match="Terrain.friction"):
        plant_config(PlantConfig(terrain=Terrain(friction=-1.0)))
    assert isinstance(make_plant(RobotParams(), None), SphericalRobotPlant)


# --- the plant choice in simulate, the YAML run config and the command line --------------

def test_simulate_on_the_contact_plant_logs_slip_and_normal_force():
    result = simulate("circle", duration=0.5, plant="contact")
    assert result.completed, result.message
    assert result.slip_velocity.shape == (len(result.t), 2)
    weight = RobotParams().total_mass * RobotParams().gravity
    assert np.all(np.abs(result.normal_force[5:] - weight) < 0.5 * weight)
    assert result.slip_speed.max() < 1e-3
    assert simulate("circle", duration=0.1).slip_velocity is None  # the no-slip plant


def test_run_config_plant_section():
    config = load_run_config(text="plant: {kind: contact, terrain: {friction: 0.4, slope: 0.05},"
                             " contact: {time_step: 0.002}}")
    assert config.plant.kind == "contact"
    assert (config.plant.terrain.friction, config.plant.terrain.slope) == (0.4, 0.05)
    assert config.plant.contact.time_step == 0.002
    assert load_run_config(text=dump_run_config(config)).plant.terrain.friction == 0.4
    with pytest.raises(ValueError, match="plant: Terrain.friction = -1"):
        load_run_config(text="plant: {terrain: {friction: -1}}")
    with pytest.raises(ValueError, match="plant.contact.time_stp"):
        load_run_config(text="plant: {contact: {time_stp: 0.001}}")


def test_command_line_plant_option(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "circle", "--plant", "contact", "--duration", "0.3",
                 "--no-plots", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    header = (out / "circle.csv").read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header[-3:] == ["slip_x [m/s]", "slip_y [m/s]", "f_normal [N]"]
    assert "kind: contact" in (out / "circle_config.yaml").read_text(encoding="utf-8")
    # The summary counts the discrete plant's updates (its integrator takes no steps).
    assert ("(300 updates of the 1 ms contact plant, controllers sampled at its step)"
            in capsys.readouterr().out)


def test_statistics_count_the_discrete_updates():
    contact = simulate("direction", duration=0.05, plant=PlantConfig(
        kind="contact", contact=ContactPlantConfig(time_step=2e-3)))
    stats = contact.statistics
    assert stats["plant_updates"] == 25 and stats["plant_time_step"] == 2e-3
    assert stats["steps"] == 0  # the controllers are sampled: nothing left to integrate
    assert describe_steps(stats) == ("25 updates of the 2 ms contact plant, controllers "
                                     "sampled at its step")
    unsampled = simulate("direction", duration=0.05, plant=PlantConfig(
        kind="contact", contact=ContactPlantConfig(time_step=2e-3, sample_controllers=False)))
    assert unsampled.statistics["steps"] >= 25
    assert describe_steps(unsampled.statistics) == (
        f"25 updates of the 2 ms contact plant, {unsampled.statistics['steps']} integrator "
        "steps between them")
    no_slip = simulate("direction", duration=0.05)
    assert no_slip.statistics["plant_time_step"] == 0.0
    assert no_slip.statistics["steps"] > 0 and no_slip.statistics["plant_updates"] == 0
    assert describe_steps(no_slip.statistics) == f"{no_slip.statistics['steps']} steps"


def test_a_discrete_plant_is_logged_at_its_updates():
    """The contact plant's samples are its own updates (periodic logging, nothing to
    resample) when its time step divides the log period; otherwise they are resampled."""
    contact = ContactRobotPlant(config=ContactPlantConfig(time_step=2e-3))
    assert samples_on_updates(contact, 0.02) and samples_on_updates(contact, 2e-3)
    assert not samples_on_updates(contact, 0.005) and not samples_on_updates(contact, 1e-3)
    assert not samples_on_updates(SphericalRobotPlant(), 0.02)
    plant = PlantConfig(kind="contact", contact=ContactPlantConfig(time_step=2e-3))
    on_updates = simulate("direction", duration=0.1, plant=plant, log_period=0.02)
    assert on_updates.statistics["log_scheme"] == "periodic"
    np.testing.assert_allclose(on_updates.t, np.arange(6) * 0.02, atol=1e-12)
    periodic = simulate("direction", duration=0.1, plant=plant, log_period=0.02,
                        log_scheme="periodic")
    np.testing.assert_array_equal(on_updates.state, periodic.state)
    between = simulate("direction", duration=0.1, plant=plant, log_period=0.005)
    assert between.statistics["log_scheme"] == "resample" and len(between.t) == 21
    assert simulate("direction", duration=0.1).statistics["log_scheme"] == "resample"
