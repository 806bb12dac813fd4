"""The robot's geometry as a system: plant state in, ``FramePoseVector`` for ``SceneGraph`` out.

:class:`RobotGeometry` registers the visuals of the three bodies as a ``SceneGraph`` source (like
Drake's ``AcrobotGeometry`` and underactuated's ``GliderGeometry``), so that any ``SceneGraph``
consumer draws the robot: Drake's ``MeshcatVisualizer`` (live and recorded, see
:mod:`~spherobot_drake.meshcat_view`), or a ``SceneGraph`` shared with a ``MultibodyPlant``.
Frames (Drake's z-up world W = the inertial frame I, metres), each with its origin at the sphere
centre O = (x, y, r):

* ``shell`` — frame S, orientation R_IS: a translucent sphere of radius r, three great-circle
  rings (``ring_x`` red ⟂ x_S, ``ring_y`` green ⟂ y_S, ``ring_z`` blue ⟂ z_S) and dots where
  x_S, y_S, z_S pierce the shell (``dot_x_plus``, ``dot_x_minus``, ...), so that its rotation
  shows;
* ``spar`` — frame D, R_ID = R_IS Rx(αD): a flat ``bar`` along x_S (the αD axis) and an
  ``axle`` along y_D (the αP axis);
* ``pendulum`` — frame P, R_IP = R_ID Ry(αP): a ``rod`` from O to the ``bob`` at (0, 0, −d) in P.

Meshcat paths are ``<prefix>/<frame>/<geometry>`` (``/spherobot/shell/ring_x``). Poses come from
the plant's 13-element state (:class:`~spherobot_drake.dynamics.StateIndex`) via
:func:`body_poses`, which reuses :func:`~spherobot_drake.dynamics.body_kinematics`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from pydrake.common import MemoryFile
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Cylinder,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    InMemoryMesh,
    MakePhongIllustrationProperties,
    Mesh,
    SceneGraph,
    Shape,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort

from .dynamics import STATE_SIZE, RobotModel, StateIndex, body_kinematics
from .params import RobotParams
from .rotations import rotation_from_quaternion

__all__ = ["BodyPoses", "body_poses", "RobotGeometry", "BODY_FRAMES"]

#: The SceneGraph frames of the robot, one per body.
BODY_FRAMES = ("shell", "spar", "pendulum")

_SHELL_RGBA = (0.55, 0.75, 0.95, 0.30)
_AXIS_RGBA = ((0.85, 0.15, 0.15, 1.0), (0.15, 0.65, 0.2, 1.0), (0.15, 0.3, 0.9, 1.0))
_SPAR_RGBA = (0.95, 0.6, 0.1, 1.0)
_PENDULUM_RGBA = (0.25, 0.25, 0.28, 1.0)
_BOB_RGBA = (0.75, 0.1, 0.55, 1.0)


@dataclasses.dataclass(frozen=True)
class BodyPoses:
    """Poses in the inertial frame I of the frames of shell S, spar D and pendulum P.

    All three have their origin at the sphere centre O = (x, y, r) [m]; the pendulum's bob is at
    ``pendulum * (0, 0, -d)``.
    """

    shell: RigidTransform
    spar: RigidTransform
    pendulum: RigidTransform


def body_poses(model: RobotModel, state: Sequence[float]) -> BodyPoses:
    """X_IS, X_ID, X_IP from a plant state (13, :class:`StateIndex` layout, SI units).

    The quaternion need not be unit length (it is normalised, as in the plant).
    """
    state = np.asarray(state, dtype=float)
    if state.shape != (STATE_SIZE,):
        raise ValueError(f"state has shape {state.shape}; expected ({STATE_SIZE},)")
    R_IS = rotation_from_quaternion(state[StateIndex.QUATERNION])
    kinematics = body_kinematics(model, R_IS, state[StateIndex.ALPHA_D],
                                 state[StateIndex.ALPHA_P])
    centre = np.array([state[StateIndex.X], state[StateIndex.Y], model.radius])

    def pose(R: np.ndarray) -> RigidTransform:
        return RigidTransform(RotationMatrix(R), centre)

    return BodyPoses(pose(kinematics.R_IS), pose(kinematics.R_ID), pose(kinematics.R_IP))


def _ring(radius: float, tube: float, segments: int = 96, sides: int = 8) -> Mesh:
    """A thin torus in the x-y plane (major ``radius``, minor ``tube`` [m]) as an in-memory OBJ
    mesh (SceneGraph has no line shape; in memory, so the HTML replay embeds it)."""
    u = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)[:, None]
    v = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)[None, :]
    rho = radius + tube * np.cos(v)
    x, y = rho * np.cos(u), rho * np.sin(u)
    vertices = np.stack([x, y, np.broadcast_to(tube * np.sin(v), x.shape)], axis=-1)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    corners = [i * sides + j, (i + 1) % segments * sides + j,
               (i + 1) % segments * sides + (j + 1) % sides, i * sides + (j + 1) % sides]
    faces = np.stack(corners, axis=-1).reshape(-1, 4) + 1  # OBJ indices start at 1
    text = "".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in vertices.reshape(-1, 3))
    text += "".join(f"f {a} {b} {c} {d}\n" for a, b, c, d in faces)
    return Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".obj", "ring.obj")))


def _visuals(radius: float, offset: float) -> dict[str, list[tuple[str, Shape, RigidTransform,
                                                                    tuple[float, ...]]]]:
    """Frame name -> [(geometry name, shape, pose in the frame, rgba)] for radius r and
    pendulum offset d [m]."""
    r, d = radius, offset
    shell = [("sphere", Sphere(r), RigidTransform(), _SHELL_RGBA)]
    # Ring ⟂ axis k: the torus about z turned so that its axis is the body's axis k.
    ring_turn = (RotationMatrix.MakeYRotation(np.pi / 2), RotationMatrix.MakeXRotation(np.pi / 2),
                 RotationMatrix())
    for k, name in enumerate("xyz"):
        shell.append((f"ring_{name}", _ring(r, 0.012 * r), RigidTransform(ring_turn[k]),
                      _AXIS_RGBA[k]))
        for sign, tag, size in ((1.0, "plus", 0.08), (-1.0, "minus", 0.05)):
            shell.append((f"dot_{name}_{tag}", Sphere(size * r),
                          RigidTransform(sign * r * np.eye(3)[k]), _AXIS_RGBA[k]))
    spar = [("bar", Box(1.9 * r, 0.22 * r, 0.06 * r), RigidTransform(), _SPAR_RGBA),
            ("axle", Cylinder(0.04 * r, 0.4 * r),
             RigidTransform(RotationMatrix.MakeXRotation(np.pi / 2), np.zeros(3)),
             _PENDULUM_RGBA)]
    pendulum = [("rod", Cylinder(0.05 * r, d), RigidTransform([0.0, 0.0, -d / 2]),
                 _PENDULUM_RGBA),
                ("bob", Sphere(min(0.6 * (r - d), 0.4 * d)), RigidTransform([0.0, 0.0, -d]),
                 _BOB_RGBA)]
    return {"shell": shell, "spar": spar, "pendulum": pendulum}


class RobotGeometry(LeafSystem):
    """Poses the robot's visuals in a ``SceneGraph`` from the plant state (float only).

    Ports:
        input ``state``: the plant state (13, :class:`StateIndex` layout, SI units).
        output ``geometry_pose``: ``FramePoseVector`` of the frames ``shell``, ``spar`` and
            ``pendulum`` (X_IS, X_ID, X_IP; see :func:`body_poses`), for
            ``scene_graph.get_source_pose_port(source_id)``.

    Args:
        scene_graph: where the frames and visuals (illustration role) are registered.
        params: robot parameters (radius r and pendulum offset d set the geometry) [m].
        source_name: the ``SceneGraph`` source's name (unique per ``SceneGraph``).

    Attributes:
        source_id: the ``SourceId`` registered in ``scene_graph``.
        frame_ids: frame name (:data:`BODY_FRAMES`) -> ``FrameId``.
    """

    def __init__(self, scene_graph: SceneGraph, params: RobotParams | None = None, *,
                 source_name: str = "spherobot") -> None:
        super().__init__()
        self.model = RobotModel(params)
        self.source_id = scene_graph.RegisterSource(source_name)
        self.frame_ids = {}
        visuals = _visuals(self.model.radius, self.model.pendulum_offset)
        for frame in BODY_FRAMES:
            frame_id = scene_graph.RegisterFrame(self.source_id, GeometryFrame(frame))
            self.frame_ids[frame] = frame_id
            for name, shape, X_FG, rgba in visuals[frame]:
                geometry_id = scene_graph.RegisterGeometry(
                    self.source_id, frame_id, GeometryInstance(X_FG, shape, name))
                scene_graph.AssignRole(self.source_id, geometry_id,
                                       MakePhongIllustrationProperties(rgba))
        self.DeclareVectorInputPort("state", STATE_SIZE)
        self.DeclareAbstractOutputPort("geometry_pose",
                                       lambda: AbstractValue.Make(FramePoseVector()),
                                       self._calc_poses)

    def _calc_poses(self, context, output) -> None:
        poses = body_poses(self.model, self.get_input_port().Eval(context))
        pose_vector = output.get_mutable_value()
        pose_vector.clear()
        for frame in BODY_FRAMES:
            pose_vector.set_value(self.frame_ids[frame], getattr(poses, frame))

    def poses(self, context) -> BodyPoses:
        """The poses on the ``geometry_pose`` output in ``context`` (this system's)."""
        pose_vector = self.GetOutputPort("geometry_pose").Eval(context)
        return BodyPoses(*(pose_vector.value(self.frame_ids[frame]) for frame in BODY_FRAMES))

    @classmethod
    def AddToBuilder(cls, builder: DiagramBuilder, state_port: OutputPort,
                     scene_graph: SceneGraph, params: RobotParams | None = None, *,
                     name: str = "robot_geometry") -> RobotGeometry:
        """Add a :class:`RobotGeometry` fed by ``state_port`` (13) whose poses go to
        ``scene_graph``; return it."""
        geometry = builder.AddNamedSystem(name, cls(scene_graph, params))
        builder.Connect(state_port, geometry.get_input_port())
        builder.Connect(geometry.get_output_port(),
                        scene_graph.get_source_pose_port(geometry.source_id))
        return geometry
