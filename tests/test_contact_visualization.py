"""Meshcat with either plant, and the slope drawn (issue 14): the HTML replay and the live view
of ``animate`` on the contact plant, the scene tilted by the terrain, and the contact plant's
own ``SceneGraph`` driving Drake's ``MeshcatVisualizer``."""

from __future__ import annotations

import base64
import math
import re

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from spherobot_drake.contact_plant import ContactRobotPlant
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.plants import PlantConfig
from spherobot_drake.terrain import Terrain
from spherobot_drake.visualization import (
    CONTACT_PLANT_PATH,
    GROUND_FRAME_PATHS,
    ROOT_PATH,
    MeshcatUnavailableError,
    animate,
    start_meshcat,
)

SLOPE = Terrain(slope=math.radians(5.0), downhill_direction=-0.5 * math.pi)


def _meshcat_or_skip():
    try:
        return start_meshcat()
    except MeshcatUnavailableError as error:
        pytest.skip(str(error))


def _packed_pose(terrain: Terrain, path: str) -> bytes:
    """The Meshcat message of ``path`` posed at ``R_WG`` (as ``tilt_scene`` should send)."""
    meshcat = _meshcat_or_skip()
    meshcat.SetTransform(path, RigidTransform(RotationMatrix(terrain.ground_rotation()),
                                              [0.0, 0.0, 0.0]))
    return meshcat._GetPackedTransform(path)


def _pose(meshcat, path: str) -> np.ndarray:
    """The 4x4 pose Meshcat holds for ``path`` (its packed ``set_transform`` message)."""
    msgpack = pytest.importorskip("msgpack")
    message = msgpack.unpackb(meshcat._GetPackedTransform(path))
    return np.array(message["matrix"]).reshape(4, 4).T  # column-major


def _html_blob(path) -> bytes:
    """The msgpack payloads embedded in a ``StaticHtml`` page (scene and animation)."""
    text = path.read_text(encoding="utf-8")
    return b"".join(base64.b64decode(p) for p in re.findall(
        r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', text))


@pytest.mark.parametrize("live", [False, True], ids=["replay", "live"])
def test_animate_the_contact_plant_on_a_slope(tmp_path, live):
    """The contact plant's own SceneGraph drives the MeshcatVisualizer (replay and live):
    its bodies and its tilted ground are drawn where the MultibodyPlant has them, and the
    no-slip plant's state-driven geometry is not drawn at all."""
    meshcat = _meshcat_or_skip()
    results = []
    path = tmp_path / "contact.html"
    returned = animate("circle", duration=0.5, html=path, live=live, meshcat=meshcat,
                       realtime_rate=0.0, on_result=results.append,
                       config={"plant": PlantConfig(kind="contact", terrain=SLOPE)})
    assert returned == path and path.stat().st_size > 1e5
    (result,) = results
    assert result.completed and result.slip_velocity is not None  # the contact plant ran
    for scene_path in GROUND_FRAME_PATHS:  # ground and path drawn on the slope
        assert meshcat._GetPackedTransform(scene_path) == _packed_pose(SLOPE, scene_path)
    for body in ("shell", "spar", "pendulum"):
        assert meshcat.HasPath(f"{CONTACT_PLANT_PATH}/spherobot/{body}")
        assert not meshcat.HasPath(f"{ROOT_PATH}/{body}")  # no second, state-driven robot
    assert meshcat.HasPath(f"{CONTACT_PLANT_PATH}/ground_visual")
    assert not meshcat.HasPath("/ground/slab")  # the plant's own ground instead
    # The shell where the plant has it at the end: R_WG of the logged state, the centre at
    # r minus the sinkage above the tilted ground (world frame W).
    plant = ContactRobotPlant(terrain=SLOPE)
    final = result.state[-1]
    shell = _pose(meshcat, f"{CONTACT_PLANT_PATH}/spherobot/shell")
    R_WG = SLOPE.ground_rotation()
    np.testing.assert_allclose(shell[:3, :3], R_WG @ RotationMatrix(
        Quaternion(final[StateIndex.QUATERNION])).matrix(), atol=1e-6)
    centre = R_WG @ [final[StateIndex.X], final[StateIndex.Y],
                     plant.params.radius - plant.static_sinkage()]
    np.testing.assert_allclose(shell[:3, 3], centre, atol=5e-5)
    blob = _html_blob(path)  # the replay holds the plant's bodies, animated
    for needle in (b"set_animation", b"/contact_plant/spherobot/shell",
                   b"/contact_plant/spherobot/pendulum", b"/contact_plant/ground_visual"):
        assert needle in blob, needle
    assert b"/spherobot/shell/sphere" not in blob


@pytest.mark.parametrize("plant", ["no_slip", "contact"])
def test_each_plant_is_drawn_by_its_own_scene_graph(tmp_path, plant):
    """The no-slip plant: RobotGeometry from the state under ROOT_PATH; the contact plant: its
    MultibodyPlant's SceneGraph under CONTACT_PLANT_PATH."""
    meshcat = _meshcat_or_skip()
    animate("direction", duration=0.2, html=tmp_path / "run.html", meshcat=meshcat,
            config={"plant": plant})
    drawn_by_state = meshcat.HasPath(f"{ROOT_PATH}/shell/sphere")
    drawn_by_plant = meshcat.HasPath(f"{CONTACT_PLANT_PATH}/spherobot/shell")
    assert (drawn_by_state, drawn_by_plant) == ((True, False) if plant == "no_slip"
                                                else (False, True))


def test_flat_ground_is_not_tilted():
    meshcat = _meshcat_or_skip()
    animate("circle", duration=0.2, html=None, live=True, meshcat=meshcat, realtime_rate=0.0,
            config={"plant": "contact"})
    assert meshcat._GetPackedTransform("/ground") == _packed_pose(Terrain(), "/ground")


def test_contact_plant_scene_graph_drives_meshcat_visualizer():
    meshcat = _meshcat_or_skip()
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", ContactRobotPlant(terrain=SLOPE))
    MeshcatVisualizer.AddToBuilder(builder, plant.GetOutputPort("query"), meshcat,
                                   MeshcatVisualizerParams(prefix="/contact_plant"))
    simulator = Simulator(builder.Build())
    plant.GetInputPort("actuation").FixValue(
        plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), np.zeros(2))
    start = meshcat._GetPackedTransform("/contact_plant/spherobot/shell")
    simulator.AdvanceTo(0.3)  # it rolls down the slope
    for body in ("shell", "spar", "pendulum"):
        assert meshcat.HasPath(f"/contact_plant/spherobot/{body}")
    assert meshcat.HasPath("/contact_plant/ground_visual")
    assert meshcat._GetPackedTransform("/contact_plant/spherobot/shell") != start
