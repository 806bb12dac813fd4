"""Families of robots a Monte Carlo study can draw from, by name (``monte_carlo.family``), and
the one generator of issue 13's random robot family (:func:`random_robot_params`), which
``benchmarks/robot_family.py`` uses too.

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

from ..params import RobotParams

__all__ = ["Family", "FAMILIES", "random_robot", "random_robot_params", "DENSITY_SCALE"]

#: Total mass per radius cubed [kg/m³] of the family, before the U(0.5, 2) factor: 400, so
#: 200–800 r³ (the presets: paper 500, RoboBall-II 1330, RT-G 1730, desk toy 1820 r³).
DENSITY_SCALE = 400.0


@dataclasses.dataclass(frozen=True)
class Family:
    """``keys``: the recorded inputs; ``draw(rng, base)`` -> (recorded inputs, config keys
    to set)."""

    keys: tuple[str, ...]
    draw: Callable[[np.random.Generator, Any], tuple[dict[str, float], dict[str, Any]]]


def random_robot_params(rng: np.random.Generator, gravity: float = 9.81) -> RobotParams:
    """One robot of the issue-13 family (SI units); four draws from ``rng``, in this order.

    Drawn: radius r ~ U(0.05, 0.5) m; total mass ``400 kg/m³ · r³ · U(0.5, 2)`` (similar
    robots of one material: mass grows with the volume); pendulum share ~ U(0.2, 0.7) of the
    total; offset d = U(0.3, 0.8) r. The rest of the mass is shell (75 %) and spar (25 %).
    Inertias from shapes, so each is realisable: thin spherical shell ``2/3 m_S r²``; spar a
    rod of length 2r and radius 0.05 r along the shell's x axis (``m_D (0.05 r)² / 2`` about
    it, ``m_D (2r)² / 12`` across); pendulum a cube of side ``0.8 min(r − d, d)`` (it fits
    between the axis and the shell), ``m_P side² / 6`` about each axis. Torque limits: twice
    the holding torque ``m_P g d sin 0.5`` at the maximum tilt (0.5 rad), on both joints;
    viscous joint friction 0.2 % of the limit per rad/s.
    """
    r = float(rng.uniform(0.05, 0.5))
    total = DENSITY_SCALE * r ** 3 * float(rng.uniform(0.5, 2.0))
    share = float(rng.uniform(0.2, 0.7))
    m_p = share * total
    m_s, m_d = 0.75 * (total - m_p), 0.25 * (total - m_p)
    d = float(rng.uniform(0.3, 0.8)) * r
    side = 0.8 * min(r - d, d)
    shell = 2.0 / 3.0 * m_s * r * r
    rod = m_d * (2 * r) ** 2 / 12.0
    cube = m_p * side ** 2 / 6.0
    limit = 2.0 * m_p * gravity * d * math.sin(0.5)
    return RobotParams(radius=r, shell_mass=m_s, shell_inertia=(shell, shell, shell),
                       spar_mass=m_d, spar_inertia=(0.5 * m_d * (0.05 * r) ** 2, rod, rod),
                       pendulum_mass=m_p, pendulum_offset=d, pendulum_inertia=(cube,) * 3,
                       spar_viscous=0.002 * limit, pendulum_viscous=0.002 * limit,
                       spar_torque_limit=limit, pendulum_torque_limit=limit, gravity=gravity)


#: The RobotParams fields the study family sets (the rest keep the base's values).
_FAMILY_FIELDS = ("radius", "shell_mass", "spar_mass", "pendulum_mass", "pendulum_offset",
                  "shell_inertia", "spar_inertia", "pendulum_inertia", "spar_viscous",
                  "pendulum_viscous", "spar_torque_limit", "pendulum_torque_limit")


def random_robot(rng: np.random.Generator, base: Any = None,
                 ) -> tuple[dict[str, float], dict[str, Any]]:
    """The study family ``random_robots``: :func:`random_robot_params` (with the base
    config's gravity) as recorded inputs and ``robot.*`` config keys."""
    gravity = 9.81 if base is None else float(base.robot.gravity)
    params = random_robot_params(rng, gravity)
    recorded = {"family.radius": params.radius, "family.total_mass": params.total_mass,
                "family.pendulum_fraction": params.pendulum_mass / params.total_mass,
                "family.offset_ratio": params.pendulum_offset / params.radius,
                "family.torque_limit": params.spar_torque_limit}
    settings = {}
    for name in _FAMILY_FIELDS:
        value = getattr(params, name)
        settings[f"robot.{name}"] = list(value) if isinstance(value, tuple) else value
    return recorded, settings


FAMILIES: dict[str, Family] = {
    "random_robots": Family(("family.radius", "family.total_mass", "family.pendulum_fraction",
                             "family.offset_ratio", "family.torque_limit"), random_robot),
}
