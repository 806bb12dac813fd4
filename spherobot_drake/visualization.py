"""3-D visualisation of a run in Drake's Meshcat: :func:`animate` simulates a scenario and shows
it as an offline HTML replay and/or a live view on localhost.

The pieces live in their own modules (their names are importable from here too):

* :mod:`~spherobot_drake.geometry`: :class:`RobotGeometry`, the plant state as ``SceneGraph``
  frame poses (shell, spar, pendulum), and :func:`body_poses`;
* :mod:`~spherobot_drake.meshcat_view`: a loopback Meshcat (:func:`start_meshcat`), Drake's
  ``MeshcatVisualizer`` on that geometry (:func:`add_meshcat_view`, live), the replay recorder
  and scenery (:class:`RobotVisualizer`), :func:`write_html`;
* :mod:`~spherobot_drake.screenshot`: headless-Chromium pictures of a replay and the command
  that makes the README's figure (``python -m spherobot_drake.visualization`` runs it).

Meshcat is only ever bound to the loopback interface. This module never prints; the live URL
is given to an ``on_url`` callback.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem, System

from .closed_loop import make_reference
from .config import RunConfig
from .config import simulate_options as run_simulate_options
from .dynamics import StateIndex
from .geometry import BodyPoses, RobotGeometry, body_poses
from .meshcat_view import (
    ROOT_PATH,
    MeshcatRobotVisualizer,
    MeshcatUnavailableError,
    RobotVisualizer,
    add_meshcat_view,
    require_fps,
    start_meshcat,
    write_html,
)
from .plants import plant_config
from .scenarios import Scenario
from .screenshot import find_chromium, main, screenshot_html
from .simulation import SimulationResult, resolve_scenario, simulate
from .terrain import Terrain

__all__ = ["BodyPoses", "body_poses", "RobotGeometry", "RobotVisualizer",
           "MeshcatRobotVisualizer", "MeshcatUnavailableError", "start_meshcat",
           "add_meshcat_view", "animate", "write_html", "require_fps", "find_chromium",
           "screenshot_html", "main", "ROOT_PATH", "SIMULATE_OPTIONS", "simulate_options",
           "tilt_scene", "SlopeFrame", "GROUND_FRAME_PATHS", "CONTACT_PLANT_PATH"]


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


#: The keyword arguments of ``simulate`` that :func:`animate`'s ``config`` may give.
SIMULATE_OPTIONS = ("params", "controller", "simulator_config", "trajectory", "monitor",
                    "plant", "sensor", "predict_state", "outcome", "fixed_rolling_steps")


def simulate_options(config: RunConfig | Mapping[str, Any] | None) -> dict[str, Any]:
    """``simulate`` keyword arguments from ``config`` (a ``RunConfig``, a mapping of
    :data:`SIMULATE_OPTIONS` names, or None for none); see :func:`animate`."""
    if config is None:
        return {}
    if isinstance(config, Mapping):
        unknown = set(config) - set(SIMULATE_OPTIONS)
        if unknown:
            raise ValueError(f"config has unknown keys {sorted(unknown)}; allowed: "
                             f"{', '.join(SIMULATE_OPTIONS)}")
        return {name: value for name, value in config.items() if value is not None}
    # The run's own mapping (config.simulate_options), so an animation runs what
    # ``spherobot simulate`` runs; the log period is the animation's frame period.
    options = run_simulate_options(config)
    options.pop("log_period")
    return {name: value for name, value in options.items() if value is not None}


def _simulate_live(scenario: str | Scenario, duration: float | None, options: dict[str, Any],
                   visualizer: RobotVisualizer, fps: float, realtime_rate: float,
                   log_period: float) -> SimulationResult:
    """:func:`simulate` with the robot's geometry and Drake's ``MeshcatVisualizer`` in the
    loop, fed by the plant state and paced at ``realtime_rate``."""
    resolved = resolve_scenario(scenario, duration)
    path = _sample_reference(make_reference(resolved, options.get("trajectory")),
                             resolved.duration)
    if path is not None:
        visualizer.draw_reference(path)

    def add_view(builder: DiagramBuilder, plant: System) -> None:
        # The no-slip plant: the robot's geometry follows the plant's state output.
        add_meshcat_view(builder, plant.GetOutputPort("state"), visualizer.meshcat,
                         options.get("params"), publish_period=1.0 / fps,
                         prefix=visualizer.prefix)
        terrain = plant_config(options.get("plant")).terrain
        if not terrain.is_flat:
            builder.AddNamedSystem("slope_frame", SlopeFrame(visualizer.meshcat, terrain,
                                                             1.0 / fps))

    # The view's publish events end an integrator step every 1/fps anyway: loggers on the
    # same period cost no extra step, and resampling every step would only add evaluations.
    return simulate(resolved, log_period=log_period, log_scheme="periodic",
                    add_systems=add_view, realtime_rate=realtime_rate, **options)


#: Meshcat path under which the contact plant's own ``SceneGraph`` is drawn (world frame:
#: its ground is tilted in the plant, so this path is not tilted by :func:`tilt_scene`).
CONTACT_PLANT_PATH = "/contact_plant"


def _simulate_contact_plant(scenario: str | Scenario, duration: float | None,
                            options: dict[str, Any], visualizer: RobotVisualizer, fps: float,
                            live: bool, realtime_rate: float, log_period: float,
                            autoplay: bool) -> SimulationResult:
    """:func:`simulate` on the contact plant with Drake's ``MeshcatVisualizer`` on the plant's
    own ``SceneGraph`` (its ``query`` port: the ``MultibodyPlant``'s bodies and tilted ground
    as simulated, sinkage and slip included) in the loop, recording at ``fps`` for the
    replay; live (paced at ``realtime_rate``) or as fast as possible."""
    resolved = resolve_scenario(scenario, duration)
    path = _sample_reference(make_reference(resolved, options.get("trajectory")),
                             resolved.duration)
    if path is not None:
        visualizer.draw_reference(path)
    views: list[MeshcatVisualizer] = []

    def add_view(builder: DiagramBuilder, plant: System) -> None:
        view = MeshcatVisualizer.AddToBuilder(
            builder, plant.GetOutputPort("query"), visualizer.meshcat,
            MeshcatVisualizerParams(publish_period=1.0 / fps, prefix=CONTACT_PLANT_PATH))
        # Poses are also set as they are recorded: the page shows the final state before
        # (or without) playing, as RobotVisualizer.record leaves it.
        view.StartRecording(set_transforms_while_recording=True)
        views.append(view)

    # The plant steps every time_step and the view publishes every 1/fps: loggers on that
    # period cost no extra step.
    result = simulate(resolved, log_period=log_period, log_scheme="periodic",
                      add_systems=add_view, realtime_rate=realtime_rate if live else 0.0,
                      **options)
    (view,) = views
    view.StopRecording()
    animation = view.get_mutable_recording()
    animation.set_autoplay(autoplay)
    animation.set_clamp_when_finished(True)
    view.PublishRecording()
    visualizer.draw_reference(result.p_ref)
    return result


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
        config: extra ``simulate`` options: None, a mapping of ``simulate``'s keyword
            arguments (:data:`SIMULATE_OPTIONS`: ``params``, ``controller``,
            ``simulator_config``, ``trajectory``, ``monitor``, ``plant``, ``sensor``,
            ``predict_state``, ``outcome``), or a :class:`RunConfig` (its robot,
            controller, simulator, monitor, plant, sensor and predict_state, as
            ``spherobot simulate`` runs them; its ``scenario`` is ignored, pass a
            Scenario as ``scenario``, and so is ``log_period``: the log runs at ``fps``).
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
    options = simulate_options(config)
    log_period = 1.0 / fps
    if meshcat is None:
        meshcat = start_meshcat()
    contact = plant_config(options.get("plant")).kind == "contact"
    visualizer = RobotVisualizer(meshcat, options.get("params"), robot=not contact)
    tilt_scene(meshcat, plant_config(options.get("plant")).terrain)
    visualizer.draw_ground()
    visualizer.frame_camera((0.0, 0.0), distance=camera_distance or 2.0)
    if contact:
        # The contact plant's own SceneGraph draws the robot and its tilted ground.
        if live and on_url is not None:
            on_url(meshcat.web_url())
        result = _simulate_contact_plant(scenario, duration, options, visualizer, fps, live,
                                         realtime_rate, log_period, autoplay)
        if on_result is not None:
            on_result(result)
        _frame_run(visualizer, result, camera_distance)
        return write_html(meshcat, html) if html is not None else None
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


#: Meshcat paths drawn in the ground frame G (terrain.py): tilted together on a slope.
GROUND_FRAME_PATHS = (ROOT_PATH, "/ground", "/reference")


def tilt_scene(meshcat: Meshcat, terrain: Terrain) -> None:
    """Draw the robot, the ground and the reference path on the terrain's slope: their Meshcat
    parents get the pose ``R_WG`` (identity on flat ground), as the states are in G."""
    pose = RigidTransform(RotationMatrix(terrain.ground_rotation()), [0.0, 0.0, 0.0])
    for path in GROUND_FRAME_PATHS:
        meshcat.SetTransform(path, pose)


class SlopeFrame(LeafSystem):
    """Keeps :func:`tilt_scene`'s poses during a live run (``MeshcatVisualizer`` deletes its
    subtree, and with it the pose, when the simulation initialises)."""

    def __init__(self, meshcat: Meshcat, terrain: Terrain, period: float) -> None:
        super().__init__()
        self.meshcat, self.terrain = meshcat, terrain
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:
        tilt_scene(self.meshcat, self.terrain)
        return EventStatus.Succeeded()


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


if __name__ == "__main__":
    raise SystemExit(main())
