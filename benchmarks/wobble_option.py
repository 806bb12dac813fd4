"""``--wobble-damping C`` for the benchmark scripts: run them with the opt-in wobble damping.

``TaskSpaceConfig.wobble_damping`` (``control/wobble_damping.py``; 0 = off = the default) set
to ``C`` [-] in every controller a script's runs use, whichever way the script makes it:
``ControllerConfig.for_robot`` (the gains from the robot, ``rolling_modes``' and
``simulate``'s when a robot is given without gains) and every ``simulate`` call's resolved
controller (``simulation.controller_with_mode``, which only ``simulate`` calls in that
module: so also ``ControllerConfig()`` and ``for_latency`` gains). C = 0 patches nothing (the
scripts' runs bit-identical to main). Not covered: linearisations that take a controller
directly (``keyhole.py``'s damping table uses ``ControllerConfig()`` as it is).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses

from spherobot_drake import simulation
from spherobot_drake.scenarios import ControllerConfig


def add_wobble_damping_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--wobble-damping C`` (default 0: off, the library's default)."""
    parser.add_argument("--wobble-damping", type=float, default=0.0, metavar="C",
                        help="TaskSpaceConfig.wobble_damping of every run (0 = off, the "
                        "default; 1 = the wobble engineer's c)")


def with_wobble_damping(config: ControllerConfig, gain: float) -> ControllerConfig:
    """A copy of ``config`` with ``task_space.wobble_damping = gain`` [-]."""
    return dataclasses.replace(config, task_space=dataclasses.replace(
        config.task_space, wobble_damping=gain))


@contextlib.contextmanager
def wobble_damping(gain: float):
    """Inside the block, every ``for_robot`` config and every ``simulate`` run's controller has
    ``task_space.wobble_damping = gain`` [-]; ``gain == 0`` changes nothing."""
    if gain == 0.0:
        yield
        return
    original_for_robot = ControllerConfig.__dict__["for_robot"]
    original_with_mode = simulation.controller_with_mode

    def for_robot(cls, params, **options):
        return with_wobble_damping(original_for_robot.__func__(cls, params, **options), gain)

    def controller_with_mode(controller, default_mode):
        controller = controller if controller is not None else ControllerConfig()
        return original_with_mode(with_wobble_damping(controller, gain), default_mode)

    ControllerConfig.for_robot = classmethod(for_robot)
    simulation.controller_with_mode = controller_with_mode
    try:
        yield
    finally:
        ControllerConfig.for_robot = original_for_robot
        simulation.controller_with_mode = original_with_mode
