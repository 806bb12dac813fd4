"""The steepest slope climbed in simulation against the feasibility check's figure (issue 14).

Run from the repository root::

    python benchmarks/steepest_slope.py             # every robot, bisection to 0.2 deg
    python benchmarks/steepest_slope.py --quick     # paper robot and one preset
    python benchmarks/steepest_slope.py --family 5  # and 5 robots of the random family

For each robot (the presets, an asymmetric robot, a weak-motor robot whose slope is set by
its torque, and robots of the issue-13 random family, ``studies.families.random_robot_params``
with seed 13) the no-slip plant is given a velocity command of 0.1 m/s straight uphill from rest;
the steepest slope it climbs (moving uphill at half the command or more after 12 s) is found by
bisection and printed next to ``feasibility.steepest_slope`` (the check's figure, the same
function ``robot_envelope`` uses) with the same controller tilt limit and motors. The controller
is the one derived from the robot (``ControllerConfig.for_robot``) with the stated max tilt;
its stage 2 (PFL) has the slope in its model (``closed_loop.build_closed_loop`` gives it the
plant's terrain), so it holds the commanded tilt on the slope.
The last column is the old figure ``asin(m_P d sin β / (M r))`` (the tilt taken from the
vertical) for comparison.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from spherobot_drake.contact_plant import ContactPlantConfig
from spherobot_drake.control.tilt import peak_acceleration_tilt
from spherobot_drake.dynamics import RobotModel
from spherobot_drake.feasibility import robot_envelope, steepest_slope
from spherobot_drake.geometry import body_poses
from spherobot_drake.params import RobotParams
from spherobot_drake.plants import PlantConfig
from spherobot_drake.presets import load_preset
from spherobot_drake.scenarios import ControllerConfig, named_scenario
from spherobot_drake.simulation import simulate
from spherobot_drake.studies.families import random_robot_params
from spherobot_drake.terrain import Terrain

#: Downhill along the ground's −y: the climb starts rolling about the shell's x axis (the
#: spar axis), far from the keyhole.
DOWNHILL_MINUS_Y = -0.5 * math.pi

#: A robot unlike the presets (anisotropic inertias, heavy pendulum).
ASYMMETRIC = RobotParams(
    radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066), spar_mass=0.7,
    spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3, pendulum_offset=0.17,
    pendulum_inertia=(0.0011, 0.0029, 0.0034), spar_viscous=0.03, pendulum_viscous=0.05)

#: The paper robot with 1.3 N·m motors: they hold its 0.5 rad tilt on flat ground (1.13 N·m)
#: but not the 0.5 rad from the slope's normal that an 11° slope needs (1.5 N·m), so holding
#: the pendulum sets its slope.
WEAK_MOTORS = RobotParams(spar_torque_limit=1.3, pendulum_torque_limit=1.3)


def controller_for(params: RobotParams, max_tilt: float) -> ControllerConfig:
    """The robot's own gains (``ControllerConfig.for_robot``) with stage 1's tilt limit
    ``max_tilt`` [rad]."""
    controller = ControllerConfig.for_robot(params)
    controller.task_space = dataclasses.replace(controller.task_space, max_tilt=max_tilt)
    return controller


def climb_run(params: RobotParams, slope: float, *, max_tilt: float = 0.5,
              speed: float = 0.1, duration: float = 12.0, plant: str = "no_slip",
              controller: ControllerConfig | None = None):
    """A velocity command ``speed`` [m/s] straight uphill from rest on ``slope`` [rad] for
    ``duration`` [s] (``plant``: ``"no_slip"`` or ``"contact"``, time step 1 ms); the
    ``SimulationResult``."""
    terrain = Terrain(slope=slope, downhill_direction=DOWNHILL_MINUS_Y)
    scenario = dataclasses.replace(named_scenario("direction"), velocity=[0.0, speed],
                                   duration=duration)
    controller = controller or controller_for(params, max_tilt)
    return simulate(scenario, params=params, controller=controller,
                    plant=PlantConfig(kind=plant, terrain=terrain,
                                      contact=ContactPlantConfig(time_step=1e-3)))


def climbed(result, speed: float = 0.1, duration: float = 12.0) -> bool:
    """Whether the run reached its end ``duration`` [s] moving uphill at half the command
    ``speed`` or more (it may have rolled back first: that counts as "tracking lost", fine
    here)."""
    if result.status in ("diverged", "stopped") or result.t[-1] < duration - 1e-9:
        return False
    return bool(result.velocity[-1, 1] > 0.5 * speed)


def climbs(params: RobotParams, slope: float, *, speed: float = 0.1, duration: float = 12.0,
           **options) -> bool:
    """:func:`climbed` of :func:`climb_run`."""
    return climbed(climb_run(params, slope, speed=speed, duration=duration, **options), speed,
                   duration)


def held_tilt(params: RobotParams, result) -> float:
    """The pendulum's tilt from the ground's normal [rad] at the end of a run (the attitude
    the plant actually has, not the one commanded)."""
    down = body_poses(RobotModel(params), result.state[-1]).pendulum.rotation().matrix() @ [
        0.0, 0.0, -1.0]
    return math.acos(max(-1.0, min(1.0, -down[2])))


def steepest_climb(params: RobotParams, *, max_tilt: float = 0.5, low: float = 0.0,
                   high: float = math.radians(35.0), tolerance: float = math.radians(0.2),
                   **options) -> tuple[float, float]:
    """The steepest slope [rad] :func:`climbs` manages, by bisection to ``tolerance``, and
    the pendulum's tilt held there (:func:`held_tilt` at the end of that run) [rad]."""
    tilt = math.nan
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        result = climb_run(params, middle, max_tilt=max_tilt, **options)
        if climbed(result, options.get("speed", 0.1), options.get("duration", 12.0)):
            low, tilt = middle, held_tilt(params, result)
        else:
            high = middle
    return low, tilt


def check_figure(params: RobotParams, max_tilt: float) -> float:
    """The feasibility check's steepest slope [rad] for a controller tilt limit ``max_tilt``
    (``robot_envelope(...).max_slope``: ``steepest_slope`` with the tilt the controller can
    command, its limit or the 1-D relation's peak ``β*``, and the weaker motor)."""
    return robot_envelope(params, max_tilt).max_slope


def old_figure(params: RobotParams, max_tilt: float) -> float:
    """The figure the check used before: ``asin(m_P d sin β / (M r))``, β from the vertical."""
    beta = min(max_tilt, peak_acceleration_tilt(params))
    return math.asin(min(1.0, params.pendulum_mass * params.pendulum_offset * math.sin(beta)
                         / (params.total_mass * params.radius)))


def robots(quick: bool, family: int = 0,
           ) -> list[tuple[str, RobotParams, float, ControllerConfig | None]]:
    """``(name, params, controller max tilt, controller)`` rows of the benchmark (None: the
    robot's own gains, :func:`controller_for`); ``family``: how many robots of the random
    family (seed 13) to add."""
    rows = [("paper", RobotParams(), 0.5, None),
            ("desk_toy", load_preset("desk_toy").params, 0.5, None)]
    if not quick:
        rows += [("paper", RobotParams(), 1.0, None),
                 ("roboball2", load_preset("roboball2").params, 0.5, None),
                 ("rt_g", load_preset("rt_g").params, 0.5, None),
                 ("asymmetric", ASYMMETRIC, 0.5, None),
                 ("weak motors (1.3 N*m)", WEAK_MOTORS, 0.5, None)]
    rng = np.random.default_rng(13)
    for index in range(family):
        params = random_robot_params(rng)
        rows.append((f"family #{index} (r {params.radius:.2f} m, {params.total_mass:.1f} kg)",
                     params, 0.5, None))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two robots only")
    parser.add_argument("--family", type=int, default=0, metavar="N",
                        help="add N robots of the random family (seed 13)")
    args = parser.parse_args(argv)
    print("robot | max tilt [rad] | climbed [deg] | check [deg] | climbed/check - 1 | "
          "tilt held there [rad] | balance at the held tilt [deg] | climbed/balance - 1 | "
          "old figure [deg] | wall [s]")
    worst = {}
    for name, params, max_tilt, controller in robots(args.quick, args.family):
        start = time.perf_counter()
        slope, tilt = steepest_climb(params, max_tilt=max_tilt, controller=controller)
        figure, old = check_figure(params, max_tilt), old_figure(params, max_tilt)
        balance = steepest_slope(params, tilt)
        worst[name] = abs(slope / figure - 1)
        print(f"{name} | {max_tilt:g} | {math.degrees(slope):.2f} | "
              f"{math.degrees(figure):.2f} | {100 * (slope / figure - 1):+.1f} % | "
              f"{tilt:.3f} | {math.degrees(balance):.2f} | {100 * (slope / balance - 1):+.1f} % | "
              f"{math.degrees(old):.2f} | {time.perf_counter() - start:.0f}", flush=True)
    name = max(worst, key=worst.get)
    print(f"largest disagreement with the check: {100 * worst[name]:.1f} % ({name}; target "
          "<= 10 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
