"""3-D visualisation of the robot in Drake's Meshcat: a live view and an offline HTML replay.

What is drawn (Meshcat paths; Drake's z-up world frame W = the inertial frame I, metres):

* ``/spherobot/shell``: frame S at the sphere centre O = (x, y, r), orientation R_IS. A
  translucent sphere of radius r, three great-circle rings (red ⟂ x_S, green ⟂ y_S,
  blue ⟂ z_S) and coloured dots where x_S, y_S, z_S pierce the shell, so that its rotation shows.
* ``/spherobot/spar``: frame D (R_ID = R_IS Rx(αD), origin O). A flat bar along x_S, the αD
  axis, with an axle along y_D (the αP axis).
* ``/spherobot/pendulum``: frame P (R_IP = R_ID Ry(αP), origin O). A rod from O to the bob, and
  the bob at (0, 0, −d) in P.
* ``/ground``: a thin box under z = 0 with a 0.5 m grid; ``/reference``: the reference path
  p_ref (a ``SetLine`` and, because WebGL lines are often 1 pixel wide, a flat ribbon under it).

Poses come from the plant's 13-element state (:class:`~spherobot_drake.dynamics.StateIndex`) via
:func:`body_poses`, which reuses :func:`~spherobot_drake.dynamics.body_kinematics`.

Two ways to drive it (DRAKE_NOTES §6, route 1):

* :meth:`RobotVisualizer.record` post-processes a :class:`SimulationResult` into a Meshcat
  recording (``SetTransform(..., time_in_recording=t)``); ``Meshcat.StaticHtml()`` then gives
  a self-contained HTML replay (three.js and the scene are inlined; it loads nothing from the
  network).
* :class:`MeshcatRobotVisualizer` is a LeafSystem with a periodic publish event that sets the
  poses while a simulation runs. It is not templated, so it must only be added to diagrams that
  are simulated in float, never to the diagram that is linearised.

:func:`animate` does either for a named scenario. Meshcat is only ever bound to the loopback
interface (``MeshcatParams(host="localhost")``). This module never prints; the live URL is given
to an ``on_url`` callback.

``python -m spherobot_drake.visualization --screenshot PNG`` writes the README's figure (see
:func:`main`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import os
import pathlib
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem, System

from .closed_loop import SimulationResult, _resolve, make_reference, simulate
from .dynamics import STATE_SIZE, RobotModel, StateIndex, body_kinematics
from .params import RobotParams
from .rotations import rotation_from_quaternion
from .scenarios import Scenario

__all__ = ["BodyPoses", "body_poses", "RobotVisualizer", "MeshcatRobotVisualizer",
           "MeshcatUnavailableError", "start_meshcat", "animate", "write_html",
           "find_chromium", "screenshot_html", "main", "ROOT_PATH"]

#: Meshcat path of the robot's subtree.
ROOT_PATH = "/spherobot"

_SHELL_RGBA = Rgba(0.55, 0.75, 0.95, 0.30)
_AXIS_RGBA = (Rgba(0.85, 0.15, 0.15, 1.0), Rgba(0.15, 0.65, 0.2, 1.0), Rgba(0.15, 0.3, 0.9, 1.0))
_SPAR_RGBA = Rgba(0.95, 0.6, 0.1, 1.0)
_PENDULUM_RGBA = Rgba(0.25, 0.25, 0.28, 1.0)
_BOB_RGBA = Rgba(0.75, 0.1, 0.55, 1.0)
_GROUND_RGBA = Rgba(0.93, 0.93, 0.9, 1.0)
_GRID_RGBA = Rgba(0.55, 0.55, 0.55, 1.0)
_REFERENCE_RGBA = Rgba(0.9, 0.2, 0.1, 1.0)


class MeshcatUnavailableError(OSError):
    """Meshcat could not be started (``DRAKE_ALLOW_NETWORK=none``, or no port to listen on).

    Drake raises a bare ``RuntimeError``; this says what to do instead. It is an ``OSError``
    (the machine's network setting), so callers that report OS errors in one line, like the
    command line, show its message.
    """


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


class RobotVisualizer:
    """Draws the robot, the ground and a reference path in a Meshcat and poses the bodies.

    Args:
        meshcat: the Meshcat to draw in (see :func:`start_meshcat`).
        params: robot parameters (radius r and pendulum offset d set the geometry) [m].
        prefix: Meshcat path of the robot's subtree.

    Attributes:
        sent: every pose set with a time, as ``(t [s], BodyPoses)`` in call order (what the
            recording holds; tests compare it with the states).
    """

    def __init__(self, meshcat: Meshcat, params: RobotParams | None = None, *,
                 prefix: str = ROOT_PATH) -> None:
        self.meshcat = meshcat
        self.model = RobotModel(params)
        self.prefix = prefix.rstrip("/")
        self.sent: list[tuple[float, BodyPoses]] = []
        self.camera_fov = 50.0  # vertical field of view [deg]
        self._draw_robot()

    # -- scene -------------------------------------------------------------------------------
    def _draw_robot(self) -> None:
        m, r = self.meshcat, self.model.radius
        d = self.model.pendulum_offset
        shell, spar, pendulum = (f"{self.prefix}/{name}" for name in ("shell", "spar",
                                                                      "pendulum"))
        m.SetObject(f"{shell}/sphere", Sphere(r), _SHELL_RGBA)
        angles = np.linspace(0.0, 2.0 * np.pi, 97)
        circle = np.vstack([np.cos(angles), np.sin(angles), np.zeros_like(angles)]) * r
        # Ring ⟂ axis k: the unit circle in the plane of the other two axes.
        for k, name in enumerate("xyz"):
            ring = np.roll(circle, k + 1, axis=0)
            m.SetLine(f"{shell}/ring_{name}", ring, 3.0, _AXIS_RGBA[k])
            offset = np.zeros(3)
            offset[k] = r
            for sign, tag in ((1.0, "plus"), (-1.0, "minus")):
                path = f"{shell}/dot_{name}_{tag}"
                m.SetObject(path, Sphere(0.08 * r if sign > 0 else 0.05 * r), _AXIS_RGBA[k])
                m.SetTransform(path, RigidTransform(sign * offset))
        m.SetObject(f"{spar}/bar", Box(1.9 * r, 0.22 * r, 0.06 * r), _SPAR_RGBA)
        m.SetObject(f"{spar}/axle", Cylinder(0.04 * r, 0.4 * r), _PENDULUM_RGBA)
        m.SetTransform(f"{spar}/axle", RigidTransform(RotationMatrix.MakeXRotation(np.pi / 2),
                                                      np.zeros(3)))
        m.SetObject(f"{pendulum}/rod", Cylinder(0.05 * r, d), _PENDULUM_RGBA)
        m.SetTransform(f"{pendulum}/rod", RigidTransform([0.0, 0.0, -d / 2]))
        bob_radius = min(0.6 * (r - d), 0.4 * d)
        m.SetObject(f"{pendulum}/bob", Sphere(bob_radius), _BOB_RGBA)
        m.SetTransform(f"{pendulum}/bob", RigidTransform([0.0, 0.0, -d]))

    def draw_ground(self, centre: Sequence[float] = (0.0, 0.0), half_size: float = 3.0,
                    spacing: float = 0.5) -> None:
        """A ground slab whose top is z = 0 and a grid on it, around ``centre`` (x, y) [m]."""
        m = self.meshcat
        m.SetProperty("/Grid", "visible", False)  # Meshcat's own grid would z-fight with ours
        m.SetProperty("/Axes", "visible", False)
        cx, cy = (float(v) for v in centre)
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
        """Pose the bodies from a plant state (13). With ``time`` [s], the poses also go into
        the recording (if one is running) at that time."""
        poses = body_poses(self.model, state)
        for name in ("shell", "spar", "pendulum"):
            self.meshcat.SetTransform(f"{self.prefix}/{name}", getattr(poses, name),
                                      time_in_recording=time)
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


def require_fps(fps: float) -> None:
    """Raise ``ValueError`` unless ``fps`` is a finite number > 0 [frames/s]."""
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps = {fps!r} is invalid; allowed: a finite number > 0 [1/s]")


class MeshcatRobotVisualizer(LeafSystem):
    """Live view: poses a :class:`RobotVisualizer` from the plant state while simulating.

    Input port ``state`` (13): the plant state (:class:`StateIndex`). A periodic publish event
    every ``publish_period`` [s] (and forced publishes) calls ``visualizer.set_state(state,
    time=t)``: shown at once and, if a recording is running, recorded at t.

    float only (not templated): add it only to diagrams simulated for viewing, never to one that
    is scalar-converted for ``Linearize``.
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


def _sample_reference(reference: System, duration: float, samples: int = 400) -> np.ndarray | None:
    """p_ref (N, 2) [m] of a time-only reference over [0, duration] s; None if it reads the
    state (waypoints: its path depends on the run)."""
    if reference.num_input_ports() > 0:
        return None
    context = reference.CreateDefaultContext()
    port = reference.GetOutputPort("reference")
    path = []
    for t in np.linspace(0.0, duration, samples):
        context.SetTime(t)
        path.append(port.Eval(context)[0:2])
    return np.array(path)


def _simulate_options(config: Any) -> dict[str, Any]:
    """``simulate`` keyword arguments from ``config`` (see :func:`animate`)."""
    if config is None:
        return {}
    names = ("params", "controller", "simulator_config", "trajectory", "monitor")
    ignored = ("scenario", "log_period")
    if isinstance(config, Mapping):
        unknown = set(config) - set(names) - {"simulator", "robot", *ignored}
        if unknown:
            raise ValueError(f"config has unknown keys {sorted(unknown)}; allowed: "
                             f"{', '.join(names)}, simulator, robot")
        get = config.get
    else:
        def get(name: str, default: Any = None) -> Any:
            return getattr(config, name, default)
    options = {name: get(name) for name in names if get(name) is not None}
    if "simulator_config" not in options and get("simulator") is not None:
        options["simulator_config"] = get("simulator")
    robot = get("robot")
    if "params" not in options and robot is not None:
        options["params"] = _as_params(robot)
    return options


def _as_params(robot: Any) -> RobotParams:
    """RobotParams from RobotParams, a dataclass with its fields (the YAML form of the run
    config) or a mapping; ``ValueError`` names a bad field."""
    if isinstance(robot, RobotParams):
        return robot
    if dataclasses.is_dataclass(robot) and not isinstance(robot, type):
        return RobotParams(**dataclasses.asdict(robot))
    if isinstance(robot, Mapping):
        return RobotParams(**robot)
    raise ValueError(f"config.robot = {robot!r} is invalid; allowed: RobotParams, its YAML "
                     "dataclass or a mapping of its fields")


def _simulate_live(scenario: str | Scenario, duration: float | None, options: dict[str, Any],
                   visualizer: RobotVisualizer, fps: float, realtime_rate: float,
                   log_period: float) -> SimulationResult:
    """:func:`simulate` with a :class:`MeshcatRobotVisualizer` fed by the plant state, paced
    at ``realtime_rate``."""
    resolved = _resolve(scenario, duration)
    path = _sample_reference(make_reference(resolved, options.get("trajectory")),
                             resolved.duration)
    if path is not None:
        visualizer.draw_reference(path)

    def add_view(builder: DiagramBuilder, plant: System) -> None:
        view = builder.AddNamedSystem("meshcat_view",
                                      MeshcatRobotVisualizer(visualizer, 1.0 / fps))
        builder.Connect(plant.GetOutputPort("state"), view.get_input_port(0))

    return simulate(resolved, log_period=log_period, add_systems=add_view,
                    realtime_rate=realtime_rate, **options)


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


def animate(scenario: str | Scenario, *, duration: float | None = None,
            html: pathlib.Path | None = None, live: bool = False, config: Any = None,
            fps: float = 30.0, on_url: Callable[[str], None] | None = None,
            on_result: Callable[[SimulationResult], None] | None = None,
            meshcat: Meshcat | None = None, realtime_rate: float = 1.0,
            camera_distance: float | None = None, autoplay: bool = True) -> pathlib.Path | None:
    """Simulate a scenario and show it in Meshcat: an HTML replay and/or a live view.

    Args:
        scenario: ``"direction"``, ``"circle"`` or a :class:`Scenario`.
        duration: overrides the scenario's duration [s].
        html: where to write the self-contained HTML replay (``Meshcat.StaticHtml``); it opens
            offline in a browser.
        live: simulate with the view in the loop, paced at ``realtime_rate``, on a Meshcat at
            ``http://localhost:PORT`` (loopback only). The URL goes to ``on_url`` before the
            run starts (nothing is printed); ``on_url`` may block, e.g. until a browser is open.
            After the run the replay is published to it too. The server stops when this
            function returns unless ``meshcat`` is given.
        config: extra ``simulate`` options: None, a mapping, or an object (e.g. the CLI's
            ``RunConfig``) with any of ``params`` (RobotParams) or ``robot`` (its fields),
            ``controller`` (ControllerConfig), ``simulator_config`` or ``simulator``
            (SimulatorConfig), ``trajectory``, ``monitor`` (MonitorConfig). Its ``scenario``
            is ignored (pass a Scenario as ``scenario``) and so is ``log_period`` (the log
            runs at ``fps``).
        fps: frames per second of the recording and of the live view [1/s].
        on_url: called with the live view's URL (live only).
        on_result: called with the :class:`SimulationResult` (e.g. to report an early stop).
        meshcat: a Meshcat to use (kept by the caller) instead of a new loopback one.
        realtime_rate: pacing of the live run (1 = real time, 0 = as fast as possible).
        camera_distance: camera distance from the robot's final position [m] (default from
            the path's extent).
        autoplay: the replay starts playing when the page opens (else it shows the final
            state until played from the page's Animations controls).

    Returns:
        The HTML path, or None when ``html`` is None (live only).

    Raises:
        ValueError: neither ``html`` nor ``live``, a bad ``fps`` or ``config``, or the errors
            of :func:`simulate` (unknown scenario, ...).
        MeshcatUnavailableError: Meshcat is disabled (``DRAKE_ALLOW_NETWORK``) or cannot start.
    """
    if html is None and not live:
        raise ValueError("animate needs html=PATH (an HTML replay) and/or live=True")
    require_fps(fps)
    options = _simulate_options(config)
    log_period = 1.0 / fps
    if meshcat is None:
        meshcat = start_meshcat()
    visualizer = RobotVisualizer(meshcat, options.get("params"))
    visualizer.draw_ground()
    visualizer.frame_camera((0.0, 0.0), distance=camera_distance or 2.0)
    if live:
        if on_url is not None:
            on_url(meshcat.web_url())
        result = _simulate_live(scenario, duration, options, visualizer, fps, realtime_rate,
                                log_period)
    else:
        result = simulate(scenario, duration=duration, log_period=log_period, **options)
    if on_result is not None:
        on_result(result)
    _frame_run(visualizer, result, camera_distance)
    visualizer.record(result, fps=fps, autoplay=autoplay)
    return write_html(meshcat, html) if html is not None else None


def _frame_run(visualizer: RobotVisualizer, result: SimulationResult,
               distance: float | None) -> None:
    """Ground around the run and the camera on the robot's final position."""
    if len(result.t) == 0:
        return
    points = np.vstack([result.position, result.p_ref])
    points = points[np.all(np.isfinite(points), axis=1)]
    low, high = points.min(axis=0), points.max(axis=0)
    extent = float(np.max(high - low))
    visualizer.draw_ground(np.round((low + high) / 2 / 0.5) * 0.5,
                           half_size=max(3.0, np.ceil(extent / 2 + 1.5)))
    final = result.state[-1]
    robot = np.array([final[StateIndex.X], final[StateIndex.Y]])
    # Look past the robot at the path: stand on the far side of it from the path's centre.
    away = robot - points.mean(axis=0)
    azimuth, target = -1.0, robot
    if np.linalg.norm(away) > 0.05:
        azimuth = float(np.arctan2(away[1], away[0])) + 0.5
        # Aim a little past the robot, so that it sits low in the picture and more path shows.
        target = robot - 0.25 * visualizer.model.radius / 0.2 * away / np.linalg.norm(away)
    visualizer.frame_camera(target, distance=distance or float(np.clip(0.6 + 0.25 * extent,
                                                                      1.0, 3.0)),
                            azimuth=azimuth, elevation=0.55)


# -- headless screenshots -----------------------------------------------------------------------
def find_chromium() -> str | None:
    """Path of a Chromium (or Chrome) executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def screenshot_html(html: pathlib.Path, png: pathlib.Path, *, width: int = 800,
                    height: int = 600, virtual_time_ms: int = 4000, chromium: str | None = None,
                    timeout: float = 45.0, attempts: int = 2) -> pathlib.Path:
    """Render an HTML file with headless Chromium (no network: every host resolves to
    nothing and the proxy is a closed local port) and save a ``width`` × ``height`` px PNG.

    WebGL runs on SwiftShader (CPU). ``virtual_time_ms`` is the page's virtual-time budget
    [ms]: how far the animation has played when the picture is taken. Headless Chromium
    occasionally never returns; after ``timeout`` [s] its process group is killed and it is
    tried again, up to ``attempts`` times.

    Raises:
        FileNotFoundError: no Chromium (``chromium`` not on PATH).
        RuntimeError: Chromium failed, timed out or wrote no PNG (with its stderr tail).
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no Chromium found (install Debian's 'chromium' package)")
    html, png = pathlib.Path(html).resolve(), pathlib.Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    failure = ""
    for _ in range(max(1, attempts)):
        with tempfile.TemporaryDirectory(prefix="spherobot_chromium_") as profile:
            target = pathlib.Path(profile) / "shot.png"
            command = [
                chromium, "--headless", "--no-sandbox", "--disable-gpu",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
                "--no-first-run", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--disable-extensions",
                "--disable-default-apps", "--hide-scrollbars",
                "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
                f"--user-data-dir={profile}", f"--screenshot={target}",
                f"--window-size={width},{height}", f"--virtual-time-budget={virtual_time_ms}",
                html.as_uri(),
            ]
            returncode, stderr = _run_process_group(command, timeout)
            if returncode == 0 and target.exists():
                shutil.move(str(target), png)
                return png
            tail = "\n".join(stderr.strip().splitlines()[-10:])
            failure = (f"timed out after {timeout} s" if returncode is None
                       else f"exited with {returncode}") + \
                f" and {'a' if target.exists() else 'no'} screenshot:\n{tail}"
    raise RuntimeError(f"chromium {failure}")


def _run_process_group(command: list[str], timeout: float) -> tuple[int | None, str]:
    """Run ``command`` in its own process group; on timeout kill that group (Chromium's
    helper processes too). Returns (exit code or None on timeout, stderr)."""
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=timeout)
        return process.returncode, stderr
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        _, stderr = process.communicate()
        return None, stderr


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spherobot_drake.visualization [--scenario circle] [--duration S]
    [--html FILE] [--screenshot PNG]``: write an HTML replay and optionally its screenshot
    (the README figure is made with ``--duration 15 --screenshot
    diagrams/figures/animation.png``)."""
    parser = argparse.ArgumentParser(prog="python -m spherobot_drake.visualization",
                                     description=main.__doc__)
    parser.add_argument("--scenario", default="circle")
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    parser.add_argument("--html", type=pathlib.Path, help="HTML replay (default: temporary)")
    parser.add_argument("--screenshot", type=pathlib.Path,
                        help="PNG of the final state (the HTML then does not autoplay)")
    parser.add_argument("--width", type=int, default=1000)
    parser.add_argument("--height", type=int, default=700)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        html = args.html or pathlib.Path(folder) / "animation.html"
        # Playing the replay headless costs real time per frame, so the picture is of the
        # final state, shown without playing.
        animate(args.scenario, duration=args.duration, html=html,
                autoplay=args.screenshot is None)
        if args.screenshot is not None:
            screenshot_html(html, args.screenshot, width=args.width, height=args.height,
                            virtual_time_ms=2000)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
