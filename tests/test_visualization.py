"""Tests of the Meshcat visualisation: poses, the offline HTML replay, the live view and a
headless-Chromium screenshot.

Kept short (a few seconds of the circle scenario); Chromium is used only where installed.
"""

from __future__ import annotations

import base64
import pathlib
import re
import urllib.request

import matplotlib.image
import numpy as np
import pytest
from pose_reference import expected_poses, random_state
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake import RobotParams, simulate
from spherobot_drake.config import RobotParamsYaml, RunConfig
from spherobot_drake.config import simulate_options as run_simulate_options
from spherobot_drake.dynamics import STATE_SIZE, RobotModel, StateIndex
from spherobot_drake.sensors import SensorConfig
from spherobot_drake.visualization import (
    ROOT_PATH,
    MeshcatRobotVisualizer,
    MeshcatUnavailableError,
    RobotVisualizer,
    animate,
    body_poses,
    find_chromium,
    screenshot_html,
    simulate_options,
    start_meshcat,
)

DURATION = 3.0  # [s] of the circle scenario
FPS = 30.0


def _meshcat_or_skip():
    try:
        return start_meshcat()
    except MeshcatUnavailableError as error:  # e.g. DRAKE_ALLOW_NETWORK=none in the env
        pytest.skip(str(error))


@pytest.fixture(scope="module")
def result():
    return simulate("circle", duration=DURATION, log_period=1.0 / FPS)


@pytest.fixture(scope="module")
def html(tmp_path_factory) -> pathlib.Path:
    _meshcat_or_skip()
    path = tmp_path_factory.mktemp("animation") / "circle.html"
    assert animate("circle", duration=DURATION, html=path, fps=FPS) == path
    return path


def test_body_poses_follow_the_state():
    params = RobotParams()
    model = RobotModel(params)
    rng = np.random.default_rng(6)
    for _ in range(20):
        state = random_state(rng)
        poses = body_poses(model, state)
        R_IS, R_ID, R_IP, centre, bob = expected_poses(state, params)
        for X in (poses.shell, poses.spar, poses.pendulum):
            np.testing.assert_allclose(X.translation(), centre, atol=1e-12)
        np.testing.assert_allclose(poses.shell.rotation().matrix(), R_IS, atol=1e-12)
        np.testing.assert_allclose(poses.spar.rotation().matrix(), R_ID, atol=1e-12)
        np.testing.assert_allclose(poses.pendulum.rotation().matrix(), R_IP, atol=1e-12)
        np.testing.assert_allclose(poses.pendulum @ np.array([0, 0, -params.pendulum_offset]),
                                   bob, atol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        body_poses(model, np.zeros(7))


def test_recording_holds_the_logged_states(result):
    meshcat = _meshcat_or_skip()
    visualizer = RobotVisualizer(meshcat)
    visualizer.record(result, fps=FPS)
    for part in ("shell/sphere", "shell/ring_x", "shell/dot_z_plus", "spar/bar", "pendulum/rod",
                 "pendulum/bob"):
        assert meshcat.HasPath(f"{ROOT_PATH}/{part}"), part
    assert meshcat.HasPath("/reference/line")
    times = np.array([t for t, _ in visualizer.sent])
    # One pose per frame over the whole run, at the logged sample times.
    assert len(times) == pytest.approx(DURATION * FPS + 1, abs=1)
    np.testing.assert_allclose(np.diff(times), 1.0 / FPS, atol=1e-9)
    params = RobotParams()
    for t, poses in visualizer.sent[::10]:
        row = int(np.argmin(np.abs(result.t - t)))
        assert result.t[row] == pytest.approx(t, abs=1e-12)
        R_IS, _, R_IP, centre, bob = expected_poses(result.state[row], params)
        np.testing.assert_allclose(poses.shell.translation(), centre, atol=1e-12)
        np.testing.assert_allclose(poses.shell.rotation().matrix(), R_IS, atol=1e-12)
        np.testing.assert_allclose(poses.pendulum @ np.array([0, 0, -params.pendulum_offset]),
                                   bob, atol=1e-12)
    # The robot actually moved along the reference during the 3 s.
    assert np.linalg.norm(result.position[-1] - result.position[0]) > 0.3


# Every http(s) URL string in Meshcat's StaticHtml (Drake 1.51), each harmless offline:
BENIGN_URLS = {
    # three.js: the XHTML namespace argument of document.createElementNS (an identifier, never
    # fetched).
    "http://www.w3.org/1999/xhtml",
    # Meshcat's gamepad code: a comment and console-warning text.
    "https://beej.us/blog/data/javascript-gamepad/",
    "https://developer.mozilla.org/en-US/docs/Web/Security/Secure_Contexts",
    # three.js VRButton: the href of a "WEBXR NOT AVAILABLE" link, shown, not loaded.
    "https://immersiveweb.dev/",
    # three.js XRControllerModelFactory: base path of VR controller models, only used when a
    # VR session starts.
    "https://cdn.jsdelivr.net/npm/@webxr-input-profiles/assets@1.0/dist/profiles",
}
_URL = re.compile(r"""https?://[^\s"'`()<>\\]+""", re.IGNORECASE)


def test_html_loads_nothing_from_outside(html):
    text = html.read_text(encoding="utf-8")
    assert 1e5 < len(text) < 2e7
    # Nothing is pulled in by the page itself.
    for tag in re.findall(r"<script\b[^>]*>", text, re.IGNORECASE):
        assert "src" not in tag.lower(), tag
    for tag in re.findall(r"<link\b[^>]*>", text, re.IGNORECASE):
        assert "href" not in tag.lower(), tag
    for target in re.findall(r"url\(\s*['\"]?([^'\")]*)", text, re.IGNORECASE):
        assert target.startswith(("data:", "#")) or not target or not re.match(
            r"[a-z]+:", target, re.IGNORECASE), target
    for call in re.findall(r"""\b(?:fetch|import|importScripts)\s*\(\s*["'`]([^"'`]*)""", text):
        assert call.startswith("data:"), call
    assert not re.search(r"""\bfrom\s*["']https?:""", text)  # static ES-module imports
    assert "viewer.connect" not in text  # no websocket back to a server
    # Any other URL string is one of the known harmless ones.
    assert set(_URL.findall(text)) <= BENIGN_URLS, set(_URL.findall(text)) - BENIGN_URLS
    # The scene and the animation are embedded as msgpack data: URLs.
    payloads = [base64.b64decode(p) for p in re.findall(
        r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', text)]
    blob = b"".join(payloads)
    for needle in (b"set_animation", b"/spherobot/shell", b"/spherobot/pendulum",
                   b"/reference/line", b"/ground/slab"):
        assert needle in blob, needle


def test_live_view_on_loopback_matches_simulate(tmp_path):
    _meshcat_or_skip()
    urls, results, listening = [], [], []

    def on_url(url: str) -> None:
        urls.append(url)
        with urllib.request.urlopen(url, timeout=5) as response:  # the page is served
            assert response.status == 200
        port = int(url.rsplit(":", 1)[1].strip("/"))
        listening.extend(_listen_addresses(port))

    path = tmp_path / "live.html"
    returned = animate("circle", duration=1.0, html=path, live=True, fps=FPS, on_url=on_url,
                       on_result=results.append, realtime_rate=0.0)
    assert returned == path and path.stat().st_size > 1e5
    assert len(urls) == 1 and re.fullmatch(r"http://(localhost|127\.0\.0\.1):\d+/?", urls[0])
    if listening:  # /proc/net/tcp{,6} readable: the server listens on loopback only
        assert set(listening) <= {"127.0.0.1", "::1"}, listening
    # The live run (view block in the loop, periodic loggers at the view's period) is the
    # same run as simulate's with periodic loggers at that period (the same steps).
    reference = simulate("circle", duration=1.0, log_period=1.0 / FPS, log_scheme="periodic")
    (live,) = results
    np.testing.assert_allclose(live.t, reference.t, atol=1e-12)
    np.testing.assert_allclose(live.state, reference.state, atol=1e-9)
    assert live.completed and live.saturation == reference.saturation


def _listen_addresses(port: int) -> list[str]:
    """Local addresses of the TCP sockets listening on ``port`` (Linux /proc)."""
    found = []
    for name, size in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        try:
            lines = pathlib.Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if fields[3] != "0A" or int(hex_port, 16) != port:  # 0A = LISTEN
                continue
            raw = bytes.fromhex(address)
            if size == 4:
                found.append(".".join(str(b) for b in raw[::-1]))
            else:
                words = [raw[i:i + 4][::-1] for i in range(0, 16, 4)]
                joined = b"".join(words)
                found.append("::1" if joined == bytes(15) + b"\x01" else joined.hex())
    return found


def test_view_block_is_fed_the_plant_state():
    meshcat = _meshcat_or_skip()
    view = MeshcatRobotVisualizer(RobotVisualizer(meshcat), publish_period=0.1)
    context = view.CreateDefaultContext()
    state = np.zeros(STATE_SIZE)
    state[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    state[StateIndex.X] = 0.5
    view.GetInputPort("state").FixValue(context, state)
    view.ForcedPublish(context)
    (t, poses), = view.visualizer.sent
    np.testing.assert_allclose(poses.shell.translation(), [0.5, 0.0, RobotParams().radius])
    with pytest.raises(ValueError, match="publish_period"):
        MeshcatRobotVisualizer(view.visualizer, publish_period=0.0)


def test_bad_arguments_and_disabled_meshcat(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="html=PATH"):
        animate("circle")
    with pytest.raises(ValueError, match="fps"):
        animate("circle", html=tmp_path / "x.html", fps=0.0)
    with pytest.raises(ValueError, match="unknown keys"):
        animate("circle", html=tmp_path / "x.html", config={"paramz": None})
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "none")
    with pytest.raises(MeshcatUnavailableError, match="DRAKE_ALLOW_NETWORK=meshcat") as error:
        animate("circle", duration=0.1, html=tmp_path / "x.html")
    assert isinstance(error.value, OSError)  # the CLI reports OSErrors in one line
    assert not (tmp_path / "x.html").exists()


def test_run_config_objects_give_simulate_options():
    simulator = SimulatorConfig()
    config = RunConfig(robot=RobotParamsYaml(radius=0.25), simulator=simulator, log_period=0.5)
    options = simulate_options(config)
    assert set(options) == {"params", "controller", "simulator_config", "monitor", "plant",
                            "fixed_rolling_steps"}
    assert options["fixed_rolling_steps"] is False
    assert options["plant"] is config.plant
    assert options["params"] == RobotParams(radius=0.25)
    assert options["simulator_config"] is simulator
    assert options["controller"] is config.controller and options["monitor"] is config.monitor
    assert simulate_options({"params": RobotParams()})["params"] == RobotParams()
    with pytest.raises(ValueError, match="radius"):
        simulate_options(RunConfig(robot=RobotParamsYaml(radius=-1.0)))
    # One form each: simulate's own keywords, or a RunConfig (no third, "robot as a mapping").
    with pytest.raises(ValueError, match=r"unknown keys \['robot'\]"):
        simulate_options({"robot": {"radius": 0.25}})


def test_animation_runs_the_config_sensor_and_predictor(tmp_path):
    # A RunConfig's sensor and state predictor reach the animated run, as in `simulate`:
    # the replay shows the run `spherobot simulate` makes with the same config.
    _meshcat_or_skip()
    sensor = SensorConfig(sample_period=0.01, delay=0.01)
    config = RunConfig(sensor=sensor, predict_state=True)
    options = simulate_options(config)
    assert options["sensor"] is sensor and options["predict_state"] is True
    results = []
    animate("circle", duration=0.5, html=tmp_path / "s.html", fps=FPS, config=config,
            on_result=results.append)
    (animated,) = results
    expected = simulate("circle", duration=0.5,
                        **(run_simulate_options(config) | {"log_period": 1.0 / FPS}))
    np.testing.assert_allclose(animated.state, expected.state, atol=1e-12)
    # The delayed, sampled state drives a different run from the true-state one.
    true_state = simulate("circle", duration=0.5, log_period=1.0 / FPS)
    assert np.max(np.abs(animated.state - true_state.state)) > 1e-4


CHROMIUM = find_chromium()


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (apt-get install chromium)")
def test_headless_chromium_screenshot_is_not_blank(html, tmp_path):
    # 1.5 s of virtual time: the replay is mid-play (each played frame costs real CPU time
    # under SwiftShader), the robot is in view, and no network is reachable from the browser.
    png = screenshot_html(html, tmp_path / "shot.png", width=640, height=480,
                          virtual_time_ms=1500, chromium=CHROMIUM, timeout=60.0)
    image = matplotlib.image.imread(png)[..., :3]
    assert image.shape[:2] == (480, 640)
    colours = np.unique((image * 255).round().astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200, len(colours)
    assert image.std() > 0.05
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    # The bob (magenta) and the reference path (red) were drawn, not only sky and ground.
    assert np.count_nonzero((r > 0.4) & (b > 0.25) & (g < 0.3)) > 20
    assert np.count_nonzero((r > 0.5) & (g < 0.3) & (b < 0.25)) > 20
