"""What a study leaves to look at: ``results.csv``, ``summary.md`` and plots.

* ``results.csv``: a row per run in index order: ``index``, ``seed``, the inputs (dotted
  keys), the metrics (header with units), ``status``, ``reason``, ``wall_time [s]``.
* ``summary.md``: runs per status, quantiles of each metric over the runs that finished
  (``ok``), the failures grouped by status with their reasons.
* Plots (PNG): a 2-D grid gives a heat map per metric (median over repeats); a 1-D grid a line
  per metric with a band (10–90 % of the repeats, min–max when fewer than 10); a Monte Carlo
  study a histogram per metric and a scatter of each metric against each drawn input.
"""

from __future__ import annotations

import csv
import math
import pathlib
from collections import Counter, defaultdict
from typing import Any

import numpy as np

from .metric_registry import METRICS
from .spec import Study

__all__ = ["write_reports", "results_table", "summary_markdown", "QUANTILES"]

QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)


def _metric_header(name: str) -> str:
    unit = METRICS[name].unit
    return f"{name} [{unit}]" if unit else name


def _text(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def results_table(study: Study, rows: list[dict[str, Any]]) -> list[list[str]]:
    """The CSV's header and rows (strings; floats at full precision, so equal runs give equal
    text)."""
    header = ["index", "seed", *study.input_keys, *map(_metric_header, study.metrics),
              "status", "reason", "wall_time [s]"]
    table = [header]
    for row in sorted(rows, key=lambda r: r["index"]):
        table.append([str(row["index"]), str(row["seed"]),
                      *(_text(row["inputs"].get(k, "")) for k in study.input_keys),
                      *(_text(row["metrics"].get(m, math.nan)) for m in study.metrics),
                      row["status"], row["reason"], f"{row['wall_time']:.4f}"])
    return table


def summary_markdown(study: Study, rows: list[dict[str, Any]]) -> str:
    """Markdown summary: statuses, metric quantiles over the finished runs, failures."""
    statuses = Counter(row["status"] for row in rows)
    ok = [row for row in rows if row["status"] == "ok"]
    walls = np.array([row["wall_time"] for row in rows if math.isfinite(row["wall_time"])])
    shape = (f"grid over {', '.join(study.grid)} ({len(rows)} runs, {study.repeats} per point)"
             if study.grid else f"Monte Carlo, {study.count} draws of "
             f"{', '.join(study.input_keys)}")
    lines = [f"# Study `{study.name}`", ""]
    if study.description:
        lines += [study.description, ""]
    lines += [f"{shape}; seed {study.seed}; scenario {study.base.scenario.name!r} "
              f"({study.base.scenario.reference}, {study.base.scenario.duration:g} s); metrics "
              f"over t in [{study.window[0]:g}, {study.window[1]:g}] s.", "",
              "Runs by status: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
              + ".", ""]
    if walls.size:
        lines += [f"Wall time per run: median {np.median(walls):.3f} s, max "
                  f"{np.max(walls):.3f} s, total {np.sum(walls):.1f} s.", ""]
    header = " | ".join(f"{100 * q:g} %" for q in QUANTILES)
    lines += [f"## Metrics over the {len(ok)} finished (ok) runs", "",
              f"| metric | {header} |", "|---|" + "---|" * len(QUANTILES)]
    for name in study.metrics:
        if any(isinstance(row["metrics"].get(name), str) for row in rows):
            continue  # a text metric: counted below
        values = _numbers(ok, name)
        cells = (" | ".join(f"{v:.4g}" for v in np.quantile(values, QUANTILES))
                 if values.size else " | ".join("—" for _ in QUANTILES))
        lines.append(f"| {_metric_header(name)} | {cells} |")
    lines.append("")
    for name in study.metrics:  # text-valued metrics (a verdict): counts over all runs
        texts = Counter(row["metrics"].get(name) for row in rows
                        if isinstance(row["metrics"].get(name), str))
        if texts:
            counts = ", ".join(f"{k or '(none)'} {v}" for k, v in sorted(texts.items()))
            lines += [f"{name} (all runs): {counts}.", ""]
    failed = [row for row in rows if row["status"] != "ok"]
    lines += [f"## Failures ({len(failed)})", ""]
    if not failed:
        lines += ["None.", ""]
    by_status: dict[str, list[dict]] = defaultdict(list)
    for row in failed:
        by_status[row["status"]].append(row)
    for status, group in sorted(by_status.items()):
        lines += [f"**{status}** ({len(group)}):", ""]
        for row in group[:20]:
            inputs = ", ".join(f"{k} = {_short(v)}" for k, v in row["inputs"].items())
            lines.append(f"- run {row['index']} ({inputs}): {row['reason'] or '(no reason)'}")
        if len(group) > 20:
            lines.append(f"- ... and {len(group) - 20} more (results.csv)")
        lines.append("")
    return "\n".join(lines)


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _numbers(rows: list[dict[str, Any]], name: str) -> np.ndarray:
    values = [row["metrics"].get(name) for row in rows]
    numbers = np.array([v for v in values if isinstance(v, (int, float))], dtype=float)
    return numbers[np.isfinite(numbers)]


def write_reports(study: Study, rows: list[dict[str, Any]], out: str | pathlib.Path, *,
                  plots: bool = True) -> list[pathlib.Path]:
    """Write ``results.csv``, ``summary.md`` and (``plots``) the PNGs into ``out``; return
    the paths written."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    csv_path = out / "results.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as stream:
        csv.writer(stream).writerows(results_table(study, rows))
    written.append(csv_path)
    summary = out / "summary.md"
    summary.write_text(summary_markdown(study, rows), encoding="utf-8")
    written.append(summary)
    if plots:
        from .plots import study_plots
        written += study_plots(study, rows, out)
    return written
