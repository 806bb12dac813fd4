"""Measure the closed-loop metrics that the tests hold at their achieved level (issue 19).

Runs every scenario of ``tests/achieved_levels.py`` (the same runs and metric functions the
tests use), prints each metric with the bound the tests will then accept, and with
``--write`` stores them in ``tests/achieved_levels.json``. Re-measure after a change that
moves a closed-loop result on purpose (new default gains, a new mapper), and say why in the
commit; a regression should instead be fixed.

Run (about 1–2 minutes; one simulation at a time)::

    PYTHONPATH=$PWD python benchmarks/measure_achieved_levels.py [--write] [--only circle ...]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import achieved_levels  # noqa: E402  (the tests' module, found through the path above)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true",
                        help="store the measured values in tests/achieved_levels.json")
    parser.add_argument("--only", nargs="*", help="runs to measure (others keep their values)")
    args = parser.parse_args(argv)
    names = args.only or list(achieved_levels.RUNS)
    unknown = set(names) - set(achieved_levels.RUNS)
    if unknown:
        print(f"unknown runs {sorted(unknown)}; known: {list(achieved_levels.RUNS)}",
              file=sys.stderr)
        return 2
    levels = (achieved_levels.load_levels() if achieved_levels.LEVELS_FILE.exists() else {})
    for name in names:
        start = time.perf_counter()
        result = achieved_levels.RUNS[name]()
        if not result.completed:
            print(f"{name}: the run failed ({result.message}); not measured", file=sys.stderr)
            return 1
        values = achieved_levels.measure(name, result)
        levels[name] = values
        print(f"{name} ({time.perf_counter() - start:.1f} s wall)")
        for metric, value in values.items():
            print(f"  {metric:28s} {value:.6g}   (tests accept <= "
                  f"{achieved_levels.bound(name, metric, value):.6g})")
    if args.write:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
        document = {"measured_at_commit": commit,
                    "by": "benchmarks/measure_achieved_levels.py",
                    "achieved": {name: levels[name] for name in achieved_levels.RUNS
                                 if name in levels}}
        achieved_levels.LEVELS_FILE.write_text(json.dumps(document, indent=2) + "\n")
        print(f"wrote {achieved_levels.LEVELS_FILE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
