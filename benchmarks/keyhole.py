"""Through the keyhole (issue 12): the numbers of the README's keyhole section.

Run: PYTHONPATH=$PWD python benchmarks/keyhole.py [--quick]

Prints four tables, each row from a simulation or a Drake linearisation:

1. the ``gimbal_lock`` scenario for 60 s (0.15 m/s along the shell's x axis, a keyhole pass
   every 4.2 s) with the robust mapper and the paper's, against the targets
   (``metrics.keyhole_metrics``);
2. near misses: the same command with a small sideways part ``v_y`` (the pendulum axis then
   passes beside the spar axis), 20 s each, at 0.15 and 0.3 m/s;
3. robots and paths: the paper robot, a small one (r = 0.1 m, 1.05 kg) and a heavy one
   (r = 0.3 m, 8 kg), motor limits scaled like the paper robot's (5 N·m = 2.12 m_P g d), on a
   0.5 m circle (0.1 Hz), a 1.5 m waypoint square and the gimbal-lock command, 60 s each;
4. damping of every closed-loop mode faster than 5 rad/s (``analysis.report.damping_rows``).

``--compare`` prints instead why the defaults: the fast modes' damping for other pointing gains
and the 0.15 m/s near misses with the first version's wider damping band.
``--quick`` shortens the runs (a smoke test; the README's numbers come from the full run).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys

import numpy as np

from spherobot_drake.analysis.linearization import linearize_closed_loop
from spherobot_drake.analysis.report import damping_rows, fast_mode_damping
from spherobot_drake.control.actuator_loop import TorqueLimits
from spherobot_drake.metrics import keyhole_metrics, keyhole_passes, tumbled
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import CircleSpec, ControllerConfig, Scenario, named_scenario
from spherobot_drake.simulation import simulate

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: E402, I001

ROBOTS = {
    "paper": RobotParams(),
    "small": RobotParams(radius=0.1, shell_mass=0.4, shell_inertia=(0.0027,) * 3,
                         spar_mass=0.15, spar_inertia=(0.0002, 0.0004, 0.0004),
                         pendulum_mass=0.5, pendulum_offset=0.06,
                         pendulum_inertia=(0.0001,) * 3, spar_torque_limit=0.62,
                         pendulum_torque_limit=0.62),
    "heavy": RobotParams(radius=0.3, shell_mass=3.0, shell_inertia=(0.18,) * 3, spar_mass=1.0,
                         spar_inertia=(0.01, 0.02, 0.02), pendulum_mass=4.0,
                         pendulum_offset=0.18, pendulum_inertia=(0.005,) * 3,
                         spar_torque_limit=15.0, pendulum_torque_limit=15.0),
}

#: The near misses' sideways command at 0.15 m/s [m/s] (scaled with the speed).
SIDEWAYS = (0.003, 0.007, 0.01, 0.015, 0.02, 0.03)


def controller_for(params: RobotParams, mode: str) -> ControllerConfig:
    """Default gains, the mapper ``mode`` and the robot's motor limits."""
    controller = ControllerConfig()
    controller.pfl = dataclasses.replace(controller.pfl,
                                         torque_limits=TorqueLimits(*params.torque_limits))
    controller.angle_mapper = dataclasses.replace(controller.angle_mapper, mode=mode)
    return controller


def paths(duration: float) -> dict[str, Scenario]:
    return {
        "0.5 m circle": Scenario(name="circle", reference="circle", duration=duration,
                                 circle=CircleSpec(radius=0.5, frequency=0.1,
                                                   centre=[-0.5, 0.0])),
        "1.5 m square": Scenario(name="square", reference="waypoints", duration=duration,
                                 waypoints=[[1.5, 0.0], [1.5, 1.5], [0.0, 1.5],
                                            [0.0, 0.0]] * 3),
        "gimbal-lock command": dataclasses.replace(named_scenario("gimbal_lock"),
                                                   duration=duration),
    }


def table_header(title: str, *columns: str) -> None:
    """Print a table's title line, its column names and the markdown rule."""
    print(title)
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))


def near_miss(speed: float, v_y: float, duration: float,
              controller: ControllerConfig | None = None):
    """The gimbal-lock command ``(speed, v_y)`` [m/s] for ``duration`` [s]: its
    ``keyhole_metrics`` and the largest pointing error after 3 s [rad]."""
    scenario = dataclasses.replace(named_scenario("gimbal_lock"), velocity=[speed, v_y],
                                   duration=duration)
    result = simulate(scenario, controller=controller)
    return (keyhole_metrics(result, (speed, v_y)),
            float(np.max(result.pointing_error[result.t > 3.0])))


def met(metrics) -> str:
    return "yes" if metrics.passed else "no"


def gimbal_lock_table(duration: float) -> None:
    table_header(f"## gimbal_lock scenario, {duration:g} s (targets: speed within 1 cm/s from "
                 "5 s outside +-1 s of each pass, cross-track <= 2 cm, peak torque <= 2x "
                 "limit, time at a limit <= 1 %)", "mapper", "passes",
                 "max speed error [mm/s]", "max cross-track [mm]", "peak torque / limit",
                 "time at a limit [%]", "tumbled", "met")
    for mode in ("robust", "paper"):
        result = simulate("gimbal_lock", duration=duration,
                          controller=controller_for(RobotParams(), mode))
        m = keyhole_metrics(result, (0.15, 0.0))
        print(f"| {mode} | {m.passes.count} | {1e3 * m.speed_max_error:.2f} | "
              f"{1e3 * m.cross_track_max_error:.2f} | {m.peak_torque_ratio:.3f} | "
              f"{100 * m.time_at_torque_limit:.2f} | {m.tumbled} | {met(m)} |", flush=True)
    print()


def near_miss_table(duration: float) -> None:
    table_header(f"## near misses: command (v, v_y), {duration:g} s, robust mapper",
                 "v [m/s]", "v_y [m/s]", "passes (< 0.05 rad)", "closest approach [rad]",
                 "max speed error [mm/s]", "max cross-track [mm]", "max pointing error [rad]",
                 "peak torque / limit", "met")
    for speed in (0.15, 0.3):
        for sideways in SIDEWAYS:
            v_y = sideways * speed / 0.15
            m, pointing = near_miss(speed, v_y, duration)
            closest = f"{min(m.passes.closest):.3f}" if m.passes.count else "-"
            print(f"| {speed:g} | {v_y:.3f} | {m.passes.count} | {closest} | "
                  f"{1e3 * m.speed_max_error:.2f} | {1e3 * m.cross_track_max_error:.2f} | "
                  f"{pointing:.3f} | {m.peak_torque_ratio:.3f} | {met(m)} |", flush=True)
    print()


def family_table(duration: float) -> None:
    table_header(f"## robots and paths, {duration:g} s (position error from t = 10 s; speed: "
                 "the largest, a tumble shows as metres per second)", "mapper", "robot",
                 "torque limit [N*m]", "path", "passes", "max error [cm]", "max speed [m/s]",
                 "peak torque / limit", "tumbled")
    for mode in ("robust", "paper"):
        for name, params in ROBOTS.items():
            controller = controller_for(params, mode)
            limit = controller.pfl.torque_limits.spar
            for label, scenario in paths(duration).items():
                result = simulate(scenario, params=params, controller=controller)
                late = result.t >= 10.0
                if scenario.reference == "circle":
                    error = np.linalg.norm(result.position - result.p_ref, axis=1)[late]
                    error_text = f"{100 * np.max(error):.2f}"
                else:
                    error_text = "-"
                speed = np.linalg.norm(result.velocity, axis=1)
                peak = float(np.max(result.peak_torque_demanded)) / limit
                print(f"| {mode} | {name} | {limit:g} | {label} | "
                      f"{keyhole_passes(result).count} | {error_text} | {np.max(speed):.2f} | "
                      f"{peak:.2f} | {tumbled(result)} |", flush=True)
    print()


def damping_table() -> None:
    table_header("## damping of every closed-loop mode faster than 5 rad/s (target zeta >= 0.6)",
                 "mapper", "operating point", "fast modes", "min zeta", "max \\|s\\| [rad/s]")
    for mode, label, count, zeta, largest in damping_rows(RobotParams(), ControllerConfig()):
        print(f"| {mode} | {label} | {count} | {zeta:.3f} | {largest:.1f} |")
    print()


def compare_table() -> None:
    """Why the defaults: other pointing gains (damping of the fast modes at rest) and the
    first version's wider damping band on the 0.15 m/s near misses."""
    table_header("## other pointing gains: fast modes at rest (target zeta >= 0.6)",
                 "K_e [1/s]", "K_v [1/s]", "min zeta", "max \\|s\\| [rad/s]")
    for error_gain, rate_gain in ((15.0, 200.0), (12.0, 80.0), (20.0, 120.0), (25.0, 150.0),
                                  (40.0, 200.0)):
        controller = ControllerConfig()
        controller.angle_mapper = dataclasses.replace(
            controller.angle_mapper, error_gain=error_gain, rate_gain=rate_gain)
        controller.task_space = dataclasses.replace(controller.task_space, mode="velocity")
        _, zeta, largest = fast_mode_damping(linearize_closed_loop(RobotParams(), controller))
        print(f"| {error_gain:g} | {rate_gain:g} | {zeta:.3f} | {largest:.1f} |")
    print()
    table_header("## near misses at 0.15 m/s with the first version's damping band (sigma0 = "
                 "0.25, lambda0 = 0.1, rate limit 12 rad/s), 20 s", "v_y [m/s]", "passes",
                 "max speed error [mm/s]", "max pointing error [rad]", "met")
    controller = ControllerConfig()
    controller.angle_mapper = dataclasses.replace(
        controller.angle_mapper, damping_threshold=0.25, damping=0.1, rate_limit=12.0)
    for v_y in SIDEWAYS:
        m, pointing = near_miss(0.15, v_y, 20.0, controller)
        print(f"| {v_y:.3f} | {m.passes.count} | {1e3 * m.speed_max_error:.2f} | "
              f"{pointing:.3f} | {met(m)} |", flush=True)
    print()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    parser.add_argument("--compare", action="store_true",
                        help="only the comparison with other pointing gains and damping")
    add_wobble_damping_argument(parser)
    args = parser.parse_args(argv)
    with wobble_damping(args.wobble_damping):
        return run(args)


def run(args) -> int:
    """The tables ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    if args.compare:
        compare_table()
        return 0
    damping_table()
    gimbal_lock_table(8.0 if args.quick else 60.0)
    near_miss_table(5.0 if args.quick else 20.0)
    family_table(4.0 if args.quick else 60.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
