"""Packaged robots (presets) with the provenance of every number.

Each preset is a YAML file in ``spherobot_drake/data/robots/`` (package data, installed with the
package)::

    name: roboball2
    title: RoboBall-II class (Texas A&M)
    description: ...
    parameters:
      radius: {value: 0.3175, source: "RoboBall II public figure ..."}
      ...

Every field of :class:`~spherobot_drake.params.RobotParams` must be there with a non-empty
``source`` (a publication, a public model, or "estimated: <why>"); a missing field, an unknown
one or an empty source is a ``ValueError`` naming it. ``--robot NAME|FILE.yaml`` on the command
line takes a preset name or a file: a file in the preset format above, or a plain mapping of
parameter names to values (as under ``robot:`` in a run config; missing keys keep the
defaults).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any

from .params import RobotParams
from .yaml_loader import package_data

__all__ = ["Preset", "PRESET_NAMES", "load_preset", "presets", "robot_from_argument",
           "parse_preset", "load_preset_file", "preset_schema", "preset_from_argument"]

#: The packaged presets, in the order ``spherobot robots`` lists them.
PRESET_NAMES = ("paper", "roboball2", "desk_toy", "rt_g")


@dataclasses.dataclass(frozen=True)
class Preset:
    """A robot with the source of each number.

    Fields: name, title, description (text); params (validated); sources: field name ->
    where its value comes from.
    """

    name: str
    title: str
    description: str
    params: RobotParams
    sources: dict[str, str]


def _entry_schema(vector: bool) -> type:
    return dataclasses.make_dataclass(
        "VectorEntry" if vector else "NumberEntry",
        [("value", list[float] if vector else float,
          dataclasses.field(default_factory=list) if vector else dataclasses.field(
              default=math.nan)),
         ("source", str, dataclasses.field(default=""))])


_SCHEMA: list[type] = []
#: The vector-valued (inertia) fields: those whose default is a tuple.
_INERTIA_FIELDS = tuple(f.name for f in dataclasses.fields(RobotParams)
                        if isinstance(f.default, tuple))


def preset_schema() -> type:
    """The dataclass schema of a preset file (for :func:`yaml_loader.load_typed`)."""
    if not _SCHEMA:
        number, vector = _entry_schema(False), _entry_schema(True)
        parameters = dataclasses.make_dataclass("PresetParameters", [
            (f.name, vector if f.name in _INERTIA_FIELDS else number,
             dataclasses.field(default_factory=vector if f.name in _INERTIA_FIELDS
                               else number))
            for f in dataclasses.fields(RobotParams)])
        _SCHEMA.append(dataclasses.make_dataclass("PresetFile", [
            ("name", str, dataclasses.field(default="")),
            ("title", str, dataclasses.field(default="")),
            ("description", str, dataclasses.field(default="")),
            ("parameters", parameters, dataclasses.field(default_factory=parameters))]))
    return _SCHEMA[0]


def parse_preset(loaded: Any, where: str) -> Preset:
    """A :class:`Preset` from a loaded preset file (``ValueError`` names what is wrong):
    every field with a value and a non-empty source."""
    values, sources = {}, {}
    for field in dataclasses.fields(RobotParams):
        entry = getattr(loaded.parameters, field.name)
        if not entry.source.strip():
            raise ValueError(f"{where}: parameters.{field.name}.source is missing or empty; "
                             "every number names its source or says 'estimated' and why")
        values[field.name], sources[field.name] = entry.value, entry.source.strip()
    try:
        params = RobotParams(**values)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    if not loaded.name:
        raise ValueError(f"{where}: 'name' must be a non-empty string")
    return Preset(name=loaded.name, title=loaded.title or loaded.name,
                  description=" ".join(loaded.description.split()), params=params,
                  sources=sources)


def load_preset_file(*, text: str | None = None, filename: str | pathlib.Path | None = None,
                     source: str | None = None) -> Preset:
    """A :class:`Preset` from a preset YAML text or file (the project's one YAML loader)."""
    from .yaml_loader import load_typed
    return parse_preset(load_typed(preset_schema(), text=text, filename=filename,
                                   source=source), source or str(filename or "preset"))


def load_preset(name: str) -> Preset:
    """The packaged preset ``name`` (one of :data:`PRESET_NAMES`)."""
    if name not in PRESET_NAMES:
        raise ValueError(f"unknown robot preset {name!r}; allowed: {', '.join(PRESET_NAMES)}")
    preset = load_preset_file(filename=package_data(f"robots/{name}.yaml"),
                              source=f"preset {name}")
    if preset.name != name:
        raise ValueError(f"preset {name}: its 'name' is {preset.name!r}")
    return preset


def presets() -> list[Preset]:
    """Every packaged preset, in :data:`PRESET_NAMES` order."""
    return [load_preset(name) for name in PRESET_NAMES]


def robot_from_argument(argument: str) -> RobotParams:
    """``--robot NAME|FILE.yaml``: a preset name, a preset file, or a plain parameter file."""
    return preset_from_argument(argument).params


def preset_from_argument(argument: str) -> Preset:
    """``--robot NAME|FILE.yaml`` as a :class:`Preset`: a packaged preset, a preset file, or a
    plain parameter file (its sources: the file for the keys it gives, ``default`` for the
    rest).

    Raises:
        ValueError: not a preset name and not a YAML file, a file that cannot be read, or a
            bad file (the message names the file and the field, with what is allowed).
    """
    if argument in PRESET_NAMES:
        return load_preset(argument)
    path = pathlib.Path(argument)
    if path.suffix.lower() not in (".yaml", ".yml") and not path.exists():
        raise ValueError(f"--robot {argument!r}: not a preset ({', '.join(PRESET_NAMES)}) "
                         "and not a YAML file")
    text = path.read_text(encoding="utf-8") if path.exists() else None
    if text is None:
        raise ValueError(f"--robot {argument!r}: cannot read: no such file")
    if _is_preset_document(text):
        return load_preset_file(text=text, source=argument)
    params = RobotParams.from_yaml(filename=str(path))
    from pydrake.common.yaml import yaml_load
    given = yaml_load(data=text) if text.strip() else None
    given = set(given) if isinstance(given, dict) else set()
    return Preset(name=path.stem, title=f"robot file {argument}", description="",
                  params=params, sources={f.name: argument if f.name in given else "default"
                                          for f in dataclasses.fields(RobotParams)})


def _is_preset_document(text: str) -> bool:
    """Whether a robot file is in the preset format (a top-level ``parameters`` key)."""
    from pydrake.common.yaml import yaml_load
    try:
        document = yaml_load(data=text) if text.strip() else None
    except Exception:  # malformed: let the loader report it with line and column
        return False
    return isinstance(document, dict) and "parameters" in document
