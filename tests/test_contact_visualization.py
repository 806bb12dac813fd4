"""Meshcat with either plant, and the slope drawn (issue 14): the HTML replay and the live view
of ``animate`` on the contact plant, the scene tilted by the terrain, and the contact plant's
own ``SceneGraph`` driving Drake's ``MeshcatVisualizer``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from spherobot_drake.contact_plant import ContactRobotPlant
from spherobot_drake.plants import PlantConfig
from spherobot_drake.terrain import Terrain
from spherobot_drake.visualization import (
    GROUND_FRAME_PATHS,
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


@pytest.mark.parametrize("live", [False, True], ids=["replay", "live"])
def test_animate_the_contact_plant_on_a_slope(tmp_path, live):
    meshcat = _meshcat_or_skip()
    results = []
    path = tmp_path / "contact.html"
    returned = animate("circle", duration=0.5, html=path, live=live, meshcat=meshcat,
                       realtime_rate=0.0, on_result=results.append,
                       config={"plant": PlantConfig(kind="contact", terrain=SLOPE)})
    assert returned == path and path.stat().st_size > 1e5
    (result,) = results
    assert result.completed and result.slip_velocity is not None  # the contact plant ran
    for scene_path in GROUND_FRAME_PATHS:  # robot, ground and path drawn on the slope
        assert meshcat._GetPackedTransform(scene_path) == _packed_pose(SLOPE, scene_path)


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
