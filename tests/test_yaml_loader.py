"""Tests of the one YAML loader (yaml_loader.load_typed) and the packaged named scenarios."""

import dataclasses
import pathlib

import pytest

from spherobot_drake.config import RunConfig, load_run_config
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import (
    SCENARIO_NAMES,
    CircleSpec,
    Scenario,
    ScenarioFile,
    named_scenario,
)
from spherobot_drake.yaml_loader import ConfigError, ConfigFileError, load_typed, package_data


@dataclasses.dataclass
class Gains:
    kp: float = 1.0
    enabled: bool = True


@dataclasses.dataclass
class Study:
    name: str = "study"
    count: int = 3
    gains: dict[str, Gains] = dataclasses.field(default_factory=dict)
    offsets: list[float] = dataclasses.field(default_factory=list)
    limit: float | None = None


def test_partial_document_keeps_defaults_and_nested_dicts_load():
    study = load_typed(Study, text="count: 5\ngains: {a: {kp: 2}, b: {enabled: false}}\n")
    assert study == Study(count=5, gains={"a": Gains(kp=2.0), "b": Gains(enabled=False)})
    assert load_typed(Study, text="limit: 0.5").limit == 0.5
    assert load_typed(Study, text="top: {name: x}", child_name="top").name == "x"


@pytest.mark.parametrize("text, needles", [
    ("gains: {a: {kd: 2}}", ("unknown key 'gains.a.kd'", "allowed keys of gains.a: kp, enabled")),
    ("cuont: 1\nnmae: x", ("unknown key 'cuont'", "['cuont', 'nmae']",
                           "allowed keys: name, count")),
    ("gains: {a: {kp: fast}}", ("gains.a.kp = 'fast': expected a number",)),
    ("gains: {a: {kp: .inf}}", ("gains.a.kp", "expected a finite number")),
    ("gains: {a: {enabled: 1}}", ("gains.a.enabled = 1: expected true or false",)),
    ("gains: [1]", ("gains must be a mapping",)),
    ("count: 2.5", ("count = 2.5: expected an integer",)),
    ("offsets: [0.1, x]", ("offsets[1] = 'x': expected a number",)),
    ("limit: [1]", ("limit = [1]: expected a number",)),
    ("name: [1]", ("name = [1]: expected a string",)),
    ("- 1\n- 2", ("the top level must be a mapping",)),
    ("count: [1\n", ("malformed YAML", "line 2")),
    ("", ("the document is empty", "'{}' for all defaults")),
    ("null", ("the document is empty",)),
])
def test_errors_name_the_full_key_and_what_is_allowed(text, needles):
    with pytest.raises(ConfigError) as info:
        load_typed(Study, text=text, source="study.yaml")
    message = str(info.value)
    assert message.startswith("study.yaml: ")
    for needle in needles:
        assert needle in message, message
    assert "\n" not in message


def test_sources_child_name_and_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="exactly one"):
        load_typed(Study)
    with pytest.raises(ConfigError, match="exactly one"):
        load_typed(Study, text="{}", filename=tmp_path / "x.yaml")
    with pytest.raises(ConfigError, match="no key 'nope' at the top level"):
        load_typed(Study, text="top: {}", child_name="nope")
    missing = tmp_path / "missing.yaml"
    with pytest.raises(ConfigFileError, match=r"missing\.yaml: cannot read") as info:
        load_typed(Study, filename=missing)
    assert isinstance(info.value, OSError) and isinstance(info.value, ValueError)
    assert load_typed(Study, text="", allow_empty=True) == Study()
    (tmp_path / "s.yaml").write_text("name: from_file\n")
    assert load_typed(Study, filename=tmp_path / "s.yaml").name == "from_file"
    with pytest.raises(ConfigError, match=r"^.*s\.yaml: unknown key 'x'"):
        load_typed(Study, text="x: 1", source=str(tmp_path / "s.yaml"))


def test_the_three_config_kinds_raise_the_one_error_type(tmp_path):
    with pytest.raises(ConfigError, match="config: unknown key 'robot.radiuss'"):
        load_run_config(text="robot: {radiuss: 1}")
    with pytest.raises(ConfigError, match=r"robot parameters YAML: .*RobotParams\.radius"):
        RobotParams.from_yaml("radius: -1")
    with pytest.raises(ConfigError, match="unknown key 'scenarios.spiral.radius'"):
        load_typed(ScenarioFile, text="scenarios: {spiral: {radius: 1}}")
    assert isinstance(load_run_config(text="  \n"), RunConfig)  # empty run config: defaults


def test_named_scenarios_come_from_the_packaged_file():
    path = package_data("scenarios.yaml")
    assert path.is_file() and path.parent.name == "data"
    assert SCENARIO_NAMES == ("direction", "circle", "gimbal_lock")
    assert named_scenario("direction") == Scenario(name="direction", velocity=[0.15, 0.15],
                                                   duration=20.0)
    assert named_scenario("circle") == Scenario(name="circle", reference="circle",
                                                circle=CircleSpec(radius=2.0, frequency=0.05,
                                                                  centre=[-2.0, 0.0]),
                                                duration=60.0)
    assert named_scenario("gimbal_lock") == Scenario(name="gimbal_lock", velocity=[0.15, 0.0],
                                                     duration=10.0)
    changed = named_scenario("circle")
    changed.circle.centre[0] = 5.0
    assert named_scenario("circle").circle.centre == [-2.0, 0.0]  # each call a fresh copy
    with pytest.raises(ValueError, match="unknown scenario 'spiral'; valid names: direction, "
                                         "circle, gimbal_lock"):
        named_scenario("spiral")


def test_pyproject_ships_the_data_folder():
    pyproject = pathlib.Path(__file__).parents[1] / "pyproject.toml"
    text = pyproject.read_text()
    assert '[tool.setuptools.package-data]\nspherobot_drake = ["data/*.yaml"' in text
