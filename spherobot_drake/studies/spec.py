"""A study file: a base run config, a grid or Monte Carlo draws over its keys, the metrics.

YAML (SI units; keys are dotted paths into :class:`~spherobot_drake.config.RunConfig`)::

    name: gains                       # label of outputs
    seed: 0                           # study seed: run i gets seed_for_run(seed, i)
    base:                             # a RunConfig, merged onto the defaults
      scenario: {reference: circle, duration: 20}
    grid:                             # every combination, the first key slowest
      controller.task_space.natural_frequency: [1, 2, 4]
      controller.pfl.natural_frequency: [20, 50]
    repeats: 1                        # runs per grid point (different seeds)
    # or, instead of grid:
    monte_carlo:
      count: 200
      draws:
        controller.model_scale: {uniform: [0.8, 1.2]}
        robot.pendulum_mass: {uniform: [-0.2, 0.2], relative: true}   # base * (1 + u)
        sensor.position_noise: {normal: [0.0, 0.001]}                  # mean, std
        robot.pendulum_offset: {log_normal: [0.0, 0.1], relative: true} # base * exp(n)
        sensor.delay: {choice: [0.0, 0.01, 0.02]}
      family: random_robots           # optional: robots drawn by a named generator
    metrics: [rms_error, max_error]   # names from METRICS
    window: [5, 20]                   # evaluation window [s] (default: last 2/3 of the run)
    time_limit: 120                   # wall-clock limit of one run [s]

Everything is checked before anything runs: an unknown key, a value of the wrong type or out
of its range, an unknown metric or distribution is a ``ValueError`` naming the key. A run's
seed comes from the study seed and the run's index alone, so the same file gives the same
runs whatever the order they are executed in. When the base config has a sensor, its noise
seed is the run's seed (unless the study sets ``sensor.seed`` itself).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import itertools
import json
import math
import pathlib
from typing import Any

import numpy as np

from ..config import RunConfig, dump_run_config, validate_run_config
from ..yaml_loader import load_document, load_typed, schema_problem
from .config_keys import KeyProblem, get_key, key_type, run_config, set_key
from .families import FAMILIES
from .metric_registry import METRICS

__all__ = ["Study", "RunSpec", "Draw", "load_study", "seed_for_run", "study_runs", "run_config",
           "DISTRIBUTIONS"]

DISTRIBUTIONS = ("uniform", "normal", "log_normal", "choice")
_STUDY_KEYS = ("name", "description", "seed", "base", "grid", "repeats", "monte_carlo",
               "metrics", "window", "time_limit")
_MONTE_CARLO_KEYS = ("count", "draws", "family")
DEFAULT_METRICS = ("rms_error", "max_error", "max_abs_alpha_p", "time_at_tilt_limit",
                   "time_at_tau_D_limit", "time_at_tau_P_limit", "peak_tau_D", "peak_tau_P")


@dataclasses.dataclass(frozen=True)
class Draw:
    """One Monte Carlo distribution: ``kind`` in :data:`DISTRIBUTIONS`, its ``parameters``
    (uniform: low, high; normal: mean, std; log_normal: mu, sigma of the log; choice: the
    values) and ``relative``: the value is ``base * (1 + x)`` (uniform, normal) or
    ``base * exp(x)`` (log-normal) instead of ``x``."""

    kind: str
    parameters: tuple[Any, ...]
    relative: bool = False

    def sample(self, rng: np.random.Generator, base: Any) -> Any:
        """One value, drawn with ``rng``."""
        if self.kind == "choice":
            return self.parameters[int(rng.integers(len(self.parameters)))]
        a, b = self.parameters
        if self.kind == "uniform":
            x = float(rng.uniform(a, b))
        elif self.kind == "normal":
            x = float(rng.normal(a, b))
        else:
            x = float(rng.normal(a, b))
            return float(base) * math.exp(x) if self.relative else math.exp(x)
        return float(base) * (1.0 + x) if self.relative else x


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of a study: its ``index``, ``seed``, the ``inputs`` recorded for it (dotted
    key -> value) and the ``settings``: every config key it sets on top of the study's base
    (the inputs, a family's robot, the sensor seed, the time limit)."""

    index: int
    seed: int
    inputs: dict[str, Any]
    settings: dict[str, Any]


@dataclasses.dataclass
class Study:
    """A validated study (see the module docstring for the file format)."""

    name: str
    description: str
    seed: int
    base: RunConfig
    grid: dict[str, list[Any]]
    repeats: int
    count: int
    draws: dict[str, Draw]
    family: str
    metrics: tuple[str, ...]
    window: tuple[float, float]
    time_limit: float
    fingerprint: str

    @functools.cached_property
    def base_yaml(self) -> str:
        """The base config as YAML text (what a worker loads, once)."""
        return dump_run_config(self.base)

    @property
    def kind(self) -> str:
        """``"grid"`` or ``"monte_carlo"``."""
        return "grid" if self.grid else "monte_carlo"

    @property
    def input_keys(self) -> tuple[str, ...]:
        """The dotted keys each run sets (grid keys, or drawn keys then family keys)."""
        if self.grid:
            return tuple(self.grid)
        family = FAMILIES[self.family].keys if self.family else ()
        return (*self.draws, *family)


def seed_for_run(study_seed: int, index: int) -> int:
    """Run ``index``'s seed (a 31-bit integer) from the study seed: NumPy's ``SeedSequence``
    of ``(study_seed, index)``, so it does not depend on any other run."""
    return int(np.random.SeedSequence([study_seed, index]).generate_state(1)[0] >> 1)


def load_study(source: str | pathlib.Path | None = None, *, text: str | None = None) -> Study:
    """Load and validate a study from a YAML file or text (see the module docstring).

    Raises:
        ValueError: ``"<file>: <key>: <what is wrong, what is allowed>"``.
    """
    if (source is None) == (text is None):
        raise ValueError("give exactly one of a file or text=")
    label = "study" if source is None else str(source)
    text, document = load_document(text=text, filename=source, source=label)
    try:
        return _study_from_document(document, text, label)
    except _KeyError as error:
        raise ValueError(f"{label}: {error}") from None


_KeyError = KeyProblem


def _study_from_document(document: Any, text: str, label: str) -> Study:
    if not isinstance(document, dict):
        raise _KeyError("the study must be a mapping of keys to values")
    for key in document:
        if key not in _STUDY_KEYS:
            raise _KeyError(f"unknown key {key!r}; allowed: {', '.join(_STUDY_KEYS)}")
    base = _base_config(document, text, label)
    name = _string(document, "name", "study")
    seed = _integer(document, "seed", 0, minimum=0)
    metrics = _metrics(document.get("metrics", list(DEFAULT_METRICS)))
    time_limit = _number(document, "time_limit", 600.0, minimum=0.0, strict=True)
    grid_document, carlo_document = document.get("grid"), document.get("monte_carlo")
    if (grid_document is None) == (carlo_document is None):
        raise _KeyError("give exactly one of grid or monte_carlo")
    grid, draws, count, family, repeats = {}, {}, 0, "", 1
    if grid_document is not None:
        grid = _grid(grid_document, base)
        repeats = _integer(document, "repeats", 1, minimum=1)
    else:
        if "repeats" in document:
            raise _KeyError("repeats applies to a grid; a Monte Carlo study sets "
                            "monte_carlo.count")
        count, draws, family = _monte_carlo(carlo_document, base)
    duration = base.scenario.duration
    window = _window(document.get("window"), duration)
    fingerprint = hashlib.sha256(json.dumps(document, sort_keys=True, default=str)
                                 .encode()).hexdigest()[:16]
    return Study(name=name, description=_string(document, "description", ""), seed=seed,
                 base=base, grid=grid, repeats=repeats, count=count, draws=draws,
                 family=family, metrics=metrics, window=window, time_limit=time_limit,
                 fingerprint=fingerprint)


def _base_config(document: dict, text: str, label: str) -> RunConfig:
    """The ``base`` run config, through the project's one YAML loader (errors name
    ``base.<key>``), then the run config's own value checks."""
    if document.get("base") is None:
        return RunConfig()
    try:
        config = load_typed(RunConfig, text=text, child_name="base", source=label,
                            allow_empty=True)
        return validate_run_config(config, f"{label}: base")
    except ValueError as error:
        raise _KeyError(str(error).removeprefix(f"{label}: ")) from None


def _string(document: dict, key: str, default: str) -> str:
    value = document.get(key, default)
    if not isinstance(value, str):
        raise _KeyError(f"{key} = {value!r}: expected a string")
    return value


def _integer(document: dict, key: str, default: int, *, minimum: int) -> int:
    value = document.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _KeyError(f"{key} = {value!r} is invalid; allowed: an integer >= {minimum}")
    return value


def _number(document: dict, key: str, default: float, *, minimum: float,
            strict: bool = False) -> float:
    value = document.get(key, default)
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (value > minimum if strict else value >= minimum))
    if not ok:
        raise _KeyError(f"{key} = {value!r} is invalid; allowed: a finite number "
                        f"{'>' if strict else '>='} {minimum:g}")
    return float(value)


def _metrics(value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise _KeyError(f"metrics = {value!r}: expected a non-empty list of metric names")
    for name in value:
        if name in ("status", "wall_time"):
            continue
        if name not in METRICS:
            raise _KeyError(f"metrics: unknown metric {name!r}; allowed: "
                            f"{', '.join(METRICS)} (status and wall_time are always recorded)")
    return tuple(dict.fromkeys(n for n in value if n not in ("status", "wall_time")))


def _window(value: Any, duration: float) -> tuple[float, float]:
    if value is None:
        return (duration / 3.0, duration)
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
            or not 0 <= value[0] < value[1]):
        raise _KeyError(f"window = {value!r} is invalid; allowed: [start, end] [s] with "
                        "0 <= start < end")
    return (float(value[0]), float(value[1]))


def _grid(value: Any, base: RunConfig) -> dict[str, list[Any]]:
    if not isinstance(value, dict) or not value:
        raise _KeyError(f"grid = {value!r}: expected a mapping of dotted keys to lists of values")
    grid = {}
    for key, values in value.items():
        where = f"grid.{key}"
        if not isinstance(values, list) or not values:
            raise _KeyError(f"{where} = {values!r}: expected a non-empty list of values")
        grid[key] = [_checked_value(base, key, v, where) for v in values]
    return grid


def _monte_carlo(value: Any, base: RunConfig) -> tuple[int, dict[str, Draw], str]:
    if not isinstance(value, dict):
        raise _KeyError(f"monte_carlo = {value!r}: expected a mapping with count and draws")
    for key in value:
        if key not in _MONTE_CARLO_KEYS:
            raise _KeyError(f"unknown key 'monte_carlo.{key}'; allowed: "
                            f"{', '.join(_MONTE_CARLO_KEYS)}")
    count = value.get("count")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise _KeyError(f"monte_carlo.count = {count!r} is invalid; allowed: an integer >= 1")
    family = value.get("family", "")
    if family and family not in FAMILIES:
        raise _KeyError(f"monte_carlo.family = {family!r} is unknown; allowed: "
                        f"{', '.join(FAMILIES)}")
    draws_document = value.get("draws") or {}
    if not isinstance(draws_document, dict) or not (draws_document or family):
        raise _KeyError("monte_carlo.draws: expected a mapping of dotted keys to "
                        "distributions (or a family)")
    draws = {key: _draw(key, spec, base) for key, spec in draws_document.items()}
    if family:
        for key in FAMILIES[family].keys:
            if key in draws:
                raise _KeyError(f"monte_carlo.draws.{key}: family {family!r} draws it already")
    return count, draws, family


def _draw(key: str, spec: Any, base: RunConfig) -> Draw:
    where = f"monte_carlo.draws.{key}"
    current = get_key(base, key, where)
    allowed = (f"allowed: one of {', '.join(DISTRIBUTIONS)} with its parameters, e.g. "
               "{uniform: [low, high]}, and optionally relative: true")
    if not isinstance(spec, dict):
        raise _KeyError(f"{where} = {spec!r}: expected a distribution; {allowed}")
    kinds = [k for k in spec if k != "relative"]
    if len(kinds) != 1 or kinds[0] not in DISTRIBUTIONS:
        raise _KeyError(f"{where} = {spec!r}: {allowed}")
    kind, parameters, relative = kinds[0], spec[kinds[0]], spec.get("relative", False)
    if not isinstance(relative, bool):
        raise _KeyError(f"{where}.relative = {relative!r}: expected true or false")
    if kind == "choice":
        if relative:
            raise _KeyError(f"{where}: relative does not apply to choice")
        if not isinstance(parameters, list) or not parameters:
            raise _KeyError(f"{where}.choice = {parameters!r}: expected a non-empty list")
        return Draw(kind, tuple(_checked_value(base, key, v, f"{where}.choice")
                                for v in parameters))
    names = {"uniform": ("low", "high"), "normal": ("mean", "std"),
             "log_normal": ("mu", "sigma")}[kind]
    if (not isinstance(parameters, list) or len(parameters) != 2
            or not all(isinstance(p, (int, float)) and not isinstance(p, bool)
                       and math.isfinite(p) for p in parameters)):
        raise _KeyError(f"{where}.{kind} = {parameters!r}: expected [{', '.join(names)}], "
                        "two finite numbers")
    a, b = map(float, parameters)
    if kind == "uniform" and not a < b:
        raise _KeyError(f"{where}.uniform = {parameters!r}: allowed: low < high")
    if kind != "uniform" and not b > 0:
        raise _KeyError(f"{where}.{kind} = {parameters!r}: allowed: {names[1]} > 0")
    if key_type(base, key, where) is not float:
        raise _KeyError(f"{where}: {kind} draws numbers but {key} is {current!r}; use choice")
    if relative and not current:
        raise _KeyError(f"{where}: relative to a base value of {current!r} is always "
                        f"{current!r}; give absolute values")
    return Draw(kind, (a, b), relative)


def _checked_value(base: RunConfig, key: str, value: Any, where: str) -> Any:
    """``value`` if it fits ``key`` of ``base`` (the loader's type check, then the config's
    own value checks)."""
    problem = schema_problem(value, key_type(base, key, where), key)
    if problem:
        raise _KeyError(f"{where}: {problem}")
    config = copy.deepcopy(base)
    set_key(config, key, value, where)
    try:
        validate_run_config(config, f"{where} = {value!r}")
    except ValueError as error:
        raise _KeyError(str(error)) from None
    return value


# ---------------------------------------------------------------------------------------------
# The runs


def study_runs(study: Study) -> list[RunSpec]:
    """Every run of ``study`` in index order (grid: the first key slowest, then repeats;
    Monte Carlo: draw ``i`` from ``default_rng(seed_for_run(seed, i))``)."""
    runs = []
    if study.grid:
        points = itertools.product(*study.grid.values())
        cases = [(dict(zip(study.grid, point)), {}) for point in points
                 for _ in range(study.repeats)]
    else:
        cases = []
        for index in range(study.count):
            rng = np.random.default_rng(seed_for_run(study.seed, index))
            inputs = {key: draw.sample(rng, get_key(study.base, key, key))
                      for key, draw in study.draws.items()}
            settings: dict[str, Any] = {}
            if study.family:
                recorded, settings = FAMILIES[study.family].draw(rng, study.base)
                inputs.update(recorded)
            cases.append((inputs, settings))
    for index, (inputs, settings) in enumerate(cases):
        seed = seed_for_run(study.seed, index)
        changes = {key: value for key, value in {**settings, **inputs}.items()
                   if not key.startswith("family.")}
        if (study.base.sensor is not None or any(k.startswith("sensor.") for k in changes)) \
                and "sensor.seed" not in changes:
            changes["sensor.seed"] = seed
        changes["monitor.max_wall_time"] = study.time_limit
        runs.append(RunSpec(index=index, seed=seed, inputs=inputs, settings=changes))
    return runs
