"""Seeded smooth random drives (issue 12): a spline through random points, for long studies.

A drive starts at rest at the origin. Every ``interval`` seconds the path passes a new point,
a random step (uniform direction, length uniform in ``[0.2, 1] · max_speed · interval``) from
the last; a cubic spline with continuous second derivative and zero end velocities
(``PiecewisePolynomial.CubicWithContinuousSecondDerivatives``) goes through them. If the
spline's speed exceeds ``max_speed`` anywhere (sampled every 0.05 s), all steps are scaled
down until it does not, so the speed stays at most ``max_speed`` [m/s].
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from .validation import require_positive_finite

__all__ = ["random_drive_trajectory", "max_speed_of"]


def max_speed_of(trajectory: PiecewisePolynomial, step: float = 0.05) -> float:
    """Largest speed [m/s] of a 2-D position trajectory, sampled every ``step`` [s]."""
    times = np.arange(trajectory.start_time(), trajectory.end_time() + step / 2, step)
    velocity = trajectory.derivative(1).vector_values(times)
    return float(np.max(np.hypot(velocity[0], velocity[1])))


def random_drive_trajectory(seed: int, duration: float = 600.0, *, interval: float = 10.0,
                            max_speed: float = 0.3) -> PiecewisePolynomial:
    """The seeded drive of the module docstring, a Drake ``PiecewisePolynomial`` of the 2-D
    position [m] (frame I) on ``[0, duration]`` s, for ``TrajectoryReference``.

    Args:
        seed: NumPy ``default_rng`` seed (the same seed gives the same drive).
        duration: length [s], > 0; rounded up to a whole number of intervals.
        interval: time between the spline's points [s], > 0.
        max_speed: speed bound [m/s], > 0.
    """
    require_positive_finite("random_drive_trajectory.duration", duration)
    require_positive_finite("random_drive_trajectory.interval", interval)
    require_positive_finite("random_drive_trajectory.max_speed", max_speed)
    rng = np.random.default_rng(seed)
    count = int(np.ceil(duration / interval - 1e-9))
    times = interval * np.arange(count + 1)
    headings = rng.uniform(-np.pi, np.pi, count)
    lengths = rng.uniform(0.2, 1.0, count) * max_speed * interval
    steps = np.vstack([np.cos(headings), np.sin(headings)]) * lengths
    scale = 1.0
    while True:
        points = np.hstack([np.zeros((2, 1)), np.cumsum(scale * steps, axis=1)])
        trajectory = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
            times, points, np.zeros((2, 1)), np.zeros((2, 1)))
        speed = max_speed_of(trajectory)
        if speed <= max_speed:
            return trajectory
        scale *= 0.98 * max_speed / speed
