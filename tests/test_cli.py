"""The ``spherobot`` command line end to end, in subprocesses (``python -m spherobot_drake``),
plus in-process checks of the pieces that need fakes (optional sub-commands, progress bar)."""

import io
import os
import pathlib
import shutil
import subprocess
import sys
import types

import numpy as np
import pytest

from spherobot_drake import cli
from spherobot_drake.config import dump_run_config, load_run_config
from spherobot_drake.diagram_export import graphviz_text
from spherobot_drake.plotting import FIGURES

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ENV = {**os.environ, "MPLBACKEND": "Agg"}
# A run the monitor stops within a fraction of a second: fixed-step Euler, 0.3 s steps.
DIVERGING = ("simulator: {integration_scheme: explicit_euler, use_error_control: false, "
             "max_step_size: 0.3}\n")


def spherobot(*args, cwd: pathlib.Path, env=None, timeout: float = 120):
    return subprocess.run([sys.executable, "-m", "spherobot_drake", *map(str, args)], cwd=cwd,
                          env=env or ENV, capture_output=True, text=True, timeout=timeout)


def assert_png(path: pathlib.Path, min_bytes: int = 5000) -> None:
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE), path
    assert len(data) > min_bytes, (path, len(data))


def assert_one_clear_error(completed, code: int, *needles: str) -> None:
    assert completed.returncode == code, (completed.returncode, completed.stderr)
    assert "Traceback" not in completed.stderr, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.fixture(scope="module")
def direction_run(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("simulate")
    completed = spherobot("simulate", "direction", "--duration", 2, "--out", "out", cwd=cwd)
    return completed, cwd / "out"


def test_simulate_writes_csv_npz_config_and_figures(direction_run):
    completed, out = direction_run
    assert completed.returncode == 0, completed.stderr
    assert "direction: 2 s simulated" in completed.stdout
    names = {p.name for p in out.iterdir()}
    figures = {f"direction_{stem}.png" for stem in FIGURES}
    assert names == {"direction.csv", "direction.npz", "direction_config.yaml",
                     "direction_summary.md"} | figures
    assert "status: ok" in completed.stdout
    assert "status: ok" in (out / "direction_summary.md").read_text()
    for name in figures:
        assert_png(out / name)


def test_simulate_csv_header_has_units_and_matches_the_npz(direction_run):
    _, out = direction_run
    header = (out / "direction.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]"
    for column in ("x [m]", "beta1 [rad]", "tau_D [N*m]", "tau_P [N*m]", "x_dot [m/s]",
                   "alpha_P [rad]", "a_ref_x [m/s^2]", "state.qw [-]"):
        assert column in header
    assert all(name.endswith("]") and " [" in name for name in header)
    assert len(set(header)) == len(header)
    table = np.loadtxt(out / "direction.csv", delimiter=",", skiprows=1)
    with np.load(out / "direction.npz") as data:
        assert set(cli.NPZ_ARRAYS) <= set(data.files)
        assert str(data["scenario"]) == "direction" and bool(data["completed"])
        t = data["t"]
        np.testing.assert_allclose(table[:, 0], t)
        assert t[-1] == pytest.approx(2.0)
        assert data["gamma"].shape == (len(t), 7) and data["state"].shape == (len(t), 13)
        np.testing.assert_allclose(table[:, header.index("tau_D [N*m]")], data["torque"][:, 0],
                                   rtol=1e-9, atol=1e-12)
    assert table.shape[1] == len(header)


def test_simulate_from_a_config_file_with_overrides(tmp_path):
    (tmp_path / "run.yaml").write_text(
        "scenario: {name: sideways, reference: velocity, velocity: [0.1, 0.0], duration: 9}\n"
        "robot: {pendulum_mass: 2.5}\n")
    completed = spherobot("simulate", "--config", "run.yaml", "--duration", 1, "--no-plots",
                          cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    out = tmp_path / "spherobot_output" / "sideways"  # the default output folder
    assert sorted(p.name for p in out.iterdir()) == ["sideways.csv", "sideways.npz",
                                                     "sideways_config.yaml", "sideways_summary.md"]
    with np.load(out / "sideways.npz") as data:
        assert data["t"][-1] == pytest.approx(1.0)  # --duration beats the file's 9 s
        np.testing.assert_allclose(data["v_ref"][-1], [0.1, 0.0])
    used = load_run_config(filename=out / "sideways_config.yaml")
    assert used.robot.pendulum_mass == 2.5 and used.scenario.duration == 1.0


def test_print_config_round_trips(tmp_path):
    printed = spherobot("simulate", "--print-config", cwd=tmp_path)
    assert printed.returncode == 0, printed.stderr
    (tmp_path / "default.yaml").write_text(printed.stdout)
    config = load_run_config(filename=tmp_path / "default.yaml")
    assert printed.stdout.endswith(dump_run_config(config))
    assert config.scenario.name == "circle"
    assert config.simulator is None  # chosen from the robot's time scales
    again = spherobot("simulate", "direction", "--duration", 3, "--config", "default.yaml",
                      "--print-config", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    overridden = load_run_config(text=again.stdout)
    assert overridden.scenario.name == "direction" and overridden.scenario.duration == 3.0
    assert not (tmp_path / "spherobot_output").exists()


BAD_CONFIGS = {
    "malformed": ("scenario: {duration: [1\n", ("malformed YAML", "line")),
    "unknown_key": ("scenario:\n  durration: 3\n", ("unknown key 'scenario.durration'",)),
    "negative_mass": ("robot: {shell_mass: -1.0}\n", ("shell_mass", "-1.0", "> 0")),
    "nan": ("controller:\n  pfl: {natural_frequency: .nan}\n",
            ("controller.pfl.natural_frequency", "nan")),
    "wrong_type": ("scenario: {circle: {radius: big}}\n", ("scenario.circle.radius", "'big'")),
    "bad_scheme": ("simulator: {integration_scheme: rk45}\n", ("integration_scheme", "rk45")),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_config_exits_2_naming_the_problem(tmp_path, case):
    text, needles = BAD_CONFIGS[case]
    (tmp_path / "bad.yaml").write_text(text)
    completed = spherobot("simulate", "--config", "bad.yaml", "--out", "out", cwd=tmp_path)
    assert_one_clear_error(completed, 2, "bad.yaml", *needles)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, needles", [
    (("simulate", "spiral"), ("unknown scenario 'spiral'", "direction, circle")),
    (("simulate",), ("SCENARIO",)),
    (("simulate", "circle", "--config", "missing.yaml"), ("missing.yaml", "cannot read")),
    (("animate", "spiral", "--html", "a.html"), ("unknown scenario 'spiral'",)),
])
def test_bad_arguments_exit_2(tmp_path, args, needles):
    completed = spherobot(*args, cwd=tmp_path)
    assert_one_clear_error(completed, 2, *needles)
    assert list(tmp_path.iterdir()) == []


def test_argparse_errors_exit_2_without_traceback(tmp_path):
    completed = spherobot("simulate", "circle", "--duration", "-1", cwd=tmp_path)
    assert completed.returncode == 2
    assert "--duration" in completed.stderr and "Traceback" not in completed.stderr


def test_a_failed_simulation_exits_1_with_the_reason_and_keeps_the_partial_logs(tmp_path):
    (tmp_path / "euler.yaml").write_text(DIVERGING)
    completed = spherobot("simulate", "direction", "--duration", 3, "--config", "euler.yaml",
                          "--out", "out", "--no-plots", cwd=tmp_path)
    assert_one_clear_error(completed, 1, "direction", "stopped at t =")
    assert "logged up to the stop" in completed.stderr
    with np.load(tmp_path / "out" / "direction.npz") as data:
        assert 0.0 < data["t"][-1] < 3.0
        assert np.all(np.isfinite(data["state"]))


def test_diagram_writes_the_current_dot_and_renders_it(tmp_path):
    completed = spherobot("diagram", "--out", "d", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "d" / "closed_loop.dot").read_text() == graphviz_text()
    if shutil.which("dot"):
        assert (tmp_path / "d" / "closed_loop.svg").read_text().rstrip().endswith("</svg>")
        assert_png(tmp_path / "d" / "closed_loop.png")
    assert sorted(p.name for p in (tmp_path / "d").iterdir() if p.name.startswith(".")) == []


def test_diagram_without_graphviz_still_writes_the_dot(tmp_path):
    empty = tmp_path / "empty_bin"
    empty.mkdir()
    completed = spherobot("diagram", "--out", "d", cwd=tmp_path, env={**ENV, "PATH": str(empty)})
    assert completed.returncode == 0, completed.stderr
    assert "'dot' is not on the PATH" in completed.stderr
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["closed_loop.dot"]


def test_demo_quick_writes_figures_diagram_and_summary(tmp_path):
    completed = spherobot("demo", "--out", "demo", "--duration-scale", "0.1", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert "| scenario | metric | measured | target | met |" in completed.stdout
    out = tmp_path / "demo"
    summary = (out / "summary.md").read_text()
    assert "Durations scaled by 0.1" in summary and "position error RMS" in summary
    for scenario in ("direction", "circle"):
        for stem in FIGURES:
            assert_png(out / f"{scenario}_{stem}.png")
    assert (out / "closed_loop.dot").exists()


def test_console_script_is_installed():
    script = shutil.which("spherobot", path=str(pathlib.Path(sys.executable).parent))
    if script is None:
        pytest.skip("the spherobot console script is not installed next to this python")
    completed = subprocess.run([script, "--help"], capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0
    for command in ("simulate", "demo", "diagram", "analyze", "animate"):
        assert command in completed.stdout


# --- in process: the optional sub-commands, with fake modules ------------------------------


def test_analyze_and_animate_say_when_they_are_not_in_this_build(monkeypatch, capsys,
                                                                  tmp_path):
    monkeypatch.setitem(sys.modules, "spherobot_drake.analysis", None)  # import fails
    monkeypatch.setitem(sys.modules, "spherobot_drake.visualization",
                        types.ModuleType("spherobot_drake.visualization"))  # no animate()
    assert cli.main(["analyze", "--out", str(tmp_path / "a")]) == 1
    assert cli.main(["animate", "circle", "--html", str(tmp_path / "v.html")]) == 1
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2
    assert all("not available in this build" in line for line in errors)
    assert "spherobot_drake.visualization.animate" in errors[1]
    assert list(tmp_path.iterdir()) == []


def test_analyze_and_animate_call_the_library(monkeypatch, capsys, tmp_path):
    analysis = types.ModuleType("spherobot_drake.analysis")

    def write_analysis_report(out_dir: pathlib.Path, *, params, controller,
                              robot_label) -> str:
        (out_dir / "poles.png").write_bytes(PNG_SIGNATURE)
        return "# report\n"

    analysis.write_analysis_report = write_analysis_report
    visualization = types.ModuleType("spherobot_drake.visualization")
    calls = []

    def animate(scenario, *, duration, html, live, config=None):
        calls.append((scenario, duration, live, config))
        html.write_text("<html></html>")
        return html

    visualization.animate = animate
    monkeypatch.setitem(sys.modules, "spherobot_drake.analysis", analysis)
    monkeypatch.setitem(sys.modules, "spherobot_drake.visualization", visualization)
    assert cli.main(["analyze", "--out", str(tmp_path / "a")]) == 0
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["poles.png"]
    html = tmp_path / "v" / "anim.html"
    assert cli.main(["animate", "direction", "--duration", "2", "--html", str(html)]) == 0
    assert html.read_text() == "<html></html>" and calls == [("direction", 2.0, False, None)]
    assert [p.name for p in html.parent.iterdir()] == ["anim.html"]
    assert cli.main(["animate", "direction"]) == 2  # neither --html nor --live
    # A config's sensor and the predictor flag reach the animated run.
    config = tmp_path / "sensed.yaml"
    config.write_text("sensor:\n  sample_period: 0.01\n  delay: 0.01\n")
    calls.clear()
    assert cli.main(["animate", "circle", "--config", str(config), "--no-predict-state",
                     "--html", str(tmp_path / "s.html")]) == 0
    (_, _, _, sensed), = calls
    assert sensed.sensor.delay == 0.01 and sensed.predict_state is False
    assert cli.main(["animate", "circle", "--predict-state", "--html",
                     str(tmp_path / "p.html")]) == 2  # a predictor needs a sensor
    assert "# report" in capsys.readouterr().out


# --- in process: helpers -------------------------------------------------------------------


def test_progress_bar_waits_a_second_then_draws_on_the_stream():
    now = [0.0]
    stream = io.StringIO()
    bar = cli.ProgressBar("circle", stream=stream, enabled=True, clock=lambda: now[0])
    bar(5.0, 60.0)
    assert stream.getvalue() == ""  # under a second of wall time: silent
    now[0] = 1.5
    bar(30.0, 60.0)
    assert "circle [" + "#" * 15 + "-" * 15 + "]" in stream.getvalue()
    assert "30.0/60.0 s sim" in stream.getvalue()
    now[0] = 1.52
    bar(31.0, 60.0)  # within the redraw interval: skipped
    assert "31.0" not in stream.getvalue()
    now[0] = 3.0
    bar(60.0, 60.0)
    bar.close()
    assert stream.getvalue().endswith("60.0/60.0 s sim,   3.0 s wall\n")
    quiet = io.StringIO()  # not a terminal: nothing by default
    silent = cli.ProgressBar("x", stream=quiet, delay=0.0)
    silent(1.0, 2.0)
    silent.close()
    assert quiet.getvalue() == ""


def test_staged_output_writes_all_or_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with cli.staged_output(out) as stage:
            (stage / "half.csv").write_text("t [s]\n")
            raise RuntimeError("simulation failed")
    assert list(out.iterdir()) == []
    with cli.staged_output(out) as stage:
        (stage / "whole.csv").write_text("t [s]\n0\n")
    assert [p.name for p in out.iterdir()] == ["whole.csv"]
    (tmp_path / "file").write_text("")
    with pytest.raises(cli.BadInput, match="is not a folder"):
        with cli.staged_output(tmp_path / "file" / "sub"):
            pass
