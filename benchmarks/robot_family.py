"""Issue 13's targets: every preset on five paths, and a seeded random family of robots.

Run: ``PYTHONPATH=$PWD python benchmarks/robot_family.py [--family N] [--quick]``. Prints a row
per case. Chunks of the family: ``--no-presets --family 25`` then ``--no-presets --first 25``
(the same robots), and ``--summary-from LOG LOG`` for the summary over both. Every path is
sized inside the robot's envelope by the feasibility check (``feasibility.robot_envelope``),
the gains are the robot's (``ControllerConfig.for_robot``,
what ``simulate`` uses when a robot is given without gains).

Targets (issue 13): no tumble (status not "tracking lost", the pendulum never above the
horizontal); position RMS <= 2 cm, or 1 % of the path's size (its bounding-box diagonal) where
that is larger, after the first 10 s; time at a torque limit <= 1 % after the first 5 s. The
direction step has no position reference: its row gives the RMS velocity error after 10 s
against 1 % of the command (the project's choice). Waypoint runs give the distance to the
last waypoint at the end against the same position bound.

The family (``studies.families.random_robot_params``, the generator the ``random_robots``
study draws from too): radius 0.05–0.5 m, pendulum 20–70 % of the total mass, offset 0.3–0.8
of the radius, thin-shell / rod / cube inertias (realisable), motors at twice the holding
torque at 0.5 rad; per robot a circle sized feasible (demand with margin = half the
envelope) and one sized infeasible (bare peak = twice the envelope). Agreement: verdict
feasible or marginal and status ok, or verdict infeasible and status tracking lost.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spherobot_drake.feasibility import check_scenario, robot_envelope
from spherobot_drake.outcome import pendulum_elevation
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES, load_preset
from spherobot_drake.scenarios import CircleSpec, ControllerConfig, Scenario
from spherobot_drake.simulation import simulate
from spherobot_drake.studies.families import random_robot_params

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: E402, I001

#: Share of the envelope a preset's path is sized to use (with the tracking margin).
ENVELOPE_SHARE = 0.5
#: Speed caps of the sizing (not part of the check): rolling rate v / r [rad/s] (the mechanism
#: turns at v / r and passes the keyhole every quarter turn), and the lag [m] a start from rest
#: behind a moving reference builds up, v² / (2 a_max).
MAX_ROLLING_RATE = 2.0
MAX_START_LAG = 0.1


def speed_cap(params: RobotParams, a_min: float) -> float:
    """Largest reference speed [m/s] the sizing allows (the two caps above)."""
    return min(MAX_ROLLING_RATE * params.radius, math.sqrt(2.0 * a_min * MAX_START_LAG))


def _size(params: RobotParams) -> float:
    """Path size scale [m]: ten radii."""
    return 10.0 * params.radius


def figure_eight(size: float, omega: float, duration: float) -> PiecewisePolynomial:
    """``p = (A sin ωt, (A/2) sin 2ωt)`` from the origin, a cubic spline sampled every 0.05 s."""
    times = np.arange(0.0, duration + 0.05, 0.05)
    points = np.vstack([size * np.sin(omega * times), 0.5 * size * np.sin(2 * omega * times)])
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, points, False)


def scenarios_for(params: RobotParams, controller: ControllerConfig, quick: bool):
    """(name, Scenario, trajectory or None) sized inside ``params``' envelope."""
    envelope = robot_envelope(params, controller.task_space.max_tilt)
    budget = ENVELOPE_SHARE * envelope.weakest_acceleration / 1.5  # bare peak allowed
    wn, zeta = controller.task_space.natural_frequency, controller.task_space.damping_ratio
    size = _size(params)
    cap = speed_cap(params, envelope.weakest_acceleration)
    cases = []
    speed = min(0.3, budget * math.e / wn, cap)
    cases.append(("direction", Scenario(name="direction", reference="velocity",
                                        velocity=[speed / math.sqrt(2)] * 2, duration=20.0),
                  None))
    radius = size / 2
    omega = min(math.sqrt(budget / radius), cap / radius)
    cases.append(("circle", Scenario(name="circle", reference="circle", circle=CircleSpec(
        radius=radius, frequency=omega / (2 * math.pi), centre=[-radius, 0.0]),
        duration=30.0 if quick else 60.0), None))
    # Figure-eight: peak |p̈| = A ω² sqrt(1 + 4) at most; size A = size / 2.
    amplitude = size / 2
    omega8 = min(math.sqrt(budget / (amplitude * math.sqrt(5.0))),
                 cap / (amplitude * math.sqrt(2.0)))
    duration8 = 30.0 if quick else 60.0
    cases.append(("figure-eight", Scenario(name="figure-eight", reference="trajectory",
                                           duration=duration8),
                  figure_eight(amplitude, omega8, duration8)))
    v_max = min(0.3, budget / (2 * zeta * wn) * 2.0, cap)  # start Kd v_max counted as margin
    square = [[size / 2, 0.0], [size / 2, size / 2], [0.0, size / 2], [0.0, 0.0]]
    legs = 4 * (size / 2) / v_max
    cases.append(("waypoints", Scenario(name="waypoints", reference="waypoints",
                                        waypoints=square, duration=10.0 + 1.6 * legs), v_max))
    try:
        from spherobot_drake.drives import random_drive_trajectory
    except ImportError:
        random_drive_trajectory = None
    if random_drive_trajectory is not None and not quick:
        drive_speed = min(0.3, math.sqrt(budget * size / 2), cap)
        trajectory = random_drive_trajectory(7, 300.0, interval=10.0, max_speed=drive_speed)
        cases.append(("random 5 min", Scenario(name="random", reference="trajectory",
                                               duration=300.0), trajectory))
    return cases


def case_inputs(controller: ControllerConfig, scenario: Scenario, extra):
    """``(controller, trajectory)`` a case of :func:`scenarios_for` runs with: a waypoint
    case's ``extra`` is stage 1's speed bound [m/s], a trajectory case's its trajectory."""
    import dataclasses
    if scenario.reference == "waypoints":
        controller = dataclasses.replace(controller, task_space=dataclasses.replace(
            controller.task_space, max_speed=extra))
    return controller, (extra if scenario.reference == "trajectory" else None)


def measure(result, params: RobotParams, controller: ControllerConfig, kind: str,
            extra=None) -> dict:
    """The target metrics of one run."""
    from spherobot_drake.closed_loop import stage2_torque_limits
    t = result.t
    limits = stage2_torque_limits(params, controller)
    after5 = t >= 5.0
    at_limit = np.any(np.abs(result.torque[after5]) >= limits * (1 - 1e-6), axis=1)
    torque_share = float(at_limit.mean()) if at_limit.size else math.nan
    tumbled = bool(np.any(pendulum_elevation(result.state) > 0.0))
    extent = np.ptp(result.p_ref, axis=0)
    bound = max(0.02, 0.01 * float(np.hypot(*extent)))
    after10 = t >= 10.0
    if kind == "direction":
        command = result.v_ref[-1]
        error = np.linalg.norm(result.velocity[after10] - command, axis=1)
        tracking, target = float(np.sqrt(np.mean(error ** 2))), 0.01 * float(np.hypot(*command))
        label = "v RMS [m/s]"
    elif kind == "waypoints":
        error = float(np.linalg.norm(result.position[-1] - result.p_ref[-1]))
        tracking, target, label = error, bound, "final dist [m]"
    else:
        error = np.linalg.norm(result.position[after10] - result.p_ref[after10], axis=1)
        tracking = float(np.sqrt(np.mean(error ** 2))) if error.size else math.nan
        target, label = bound, "RMS [m]"
    met = (not tumbled and result.status == "ok" and tracking <= target
           and torque_share <= 0.01)
    return {"tracking": tracking, "target": target, "label": label,
            "torque_share": torque_share, "tumbled": tumbled, "met": met}


def gain_rows() -> None:
    """The derived gains of every preset (``ControllerConfig.for_robot``) and rule step 4's
    figures (``control/robot_gains.py``)."""
    from spherobot_drake.control.robot_gains import stage1_loop_margin
    print("| robot | wn2 [rad/s] | wn1 [rad/s] | K_e [1/s] | max tilt [rad] | zero z [rad/s] "
          "| loop plateau | gain margin |")
    print("|---|---|---|---|---|---|---|---|")
    for name in PRESET_NAMES:
        params = load_preset(name).params
        config = ControllerConfig.for_robot(params)
        margin = stage1_loop_margin(params, config)
        print(f"| {name} | {config.pfl.natural_frequency:.3g} | "
              f"{config.task_space.natural_frequency:.3g} | {config.angle_mapper.error_gain:.3g} "
              f"| {config.task_space.max_tilt:.3g} | {margin.zero:.3g} | {margin.plateau:.2f} | "
              f"{margin.gain_margin:.2f} |")
    print()


def preset_rows(quick: bool, only: str = "") -> list[dict]:
    """A row per preset × path; ``only``: ``ROBOT`` or ``ROBOT:PATH`` to run a subset."""
    rows = []
    robot_only, _, path_only = only.partition(":")
    print("| robot | path | verdict | status | metric | measured | target | at torque limit "
          "(t>5 s) | met | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in PRESET_NAMES:
        if robot_only and name != robot_only:
            continue
        params = load_preset(name).params
        controller = ControllerConfig.for_robot(params)
        for case in scenarios_for(params, controller, quick):
            kind, scenario, extra = case
            if path_only and kind != path_only:
                continue
            config, trajectory = case_inputs(controller, scenario, extra)
            started = time.perf_counter()
            result = simulate(scenario, params=params, controller=config,
                              trajectory=trajectory)
            wall = time.perf_counter() - started
            m = measure(result, params, config, kind)
            row = {"robot": name, "path": kind, "verdict": result.verdict.verdict,
                   "status": result.status, **m, "wall": wall}
            rows.append(row)
            print(f"| {name} | {kind} | {row['verdict']} | {row['status']} | {m['label']} | "
                  f"{m['tracking']:.3g} | {m['target']:.3g} | {100 * m['torque_share']:.2f} % "
                  f"| {'yes' if m['met'] else 'NO'} | {wall:.1f} |", flush=True)
            if result.status != "ok":
                print(f"|   | reason: {result.outcome.reason} | | | | | | | | |")
    return rows


def family_robots(count: int, seed: int = 13, first: int = 0,
                  only: frozenset[int] | None = None):
    """``(index, params)`` of robots ``first .. count − 1`` of the seeded family (or only
    those in ``only``). Every robot is drawn from 0 on, so a chunk or a subset gives the same
    robots as the whole family."""
    rng = np.random.default_rng(seed)
    for index in range(count):
        params = random_robot_params(rng)
        if index >= first and (only is None or index in only):
            yield index, params


def family_rows(count: int, seed: int = 13, duration: float = 30.0,
                first: int = 0, only: frozenset[int] | None = None) -> list[dict]:
    """Rows of robots ``first .. count − 1`` of the seeded family (or only those in ``only``;
    the generator draws every robot from 0 on, so a chunk gives the same robots as the whole
    run)."""
    rows = []
    print("\n| # | radius [m] | pendulum share | offset/r | limit [N*m] | circle | verdict | "
          "status | RMS after 10 s [m] | target | at limit | agree | targets |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for index, params in family_robots(count, seed, first, only):
        controller = ControllerConfig.for_robot(params)
        envelope = robot_envelope(params, controller.task_space.max_tilt)
        a_min = envelope.weakest_acceleration
        radius = _size(params) / 2
        cap = speed_cap(params, a_min)
        for label, peak in (("inside", ENVELOPE_SHARE * a_min / 1.5), ("outside", 2.0 * a_min)):
            omega = math.sqrt(peak / radius)
            if label == "inside":
                omega = min(omega, cap / radius)
            scenario = Scenario(name=label, reference="circle", circle=CircleSpec(
                radius=radius, frequency=omega / (2 * math.pi), centre=[-radius, 0.0]),
                duration=duration)
            verdict = check_scenario(params, scenario, controller).verdict
            result = simulate(scenario, params=params, controller=controller)
            m = measure(result, params, controller, "circle")
            predicted_ok = verdict in ("feasible", "marginal")
            agree = predicted_ok == (result.status == "ok")
            rows.append({"verdict": verdict, "status": result.status, "agree": agree,
                         "met": m["met"], "feasible": verdict == "feasible"})
            share = params.pendulum_mass / params.total_mass
            print(f"| {index} | {params.radius:.3f} | {share:.2f}"
                  f" | {params.pendulum_offset / params.radius:.2f} | "
                  f"{params.spar_torque_limit:.3g} | {label} | {verdict} | {result.status} | "
                  f"{m['tracking']:.3g} | {m['target']:.3g} | {100 * m['torque_share']:.2f} % | "
                  f"{'yes' if agree else 'NO'} | {'yes' if m['met'] else 'no'} |", flush=True)
    print_summary(rows)
    return rows


def family_direction_rows(count: int, seed: int = 13, only: frozenset[int] | None = None,
                          untransported: bool = False) -> list[dict]:
    """The direction step (20 s, sized as for the presets by :func:`scenarios_for`) of robots
    ``0 .. count − 1`` of the seeded family (or only those in ``only``). ``untransported``:
    the gains without rule step 0 (``for_robot`` with the defaults as ``base``: ωn₁ <= 2 rad/s,
    K_e <= 15 1/s whatever the robot's time scale), for comparison."""
    rows = []
    print("\n| # | radius [m] | wn1 [rad/s] | K_e [1/s] | speed [m/s] | status | v RMS [m/s] | "
          "target | at limit | met |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for index, params in family_robots(count, seed, only=only):
        base = ControllerConfig() if untransported else None
        controller = ControllerConfig.for_robot(params, base=base)
        kind, scenario, _ = scenarios_for(params, controller, quick=True)[0]
        result = simulate(scenario, params=params, controller=controller)
        m = measure(result, params, controller, kind)
        rows.append(m)
        print(f"| {index} | {params.radius:.3f} | {controller.task_space.natural_frequency:.3g} | "
              f"{controller.angle_mapper.error_gain:.3g} | {np.hypot(*scenario.velocity):.3g} | "
              f"{result.status} | {m['tracking']:.3g} | {m['target']:.3g} | "
              f"{100 * m['torque_share']:.2f} % | {'yes' if m['met'] else 'NO'} |", flush=True)
    share = max((r["tracking"] / r["target"] for r in rows), default=math.nan)
    print(f"\nfamily direction steps: {sum(r['met'] for r in rows)} of {len(rows)} meet every "
          f"target; largest v RMS / target {share:.2f}")
    return rows


def family_margins(count: int, seed: int = 13) -> None:
    """No simulation: the stage-1 loop of every family robot against its inverse response
    (``robot_gains.stage1_loop_margin``) with the derived gains and with the gains before rule
    step 4 (ωn₁ = min(2, ωn₂/5), K_e = 15)."""
    import dataclasses

    from spherobot_drake.control.robot_gains import stage1_loop_margin
    print("\n| # | radius [m] | zero z [rad/s] | before: wn1, K_e | stable | gain margin | "
          "derived: wn1, K_e | stable | gain margin |")
    print("|---|---|---|---|---|---|---|---|---|")
    margins = []
    for index, params in family_robots(count, seed):
        new = ControllerConfig.for_robot(params)
        old = dataclasses.replace(
            new, task_space=dataclasses.replace(
                new.task_space, natural_frequency=min(2.0, new.pfl.natural_frequency / 5)),
            angle_mapper=dataclasses.replace(new.angle_mapper, error_gain=15.0))
        before, after = stage1_loop_margin(params, old), stage1_loop_margin(params, new)
        margins.append((before, after))
        print(f"| {index} | {params.radius:.3f} | {after.zero:.3g} | "
              f"{old.task_space.natural_frequency:.3g}, 15 | {'yes' if before.stable else 'NO'} "
              f"| {before.gain_margin:.2f} | {new.task_space.natural_frequency:.3g}, "
              f"{new.angle_mapper.error_gain:.3g} | {'yes' if after.stable else 'NO'} | "
              f"{after.gain_margin:.2f} |")
    old_gm = [b.gain_margin for b, _ in margins]
    new_gm = [a.gain_margin for _, a in margins]
    print(f"\nbefore: {sum(not b.stable for b, _ in margins)} of {count} unstable, gain margin "
          f"{min(old_gm):.2f}-{max(old_gm):.2f}; derived: "
          f"{sum(not a.stable for _, a in margins)} unstable, gain margin "
          f"{min(new_gm):.3f}-{max(new_gm):.2f}")


def print_summary(rows: list[dict]) -> None:
    """The family's summary line over ``rows`` (dicts with verdict, agree, met, feasible)."""
    pairs = len(rows)
    agreement = sum(r["agree"] for r in rows) / pairs if pairs else math.nan
    feasible = [r for r in rows if r["feasible"]]
    print(f"\nfamily: {pairs // 2} robots, {pairs} pairs; verdict agrees with the outcome in "
          f"{100 * agreement:.1f} % (target >= 95 %); feasible pairs meeting every target: "
          f"{sum(r['met'] for r in feasible)} of {len(feasible)}")


def summary_from_logs(paths: list[str]) -> None:
    """The summary over the family rows printed in the logs ``paths`` (chunks of one family,
    e.g. ``--first 0 --family 25`` and ``--first 25``), each robot counted once."""
    rows = {}
    for path in paths:
        for line in open(path, encoding="utf-8"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) == 13 and cells[0].isdigit():
                rows[(int(cells[0]), cells[5])] = {
                    "verdict": cells[6], "agree": cells[11] == "yes", "met": cells[12] == "yes",
                    "feasible": cells[6] == "feasible"}
    print_summary([rows[key] for key in sorted(rows)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", type=int, default=50, help="robots in the family")
    parser.add_argument("--quick", action="store_true", help="shorter runs, no random drive")
    parser.add_argument("--no-presets", action="store_true")
    parser.add_argument("--only", default="", metavar="ROBOT[:PATH]",
                        help="run only this preset (and path), e.g. rt_g:figure-eight")
    parser.add_argument("--first", type=int, default=0,
                        help="first robot of the family to run (chunks; the same robots)")
    parser.add_argument("--summary-from", nargs="+", metavar="LOG",
                        help="only print the family summary over the rows in these logs")
    parser.add_argument("--robots", default="", metavar="I,J,...",
                        help="run only these robots of the family (e.g. the earlier misses)")
    parser.add_argument("--margins", action="store_true",
                        help="only the family's stage-1 loop margins (no simulation)")
    parser.add_argument("--direction", action="store_true",
                        help="only the family's direction steps (with --robots: those)")
    parser.add_argument("--untransported", action="store_true",
                        help="with --direction: the gains without rule step 0, to compare")
    add_wobble_damping_argument(parser)
    args = parser.parse_args()
    with wobble_damping(args.wobble_damping):
        run(args)


def run(args) -> None:
    """The runs ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    if args.margins:
        family_margins(args.family)
        return
    if args.direction:
        only = frozenset(int(i) for i in args.robots.split(",")) if args.robots else None
        family_direction_rows(args.family, only=only, untransported=args.untransported)
        return
    if args.summary_from:
        summary_from_logs(args.summary_from)
        return
    gain_rows()
    if not args.no_presets:
        preset_rows(args.quick, args.only)
    only = frozenset(int(i) for i in args.robots.split(",")) if args.robots else None
    if args.family > args.first:
        family_rows(args.family, first=args.first, only=only)


if __name__ == "__main__":
    main()
