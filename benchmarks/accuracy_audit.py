"""Is the default integrator accurate on robots and paths we are not shown? (session 11)

Run from the repository root::

    python benchmarks/accuracy_audit.py            # every robot below, every path (~2 h)
    python benchmarks/accuracy_audit.py --quick    # two cheap rows (< 3 min)
    python benchmarks/accuracy_audit.py --robots big,#2 --paths circle,waypoints
    python benchmarks/accuracy_audit.py --shard 0/2   # half the rows (run 1/2 alongside)
    python benchmarks/accuracy_audit.py --summary-from LOG0 LOG1   # the shards' summary
    python benchmarks/accuracy_audit.py --caps --robots #42 --paths direction  # RK3 caps

For each robot (:func:`audit_robots`) and each of ``robot_family.scenarios_for``'s paths
(direction step 20 s, circle and figure-eight 60 s, the square of waypoints cut to
:data:`MAX_DURATION`, and the seeded random drive cut to :data:`RANDOM_DURATION`) that
``feasibility.check_scenario`` calls feasible, the run with ``simulate``'s own integrator
(``integrator_choice``: RK3 1e-2, error control, max step from the loop's rate, at most 22 ms)
and the same run at RK5 1e-8, max step 5 ms
(``speed_table.SMOOTH_REFERENCE``), both with the gains from the robot. Per row: the
integrator chosen and its max step, evaluations, x real time (CPU), the largest path gap at
the common 50 Hz samples, every target metric's deviation (:func:`row_metrics`) and issue 13's
targets (``robot_family.measure``) met by each run.

Bounds (:func:`within_bounds`):

* path: :func:`path_bound` = ``max(0.5 mm, 0.25 % r)``. The paths are sized to ten radii and
  the position target grows with the path (1 % of its diagonal), so the bound grows with the
  robot; 0.25 % of the paper robot's 0.2 m is the 0.5 mm kept for r <= 0.2 m (the 2 cm target
  does not shrink below that).
* every metric within 2 % of ``max(|reference|, floor)``; the floors
  (:data:`METRIC_FLOORS`): 1 mm for lengths (5 % of the 2 cm target, so the least allowed
  difference is 20 µm, 1/25 of the path bound), 1 mm/s for velocities (the direction step's
  steady tolerance; 20 µm/s, session 11's absolute reading of the ripple bound), 0.01 rad
  for angles, 0.05 for the share of samples at a torque limit (0.1 percentage point, a tenth
  of the 1 % target and about one 50 Hz sample of a 20 s window).
* the targets verdict (met / not met) the same as the reference's.

``--check-reference``: the reference against RK5 1e-10 at 2 ms (:func:`reference_rows`).
``--caps``: rows again with the explicit RK3's cap ``integrator_choice.MAX_STEP`` at 22, 16
and 11 ms (:func:`cap_rows`): what the rows outside the bounds need (README, issue 17,
"Session 11: the default integrator on robots and paths we are not shown").
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import sys
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake.feasibility import check_scenario
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from integrator_study import path_gap  # noqa: E402, I001  (benchmarks/integrator_study.py)
from machine import print_calibration  # noqa: E402
from robot_family import case_inputs, family_robots, measure, scenarios_for  # noqa: E402
from speed_table import SMOOTH_REFERENCE  # noqa: E402
from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: E402

#: Length [s] the seeded random drive (``robot_family``'s 5 min drive) is cut to, and every
#: other path's longest (circle and figure-eight: 60 s; the slowest robots' waypoint squares
#: take up to 155 s and end before the last waypoint then, in both runs).
RANDOM_DURATION = 40.0
MAX_DURATION = 60.0
#: Family robots of the full audit (seeded family, ``robot_family.family_robots``): #0–#10
#: and the rest of ``rolling_steps.SMALL_ROBOTS`` (r < 0.2 m; session 10 ran those on fast
#: circles only).
FAMILY_INDICES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 14, 29, 33, 34, 35, 36, 38, 42, 46, 48)
#: ``--caps``: the explicit RK3's max-step caps [s] tried (``integrator_choice.MAX_STEP``).
CAPS = (0.022, 0.016, 0.011)
#: Relative bound on every metric [-] and the path's [m] floor.
METRIC_BOUND = 0.02
PATH_FLOOR = 5e-4
PATH_SHARE_OF_RADIUS = 0.0025
#: Absolute floor of each metric's scale in :func:`within_bounds` (module docstring).
METRIC_FLOORS = {"length": 1e-3, "velocity": 1e-3, "angle": 1e-2, "share": 0.05}


def similar(params: RobotParams, factor: float) -> RobotParams:
    """``params`` geometrically similar at ``factor`` times the size, of the same density:
    lengths x k, masses x k³, inertias x k⁵, torques (limits, Coulomb friction) x k⁴ and
    viscous friction x k^4.5 (a torque per rad/s, and rates scale as k^-1/2 under gravity)."""
    k = factor
    return params.replace(
        radius=params.radius * k, pendulum_offset=params.pendulum_offset * k,
        shell_mass=params.shell_mass * k ** 3, spar_mass=params.spar_mass * k ** 3,
        pendulum_mass=params.pendulum_mass * k ** 3,
        **{name: tuple(v * k ** 5 for v in getattr(params, name))
           for name in ("shell_inertia", "spar_inertia", "pendulum_inertia")},
        **{name: getattr(params, name) * k ** 4 for name in (
            "spar_torque_limit", "pendulum_torque_limit", "spar_coulomb", "pendulum_coulomb")},
        **{name: getattr(params, name) * k ** 4.5 for name in ("spar_viscous",
                                                               "pendulum_viscous")})


def audit_robots(names=None) -> list[tuple[str, RobotParams, ControllerConfig]]:
    """``(name, params, controller)`` of the audit, or of those in ``names`` (any ``"#i"`` of
    the family): the family's :data:`FAMILY_INDICES` (``"#i"``) and five robots outside it,
    each the paper robot changed in one respect: ``big`` (similar, 3x: r = 0.6 m, 108 kg),
    ``heavy`` (every mass and inertia x3, the same motors), ``light pendulum`` (0.4 kg of
    2.4 kg, share 0.17; the family's is 0.2–0.7), ``high friction`` (viscous
    0.2 N·m·s/rad, 20x, and Coulomb 0.05 N·m on both joints) and ``servo`` (stage 2 the PD
    servo instead of the PFL), and the presets (``presets.PRESET_NAMES``) on these paths.
    Gains: ``ControllerConfig.for_robot``."""
    paper = RobotParams.preset("paper")
    wanted = {int(n[1:]) for n in names or () if n.startswith("#")} or set(FAMILY_INDICES)
    robots = [(f"#{i}", p) for i, p in family_robots(max(wanted) + 1, only=frozenset(wanted))]
    robots += [("big", similar(paper, 3.0)), ("heavy", paper.scaled(3.0)),
               ("light pendulum", paper.replace(pendulum_mass=0.4)),
               ("high friction", paper.replace(spar_viscous=0.2, pendulum_viscous=0.2,
                                               spar_coulomb=0.05, pendulum_coulomb=0.05))]
    robots += [(name, RobotParams.preset(name)) for name in PRESET_NAMES]
    chosen = [(n, p, ControllerConfig.for_robot(p)) for n, p in robots]
    chosen.append(("servo", paper, ControllerConfig.for_robot(
        paper, base=ControllerConfig(stage2="servo"))))
    return [row for row in chosen if names is None or row[0] in names]


def audit_cases(params: RobotParams, controller: ControllerConfig, paths=None):
    """``(path, scenario, controller, trajectory, verdict)`` of ``robot_family.scenarios_for``
    (the random drive cut to :data:`RANDOM_DURATION`), only those in ``paths`` if given."""
    cases = []
    for kind, scenario, extra in scenarios_for(params, controller, quick=False):
        kind = kind.split(" ")[0]
        if paths is not None and kind not in paths:
            continue
        limit = RANDOM_DURATION if kind == "random" else MAX_DURATION
        scenario = dataclasses.replace(scenario, duration=min(scenario.duration, limit))
        config, trajectory = case_inputs(controller, scenario, extra)
        verdict = check_scenario(params, scenario, config, trajectory=trajectory).verdict
        cases.append((kind, scenario, config, trajectory, verdict))
    return cases


def row_metrics(result, params, controller, kind: str) -> dict[str, tuple[float, str]]:
    """name -> (value, unit kind of :data:`METRIC_FLOORS`) of issue 13's metrics
    (``robot_family.measure``: the tracking metric, the share of samples at a torque limit
    after 5 s) with the largest position error [m] after 10 s (the direction step: the
    largest velocity error [m/s] after 10 s, its ripple) and the largest |α_P| [rad]."""
    m = measure(result, params, controller, kind)
    after10 = result.t >= 10.0
    if kind == "direction":
        error = np.abs(result.velocity[after10] - result.v_ref[-1]).max()
        peak = ("ripple", float(error), "velocity")
    else:
        error = np.linalg.norm(result.position[after10] - result.p_ref[after10], axis=1)
        peak = ("max error", float(error.max()) if error.size else math.nan, "length")
    return {"tracking": (m["tracking"], "velocity" if kind == "direction" else "length"),
            "torque share": (m["torque_share"], "share"), peak[0]: peak[1:],
            "max alpha_P": (float(np.abs(result.alpha[:, 1]).max()), "angle")}


def path_bound(params: RobotParams) -> float:
    """``max(PATH_FLOOR, PATH_SHARE_OF_RADIUS · r)`` [m] (module docstring)."""
    return max(PATH_FLOOR, PATH_SHARE_OF_RADIUS * params.radius)


def deviations(ours: dict, theirs: dict) -> dict[str, float]:
    """name -> ``|ours − theirs| / max(|theirs|, floor)`` [-] (:data:`METRIC_FLOORS`)."""
    return {name: abs(ours[name][0] - value) / max(abs(value), METRIC_FLOORS[unit])
            for name, (value, unit) in theirs.items()}


def within_bounds(path: float, bound: float, relative: dict[str, float],
                  met: tuple[bool, bool]) -> bool:
    """Path gap [m] within ``bound``, every deviation within :data:`METRIC_BOUND` (NaN
    fails) and the same targets verdict as the reference's."""
    return (path <= bound and all(v <= METRIC_BOUND for v in relative.values())
            and met[0] == met[1])


def run_case(params, case, simulator_config=None):
    """``(result, CPU [s])`` of ``case`` (:func:`audit_cases`) with ``simulator_config``
    (None: ``simulate``'s own integrator, logs resampled; else 50 Hz periodic logs)."""
    from spherobot_drake.simulation import simulate
    _, scenario, config, trajectory, _ = case
    start = time.process_time()
    result = simulate(scenario, params=params, controller=config, trajectory=trajectory,
                      simulator_config=simulator_config,
                      log_scheme="resample" if simulator_config is None else "periodic")
    return result, time.process_time() - start


def audit_row(name, params, controller, case, reference=None) -> dict:
    """One case (:func:`audit_cases`) with the default integrator against the reference run
    (made here if not given)."""
    kind, scenario, config, _, verdict = case
    ours, cpu = run_case(params, case)
    if reference is None:
        reference, _ = run_case(params, case, SMOOTH_REFERENCE)
    mine, theirs = (row_metrics(r, params, config, kind) for r in (ours, reference))
    relative = deviations(mine, theirs)
    met = tuple(measure(r, params, config, kind)["met"] for r in (ours, reference))
    gap, bound = path_gap(ours, reference), path_bound(params)
    stats = ours.statistics
    return {"robot": name, "path": kind, "verdict": verdict, "radius": params.radius,
            "integrator": stats["integrator"], "max_step": stats["max_step_size"],
            "rate": np.nanmax([stats["closed_loop_rate"], stats["friction_rate"]]),
            "reason": stats["integrator_reason"],
            "evaluations": stats["derivative_evaluations"],
            "reference_evaluations": reference.statistics["derivative_evaluations"],
            "real_time": scenario.duration / cpu, "path_gap": gap, "path_bound": bound,
            "relative": relative, "metrics": mine, "reference_metrics": theirs, "met": met,
            "status": (ours.status, reference.status), "reference": reference,
            "within": within_bounds(gap, bound, relative, met)}


def cap_rows(robots, paths, caps=CAPS) -> None:
    """Print each case again with ``integrator_choice.MAX_STEP`` (the explicit RK3's cap) at
    each of ``caps`` [s] (restored afterwards), with the shell's rolling rate of the command
    (the path's largest reference speed / r [1/s]) and the pendulum's share of the mass."""
    from spherobot_drake import integrator_choice
    print("| robot | path | rolling v/r [1/s] | pendulum share | cap [ms] | evaluations | "
          "path gap [mm] | deviation per metric | within |\n|" + "---|" * 9)
    saved = integrator_choice.MAX_STEP
    for name, params, controller in robots:
        for case in audit_cases(params, controller, paths):
            reference = None
            for cap in caps:
                integrator_choice.MAX_STEP = cap
                try:
                    row = audit_row(name, params, controller, case, reference)
                finally:
                    integrator_choice.MAX_STEP = saved
                reference = row["reference"]
                speed = np.linalg.norm(reference.v_ref, axis=1).max()
                cells = ", ".join(f"{k} {v * 100:.2f} %" for k, v in row["relative"].items())
                print(f"| {name} | {case[0]} | {speed / params.radius:.2f} | "
                      f"{params.pendulum_mass / params.total_mass:.2f} | {cap * 1e3:.3g} | "
                      f"{row['evaluations']} | {row['path_gap'] * 1e3:.3f} | {cells} | "
                      f"{'yes' if row['within'] else 'NO'} |", flush=True)


HEADER = ("| robot | path | s | integrator (max step at start, fastest rate) | evaluations "
          "(reference) | x real time (CPU) | path gap [mm] / bound | deviation per metric | "
          "targets met ours / ref | within |\n|" + "---|" * 10)


def print_row(row: dict) -> None:
    """A table line of :func:`audit_row`'s dict."""
    cells = ", ".join(f"{k} {v * 100:.2f} %" for k, v in row["relative"].items())
    met = " / ".join("yes" if m else "no" for m in row["met"])
    status = "" if row["status"] == ("ok", "ok") else f" ({' / '.join(row['status'])})"
    print(f"| {row['robot']} | {row['path']} | {row['duration']:g} | {row['integrator']} "
          f"({row['max_step'] * 1e3:.3g} ms, {row['rate']:.3g} 1/s) | {row['evaluations']} "
          f"({row['reference_evaluations']}) | {row['real_time']:.1f} | "
          f"{row['path_gap'] * 1e3:.3f} / {row['path_bound'] * 1e3:.2f} | {cells} | "
          f"{met}{status} | {'yes' if row['within'] else 'NO'} |", flush=True)


def audit(robots, paths=None, shard: tuple[int, int] = (0, 1)) -> list[dict]:
    """Print and return a row per feasible case of ``robots`` (:func:`audit_robots`), those
    whose running number is ``shard[0]`` modulo ``shard[1]``; infeasible cases are listed."""
    print_calibration()
    print(HEADER)
    rows, number = [], 0
    for name, params, controller in robots:
        for case in audit_cases(params, controller, paths):
            if case[4] != "feasible":
                print(f"| {name} | {case[0]} | skipped: check_scenario says {case[4]} |")
                continue
            number += 1
            if number % shard[1] != shard[0]:
                continue
            row = audit_row(name, params, controller, case) | {"duration": case[1].duration}
            rows.append(row)
            print_row(row)
    print_summary(rows)
    print_calibration()
    return rows


def print_summary(rows: list[dict]) -> None:
    """How many rows are within the bounds, and per path kind the largest path gap per bound
    and the largest metric deviation, with the rows they come from."""
    failed = [f"{r['robot']} {r['path']}" for r in rows if not r["within"]]
    print(f"\n{len(rows) - len(failed)} of {len(rows)} rows within the bounds"
          + (f"; outside: {', '.join(failed)}" if failed else ""))
    print("\n| path | rows | largest path gap / bound | largest metric deviation | "
          "evaluations / reference's |\n|---|---|---|---|---|")
    for kind in dict.fromkeys(r["path"] for r in rows):
        mine = [r for r in rows if r["path"] == kind]
        gap = max(mine, key=lambda r: r["path_gap"] / r["path_bound"])
        worst = max(((v, k, r["robot"]) for r in mine for k, v in r["relative"].items()),
                    key=lambda item: item[0])
        cost = [r["evaluations"] / r["reference_evaluations"] for r in mine]
        print(f"| {kind} | {len(mine)} | {gap['path_gap'] / gap['path_bound']:.2f} "
              f"({gap['robot']}) | {worst[0] * 100:.2f} % ({worst[1]}, {worst[2]}) | "
              f"{min(cost):.3f}-{max(cost):.3f} |")


#: ``--check-reference``: a tighter RK5 than the reference (accuracy 1e-10, max step 2 ms).
TIGHTER = SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=0.002,
                          accuracy=1e-10, use_error_control=True)


def reference_rows(robots, paths) -> None:
    """Print each case's reference (RK5 1e-8, 5 ms) against :data:`TIGHTER`: the path gap
    [m] and each metric's deviation (:func:`deviations`)."""
    print("| robot | path | evaluations, tighter | path gap [m] | deviation per metric |\n|"
          + "---|" * 5)
    for name, params, controller in robots:
        for case in audit_cases(params, controller, paths):
            runs = [run_case(params, case, c)[0] for c in (SMOOTH_REFERENCE, TIGHTER)]
            metrics = [row_metrics(r, params, case[2], case[0]) for r in runs]
            cells = ", ".join(f"{k} {v * 100:.4f} %"
                              for k, v in deviations(*metrics).items())
            print(f"| {name} | {case[0]} | {runs[1].statistics['derivative_evaluations']} | "
                  f"{path_gap(*runs):.1e} | {cells} |", flush=True)


def rows_from_logs(paths: list[str]) -> list[dict]:
    """The rows :func:`print_row` printed into the logs ``paths`` (e.g. the shards of one
    audit), with the keys :func:`print_summary` reads."""
    rows = []
    for path in paths:
        for line in open(path, encoding="utf-8"):
            # " | " parts the cells; the "max alpha_P" metric has bars without spaces.
            cells = [c.strip() for c in line.strip().removeprefix("| ").removesuffix(" |")
                     .split(" | ")]
            if len(cells) != 10 or cells[-1] not in ("yes", "NO"):
                continue
            evaluations, reference = cells[4].replace("(", "").replace(")", "").split()
            gap, bound = (float(v) * 1e-3 for v in cells[6].split("/"))
            relative = {}
            for item in cells[7].split(","):
                name, value, _ = item.strip().rsplit(" ", 2)
                relative[name] = float(value) / 100
            rows.append({"robot": cells[0], "path": cells[1], "evaluations": int(evaluations),
                         "reference_evaluations": int(reference), "path_gap": gap,
                         "path_bound": bound, "relative": relative,
                         "within": cells[-1] == "yes"})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two cheap rows (< 3 min)")
    parser.add_argument("--robots", default="", metavar="NAME,...",
                        help="only these (#i of the family, big, heavy, light pendulum, ...)")
    parser.add_argument("--paths", default="", metavar="PATH,...",
                        help="only these (direction, circle, figure-eight, waypoints, random)")
    parser.add_argument("--shard", default="0/1", metavar="K/N",
                        help="only the rows numbered K modulo N (to run N processes)")
    parser.add_argument("--caps", nargs="?", const=",".join(f"{c * 1e3:g}" for c in CAPS),
                        metavar="MS,...", help="instead: the rows again with the RK3 cap at "
                        "these [ms] (default 22, 16 and 11)")
    parser.add_argument("--check-reference", action="store_true",
                        help="instead: the reference against RK5 1e-10 at 2 ms")
    parser.add_argument("--summary-from", nargs="+", metavar="LOG",
                        help="only print the summary over the rows in these logs (shards)")
    add_wobble_damping_argument(parser)
    args = parser.parse_args(argv)
    with wobble_damping(args.wobble_damping):
        return run(args)


def run(args) -> int:
    """The rows ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    if args.summary_from:
        print_summary(rows_from_logs(args.summary_from))
        return 0
    robots = args.robots.split(",") if args.robots else None
    paths = args.paths.split(",") if args.paths else None
    if args.quick:
        robots, paths = robots or QUICK_ROBOTS, paths or QUICK_PATHS
    if args.check_reference:
        reference_rows(audit_robots(robots), paths)
        return 0
    if args.caps:
        cap_rows(audit_robots(robots), paths, [float(c) * 1e-3 for c in args.caps.split(",")])
        return 0
    audit(audit_robots(robots), paths, tuple(int(k) for k in args.shard.split("/")))
    return 0


#: ``--quick``: the cheap rows that ``tests/test_accuracy_audit.py`` checks too.
QUICK_ROBOTS = ("high friction",)
QUICK_PATHS = ("direction", "waypoints")

if __name__ == "__main__":
    sys.exit(main())
