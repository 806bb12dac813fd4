"""The ground the robot rolls on: a plane with a slope and a friction coefficient (pure numpy).

Frames: the world W has z up and gravity ``−g e_z``. The ground frame G has its x–y plane in
the ground and z along the ground's normal; it is the frame the robot's state, the references
and the controllers use (the "inertial frame I" of MODEL.md). On flat ground G = W. On a slope
of angle ``s`` whose downhill direction makes the angle ``ψ`` with G's x axis::

    R_WG = Rz(ψ) Ry(s) Rz(−ψ),      up_G = R_WGᵀ e_z = (−sin s cos ψ, −sin s sin ψ, cos s),

so gravity in G is ``−g up_G``: a component ``g sin s`` along the plane toward
``(cos ψ, sin ψ)`` and ``g cos s`` into it. The no-slip plant rolls on the plane with this
gravity (``dynamics.RobotModel``); the contact plant tilts its ground half-space by ``R_WG``.
Both planes pass through the world origin.
"""

# No `from __future__ import annotations`: yaml_load_typed needs real field types.
import dataclasses
import math

import numpy as np

from .validation import require, to_float

__all__ = ["Terrain", "MAX_SLOPE", "FLAT"]

#: Largest accepted slope [rad] (60°): steeper than any pendulum robot can hold.
MAX_SLOPE = math.pi / 3


@dataclasses.dataclass
class Terrain:
    """Ground plane and its friction (SI units, angles in radians).

    Fields:
        friction: Coulomb friction coefficient μ between shell and ground [-], > 0 (the
            contact plant; the no-slip plant assumes the robot never slips).
        slope: angle between the plane and the horizontal [rad], 0 <= slope <= π/3.
        downhill_direction: direction of steepest descent in the ground frame, as an angle
            from its x axis [rad], finite.
    """

    friction: float = 1.0
    slope: float = 0.0
    downhill_direction: float = 0.0

    def validate(self) -> "Terrain":
        """Raise ``ValueError`` naming a bad field and its allowed range; return ``self``."""
        checks = (("friction", self.friction, lambda v: v > 0.0, "> 0"),
                  ("slope", self.slope, lambda v: 0.0 <= v <= MAX_SLOPE,
                   f"0 <= slope <= {MAX_SLOPE:.6g} rad (60 degrees)"),
                  ("downhill_direction", self.downhill_direction, lambda v: True,
                   "a finite angle [rad]"))
        for name, value, ok, allowed in checks:
            number = to_float(value)
            require(number is not None and math.isfinite(number) and ok(number),
                    f"Terrain.{name}", value, allowed)
        return self

    @property
    def is_flat(self) -> bool:
        """Whether the slope is zero (then G = W)."""
        return float(self.slope) == 0.0

    def key(self) -> tuple[float, float]:
        """``(slope, downhill_direction)``: what the rigid-body dynamics depend on."""
        if self.is_flat:
            return (0.0, 0.0)
        return (float(self.slope), float(self.downhill_direction))

    def up_in_ground(self) -> np.ndarray:
        """``up_G``: the world's vertical expressed in G [unit] (gravity is ``−g up_G``)."""
        s, psi = self.key()
        return np.array([-math.sin(s) * math.cos(psi), -math.sin(s) * math.sin(psi),
                         math.cos(s)])

    def downhill(self) -> np.ndarray:
        """Unit vector of steepest descent in the ground plane, G frame (x, y)."""
        return np.array([math.cos(self.downhill_direction), math.sin(self.downhill_direction)])

    def ground_rotation(self) -> np.ndarray:
        """``R_WG`` (3×3): the ground frame's axes in the world."""
        s, psi = self.key()
        c, n = math.cos(psi), math.sin(psi)
        Rz = np.array([[c, -n, 0.0], [n, c, 0.0], [0.0, 0.0, 1.0]])
        Ry = np.array([[math.cos(s), 0.0, math.sin(s)], [0.0, 1.0, 0.0],
                       [-math.sin(s), 0.0, math.cos(s)]])
        return Rz @ Ry @ Rz.T


#: Flat ground with friction 1 (the default).
FLAT = Terrain()
