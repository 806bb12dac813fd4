"""The one YAML loader: typed dataclasses from text or a file, with errors that name the key.

Every configuration file of the project goes through :func:`load_typed`: run configs
(:func:`~spherobot_drake.config.load_run_config`), robot files
(:meth:`~spherobot_drake.params.RobotParams.from_yaml`), the packaged named scenarios
(``data/scenarios.yaml``, :func:`~spherobot_drake.scenarios.named_scenario`), robot presets and
study files. It reads with Drake's ``yaml_load_typed`` (partial documents are merged onto the
schema's defaults), but first checks the document against the schema so that an unknown key, a
wrong type or a non-finite number is a :class:`ConfigError` naming the full key
(``scenario.circle.radius``) and what is allowed, instead of Drake's bare field name.

Schemas are dataclasses (or bound Drake structs such as ``SimulatorConfig``) whose fields are
``float``, ``int``, ``bool``, ``str``, ``list[X]``, ``dict[str, X]``, ``X | None`` or nested
schemas. No ``from __future__ import annotations`` here or in a schema's module:
``yaml_load_typed`` needs real (not string) field types.
"""

import dataclasses
import math
import pathlib
import types
import typing
from typing import Any, TypeVar

__all__ = ["ConfigError", "ConfigFileError", "load_typed", "load_document", "schema_problem",
           "package_data"]

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration that cannot be loaded: ``"<source>: <the key, its value, what is
    allowed>"``."""


class ConfigFileError(ConfigError, OSError):
    """A configuration file that cannot be read (missing, unreadable, not UTF-8).

    Also an ``OSError``, so that code that reports OS errors (a missing file) catches it too.
    """


def load_typed(schema: type[T], *, text: str | None = None,
               filename: str | pathlib.Path | None = None, child_name: str | None = None,
               source: str | None = None, allow_empty: bool = False) -> T:
    """Load an instance of the dataclass ``schema`` from YAML text or a file.

    Args:
        schema: the dataclass (its defaults fill in missing keys).
        text, filename: exactly one of them.
        child_name: load only this top-level key's sub-document.
        source: what the messages call the document (default: the file name, else ``"YAML
            text"``).
        allow_empty: an empty document (or ``null``) gives the defaults; otherwise it is an
            error saying a mapping is expected.

    Raises:
        ConfigFileError: the file cannot be read.
        ConfigError: not exactly one of ``text``/``filename``, malformed YAML (with its line and
            column), a missing ``child_name``, an unknown key, a wrong type or a non-finite
            number; the message names the full key and what is allowed.
    """
    from pydrake.common.yaml import yaml_load_typed

    if source is None:
        source = "YAML text" if filename is None else str(filename)
    text, document = load_document(text=text, filename=filename, source=source)
    path = ""
    if child_name is not None:
        if not isinstance(document, dict) or child_name not in document:
            raise ConfigError(f"{source}: no key {child_name!r} at the top level")
        document, path = document[child_name], child_name
    if document is None:
        if allow_empty:
            return schema()
        raise ConfigError(f"{source}: the document is empty; allowed: a mapping of keys to "
                          "values ('{}' for all defaults)")
    problem = schema_problem(document, schema, path)
    if problem:
        raise ConfigError(f"{source}: {problem}")
    options: dict[str, Any] = {} if child_name is None else {"child_name": child_name}
    try:
        return yaml_load_typed(schema=schema, data=text, **options)
    except (RuntimeError, TypeError, ValueError, AssertionError, KeyError) as error:
        raise ConfigError(f"{source}: {_one_line(error)}") from None


def load_document(*, text: str | None = None, filename: str | pathlib.Path | None = None,
                  source: str | None = None) -> tuple[str, Any]:
    """Read YAML text or a file untyped: ``(text, document)`` (``None`` for an empty one).
    For documents whose schema is data-dependent (a study's dotted keys); the checks of
    :func:`schema_problem` then apply key by key.

    Raises:
        ConfigFileError: the file cannot be read.
        ConfigError: not exactly one of ``text``/``filename``, or malformed YAML (with its line
            and column).
    """
    from pydrake.common.yaml import yaml_load

    if (text is None) == (filename is None):
        raise ConfigError("give exactly one of text= or filename=")
    if source is None:
        source = "YAML text" if filename is None else str(filename)
    if filename is not None:
        try:
            text = pathlib.Path(filename).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigFileError(f"{source}: cannot read: {error}") from None
    try:
        document = yaml_load(data=text) if text.strip() else None
    except Exception as error:  # PyYAML's parser and scanner errors
        raise ConfigError(f"{source}: malformed YAML: {_yaml_error(error)}") from None
    return text, document


def package_data(name: str) -> pathlib.Path:
    """Path of a file shipped in the package's ``data`` folder (e.g. ``"scenarios.yaml"``)."""
    return pathlib.Path(__file__).with_name("data") / name


def schema_problem(value: Any, schema: Any, path: str = "") -> str:
    """A message for the first part of ``value`` (a loaded YAML document) that does not fit
    ``schema``, else ``""``. ``path`` is the key of ``value`` in its document."""
    where = path or "the top level"
    fields = _fields(schema) if isinstance(schema, type) else None
    if fields is not None:
        if not isinstance(value, dict):
            return f"{where} must be a mapping of keys to values; got {value!r}"
        unknown = [str(key) for key in value if key not in fields]
        if unknown:
            return (f"unknown key {_join(path, unknown[0])!r} (unknown keys at {where}: "
                    f"{unknown}); allowed keys{' of ' + path if path else ''}: "
                    f"{', '.join(fields)}")
        for key, item in value.items():
            problem = schema_problem(item, fields[key], _join(path, key))
            if problem:
                return problem
        return ""
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):  # Optional[X], X | None
        if value is None and type(None) in args:
            return ""
        return schema_problem(value, next(a for a in args if a is not type(None)), path)
    if origin is list:
        if not isinstance(value, list):
            return f"{where} = {value!r}: expected a list"
        for i, item in enumerate(value):
            problem = schema_problem(item, args[0], f"{path}[{i}]")
            if problem:
                return problem
        return ""
    if origin is dict:
        if not isinstance(value, dict):
            return f"{where} must be a mapping of keys to values; got {value!r}"
        for key, item in value.items():
            problem = schema_problem(item, args[1], _join(path, str(key)))
            if problem:
                return problem
        return ""
    return _scalar_problem(value, schema, where)


def _scalar_problem(value: Any, schema: Any, where: str) -> str:
    if schema is float:
        number = _as_number(value)
        if number is None:
            return f"{where} = {value!r}: expected a number"
        if not math.isfinite(number):
            return f"{where} = {value!r}: expected a finite number"
        return ""
    if schema is int and (isinstance(value, bool) or not isinstance(value, int)):
        return f"{where} = {value!r}: expected an integer"
    if schema is bool and not isinstance(value, bool):
        return f"{where} = {value!r}: expected true or false"
    if schema is str and not isinstance(value, str):
        return f"{where} = {value!r}: expected a string"
    return ""


def _fields(schema: type) -> dict[str, Any] | None:
    """Field name -> type of a dataclass or a bound Drake struct (``__fields__``)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if fields is not None:
        return {f.name: f.type for f in fields}
    return None


def _as_number(value: Any) -> float | None:
    """The number Drake would read (it also converts numeric strings such as ``1e3``)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _yaml_error(error: BaseException) -> str:
    """PyYAML's problem and its line and column, on one line."""
    problem, mark = getattr(error, "problem", None), getattr(error, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    return _one_line(error)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key
