"""Families of robots a Monte Carlo study can draw from, by name (``monte_carlo.family``).

A family draws a few descriptive numbers (recorded as the run's inputs, ``family.*``) and
turns them into a complete, physically consistent robot (the config keys it sets).

``random_robots`` is the seeded family of the "Any robot" issue (13): shell radius
0.05–0.5 m, pendulum 20–70 % of the total mass, pendulum offset 0.3–0.8 of the radius,
realisable inertias, torque limits twice the holding torque at a 0.5 rad tilt.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Family", "FAMILIES", "random_robot"]

#: Paper robot's total mass [kg] at its radius [m]: the family's mass scales with r².
_PAPER_TOTAL_MASS, _PAPER_RADIUS = 4.0, 0.2


@dataclasses.dataclass(frozen=True)
class Family:
    """``keys``: the recorded inputs; ``draw(rng, base)`` -> (recorded inputs, config keys
    to set)."""

    keys: tuple[str, ...]
    draw: Callable[[np.random.Generator, Any], tuple[dict[str, float], dict[str, Any]]]


def random_robot(rng: np.random.Generator, base: Any = None,
                 ) -> tuple[dict[str, float], dict[str, Any]]:
    """One robot of the issue-13 family (SI units).

    Drawn: radius r ~ U(0.05, 0.5) m; total mass ``4 kg (r / 0.2 m)² · U(0.5, 1.5)``;
    pendulum fraction ~ U(0.2, 0.7); offset ratio d / r ~ U(0.3, 0.8). The rest of the mass is
    shell (75 %) and spar (25 %). Inertias scale the paper robot's with ``m r²`` (thin shell
    ``2/3 m r²``; spar ``m r² (0.1, 0.2, 0.2)``; pendulum ``0.0125 m r²`` about each axis),
    so each is realisable. Torque limits: twice the holding torque ``m_P g d sin 0.5`` of the
    maximum tilt (0.5 rad), on both joints.
    """
    radius = float(rng.uniform(0.05, 0.5))
    total = _PAPER_TOTAL_MASS * (radius / _PAPER_RADIUS) ** 2 * float(rng.uniform(0.5, 1.5))
    fraction = float(rng.uniform(0.2, 0.7))
    ratio = float(rng.uniform(0.3, 0.8))
    pendulum_mass = fraction * total
    shell_mass, spar_mass = 0.75 * (total - pendulum_mass), 0.25 * (total - pendulum_mass)
    offset = ratio * radius
    gravity = 9.81 if base is None else float(base.robot.gravity)
    holding = pendulum_mass * gravity * offset * math.sin(0.5)
    r2 = radius ** 2
    recorded = {"family.radius": radius, "family.total_mass": total,
                "family.pendulum_fraction": fraction, "family.offset_ratio": ratio,
                "family.torque_limit": 2.0 * holding}
    settings = {
        "robot.radius": radius, "robot.shell_mass": shell_mass, "robot.spar_mass": spar_mass,
        "robot.pendulum_mass": pendulum_mass, "robot.pendulum_offset": offset,
        "robot.shell_inertia": [2.0 / 3.0 * shell_mass * r2] * 3,
        "robot.spar_inertia": [spar_mass * r2 * k for k in (0.1, 0.2, 0.2)],
        "robot.pendulum_inertia": [0.0125 * pendulum_mass * r2] * 3,
        "robot.spar_torque_limit": 2.0 * holding,
        "robot.pendulum_torque_limit": 2.0 * holding,
    }
    return recorded, settings


FAMILIES: dict[str, Family] = {
    "random_robots": Family(("family.radius", "family.total_mass", "family.pendulum_fraction",
                             "family.offset_ratio", "family.torque_limit"), random_robot),
}
