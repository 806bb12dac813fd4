"""The committed diagrams/closed_loop.dot is the current closed loop; the export is stable."""

import pathlib
import re
import shutil
import subprocess

import pytest

from spherobot_drake.diagram_export import closed_loop_diagram, graphviz_text, normalize_graphviz

DIAGRAMS = pathlib.Path(__file__).resolve().parents[1] / "diagrams"
SUBSYSTEMS = ("plant", "reference", "task_space", "angle_mapper", "actuator_controller")


def test_committed_dot_is_up_to_date():
    committed = (DIAGRAMS / "closed_loop.dot").read_text(encoding="utf-8")
    assert graphviz_text() == committed, (
        "diagrams/closed_loop.dot is stale; regenerate it with `spherobot diagram --out "
        "diagrams` and commit the .dot and .svg")


def test_committed_svg_shows_every_block():
    svg = (DIAGRAMS / "closed_loop.svg").read_text(encoding="utf-8")
    assert svg.lstrip().startswith("<?xml") and "</svg>" in svg
    for name in SUBSYSTEMS:
        assert f"name={name}" in svg


def test_export_does_not_depend_on_system_ids():
    first = closed_loop_diagram("circle")
    second = closed_loop_diagram("circle")  # built later: other numeric system ids
    raw = [d.GetGraphvizString(max_depth=1) for d in (first, second)]
    assert raw[0] != raw[1]  # Drake's ids differ, which is what the normalisation is for
    assert normalize_graphviz(raw[0]) == normalize_graphviz(raw[1])
    text = normalize_graphviz(raw[0])
    assert not re.search(r"^s\d+ \[", text, re.MULTILINE)
    for name in SUBSYSTEMS:
        assert f'"{name}" [shape=none' in text


def test_normalize_graphviz_names_nodes_renumbers_clusters_and_sorts_edges():
    text = ("digraph _17 {\nsubgraph cluster17diagram {\n"
            "s9 [shape=none, label=<\nname=plant\n>];\n"
            "s4 [shape=none, label=<\nname=reference\n>];\n"
            "s9:y0:e -> s4:u0:w\ns4:y0:e -> s9:u0:w\n}\n}\n")
    assert normalize_graphviz(text) == (
        'digraph _0 {\nsubgraph cluster0diagram {\n'
        '"plant" [shape=none, label=<\nname=plant\n>];\n'
        '"reference" [shape=none, label=<\nname=reference\n>];\n'
        '"plant":y0:e -> "reference":u0:w\n"reference":y0:e -> "plant":u0:w\n}\n}\n')


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz dot not installed")
def test_graphviz_accepts_the_direction_diagram():
    completed = subprocess.run(["dot", "-Tcanon"], input=graphviz_text(
        closed_loop_diagram("direction")), capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    assert "ConstantVelocityReference" in completed.stdout


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz dot not installed")
def test_background_render_writes_both_files_and_reports_dot_errors(tmp_path):
    from spherobot_drake.cli_output import RunFailed
    from spherobot_drake.cli_views import DiagramExport, start_diagram
    from spherobot_drake.diagram_export import start_render
    export = start_diagram(tmp_path, closed_loop_diagram("direction"))
    assert export.finish() == []
    for fmt in ("svg", "png"):  # one dot process writes both, as two would
        alone = tmp_path / f"alone.{fmt}"
        subprocess.run(["dot", f"-T{fmt}", str(tmp_path / "closed_loop.dot"), "-o", str(alone)],
                       check=True, timeout=60)
        assert (tmp_path / f"closed_loop.{fmt}").read_bytes() == alone.read_bytes()
    broken = tmp_path / "broken.dot"
    broken.write_text("digraph { a -> }")
    with pytest.raises(RunFailed, match="dot -Tsvg -Tpng .*broken.dot failed: .*syntax error"):
        DiagramExport(broken, start_render(broken)).finish()
