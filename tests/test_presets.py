"""Presets: every number has a source, the public figures are the published ones, bad files are
clear errors, and the files are package data."""

from __future__ import annotations

import dataclasses
import pathlib

import pytest
import tomllib

from spherobot_drake.params import RobotParams
from spherobot_drake.presets import (
    PRESET_NAMES,
    load_preset,
    load_preset_file,
    presets,
    robot_from_argument,
)

FIELDS = [f.name for f in dataclasses.fields(RobotParams)]


def test_every_preset_gives_every_field_with_a_source():
    assert set(PRESET_NAMES) >= {"paper", "roboball2", "desk_toy", "rt_g"}
    for preset in presets():
        assert sorted(preset.sources) == sorted(FIELDS), preset.name
        assert all(len(source) > 5 for source in preset.sources.values()), preset.name
        assert preset.title and preset.description


def test_paper_preset_is_the_default_robot():
    assert load_preset("paper").params == RobotParams()
    assert RobotParams.preset("paper") == RobotParams()


def test_public_figures_are_the_published_ones():
    ball = RobotParams.preset("roboball2")
    assert (ball.radius, ball.pendulum_mass, ball.pendulum_offset, ball.spar_mass) == (
        0.3175, 22.03, 0.095, 16.54)
    rtg = RobotParams.preset("rt_g")
    assert (rtg.radius, rtg.shell_mass, rtg.pendulum_mass, rtg.pendulum_offset) == (
        0.40, 27.6, 73.4, 0.27)
    assert "2511.01288" in load_preset("rt_g").sources["pendulum_mass"]
    toy = RobotParams.preset("desk_toy")
    assert toy.radius == pytest.approx(0.05)
    # Every number not from a publication says so.
    for preset in presets():
        for name, source in preset.sources.items():
            published = any(k in source for k in ("public figure", "Table I", "URDF",
                                                  "standard gravity", "project default",
                                                  "not rated", "numerical regularisation"))
            assert published or source.startswith("estimated"), (preset.name, name, source)


def _document(drop: str = "", **parameter_changes) -> str:
    """The paper preset as YAML text, with some entries changed or one dropped."""
    from pydrake.common.yaml import yaml_dump
    preset = load_preset("paper")
    parameters = {name: {"value": list(v) if isinstance(v, tuple) else v,
                         "source": preset.sources[name]}
                  for name, v in dataclasses.asdict(preset.params).items() if name != drop}
    parameters.update(parameter_changes)
    return yaml_dump({"name": "mine", "title": "t", "description": "d",
                      "parameters": parameters})


def test_bad_presets_are_clear_errors():
    with pytest.raises(ValueError, match="f.yaml: parameters.radius.source is missing or empty"):
        load_preset_file(text=_document(radius={"value": 0.2, "source": " "}), source="f.yaml")
    with pytest.raises(ValueError, match="unknown key 'parameters.wheels'"):
        load_preset_file(text=_document(wheels={"value": 2, "source": "x"}), source="f.yaml")
    with pytest.raises(ValueError, match="f.yaml: parameters.gravity.source is missing"):
        load_preset_file(text=_document(drop="gravity"), source="f.yaml")
    with pytest.raises(ValueError, match="f.yaml: RobotParams.spar_torque_limit"):
        load_preset_file(text=_document(spar_torque_limit={"value": -1.0, "source": "x"}),
                         source="f.yaml")
    with pytest.raises(ValueError, match="parameters.radius.value"):
        load_preset_file(text=_document(radius={"value": "big", "source": "x"}),
                         source="f.yaml")
    with pytest.raises(ValueError, match="unknown robot preset 'nope'; allowed: paper"):
        load_preset("nope")


def test_robot_argument_takes_a_name_a_preset_file_or_a_plain_file(tmp_path):
    assert robot_from_argument("rt_g") == RobotParams.preset("rt_g")
    plain = tmp_path / "mine.yaml"
    plain.write_text("radius: 0.3\npendulum_offset: 0.2\nspar_torque_limit: 9.0\n")
    assert robot_from_argument(str(plain)) == RobotParams(radius=0.3, pendulum_offset=0.2,
                                                          spar_torque_limit=9.0)
    from spherobot_drake.yaml_loader import package_data
    copy = tmp_path / "copy.yml"  # the packaged file, copied
    copy.write_text(package_data("robots/rt_g.yaml").read_text())
    assert robot_from_argument(str(copy)) == RobotParams.preset("rt_g")
    with pytest.raises(ValueError, match="not a preset"):
        robot_from_argument("no_such_robot")


def test_preset_files_are_package_data():
    root = pathlib.Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())
    patterns = project["tool"]["setuptools"]["package-data"]["spherobot_drake"]
    assert "data/robots/*.yaml" in patterns
    for name in PRESET_NAMES:
        assert (root / "spherobot_drake" / "data" / "robots" / f"{name}.yaml").is_file()
