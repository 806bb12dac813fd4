"""Plots of a study's rows (matplotlib, PNG): heat maps for a 2-D grid, lines with bands for
a 1-D grid, histograms and scatter against the drawn inputs for Monte Carlo.

Only runs with status ``ok`` and finite metric values are plotted; a grid point without one
is left blank (grey).
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from .metric_registry import METRICS
from .spec import Study

__all__ = ["study_plots"]

_BAND = (0.1, 0.9)


def _label(name: str) -> str:
    unit = METRICS[name].unit if name in METRICS else ""
    return f"{name} [{unit}]" if unit else name


def _numeric_metrics(study: Study, rows: list[dict[str, Any]]) -> list[str]:
    names = []
    for name in study.metrics:
        values = [r["metrics"].get(name) for r in rows if r["status"] == "ok"]
        if any(isinstance(v, float) and math.isfinite(v) for v in values):
            names.append(name)
    return names


def _positions(values: list[Any]) -> tuple[np.ndarray, list[str], bool]:
    """Axis positions of grid values: the numbers themselves, or 0..n-1 for non-numbers."""
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric:
        return np.asarray(values, dtype=float), [f"{v:g}" for v in values], True
    return np.arange(len(values), dtype=float), [str(v) for v in values], False


def _point_values(rows: list[dict[str, Any]], name: str, match: dict[str, Any]) -> np.ndarray:
    values = [r["metrics"].get(name) for r in rows if r["status"] == "ok"
              and all(r["inputs"].get(k) == v for k, v in match.items())]
    array = np.array([v for v in values if isinstance(v, float)], dtype=float)
    return array[np.isfinite(array)]


def study_plots(study: Study, rows: list[dict[str, Any]],
                out: pathlib.Path) -> list[pathlib.Path]:
    """Write the study's figures into ``out``; return their paths (none for a grid over
    more than two keys)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = _numeric_metrics(study, rows)
    written = []

    def save(figure, name: str) -> None:
        path = out / f"{study.name}_{name}.png"
        figure.tight_layout()
        figure.savefig(path, dpi=100)
        plt.close(figure)
        written.append(path)

    if study.grid and len(study.grid) == 2:
        (key_y, values_y), (key_x, values_x) = study.grid.items()
        for name in metrics:
            grid = np.full((len(values_y), len(values_x)), np.nan)
            for i, vy in enumerate(values_y):
                for j, vx in enumerate(values_x):
                    found = _point_values(rows, name, {key_y: vy, key_x: vx})
                    if found.size:
                        grid[i, j] = np.median(found)
            figure, axes = plt.subplots(figsize=(6.4, 4.8))
            axes.set_facecolor("0.8")
            image = axes.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto",
                                cmap="viridis")
            axes.set_xticks(range(len(values_x)), [_short(v) for v in values_x])
            axes.set_yticks(range(len(values_y)), [_short(v) for v in values_y])
            axes.set_xlabel(key_x)
            axes.set_ylabel(key_y)
            if grid.size <= 144:
                for (i, j), value in np.ndenumerate(grid):
                    if math.isfinite(value):
                        bright = image.norm(value) > 0.6  # viridis is light at the top
                        axes.text(j, i, f"{value:.3g}", ha="center", va="center",
                                  color="black" if bright else "white", fontsize=8)
            figure.colorbar(image, label=_label(name))
            axes.set_title(f"{study.name}: {name}" + (" (median)" if study.repeats > 1 else ""))
            save(figure, f"heatmap_{name}")
    elif study.grid and len(study.grid) == 1:
        (key, values), = study.grid.items()
        x, ticks, numeric = _positions(values)
        for name in metrics:
            middle, low, high = (np.full(len(values), np.nan) for _ in range(3))
            for i, value in enumerate(values):
                found = _point_values(rows, name, {key: value})
                if found.size:
                    middle[i] = np.median(found)
                    if found.size >= 10:
                        low[i], high[i] = np.quantile(found, _BAND)
                    else:
                        low[i], high[i] = found.min(), found.max()
            figure, axes = plt.subplots(figsize=(6.4, 4.0))
            axes.plot(x, middle, "o-", label="median")
            axes.fill_between(x, low, high, alpha=0.3,
                              label="10-90 %" if study.repeats >= 10 else "min-max")
            if not numeric:
                axes.set_xticks(x, ticks)
            axes.set_xlabel(key)
            axes.set_ylabel(_label(name))
            axes.legend()
            axes.grid(True, alpha=0.3)
            axes.set_title(f"{study.name}: {name} ({study.repeats} run(s) per point)")
            save(figure, f"line_{name}")
    elif not study.grid:
        ok = [r for r in rows if r["status"] == "ok"]
        inputs = [k for k in study.input_keys
                  if all(isinstance(r["inputs"].get(k), (int, float)) for r in ok) and ok]
        for name in metrics:
            values = np.array([r["metrics"].get(name, np.nan) for r in ok], dtype=float)
            finite = np.isfinite(values)
            figure, axes = plt.subplots(figsize=(6.4, 4.0))
            axes.hist(values[finite], bins=min(30, max(5, int(np.sqrt(finite.sum())))))
            axes.set_xlabel(_label(name))
            axes.set_ylabel("runs")
            axes.set_title(f"{study.name}: {name} over {int(finite.sum())} runs")
            save(figure, f"histogram_{name}")
            if not inputs:
                continue
            columns = min(3, len(inputs))
            rows_count = math.ceil(len(inputs) / columns)
            figure, grid = plt.subplots(rows_count, columns, squeeze=False,
                                        figsize=(4.0 * columns, 3.2 * rows_count))
            for axes, key in zip(grid.flat, inputs):
                drawn = np.array([r["inputs"][key] for r in ok], dtype=float)
                axes.scatter(drawn[finite], values[finite], s=8)
                axes.set_xlabel(key)
                axes.set_ylabel(_label(name))
                axes.grid(True, alpha=0.3)
            for axes in list(grid.flat)[len(inputs):]:
                axes.set_visible(False)
            figure.suptitle(f"{study.name}: {name} against the drawn inputs")
            save(figure, f"scatter_{name}")
    return written


def _short(value: Any) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) \
        else str(value)
