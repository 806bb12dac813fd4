"""Dotted keys into a :class:`~spherobot_drake.config.RunConfig` (``controller.pfl.
natural_frequency``): read, type and set them; a run's config from the base and its settings.

An optional section the base leaves out (``sensor``) reads as its defaults and is created
when one of its keys is set. A key that does not exist is a :class:`KeyProblem` naming it and
listing the keys allowed there.
"""

from __future__ import annotations

import copy
import dataclasses
import typing
from typing import Any

__all__ = ["KeyProblem", "get_key", "set_key", "key_type", "run_config"]


class KeyProblem(ValueError):
    """A bad key or value in a study (the message names it)."""


def get_key(config: Any, key: str, where: str) -> Any:
    """The value of the dotted ``key`` (``where`` names it in errors)."""
    parent, leaf = _parent(config, key, where, create=False)
    return getattr(parent, leaf) if parent is not None else None


def _parent(config: Any, key: str, where: str, *, create: bool) -> tuple[Any, str]:
    """The object holding the last part of ``key`` and that part's name. An optional section
    left out of the base (``sensor``) is read as its defaults (and created if ``create``)."""
    parts = key.split(".")
    node, path = config, ""
    for i, part in enumerate(parts):
        names = _field_names(node)
        if names is None:
            raise KeyProblem(f"{where}: {path!r} is a value, it has no key {part!r}")
        if part not in names:
            scope = f" of {path}" if path else ""
            raise KeyProblem(f"{where}: unknown key {part!r}{scope}; allowed: {', '.join(names)}")
        if i == len(parts) - 1:
            return node, part
        child = getattr(node, part)
        if child is None:
            child = _optional_default(node, part)
            if create:
                setattr(node, part, child)
        node, path = child, f"{path}.{part}" if path else part
    raise KeyProblem(f"{where}: empty key")  # pragma: no cover (split gives >= 1 part)


def _field_names(node: Any) -> list[str] | None:
    if dataclasses.is_dataclass(node):
        return [f.name for f in dataclasses.fields(node)]
    fields = getattr(type(node), "__fields__", None)  # Drake's bound structs
    return [f.name for f in fields] if fields is not None else None


def _optional_default(node: Any, name: str) -> Any:
    hint = typing.get_type_hints(type(node))[name]
    kind = next(a for a in typing.get_args(hint) if a is not type(None))
    return kind()


def key_type(config: Any, key: str, where: str) -> Any:
    """The declared type of the dotted ``key`` (as the YAML loader checks it)."""
    parent, leaf = _parent(config, key, where, create=False)
    if dataclasses.is_dataclass(parent):
        return typing.get_type_hints(type(parent))[leaf]
    return next(f.type for f in type(parent).__fields__ if f.name == leaf)


def set_key(config: Any, key: str, value: Any, where: str = "") -> None:
    """Set the dotted ``key`` of ``config`` to ``value`` (numbers become floats where the
    field is a float)."""
    parent, leaf = _parent(config, key, where or key, create=True)
    if isinstance(getattr(parent, leaf), float) and not isinstance(value, bool):
        value = float(value)
    setattr(parent, leaf, value)


def run_config(base: Any, settings: dict[str, Any]) -> Any:
    """A copy of ``base`` with the dotted keys of ``settings`` set (not validated: see
    :func:`~spherobot_drake.config.validate_run_config`)."""
    config = copy.deepcopy(base)
    for key, value in settings.items():
        set_key(config, key, value)
    return config
