"""Opt-in damping of the wobble: the spar axis drifting off the rolling axis at fast rolling
(README, "Fast rolling: the wobble"; ``analysis/rolling_modes.py`` measures it).

While the shell rolls at ``ω_S`` (frame I) about the horizontal rolling axis
``n = ω_h / |ω_h|`` (``ω_h`` the horizontal part of ``ω_S``; no slip, eq. 9: the velocity
``v = r ω_S × e_z`` is along ``−e_z × n``), the spar axis ``s = R_IS e_x`` leaves ``n`` by the
misalignment δ. A shell (a uniform sphere) turns about ``ω_S`` whatever its own axes, so a
misaligned spar axis cones about ``n``; its horizontal deviation from ``n`` along
``t = e_z × n`` is ``(s · t)``, and the spar axis's line meets ``n`` again when ``n`` turns
toward it: the rolling axis turns at ``θ̇_n = a_n / |v|`` under an acceleration ``a_n`` along
``n`` (across the path; eq. 19's ``a_d`` is what the tilt realises, eq. 17–18). The term

    a_w = c |v| ωn₁ f(|ω_h| / (2 ωn₁)) (s · n)(s · t) n,   f(x) = x⁴ / sqrt(1 + x⁸),

turns the rolling axis toward the spar axis's horizontal projection at ``c ωn₁`` times the
horizontal deviation (``(s · n)(s · t) = sin δ_h cos δ_h`` for a horizontal deviation
``δ_h``: zero when the two lines meet, either way round), over a turn of the cone a
realignment of the cone's half-angle at about ``c ωn₁ / 2``. ``ωn₁`` is stage 1's natural
frequency [rad/s] (the rate at which eq. 19 moves the path back, ``TaskSpaceConfig``), so the
term turns the path no faster than stage 1 corrects it; ``f`` fades it out below twice that
rate, where the spar axis cones slower than stage 1 reacts and the position loop would
cancel the term (``f`` = 0.06 at ``|ω_h| = ωn₁``, 0.71 at ``2 ωn₁``, → 1). The fade's
steepness (``x⁴``, not ``x²``) is a choice, not derived: with ``x²`` the term's ripple on a
slow run (the presets' direction runs roll at about 1 1/s, their spar axis 45° off the
rolling axis) took the paper robot's velocity RMS from 1.3 to 6.8 mm/s, above issue 13's
3 mm/s (``benchmarks/fast_rolling.py --damped`` measures the present one). Written without
dividing by ``|ω_h|`` (smooth through rest, AutoDiff-safe), with ``|v| = r |ω_h|`` and
``x² = |ω_h|² / (2 ωn₁)²``:

    a_w = c r ωn₁ x² (s · ω_h)(s · (e_z × ω_h)) ω_h / ((2 ωn₁)² sqrt(1 + x⁸)).

``c`` [-] is ``TaskSpaceConfig.wobble_damping``; 0 (default) disables the term. The term
modifies eq. 19's ``a_d`` (and the velocity and setpoint modes' ``a_d`` alike) before eq. 17.
"""

from __future__ import annotations

import numpy as np

from ..rotations import rotation_from_quaternion

__all__ = ["wobble_damping_acceleration"]


def wobble_damping_acceleration(quaternion, omega, gain: float, natural_frequency: float,
                                radius: float):
    """``a_w`` [m/s², frame I, x–y] of the module docstring: ``quaternion`` the shell's
    (``R_IS``), ``omega`` its angular velocity ``ω_S`` [rad/s, frame I] (3), ``gain`` c [-],
    ``natural_frequency`` stage 1's ωn₁ [rad/s], ``radius`` r [m]. Zeros when ``gain`` is 0."""
    if gain == 0.0:
        return np.zeros(2)
    spar = rotation_from_quaternion(quaternion)[:, 0]
    wx, wy = omega[0], omega[1]
    along = spar[0] * wx + spar[1] * wy             # s · ω_h
    across = spar[1] * wx - spar[0] * wy            # s · (e_z × ω_h) = s · (−ω_y, ω_x, 0)
    corner = 2.0 * natural_frequency
    scaled = (wx * wx + wy * wy) / (corner * corner)       # x² = (|ω_h| / (2 ωn₁))²
    factor = gain * radius * natural_frequency * along * across * scaled / (
        corner * corner * np.sqrt(1.0 + scaled ** 4))
    return np.array([factor * wx, factor * wy])
