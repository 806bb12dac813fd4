"""Fixed RK3 steps where the shell rolls fast (issue 17's "every preset >= 20x"), opt-in:
``simulate(..., fixed_rolling_steps=True)`` (off by default: see the end of this docstring).

Drake's error norm holds every state to the same absolute accuracy (pydrake 1.51 binds no
state weights), and the entry that sets RK3's steps is an actuator rate's
(``integrator_diagnosis.py``). The actuators turn at about the rolling rate ``v/r`` (the
spar) and their motion repeats every turn of the shell (a keyhole pass every quarter turn),
so a small robot on a fast path has large rates and the absolute 1e-2 rad/s asks it for
finer steps than the path needs: the desk toy on the paper's circle (``v/r`` = 12.6 1/s)
took 5 ms steps at 1e-2, with 15 % of its evaluations rejected, and a looser accuracy
scaled with the rate (4e-2) still took 28400 evaluations and ended about 1 mm off its
reference (README, issue 17, the desk toy).

Fixed RK3 steps resolve the rolling itself (:func:`rolling_step`). At each re-measurement
of a run (``integrator_choice.advance_watching_rate``, every 3 s), if
:data:`ROLLING_PER_STEP` ``/ v/r`` is below the max step the loop's rate allows
(``integrator_choice.stable_max_step``, so the fixed steps are stable) and above the error
control's mean step over the piece just run (so they cost less), the next piece runs at that
fixed step (``set_fixed_step_mode``), until the first condition fails. ``v/r`` is the
shell's rolling rate (:func:`rolling_rate`), extrapolated to the piece's end where it rises
(:func:`expected_rolling`), so a start from rest, its transient and a shell still speeding
up (a saturated command) stay under error control.

A run rolling slower than ``ROLLING_PER_STEP / integrator_choice.MAX_STEP`` = 4.5 1/s is not
touched: the paper robot's, RoboBall-II's and RT-G's circles and direction runs, every
preset's issue-13 paths and the family's feasible paths (sized to roll at <= 2 1/s) run bit
for bit as without the rule. Faster runs can switch: the desk toy's paper circle (its 20x),
the family's infeasible circles, and the small robots' fast feasible circles, where the rule
is **not** proven (below). The statistics are ``integrator_choice.watch_statistics``'s.

**The constant is chosen, not derived.** RK3 on a rotation at rate ``w`` with step ``h``
damps the amplitude by ``(hw)^4/24`` a step (the phase is off by about ``(hw)^5/30``),
``2 pi (hw)^3 / 24`` a turn: 4.2e-6 a step and 2.6e-4 a turn at ``ROLLING_PER_STEP`` =
0.1 rad. The error control allows the paper robot's circle 0.069 rad a step (its 22 ms cap
at pi 1/s), 8.6e-5 a turn. Holding every robot to that would be 0.069 rad a step, finer
than the desk toy's own error-controlled steps (its first piece's mean step, 12.45 ms at
12.6 1/s, is 0.156 rad, 1.0e-3 a turn; 0.096 rad when it switches): the error control's
steps are not set by the rolling's resolution, and that bound does not give the constant.
0.1 rad was chosen on the desk toy's paper circle (the round value that gives it 20x within
1 mm of its reference).
On the small robots' fast feasible circles (``benchmarks/rolling_steps.py --family``) the
rule does not hold a changed run's bounds (path within 1 mm, every metric within 2 %) in
general, and error control alone misses them on several of those runs too (README, issue
17, "Other small robots on fast circles").
"""

from __future__ import annotations

import math

from .dynamics import StateIndex

__all__ = ["ROLLING_PER_STEP", "rolling_rate", "expected_rolling", "rolling_step"]

#: The shell's turn per fixed step [rad] (:func:`rolling_step`): 63 steps a turn, 16 per
#: keyhole pass. The paper robot's circle turns 0.069 rad per step at the 22 ms cap
#: (``integrator_choice.MAX_STEP``; RoboBall-II 0.044, RT-G 0.035): it never binds there.
ROLLING_PER_STEP = 0.1


def rolling_rate(plant_context) -> float:
    """The shell's rolling rate ``|ω_xy|`` [1/s]: the horizontal part of its angular velocity
    (inertial frame, ``StateIndex.OMEGA``) in the plant's ``plant_context``; ``v / r`` when it
    rolls without slipping."""
    omega = plant_context.get_continuous_state_vector().CopyToVector()[StateIndex.OMEGA]
    return math.hypot(omega[0], omega[1])


def expected_rolling(previous: float, now: float) -> float:
    """The rolling rate [1/s] a piece is sized for: ``now``'s, or the rate extrapolated to the
    piece's end, ``2 now - previous`` (``previous`` one piece earlier), if that is larger. A
    shell that speeds up (a start from rest, a saturated command) thus gets finer steps,
    which the error control's mean step usually beats (:func:`rolling_step`)."""
    return max(now, 2.0 * now - previous)


def rolling_step(rolling: float, stable_step: float, mean_step: float) -> float:
    """The fixed step [s] for the next piece of a run (module docstring), or
    NaN to keep (or return to) error control.

    ``ROLLING_PER_STEP / rolling`` (``rolling`` [1/s]: :func:`expected_rolling` of
    :func:`rolling_rate` at the last two measurements) where that is
    shorter than ``stable_step`` [s] (``integrator_choice.stable_max_step``) and longer than
    ``mean_step`` [s], the error control's mean step over the piece just run (NaN if that
    piece already ran at fixed steps: they go on while the first condition holds)."""
    if not rolling > 0.0:
        return math.nan
    step = ROLLING_PER_STEP / rolling
    if not step < stable_step or mean_step >= step:
        return math.nan
    return step
