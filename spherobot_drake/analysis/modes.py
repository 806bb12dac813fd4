"""What each eigenmode of a linearised model is: the designed poles and the explanations
attached to ``LinearModel.modes`` (issue 4)."""

from __future__ import annotations

import numpy as np

from ..dynamics import QUATERNION_STABILISATION
from ..params import RobotParams
from ..scenarios import ControllerConfig
from .models import LinearModel, Mode


def designed_poles(damping_ratio: float, natural_frequency: float) -> np.ndarray:
    """``−ζωn ± j ωn sqrt(1 − ζ²)`` (real pair for ζ ≥ 1) [1/s]: roots of s² + 2ζωn s + ωn²."""
    z, w = damping_ratio, natural_frequency
    root = complex(z * z - 1.0) ** 0.5
    return np.array([-z * w - w * root, -z * w + w * root])


def _is(mode: Mode, *prefixes: str) -> bool:
    return any(mode.states[0].startswith(p) for p in prefixes) if mode.states else False


def _common_explanations(mode: Mode, tol: float) -> str:
    lam = mode.eigenvalue
    if abs(lam + 2.0 * QUATERNION_STABILISATION) < 1e-6 and _is(mode, "qw"):
        return ("quaternion norm direction: -2k from the stabilisation -k(|q|^2-1)q, "
                f"k = {QUATERNION_STABILISATION} 1/s (4 numbers for 3 DOF; no physics)")
    if abs(lam) < tol:
        names = set(n.split(" ")[0] for n in mode.states)
        if names & {"qz", "omega_z"} and not names & {"x", "y", "qx", "qy"}:
            return ("heading psi (yaw about the vertical): free, nothing acts on it at rest "
                    "(both actuator axes horizontal, no ground torque about the vertical); "
                    "yaw angle and yaw rate form a double zero (Jordan block)")
        if names & {"x", "y"}:
            return ("free position x, y: velocity mode has no position feedback, and "
                    "position minus r times the shell's rolling angle is a constant of the "
                    "linear model")
        if names & {"qx", "qy"}:
            return ("shell rolling angle with the pendulum's absolute attitude fixed: the "
                    "shell is a uniform sphere, gravity and the controller see only the "
                    "pendulum's attitude, so the shell's own angle is free")
        return "zero mode"
    return ""


def explain_closed_loop_modes(model: LinearModel, params: RobotParams,
                              controller: ControllerConfig) -> None:
    """Set each mode's ``explanation`` of a closed-loop model (``linearize_closed_loop``):
    the quaternion-norm mode, the free zero modes, the outer velocity loop (designed
    ``−ζ ωn``, eq. 19) and the pendulum-attitude loop (PFL, eq. 33)."""
    tol = 1e-5
    config = controller.task_space
    for mode in model.modes:
        text = _common_explanations(mode, tol)
        if not text:
            lam = mode.eigenvalue
            if abs(lam) < 0.5 and _is(mode, "qz", "omega_z"):
                text = ("heading coupled to the commanded tilt (slow; a Taylor model along an "
                        "accelerating motion, so not a stability statement)")
            elif abs(lam) < 10.0:
                designed = -config.damping_ratio * config.natural_frequency
                text = (f"outer (velocity) loop, designed -zeta wn = {designed:g} "
                        f"(wn = {config.natural_frequency:g} rad/s, I-P); moved by the finite "
                        "inner-loop bandwidth")
            else:
                zeta = -lam.real / abs(lam)
                text = (f"pendulum-attitude loop (PFL alpha loop closed through the angle "
                        f"mapper and the shell): |s| = {abs(lam):.2f} rad/s, zeta = "
                        f"{zeta:.3f}; designed {controller.pfl.natural_frequency:g} rad/s, "
                        f"zeta2 = {controller.pfl.damping_ratio:g}")
        mode.explanation = text


def explain_actuator_loop_modes(model: LinearModel, controller: ControllerConfig) -> None:
    """Set each mode's ``explanation`` of an inner-loop model (``linearize_actuator_loop``):
    the designed α-loop poles of eq. 33 (:func:`designed_poles`), the free zero modes and
    the undamped rocking with α held."""
    poles = designed_poles(controller.pfl.damping_ratio, controller.pfl.natural_frequency)
    scale = controller.pfl.natural_frequency
    for mode in model.modes:
        text = _common_explanations(mode, 1e-6)
        lam = mode.eigenvalue
        if not text:
            distance = np.min(np.abs(poles - lam))
            if distance < 1e-3 * scale:
                text = (f"designed alpha-loop pole (distance {distance:.2e} 1/s), "
                        "alpha_ddot = u exactly (PFL, matched model)")
            elif abs(lam.real) < 1e-6 * scale:
                text = ("rocking of the robot with the pendulum locked to the shell (alpha "
                        "held): an undamped rolling pendulum (no rolling friction)")
        mode.explanation = text
