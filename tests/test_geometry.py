"""Tests of the geometry system: plant state -> SceneGraph frame poses, drawn by Drake's own
MeshcatVisualizer, in a SceneGraph of its own or one shared with a MultibodyPlant."""

import numpy as np
import pytest
from pose_reference import expected_poses, random_state
from pydrake.geometry import Mesh, Role, SceneGraph, Sphere
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from spherobot_drake import RobotParams
from spherobot_drake.dynamics import STATE_SIZE, StateIndex
from spherobot_drake.geometry import BODY_FRAMES, RobotGeometry
from spherobot_drake.meshcat_view import (
    ROOT_PATH,
    MeshcatUnavailableError,
    add_meshcat_view,
    start_meshcat,
)

PARAMS = RobotParams(radius=0.3, pendulum_offset=0.1)


def _diagram(state: np.ndarray, *, meshcat=None, with_multibody: bool = False):
    builder = DiagramBuilder()
    if with_multibody:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        plant.Finalize()
    else:
        scene_graph = builder.AddSystem(SceneGraph())
    source = builder.AddSystem(ConstantVectorSource(state))
    if meshcat is None:
        geometry = RobotGeometry.AddToBuilder(builder, source.get_output_port(), scene_graph,
                                              PARAMS)
    else:
        add_meshcat_view(builder, source.get_output_port(), meshcat, PARAMS,
                         scene_graph=scene_graph)
        geometry = builder.GetSubsystemByName("robot_geometry")
    return builder.Build(), scene_graph, geometry


@pytest.mark.parametrize("with_multibody", [False, True], ids=["own", "multibody"])
def test_scene_graph_poses_follow_the_state(with_multibody):
    rng = np.random.default_rng(18)
    for _ in range(5):
        state = random_state(rng)
        diagram, scene_graph, geometry = _diagram(state, with_multibody=with_multibody)
        context = diagram.CreateDefaultContext()
        query = scene_graph.get_query_output_port().Eval(
            scene_graph.GetMyContextFromRoot(context))
        R_IS, R_ID, R_IP, centre, bob = expected_poses(state, PARAMS)
        for frame, R in zip(BODY_FRAMES, (R_IS, R_ID, R_IP)):
            X = query.GetPoseInWorld(geometry.frame_ids[frame])
            np.testing.assert_allclose(X.rotation().matrix(), R, atol=1e-12)
            np.testing.assert_allclose(X.translation(), centre, atol=1e-12)
        inspector = query.inspector()
        bob_id = inspector.GetGeometryIdByName(geometry.frame_ids["pendulum"],
                                               Role.kIllustration, "bob")
        np.testing.assert_allclose(query.GetPoseInWorld(bob_id).translation(), bob, atol=1e-12)


def test_visuals_are_registered_per_body_with_the_robot_dimensions():
    diagram, scene_graph, geometry = _diagram(np.r_[0, 0, 1, 0, 0, 0, np.zeros(7)])
    inspector = scene_graph.model_inspector()
    names = {frame: sorted(inspector.GetName(g) for g in inspector.GetGeometries(
        geometry.frame_ids[frame], Role.kIllustration)) for frame in BODY_FRAMES}
    dots = [f"dot_{axis}_{sign}" for axis in "xyz" for sign in ("minus", "plus")]
    assert names == {"shell": sorted(["sphere", "ring_x", "ring_y", "ring_z", *dots]),
                     "spar": ["axle", "bar"], "pendulum": ["bob", "rod"]}
    r, d = PARAMS.radius, PARAMS.pendulum_offset
    shell = geometry.frame_ids["shell"]

    def by_name(frame_id, name):
        return inspector.GetGeometryIdByName(frame_id, Role.kIllustration, name)

    sphere = by_name(shell, "sphere")
    assert isinstance(inspector.GetShape(sphere), Sphere)
    assert inspector.GetShape(sphere).radius() == r
    for k, axis in enumerate("xyz"):
        ring = by_name(shell, f"ring_{axis}")
        assert isinstance(inspector.GetShape(ring), Mesh)
        # The ring's normal (the torus axis, z of its mesh) is the body axis it is ⟂ to.
        normal = inspector.GetPoseInFrame(ring).rotation().matrix()[:, 2]
        np.testing.assert_allclose(np.abs(normal), np.eye(3)[k], atol=1e-12)
        np.testing.assert_allclose(inspector.GetPoseInFrame(by_name(shell, f"dot_{axis}_plus"))
                                   .translation(), r * np.eye(3)[k], atol=1e-15)
    bob = by_name(geometry.frame_ids["pendulum"], "bob")
    np.testing.assert_allclose(inspector.GetPoseInFrame(bob).translation(), [0, 0, -d])
    assert inspector.GetShape(bob).radius() == pytest.approx(min(0.6 * (r - d), 0.4 * d))
    rgba = inspector.GetIllustrationProperties(sphere).GetProperty("phong", "diffuse")
    assert rgba.a() == pytest.approx(0.3)  # the shell is translucent


def test_drakes_meshcat_visualizer_draws_the_robot_for_either_scene_graph():
    try:
        meshcat = start_meshcat()
    except MeshcatUnavailableError as error:
        pytest.skip(str(error))
    state = np.zeros(STATE_SIZE)
    state[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    for with_multibody in (False, True):
        meshcat.Delete()
        diagram, _, _ = _diagram(state, meshcat=meshcat, with_multibody=with_multibody)
        simulator = Simulator(diagram)
        simulator.AdvanceTo(0.1)  # initialisation and periodic publishes of MeshcatVisualizer
        for part in ("shell/sphere", "shell/ring_z", "spar/bar", "spar/axle", "pendulum/rod",
                     "pendulum/bob"):
            assert meshcat.HasPath(f"{ROOT_PATH}/{part}"), (with_multibody, part)
