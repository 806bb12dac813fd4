"""Graphviz export of the closed-loop diagram (Drake's ``GetGraphvizString``), reproducibly.

Drake names the Graphviz nodes and clusters after each system's numeric id (``s12``,
``cluster12diagram``), a process-wide counter, and lists the edges in an order that follows
memory addresses. :func:`normalize_graphviz` replaces the node ids by the subsystem names and
the cluster ids by their order of appearance, and sorts the edges, so the same diagram always
gives the same text; the export and the staleness test both use it.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
import shutil
import subprocess

from pydrake.systems.framework import Diagram

from .closed_loop import build_closed_loop, make_reference, task_space_mode_for
from .control.state_predictor import predictor_for
from .params import RobotParams
from .scenarios import ControllerConfig, Scenario, named_scenario
from .sensors import NoisySensor, SensorConfig

__all__ = ["closed_loop_diagram", "graphviz_text", "normalize_graphviz", "render",
           "start_render", "finish_render", "RENDER_FORMATS"]

RENDER_FORMATS = ("svg", "png")

_NODE = re.compile(r"^(s\d+) \[", re.MULTILINE)
_NAME = re.compile(r"^name=(\S+)$", re.MULTILINE)
_EDGE = re.compile(r"^\S+ -> \S+$")
_NUMBERED = re.compile(r"(?<=digraph _)(\d+)|(?<=cluster)(\d+)")


def closed_loop_diagram(scenario: str | Scenario = "circle", *,
                        params: RobotParams | None = None,
                        controller: ControllerConfig | None = None,
                        log_period: float = 0.02, sensor: SensorConfig | None = None,
                        predict_state: bool | None = None) -> Diagram:
    """The diagram that ``simulate`` runs for ``scenario`` (loggers included); with a
    ``sensor``, its block and (``predict_state``, by default when it has a delay) the state
    predictor, as ``simulate`` adds them."""
    if isinstance(scenario, str):
        scenario = named_scenario(scenario)
    controller = dataclasses.replace(controller) if controller else ControllerConfig()
    mode = controller.task_space.mode or task_space_mode_for(scenario.reference)
    controller.task_space = dataclasses.replace(controller.task_space, mode=mode)
    predictor = predictor_for(params if params is not None else RobotParams(), sensor,
                              model_scale=controller.model_scale, predict_state=predict_state)
    return build_closed_loop(params, reference=make_reference(scenario), controller=controller,
                             log_period=log_period,
                             sensor=NoisySensor(sensor) if sensor is not None else None,
                             state_predictor=predictor)


def normalize_graphviz(text: str) -> str:
    """Drake's Graphviz text with stable node ids (subsystem names) and sorted edges."""
    names: dict[str, str] = {}
    starts = [m.start() for m in _NODE.finditer(text)] + [len(text)]
    for start, end in zip(starts, starts[1:]):
        node = _NODE.match(text, start).group(1)
        name = _NAME.search(text, start, end)
        names[node] = f'"{name.group(1)}"' if name else node
    text = re.sub(r"(?<![\w\"])s\d+(?=[ :])", lambda m: names.get(m.group(0), m.group(0)), text)
    clusters: dict[str, str] = {}
    text = _NUMBERED.sub(lambda m: clusters.setdefault(m.group(0), str(len(clusters))), text)
    lines = text.splitlines()
    out: list[str] = []
    edges: list[str] = []
    for line in lines:
        if _EDGE.match(line):
            edges.append(line)
            continue
        out.extend(sorted(edges))
        edges = []
        out.append(line)
    out.extend(sorted(edges))
    return "\n".join(out) + "\n"


def graphviz_text(diagram: Diagram | None = None, *, max_depth: int = 1) -> str:
    """Normalised Graphviz source of ``diagram`` (default: the circle scenario's closed loop)."""
    diagram = diagram if diagram is not None else closed_loop_diagram("circle")
    return normalize_graphviz(diagram.GetGraphvizString(max_depth=max_depth))


def start_render(dot_file: pathlib.Path, formats: tuple[str, ...] = RENDER_FORMATS
                 ) -> subprocess.Popen | None:
    """Start Graphviz's ``dot`` rendering ``dot_file`` next to it in every format of
    ``formats`` (``name.svg``, ``name.png``; one process writes them all) and return without
    waiting: the caller goes on while ``dot`` works, and :func:`finish_render` waits.

    Returns:
        The running ``dot``, or None when ``dot`` is not on the PATH.
    """
    dot = shutil.which("dot")
    if dot is None:
        return None
    outputs = [arg for fmt in formats for arg in (f"-T{fmt}", "-o", str(_target(dot_file, fmt)))]
    return subprocess.Popen([dot, *outputs, str(dot_file)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def finish_render(process: subprocess.Popen | None, dot_file: pathlib.Path,
                  formats: tuple[str, ...] = RENDER_FORMATS) -> list[pathlib.Path] | None:
    """Wait for the ``dot`` of :func:`start_render` (None: no ``dot``) and return the written
    files, or None when there was no ``dot``.

    Raises:
        RuntimeError: ``dot`` failed (its error output in the message).
    """
    if process is None:
        return None
    _, errors = process.communicate()
    if process.returncode != 0:
        raise RuntimeError(f"dot {' '.join(f'-T{fmt}' for fmt in formats)} {dot_file} failed: "
                           f"{errors.strip()}")
    return [_target(dot_file, fmt) for fmt in formats]


def render(dot_file: pathlib.Path, formats: tuple[str, ...] = RENDER_FORMATS
           ) -> list[pathlib.Path] | None:
    """Render ``dot_file`` with Graphviz's ``dot`` next to it (``name.svg``, ``name.png``)
    and wait for it (:func:`start_render`, :func:`finish_render`).

    Returns:
        The written files, or None when ``dot`` is not on the PATH.

    Raises:
        RuntimeError: ``dot`` failed (its error output in the message).
    """
    return finish_render(start_render(dot_file, formats), dot_file, formats)


def _target(dot_file: pathlib.Path, fmt: str) -> pathlib.Path:
    return dot_file.with_suffix(f".{fmt}")
