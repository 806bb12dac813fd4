"""Figures and the markdown report of ``spherobot analyze``."""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from ..closed_loop import controller_with_mode
from ..control.pfl import PflConfig
from ..dynamics import StateIndex
from ..params import RobotParams
from .controllability_rank import (
    TANGENT_STATE_NAMES,
    controllability,
    describe_uncontrollable,
    tangent_space_projection,
)
from .linearization import (
    linearize_actuator_loop,
    linearize_closed_loop,
    linearize_plant,
)
from .models import LinearModel, StepResponse
from .modes import designed_poles
from .steps import alpha_step, velocity_step


# --------------------------------------------------------------------------------------
# Figures and report
# --------------------------------------------------------------------------------------
def _plot_poles(path: pathlib.Path, models: dict[str, LinearModel],
                designed: dict[str, np.ndarray]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    markers = ["x", "+", "1", "2"]
    for ax, limit in zip(axes, (None, 3.0)):
        for (name, model), marker in zip(models.items(), markers):
            ev = model.eigenvalues
            ax.plot(ev.real, ev.imag, marker, ms=9, label=name)
        for name, poles in designed.items():
            ax.plot(poles.real, poles.imag, "o", mfc="none", ms=11, label=name)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        ax.grid(True, alpha=0.3)
        if limit:
            ax.set_xlim(-limit, 0.5)
            ax.set_ylim(-limit, limit)
            ax.set_title("zoom: outer loop and zero modes")
        else:
            ax.set_title("pole map")
            ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_step(path: pathlib.Path, response: StepResponse, unit: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(response.t, response.nonlinear, label="nonlinear (Drake Simulator)")
    ax.plot(response.t, response.linear, "--", label="linear model")
    ax.plot(response.t, response.ideal, ":", label=(
        f"designed 2nd order (zeta = {response.damping_ratio:g}, "
        f"wn = {response.natural_frequency:g} rad/s)"))
    for level in (0.98, 1.02):
        ax.axhline(level * response.step, color="grey", lw=0.5)
    ax.set_ylabel(unit)
    ax.set_title(response.name)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax2.plot(response.t, (response.nonlinear - response.linear) / response.step)
    ax2.set_ylabel("(nonlin - lin) / step")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _mode_table(model: LinearModel) -> list[str]:
    lines = ["| eigenvalue [1/s] | states moved (|v_i|/max) | explanation |", "|---|---|---|"]
    for mode in model.modes:
        lam = mode.eigenvalue
        value = f"{lam.real:.6g}" + (f" {lam.imag:+.6g}j" if abs(lam.imag) > 1e-12 else "")
        states = ", ".join(f"{n.split(' ')[0]} {w:.2f}" for n, w in mode.participation[:4])
        lines.append(f"| {value} | {states} | {mode.explanation} |")
    return lines


def _metrics_table(response: StepResponse, unit: str) -> list[str]:
    lines = ["| | rise 10-90 % [s] | overshoot | peak [s] | settling 2 % [s] | "
             f"steady error [{unit}] |", "|---|---|---|---|---|---|"]
    for name, m in (("nonlinear", response.metrics_nonlinear),
                    ("linear model", response.metrics_linear),
                    ("2nd-order formula", response.metrics_formula)):
        peak = f"{m.peak_time:.4f}" if m.overshoot > 0 else "-"
        lines.append(f"| {name} | {m.rise_time:.4f} | {100 * m.overshoot:.3f} % | {peak} | "
                     f"{m.settling_time:.4f} | {m.steady_state_error:.3g} |")
    return lines


def write_analysis_report(out_dir: pathlib.Path, *, params: RobotParams | None = None,
                          controller=None, robot_label: str = "default `RobotParams`") -> str:
    """Run the whole analysis for ``params`` and ``controller`` (defaults if None; a
    ``ControllerConfig``, put in velocity mode); write the figures (``pole_map.png``,
    ``step_alpha.png``, ``step_velocity.png``) and ``analysis_report.md`` into ``out_dir``
    (created if missing); return the report text (markdown), which names the robot as
    ``robot_label``.

    Takes about 10 s (two nonlinear simulations and a few linearisations).
    """
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    params = params if params is not None else RobotParams()
    controller = controller_with_mode(controller, "velocity")
    controller.task_space = dataclasses.replace(controller.task_space, mode="velocity")
    rest = linearize_closed_loop(params, controller, operating_point="rest")
    tilt = linearize_closed_loop(params, controller, operating_point="tilt")
    inner = linearize_actuator_loop(params, controller)
    underdamped = dataclasses.replace(controller,
                                      pfl=dataclasses.replace(controller.pfl,
                                                              damping_ratio=0.7))
    inner07 = linearize_actuator_loop(params, underdamped)
    pfl = controller.pfl
    designed_inner = designed_poles(pfl.damping_ratio, pfl.natural_frequency)
    designed07 = designed_poles(0.7, pfl.natural_frequency)
    ts = controller.task_space
    designed_outer = designed_poles(ts.damping_ratio, ts.natural_frequency)

    alpha = alpha_step(params, controller)
    velocity = velocity_step(params, controller)
    _plot_poles(out_dir / "pole_map.png",
                {"closed loop, rest": rest, "closed loop, tilt (Taylor)": tilt,
                 "inner loop (plant + PFL)": inner},
                {"designed PFL (zeta2, wn2)": designed_inner,
                 "designed outer (zeta, wn)": designed_outer})
    _plot_step(out_dir / "step_alpha.png", alpha, "alpha_P [rad]")
    _plot_step(out_dir / "step_velocity.png", velocity, "velocity along command [m/s]")

    lines = ["# Linear analysis and step responses", "",
             f"Robot: {robot_label}; controller: velocity mode (zeta = "
             f"{ts.damping_ratio:g}, wn = {ts.natural_frequency:g} rad/s, setpoint weight "
             f"b = {ts.velocity_setpoint_weight:g}), PFL zeta2 = {pfl.damping_ratio:g}, "
             f"wn2 = {pfl.natural_frequency:g} rad/s, matched model.", "",
             "## Inner loop (plant + PFL, alpha_d as input)", ""]
    errors = designed_pole_errors(inner07, designed07)
    lines += [f"zeta2 = 0.7: designed {designed07[1]:.6g}; found (both joints) max error "
              f"{max(errors):.2e} 1/s.",
              f"zeta2 = 1 (default, double pole at {designed_inner[0].real:g}): "
              f"{_double_pole_summary(inner, pfl)}", ""]
    lines += _mode_table(inner) + [""]
    lines += ["## Closed loop at rest (equilibrium)", "", rest.method + ".", "",
              "The task-space block feeds the mapper the tilt as a Cartesian vector "
              "beta1 * a_d/|a_d|, smooth through zero demand, so Drake's AutoDiff `Linearize` "
              "sees the outer loop here (the polar pair (beta1, beta2) has no derivative at "
              "a_d = 0).", ""]
    lines += _mode_table(rest) + [""]
    lines += [attitude_loop_note(rest, pfl), ""]
    lines += damping_section(params, controller)
    lines += ["## Closed loop with a tilt commanded (not an equilibrium)", "",
              tilt.description + ". " + tilt.method + f"; |f0| = "
              f"{np.linalg.norm(tilt.f0):.4g} (the acceleration).", ""]
    lines += _mode_table(tilt) + [""]
    lines += ["## Open-loop plant: controllability from (tau_D, tau_P)", ""]
    for op in ("rest", "rolling"):
        model = linearize_plant(params, operating_point=op)
        full = controllability(model.A, model.B, model.state_names)
        T, T_plus = tangent_space_projection(model.x0[StateIndex.QUATERNION])
        tangent = controllability(T_plus @ model.A @ T, T_plus @ model.B,
                                  TANGENT_STATE_NAMES)
        lines += [f"### {model.description}", "", model.method + ".", "",
                  f"13 quaternion coordinates: rank {full.rank}/13; tangent space (rotation "
                  f"vector, norm direction dropped): rank {tangent.rank}/12. Singular values "
                  "of the scaled controllability matrix (tangent): "
                  + ", ".join(f"{v:.2g}" for v in tangent.singular_values)
                  + f" (tolerance {tangent.tolerance:.1g}).", "",
                  "Uncontrollable directions (tangent coordinates, row-echelon basis):", ""]
        lines += [f"- {d}" for d in describe_uncontrollable(tangent, TANGENT_STATE_NAMES)]
        lines += [""]
    lines += ["At rest: x - r theta_y and y + r theta_x are constants of the linear model (the "
              "rolling constraint integrates the same omega into position and shell angle: "
              "linearly, position and shell orientation cannot be set independently; the "
              "nonlinear, nonholonomic system can), and the heading theta_z and yaw rate "
              "omega_z are untouched (both motor axes horizontal, contact force through the "
              "contact point). The quaternion norm direction (13th coordinate) is "
              "uncontrollable by construction (mode -2k). Rolling: the heading becomes "
              "weakly controllable (singular values growing like v and v^2), leaving the "
              "rolling integral and one conserved mix of lateral position, pitch and yaw "
              "rate.", ""]
    lines += ["## Step responses (nonlinear simulation vs linear model vs formula)", "",
              f"### {alpha.name}", "",
              f"max |nonlinear - linear| / step = {alpha.max_relative_difference:.2e}", ""]
    lines += _metrics_table(alpha, "rad") + [""]
    lines += [f"### {velocity.name}", "",
              f"max |nonlinear - linear| / step = {velocity.max_relative_difference:.2e}", ""]
    lines += _metrics_table(velocity, "m/s") + [""]
    lines += ["Figures: pole_map.png, step_alpha.png, step_velocity.png.", ""]
    text = "\n".join(lines)
    (out_dir / "analysis_report.md").write_text(text)
    return text


#: Issue 12's damping target: every closed-loop mode faster than this [rad/s] ...
FAST_MODE_THRESHOLD = 5.0
#: ... has at least this damping ratio ζ = −Re s / |s| [-].
FAST_MODE_MIN_DAMPING = 0.6

#: Operating points of the damping table: (label, linearize_closed_loop keywords).
DAMPING_OPERATING_POINTS = (
    ("rest", {"operating_point": "rest"}),
    ("tilt commanded (0.5 m/s^2)", {"operating_point": "tilt"}),
    ("rolling 0.3 m/s along +y (about the spar axis)",
     {"operating_point": "rolling", "rolling_velocity": (0.0, 0.3)}),
    ("rolling 0.3 m/s along +x (toward the keyhole)",
     {"operating_point": "rolling", "rolling_velocity": (0.3, 0.0)}),
)


def fast_mode_damping(model: LinearModel, threshold: float = FAST_MODE_THRESHOLD
                      ) -> tuple[int, float, float]:
    """``(count, smallest ζ, largest |s|)`` of the modes with ``|s| > threshold`` [rad/s]
    (``ζ = −Re s / |s|``; NaN when there is none)."""
    eigenvalues = model.eigenvalues
    fast = eigenvalues[np.abs(eigenvalues) > threshold]
    if fast.size == 0:
        return 0, float("nan"), float("nan")
    return int(fast.size), float(np.min(-fast.real / np.abs(fast))), float(np.abs(fast).max())


def damping_rows(params: RobotParams, controller) -> list[tuple[str, str, int, float, float]]:
    """``(mapper mode, operating point, count, smallest ζ, largest |s|)`` of the fast modes
    (:func:`fast_mode_damping`) of the full closed loop, Drake ``Linearize`` /
    ``FirstOrderTaylorApproximation``, for the robust mapper and the paper's extraction."""
    rows = []
    for mode in ("robust", "paper"):
        config = dataclasses.replace(controller, angle_mapper=dataclasses.replace(
            controller.angle_mapper, mode=mode))
        for label, keywords in DAMPING_OPERATING_POINTS:
            model = linearize_closed_loop(params, config, **keywords)
            rows.append((mode, label, *fast_mode_damping(model)))
    return rows


def damping_section(params: RobotParams, controller) -> list[str]:
    """The report's table of :func:`damping_rows` against the target ζ >= 0.6."""
    lines = [f"## Damping of every closed-loop mode faster than {FAST_MODE_THRESHOLD:g} rad/s",
             "", "Target (issue 12): zeta >= "
             f"{FAST_MODE_MIN_DAMPING:g} at rest and while rolling at 0.3 m/s. The robust "
             "mapper holds (alpha_d, alpha_dot_d) as its own state and stage 2 feeds "
             "alpha_ddot_d forward; the paper's stateless extraction makes alpha_d follow the "
             "shell.", "",
             r"| mapper | operating point | fast modes | min zeta | max \|s\| [rad/s] | met |",
             "|---|---|---|---|---|---|"]
    for mode, label, count, zeta, largest in damping_rows(params, controller):
        met = "yes" if zeta >= FAST_MODE_MIN_DAMPING else "no"
        lines.append(f"| {mode} | {label} | {count} | {zeta:.3f} | {largest:.1f} | {met} |")
    return lines + [""]


def attitude_loop_poles(model: LinearModel, pfl: PflConfig) -> np.ndarray:
    """The closed loop's fast poles [1/s]: those with ``|s| >= ωn2 / 2``, the
    pendulum-attitude (actuator) loop's, whose design is ``ζ2, ωn2`` (``pfl``)."""
    eigenvalues = model.eigenvalues
    return eigenvalues[np.abs(eigenvalues) >= 0.5 * pfl.natural_frequency]


def attitude_loop_note(model: LinearModel, pfl: PflConfig) -> str:
    """The report's sentence on the full loop's pendulum-attitude poles, computed from
    ``model``: their ``|s|`` and damping ratios ``ζ = −Re s / |s|`` against the design."""
    poles = attitude_loop_poles(model, pfl)
    if poles.size == 0:
        return (f"The full loop has no pole with |s| >= {0.5 * pfl.natural_frequency:g} "
                "rad/s (the designed pendulum-attitude loop is not visible).")
    magnitude, zeta = np.abs(poles), -poles.real / np.abs(poles)
    found = (f"the pendulum-attitude poles (|s| >= wn2/2) are at |s| = "
             f"{magnitude.min():.3g}-{magnitude.max():.3g} rad/s with zeta = "
             f"{zeta.min():.2f}-{zeta.max():.2f}, against the designed zeta2 = "
             f"{pfl.damping_ratio:g}, wn2 = {pfl.natural_frequency:g} rad/s")
    if zeta.min() >= 0.7 * pfl.damping_ratio:
        return f"In the full loop {found}: close to the design."
    return ("Note: in the full loop the 'alpha loop' is not the designed one: " + found
            + ". The angle mapper makes alpha_d follow the shell's orientation (it holds the "
            "pendulum's absolute attitude), and the velocity feedback (which the shell's "
            "reaction to the pendulum's acceleration moves at the fast time scale) feeds back "
            "into alpha_d.")


def designed_pole_errors(model: LinearModel, designed: np.ndarray) -> list[float]:
    """Distance [1/s] of each designed pole (each twice: the two joints) to the nearest
    eigenvalue of ``model`` not yet matched (e.g. the inner loop's α poles, eq. 33, against
    :func:`~spherobot_drake.analysis.modes.designed_poles`)."""
    remaining = list(model.eigenvalues)
    errors = []
    for pole in list(designed) * 2:
        k = int(np.argmin([abs(v - pole) for v in remaining]))
        errors.append(abs(remaining.pop(k) - pole))
    return errors


def _double_pole_summary(model: LinearModel, pfl: PflConfig) -> str:
    kp, kd = pfl.gains()
    cluster = sorted(model.eigenvalues, key=lambda v: abs(v + pfl.natural_frequency))[:4]
    mean = np.mean(cluster)
    spread = max(abs(v - mean) for v in cluster)
    return (f"the four eigenvalues nearest split by {spread:.1e} 1/s (a defective double "
            f"root: eigenvalue error ~ sqrt(eps)·wn2); their mean {mean.real:.12g} and the "
            f"alpha rows of A equal [0 I; -{kp:g} I -{kd:g} I] (see tests).")

