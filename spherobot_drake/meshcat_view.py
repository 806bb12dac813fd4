"""Drake's ``MeshcatVisualizer`` on the robot's geometry: a loopback Meshcat, the live view, the
recorded replay and the scenery (ground, reference path, camera).

The robot is always drawn through ``SceneGraph``: for the no-slip plant
:class:`~spherobot_drake.geometry.RobotGeometry` turns the plant state into frame poses and
Drake's ``MeshcatVisualizer`` draws them; a plant with a ``SceneGraph`` of its own (the contact
plant's ``query`` port) drives a ``MeshcatVisualizer`` directly (``visualization.animate``),
and :class:`RobotVisualizer` then draws only the scenery (``robot=False``).

* Live: :func:`add_meshcat_view` adds ``RobotGeometry`` (+ a ``SceneGraph``) and a
  ``MeshcatVisualizer`` to a diagram that is simulated in float (never to one that is
  linearised: ``RobotGeometry`` is not templated).
* Replay: :meth:`RobotVisualizer.record` feeds the logged states of a
  :class:`~spherobot_drake.simulation.SimulationResult` through its own small diagram (state
  source → ``RobotGeometry`` → ``SceneGraph`` → ``MeshcatVisualizer``) between Meshcat's
  ``StartRecording`` and ``PublishRecording``; :func:`write_html` then saves
  ``Meshcat.StaticHtml()``, a self-contained replay (three.js and the scene are inlined; it
  loads nothing from the network).

The ground (``/ground``: a slab under z = 0 and a 0.5 m grid) and the reference path
(``/reference``: a line and, because WebGL lines are often 1 pixel wide, a flat ribbon under it)
are static scenery drawn once with Meshcat's line and mesh calls (``SceneGraph`` has no lines).
Meshcat is only ever bound to the loopback interface (``MeshcatParams(host="localhost")``).
This module never prints.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pathlib
import tempfile
from collections.abc import Iterator, Sequence

import numpy as np
from pydrake.geometry import (
    Box,
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem, OutputPort
from pydrake.systems.primitives import ConstantVectorSource

from .dynamics import STATE_SIZE, RobotModel, StateIndex
from .geometry import BodyPoses, RobotGeometry
from .params import RobotParams
from .simulation import SimulationResult

__all__ = ["ROOT_PATH", "MeshcatUnavailableError", "start_meshcat", "add_meshcat_view",
           "RobotVisualizer", "MeshcatRobotVisualizer", "require_fps", "write_html"]

#: Meshcat path of the robot's subtree (the ``MeshcatVisualizer`` prefix).
ROOT_PATH = "/spherobot"

_GROUND_RGBA = Rgba(0.93, 0.93, 0.9, 1.0)
_GRID_RGBA = Rgba(0.55, 0.55, 0.55, 1.0)
_REFERENCE_RGBA = Rgba(0.9, 0.2, 0.1, 1.0)


class MeshcatUnavailableError(OSError):
    """Meshcat could not be started (``DRAKE_ALLOW_NETWORK=none``, or no port to listen on).

    Drake raises a bare ``RuntimeError``; this says what to do instead. It is an ``OSError``
    (the machine's network setting), so callers that report OS errors in one line, like the
    command line, show its message.
    """


@contextlib.contextmanager
def _quiet_drake_info() -> Iterator[None]:
    """Silence Drake's "Meshcat listening for connections at ..." INFO line (the caller
    reports the URL itself)."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        yield
    finally:
        logger.setLevel(level)


def start_meshcat(port: int | None = None) -> Meshcat:
    """A Meshcat server bound to 127.0.0.1 only (never all interfaces).

    Args:
        port: TCP port; None takes the first free one from 7000 up.

    Raises:
        MeshcatUnavailableError: Meshcat is disabled (``DRAKE_ALLOW_NETWORK`` without
            ``meshcat``) or the port could not be opened; the message says what to do.
    """
    try:
        with _quiet_drake_info():
            return Meshcat(MeshcatParams(host="localhost", port=port))
    except RuntimeError as error:
        setting = os.environ.get("DRAKE_ALLOW_NETWORK")
        if "DRAKE_ALLOW_NETWORK" in str(error):
            raise MeshcatUnavailableError(
                f"the 3-D view needs Meshcat, which is disabled by DRAKE_ALLOW_NETWORK="
                f"{setting!r}; set DRAKE_ALLOW_NETWORK=meshcat (it listens on localhost only) "
                "or unset it") from error
        raise MeshcatUnavailableError(f"Meshcat could not start on localhost"
                                      f"{'' if port is None else f' port {port}'}: {error}"
                                      ) from error


def require_fps(fps: float) -> None:
    """Raise ``ValueError`` unless ``fps`` is a finite number > 0 [frames/s]."""
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps = {fps!r} is invalid; allowed: a finite number > 0 [1/s]")


def add_meshcat_view(builder: DiagramBuilder, state_port: OutputPort, meshcat: Meshcat,
                     params: RobotParams | None = None, *, publish_period: float = 1.0 / 30.0,
                     scene_graph: SceneGraph | None = None,
                     prefix: str = ROOT_PATH) -> MeshcatVisualizer:
    """Add the robot's geometry, fed by ``state_port`` (the plant state, 13), and Drake's
    ``MeshcatVisualizer`` publishing every ``publish_period`` [s]; return the visualizer.

    ``scene_graph``: the plant's own ``SceneGraph`` if it has one (e.g. a ``MultibodyPlant``);
    else a new one is added.
    """
    if scene_graph is None:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    RobotGeometry.AddToBuilder(builder, state_port, scene_graph, params)
    return MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat,
        MeshcatVisualizerParams(publish_period=publish_period, prefix=prefix))


class RobotVisualizer:
    """Draws the robot (through ``SceneGraph`` and ``MeshcatVisualizer``), the ground and a
    reference path in a Meshcat, poses the bodies and records replays.

    Args:
        meshcat: the Meshcat to draw in (see :func:`start_meshcat`).
        params: robot parameters (radius r and pendulum offset d set the geometry) [m].
        prefix: Meshcat path of the robot's subtree.
        robot: draw the robot from the plant state (``RobotGeometry``). False when the
            plant's own ``SceneGraph`` draws it (the contact plant, ``visualization.animate``):
            then only the scenery is drawn, without a ground slab (the plant has its own
            ground), and :meth:`set_state` / :meth:`record` are not available.

    Attributes:
        sent: every pose set with a time, as ``(t [s], BodyPoses)`` in call order, read back
            from ``RobotGeometry``'s output (what the recording holds; tests compare it with
            the states).
    """

    def __init__(self, meshcat: Meshcat, params: RobotParams | None = None, *,
                 prefix: str = ROOT_PATH, robot: bool = True) -> None:
        self.meshcat = meshcat
        self.model = RobotModel(params)
        self.prefix = prefix.rstrip("/")
        self.sent: list[tuple[float, BodyPoses]] = []
        self.camera_fov = 50.0  # vertical field of view [deg]
        self.robot = robot
        if not robot:
            return
        builder = DiagramBuilder()
        self._state = builder.AddNamedSystem("state", ConstantVectorSource(np.zeros(STATE_SIZE)))
        self._view = add_meshcat_view(builder, self._state.get_output_port(), meshcat, params,
                                      prefix=self.prefix)
        self._diagram = builder.Build()
        self._geometry = self._diagram.GetSubsystemByName("robot_geometry")
        self._context = self._diagram.CreateDefaultContext()
        rest = np.zeros(STATE_SIZE)
        rest[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
        self.set_state(rest)  # draws the robot, upright at the origin

    # -- scenery -----------------------------------------------------------------------------
    def draw_ground(self, centre: Sequence[float] = (0.0, 0.0), half_size: float = 3.0,
                    spacing: float = 0.5) -> None:
        """A ground slab whose top is z = 0 and a grid on it, around ``centre`` (x, y) [m]."""
        m = self.meshcat
        m.SetProperty("/Grid", "visible", False)  # Meshcat's own grid would z-fight with ours
        m.SetProperty("/Axes", "visible", False)
        cx, cy = (float(v) for v in centre)
        if self.robot:  # (else the plant's SceneGraph has a ground of its own)
            m.SetObject("/ground/slab", Box(2 * half_size, 2 * half_size, 0.02), _GROUND_RGBA)
            m.SetTransform("/ground/slab", RigidTransform([cx, cy, -0.0101]))
        ticks = np.arange(-half_size, half_size + 1e-9, spacing)
        n = len(ticks)
        z = np.full(n, 0.0005)
        lo, hi = np.full(n, -half_size), np.full(n, half_size)
        start = np.hstack([np.vstack([ticks + cx, lo + cy, z]),
                           np.vstack([lo + cx, ticks + cy, z])])
        end = np.hstack([np.vstack([ticks + cx, hi + cy, z]),
                         np.vstack([hi + cx, ticks + cy, z])])
        m.SetLineSegments("/ground/grid", start, end, 1.0, _GRID_RGBA)

    def draw_reference(self, path_xy: np.ndarray, width: float = 0.03) -> None:
        """The reference path (N, 2) [m, inertial frame] on the ground: a line and a flat
        ribbon ``width`` [m] wide."""
        path_xy = np.asarray(path_xy, dtype=float).reshape(-1, 2)
        path_xy = path_xy[np.all(np.isfinite(path_xy), axis=1)]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(path_xy, axis=0), axis=1) > 1e-6])
        path_xy = path_xy[keep]
        if len(path_xy) < 2:
            return
        points = np.vstack([path_xy.T, np.full(len(path_xy), 0.003)])
        self.meshcat.SetLine("/reference/line", points, 3.0, _REFERENCE_RGBA)
        tangent = np.gradient(path_xy, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) * (width / 2)
        n = len(path_xy)
        left, right = path_xy + normal, path_xy - normal
        vertices = np.vstack([np.vstack([left, right]).T, np.full(2 * n, 0.002)])
        i = np.arange(n - 1)
        faces = np.hstack([np.vstack([i, i + n, i + 1]), np.vstack([i + 1, i + n, i + n + 1])])
        self.meshcat.SetTriangleMesh("/reference/ribbon", vertices, faces.astype(np.int32),
                                     _REFERENCE_RGBA)

    def frame_camera(self, target_xy: Sequence[float], distance: float = 1.6,
                     azimuth: float = -1.0, elevation: float = 0.5) -> None:
        """Look at the point (x, y, r/2) [m] from ``distance`` [m], ``azimuth`` [rad] about z from
        the +x axis and ``elevation`` [rad] above the ground."""
        target = np.array([target_xy[0], target_xy[1], 0.5 * self.model.radius], dtype=float)
        direction = np.array([np.cos(elevation) * np.cos(azimuth),
                              np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
        self.meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=self.camera_fov))
        self.meshcat.SetCameraPose(target + distance * direction, target)

    # -- poses -------------------------------------------------------------------------------
    def set_state(self, state: Sequence[float], time: float | None = None) -> BodyPoses:
        """Pose the bodies from a plant state (13) by publishing the ``MeshcatVisualizer``.
        With ``time`` [s], the poses also go into the recording (if one is running) at that
        time."""
        if not self.robot:
            raise ValueError("RobotVisualizer(robot=False) draws no robot: the plant's own "
                             "SceneGraph poses it")
        source_context = self._state.GetMyContextFromRoot(self._context)
        self._state.get_mutable_source_value(source_context).set_value(
            np.asarray(state, dtype=float))
        if time is not None:
            self._context.SetTime(float(time))
        poses = self._geometry.poses(self._geometry.GetMyContextFromRoot(self._context))
        self._diagram.ForcedPublish(self._context)
        if time is not None:
            self.sent.append((float(time), poses))
        return poses

    def record(self, result: SimulationResult, *, fps: float = 30.0,
               draw_reference: bool = True, autoplay: bool = True) -> None:
        """Replace the recording with the run in ``result``, sampled at ``fps`` [1/s], and
        publish it (ready for ``StaticHtml``). Samples are the logged states nearest each
        frame; the scene is left at the final state, which is what a page shows before (or
        without, ``autoplay=False``) playing the animation and after it has played."""
        require_fps(fps)
        if not self.robot:
            raise ValueError("RobotVisualizer(robot=False) records no robot: record with the "
                             "plant's own MeshcatVisualizer (visualization.animate does)")
        if len(result.t) == 0:
            raise ValueError("the SimulationResult has no samples to animate")
        if draw_reference:
            self.draw_reference(result.p_ref)
        m = self.meshcat
        self.sent = []
        m.DeleteRecording()
        m.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
        frame_times = np.arange(0.0, result.t[-1] + 0.5 / fps, 1.0 / fps)
        rows = np.unique(np.searchsorted(result.t, frame_times - 0.5 / fps))
        rows = rows[rows < len(result.t)]
        for row in rows:
            self.set_state(result.state[row], time=float(result.t[row]))
        m.StopRecording()
        animation = m.get_mutable_recording()
        animation.set_autoplay(autoplay)
        animation.set_clamp_when_finished(True)
        m.PublishRecording()
        self.set_state(result.state[-1])


class MeshcatRobotVisualizer(LeafSystem):
    """A :class:`RobotVisualizer` posed from the plant state by a periodic publish event (for
    a diagram without a ``SceneGraph`` of its own; :func:`add_meshcat_view` is the direct
    route). Not templated: add it only to diagrams that are simulated in float.

    Ports:
        input ``state``: the plant state (13).

    Args:
        visualizer: the scene to pose.
        publish_period: [s], > 0.
    """

    def __init__(self, visualizer: RobotVisualizer, publish_period: float = 1.0 / 30.0) -> None:
        super().__init__()
        if not (np.isfinite(publish_period) and publish_period > 0):
            raise ValueError(f"publish_period = {publish_period!r} is invalid; allowed: > 0 [s]")
        self.visualizer = visualizer
        self.DeclareVectorInputPort("state", STATE_SIZE)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context) -> EventStatus:
        self.visualizer.set_state(self.get_input_port(0).Eval(context), time=context.get_time())
        return EventStatus.Succeeded()


def write_html(meshcat: Meshcat, html: pathlib.Path) -> pathlib.Path:
    """Write ``meshcat.StaticHtml()`` (self-contained replay, ~2 MB) to ``html`` atomically
    (a temporary file in the same folder, then renamed); return the path."""
    html = pathlib.Path(html)
    html.parent.mkdir(parents=True, exist_ok=True)
    text = meshcat.StaticHtml()
    handle, temporary = tempfile.mkstemp(prefix=f".{html.name}.", dir=html.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        umask = os.umask(0o022)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp's 0600 would hide it from others
        os.replace(temporary, html)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    return html
