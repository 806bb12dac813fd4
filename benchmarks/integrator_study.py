"""The measurements behind the integrator choice of issue 17 (README, "Performance"), each
against a reference run (``speed_table.SMOOTH_REFERENCE``: RK5, accuracy 1e-8, max step 5 ms,
50 Hz loggers; the saturated run: RK3 at accuracy 1e-5 and 1e-4).

Run from the repository root (each part prints its own rows; all of them take ~10 min)::

    python benchmarks/integrator_study.py sweep        # direction ripple against the max step
    python benchmarks/integrator_study.py mapper       # the same for four mapper laws
    python benchmarks/integrator_study.py fixed        # fixed-step RK3 and radau3 on the circle
    python benchmarks/integrator_study.py presets      # presets' direction runs, old vs chosen
    python benchmarks/integrator_study.py desk_toy     # the desk toy's circle: reproducible?
    python benchmarks/integrator_study.py saturated    # does the 3 m/s run converge?
    python benchmarks/integrator_study.py saturated_presets  # the same on every preset
    python benchmarks/integrator_study.py ripple_model # the ripple's error against the step
    python benchmarks/integrator_study.py desk_toy_settings  # the desk toy's circle: any cheaper?
    python benchmarks/integrator_study.py spar_rates   # actuator rates against v/r, presets
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from spherobot_drake.closed_loop import controller_with_mode, task_space_mode_for
from spherobot_drake.control.pointing import AngleMapperConfig
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.metrics import circle_metrics, direction_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.simulation import loop_simulator, resolve_scenario, simulate

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from speed_table import (  # noqa: E402, I001  (benchmarks/speed_table.py: issue 17's table)
    SATURATED_REFERENCE, SCENARIOS, SMOOTH_REFERENCE, metric_values, rk3)


def run(scenario, duration, config, **options):
    start = time.process_time()
    result = simulate(scenario, duration=duration, simulator_config=config,
                      log_scheme=("periodic" if config in (SMOOTH_REFERENCE,
                                                           SATURATED_REFERENCE)
                                  else "resample"),
                      **options)
    return result, time.process_time() - start


def path_gap(result, reference, until: float = np.inf) -> float:
    """Largest position difference [m] at the common samples up to ``until`` [s]."""
    n = min(len(result.t), len(reference.t), int(np.searchsorted(reference.t, until,
                                                                 side="right")))
    return float(np.max(np.linalg.norm(result.position[:n] - reference.position[:n], axis=1)))


def ripple_row(label, result, reference, cpu) -> None:
    ours, theirs = (direction_metrics(r).steady_max_error for r in (result, reference))
    late = result.t >= direction_metrics(result).steady_from
    velocity = np.max(np.linalg.norm(result.velocity - reference.velocity, axis=1)[late])
    print(f"| {label} | {result.statistics['derivative_evaluations']} | {cpu:.2f} | "
          f"{ours * 1e3:.4f} | {abs(ours - theirs) / theirs * 100:.2f} % | "
          f"{velocity * 1e6:.1f} |", flush=True)


RIPPLE_HEADER = ("| setting | evaluations | CPU [s] | ripple [mm/s] | off the reference | "
                 "largest velocity difference, t >= 10 s [µm/s] |\n|---|---|---|---|---|---|")


def sweep() -> None:
    """The direction run's ripple (steady_max_error) against RK3's max step (accuracy 1e-2;
    and one looser row, whose steps sit at the stability bound)."""
    reference, _ = run("direction", 20.0, SMOOTH_REFERENCE)
    print(f"\n## direction 20 s, RK3 1e-2; reference ripple "
          f"{direction_metrics(reference).steady_max_error * 1e3:.4f} mm/s")
    print(RIPPLE_HEADER)
    for max_step in (0.02, 0.018, 0.016, 0.015, 0.0125):
        result, cpu = run("direction", 20.0, rk3(1e-2, max_step))
        ripple_row(f"max step {max_step * 1e3:g} ms", result, reference, cpu)
    result, cpu = run("direction", 20.0, rk3(3e-2, 0.1))
    ripple_row("accuracy 3e-2, max step 100 ms", result, reference, cpu)
    result, cpu = run("direction", 20.0, None)
    ripple_row("chosen", result, reference, cpu)


#: (label, K_v [1/s], rate feed-forward) of :func:`mapper`: the former law, it with K_v
#: halved, and the default (K_v = 60 1/s with the feed-forward, pointing.py).
MAPPER_LAWS = (("K_v 200, no feed-forward (former default)", 200.0, False),
               ("K_v 100, no feed-forward", 100.0, False),
               ("K_v 100, feed-forward", 100.0, True),
               ("K_v 60, feed-forward (default)", 60.0, True))


def mapper() -> None:
    """Is the ripple's error the fast modes'? The direction run's ripple against its own
    reference at RK3 1e-2 for each mapper law of :data:`MAPPER_LAWS`, and the 60 s circle's
    cost (chosen integrator, and RK3 1e-1 / 0.1 s) and tracking with each."""
    for label, rate_gain, feed_forward in MAPPER_LAWS:
        controller = ControllerConfig(angle_mapper=AngleMapperConfig(
            rate_gain=rate_gain, rate_feed_forward=feed_forward))
        reference, _ = run("direction", 20.0, SMOOTH_REFERENCE, controller=controller)
        print(f"\n## direction 20 s, mapper {label}; reference ripple "
              f"{direction_metrics(reference).steady_max_error * 1e3:.4f} mm/s")
        print(RIPPLE_HEADER)
        for max_step in (0.02, 0.022, 0.025, 0.015):
            result, cpu = run("direction", 20.0, rk3(1e-2, max_step), controller=controller)
            ripple_row(f"RK3 1e-2, max step {max_step * 1e3:g} ms", result, reference, cpu)
    print("\n## circle 60 s by mapper law: the chosen integrator (its fastest rate at the "
          "end) and RK3 1e-1 / 0.1 s")
    print("| mapper | integrator | fastest rate [1/s] | evaluations | RMS error [mm] | "
          "max error [mm] | max abs alpha_P [rad] |\n|---|---|---|---|---|---|---|")
    for label, rate_gain, feed_forward in MAPPER_LAWS:
        controller = ControllerConfig(angle_mapper=AngleMapperConfig(
            rate_gain=rate_gain, rate_feed_forward=feed_forward))
        for name, config in (("chosen", None), ("RK3 1e-1, 0.1 s", rk3(1e-1, 0.1))):
            result, _ = run("circle", 60.0, config, controller=controller)
            m = circle_metrics(result)
            rates = result.statistics.get("rate_watch", {}).get("rates") or [float("nan")]
            print(f"| {label} | {name} | {rates[-1]:.0f} | "
                  f"{result.statistics['derivative_evaluations']} | {m.rms_error * 1e3:.3f} | "
                  f"{m.max_error * 1e3:.3f} | {m.max_abs_alpha_p:.3f} |", flush=True)


def fixed() -> None:
    """Fixed-step RK3 and error-controlled radau3 on the paper circle."""
    reference, _ = run("circle", 60.0, SMOOTH_REFERENCE)
    print("\n## circle 60 s against RK5 1e-8")
    print("| setting | evaluations | path, t <= 1 s [µm] | path, whole run [µm] |\n"
          "|---|---|---|---|")
    settings = {f"RK3 fixed {h * 1e3:g} ms": SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=h, accuracy=1e-2,
        use_error_control=False) for h in (0.01, 0.02, 0.022)}
    settings["radau3 1e-2, max step 0.06 s"] = SimulatorConfig(
        integration_scheme="radau3", max_step_size=0.06, accuracy=1e-2)
    for label, config in settings.items():
        result, _ = run("circle", 60.0, config)
        print(f"| {label} | {result.statistics['derivative_evaluations']} | "
              f"{path_gap(result, reference, 1.0) * 1e6:.0f} | "
              f"{path_gap(result, reference) * 1e6:.0f} |", flush=True)


def presets() -> None:
    """Each preset's direction run, the former fixed 20 ms max step against the chosen one,
    both against the preset's own reference."""
    for name in ("roboball2", "rt_g", "desk_toy"):
        params = RobotParams.preset(name)
        reference, _ = run("direction", 20.0, SMOOTH_REFERENCE, params=params)
        print(f"\n## {name} direction 20 s; reference ripple "
              f"{direction_metrics(reference).steady_max_error * 1e3:.4f} mm/s")
        print(RIPPLE_HEADER)
        for label, config in (("RK3 1e-2, max step 20 ms", rk3(1e-2, 0.02)),
                              ("chosen", None)):
            result, cpu = run("direction", 20.0, config, params=params)
            ripple_row(label, result, reference, cpu)


def desk_toy() -> None:
    """The desk toy's circle (20 s) at several settings against RK5 1e-8: up to 15 s (before
    its first keyhole passes) and over the whole run; evaluations for the 60 s circle at
    RK3's loosest accuracy."""
    params = RobotParams.preset("desk_toy")
    reference, _ = run("circle", 20.0, SMOOTH_REFERENCE, params=params)
    print(f"\n## desk_toy circle 20 s; keyhole passes of the reference at "
          f"{np.round(reference.keyhole_pass_times, 2).tolist()} s")
    print("| setting | evaluations | path, t <= 15 s [µm] | path at 20 s [µm] |\n"
          "|---|---|---|---|")
    settings = {"RK5 1e-9, max step 2 ms": SimulatorConfig(
        integration_scheme="runge_kutta5", max_step_size=0.002, accuracy=1e-9),
        "RK3 1e-4, max step 5 ms": rk3(1e-4, 0.005), "RK3 1e-2, max step 20 ms":
        rk3(1e-2, 0.02), "chosen": None}
    for label, config in settings.items():
        result = simulate("circle", duration=20.0, params=params, simulator_config=config,
                          log_scheme="periodic")
        end = float(np.linalg.norm(result.position[-1] - reference.position[-1]))
        print(f"| {label} | {result.statistics['derivative_evaluations']} | "
              f"{path_gap(result, reference, 15.0) * 1e6:.0f} | {end * 1e6:.0f} |", flush=True)
    result, cpu = run("circle", 60.0, rk3(1e-1, 0.05), params=params)
    print(f"\ncircle 60 s at RK3 1e-1, max step 0.05 s: "
          f"{result.statistics['derivative_evaluations']} evaluations, CPU {cpu:.2f} s "
          f"({60.0 / cpu:.1f}x), keyhole passes {len(result.keyhole_pass_times)}")


def saturated() -> None:
    """The 3 m/s run at several accuracies against RK3 at 1e-5 (the speed table's
    reference): how fast does it converge?"""
    scenario = SCENARIOS["3 m/s (saturated)"][0]
    reference, cpu = run(scenario, 5.0, SATURATED_REFERENCE)
    print(f"\n## 3 m/s, 5 s; reference RK3 1e-5: "
          f"{reference.statistics['derivative_evaluations']} evaluations, CPU {cpu:.0f} s, "
          f"tilt at its limit {reference.saturation['tilt']:.2f} s")
    limit = ControllerConfig().task_space.max_tilt
    near = np.mean(reference.beta[:, 0] >= limit - 1e-3)
    at = np.mean(reference.beta[:, 0] >= limit * (1 - 1e-9))
    print(f"reference samples at the tilt limit: {at * 100:.0f} %, within 1 mrad of it: "
          f"{near * 100:.0f} %")
    print("| setting | evaluations | path vs reference [µm] | tilt at its limit [s] |\n"
          "|---|---|---|---|")
    for label, config in (("RK3 1e-4, max step 5 ms", rk3(1e-4, 0.005)),
                          ("RK3 1e-3, max step 5 ms", rk3(1e-3, 0.005)),
                          ("chosen", None)):
        result = simulate(scenario, duration=5.0, simulator_config=config,
                          log_scheme="periodic")
        print(f"| {label} | {result.statistics['derivative_evaluations']} | "
              f"{path_gap(result, reference) * 1e6:.0f} | {result.saturation['tilt']:.2f} |",
              flush=True)


def saturated_presets(duration: float = 3.0) -> None:
    """The 3 m/s command on every preset (gains from the robot), the stage-1 anti-windup's
    fade (``TaskSpaceConfig.anti_windup_band`` 0.05) against the old switch (0): the chosen
    integrator against RK3 at 1e-4, both with 50 Hz loggers."""
    scenario = SCENARIOS["3 m/s (saturated)"][0]
    print(f"\n## 3 m/s, {duration:g} s, every preset: chosen vs RK3 1e-4\n"
          "| preset | anti_windup_band | evaluations chosen / RK3 1e-4 | path gap [µm] | "
          "tilt at its limit [s] | outcome |\n|---|---|---|---|---|---|")
    for name in PRESET_NAMES:
        params = RobotParams.preset(name)
        for band in (0.05, 0.0):
            controller = ControllerConfig.for_robot(params)
            controller.task_space = dataclasses.replace(controller.task_space,
                                                        anti_windup_band=band)
            chosen, tight = (simulate(scenario, duration=duration, params=params,
                                      controller=controller, simulator_config=config,
                                      log_scheme="periodic")
                             for config in (None, rk3(1e-4, 0.005)))
            print(f"| {name} | {band:g} | {chosen.statistics['derivative_evaluations']} / "
                  f"{tight.statistics['derivative_evaluations']} | "
                  f"{path_gap(chosen, tight) * 1e6:.0f} | {chosen.saturation['tilt']:.2f} / "
                  f"{tight.saturation['tilt']:.2f} | {chosen.outcome.status} |", flush=True)


def start_modes(params: RobotParams, scenario_name: str,
                controller: ControllerConfig) -> np.ndarray:
    """The eigenvalues [1/s] of a run's loop at its initial state."""
    scenario = resolve_scenario(scenario_name)
    controller = controller_with_mode(controller, task_space_mode_for(scenario.reference))
    diagram, simulator, _ = loop_simulator(params, scenario, None, controller)
    simulator.Initialize()
    # As integrator_choice.closed_loop_rate, all the eigenvalues.
    taylor = FirstOrderTaylorApproximation(diagram, simulator.get_context(),
                                           input_port_index=InputPortSelection.kNoInput,
                                           output_port_index=OutputPortSelection.kNoOutput)
    return np.linalg.eigvals(taylor.A())


def rk3_amplification(z):
    """RK3's amplification ``R(z) = 1 + z + z²/2 + z³/6`` of one step of ``ẋ = λx``,
    ``z = hλ``."""
    return 1.0 + z + z * z / 2.0 + z ** 3 / 6.0


def ripple_model() -> None:
    """The direction run's ripple error (steady_max_error against the robot's own RK5 1e-8
    reference) at RK3 1e-2 and several max steps, paper robot and RT-G (each with its own
    gains; the default mapper and session 6's, K_v 200 1/s without feed-forward): measured,
    and predicted from the first row by ``h⁴/|1 − R(hλ)|`` (λ the loop's fastest mode at
    the start, R RK3's amplification); ``K`` = error / (h⁴/|1 − R(hλ)|) in %/s⁴: constant
    along a robot's rows if the model holds, and what it is for each loop (a max-step rule
    from the eigenvalues alone would have to predict it)."""
    session6 = {"rate_gain": 200.0, "rate_feed_forward": False}
    for name, mapper, steps in (
            ("paper", None, (0.015, 0.018, 0.022, 0.025, 0.03)),
            ("rt_g", None, (0.015, 0.022, 0.026, 0.03, 0.035)),
            ("paper", session6, (0.0125, 0.015, 0.016, 0.018, 0.02)),
            ("rt_g", session6, (0.009, 0.0115, 0.013, 0.0145))):
        params = RobotParams.preset(name)
        controller = ControllerConfig.for_robot(params)
        if mapper:
            controller.angle_mapper = dataclasses.replace(controller.angle_mapper, **mapper)
        modes = start_modes(params, "direction", controller)
        fastest = modes[np.argmax(np.abs(modes))]
        reference, _ = run("direction", 20.0, SMOOTH_REFERENCE, params=params,
                           controller=controller)
        theirs = direction_metrics(reference).steady_max_error
        print(f"\n{name}, mapper {'K_v 200, no feed-forward (session 6)' if mapper else 'default'}"
              f", direction 20 s: fastest mode {fastest:.1f} 1/s at the start; "
              f"reference ripple {theirs * 1e3:.4f} mm/s\n")
        print("| max step [ms] | evaluations | off the reference (measured) | predicted from "
              "the first row | K [%/s⁴] |\n|---|---|---|---|---|")
        first = None
        for step in (*steps, None):
            result, _ = run("direction", 20.0, rk3(1e-2, step) if step else None,
                            params=params, controller=controller)
            h = step or result.statistics["max_step_size"]
            off = abs(direction_metrics(result).steady_max_error - theirs) / theirs
            shape = h ** 4 / abs(1.0 - rk3_amplification(h * fastest))
            first = first or (off, shape)
            label = f"{h * 1e3:.2f}" + ("" if step else " (chosen, at the start)")
            print(f"| {label} | {result.statistics['derivative_evaluations']} | "
                  f"{off * 100:.2f} % | {first[0] * shape / first[1] * 100:.2f} % | "
                  f"{off * 100 / shape:.3g} |", flush=True)


def desk_toy_settings() -> None:
    """The desk toy's 60 s circle at the chosen integrator and at other schemes/accuracies
    (max step 0.022 s): evaluations, CPU, real-time factor, the path against RK5 1e-8 over
    the first 15 s and the whole run, and the circle metrics' largest relative difference
    from the reference's (issue 17's bounds: 0.5 mm, 2 %); then the chosen run's steps per
    5 s and its keyhole passes (where the steps go)."""
    params = RobotParams.preset("desk_toy")
    reference, _ = run("circle", 60.0, SMOOTH_REFERENCE, params=params)
    theirs = metric_values(circle_metrics, reference)
    print(f"\n## desk_toy circle 60 s; reference RK5 1e-8 metrics "
          f"{ {k: round(v, 6) for k, v in theirs.items()} }\n| setting | evaluations | steps | "
          "CPU [s] | x real time (CPU) | path, t <= 15 s [µm] | path [µm] | worst metric |"
          "\n|---|---|---|---|---|---|---|---|")

    def config(scheme, accuracy):
        return SimulatorConfig(integration_scheme=scheme, accuracy=accuracy, max_step_size=0.022)
    settings = {"chosen": None, "RK3 4e-2": rk3(4e-2, 0.022), "RK3 1e-1": rk3(1e-1, 0.022),
                "Bogacki-Shampine 3 1e-2": config("bogacki_shampine3", 1e-2),
                "Bogacki-Shampine 3 4e-2": config("bogacki_shampine3", 4e-2),
                "Bogacki-Shampine 3 1e-1": config("bogacki_shampine3", 1e-1),
                "RK5 1e-3 (the loosest Drake runs RK5 at)": config("runge_kutta5", 1e-3),
                "radau3 1e-2, max step 0.05 s": SimulatorConfig(
                    integration_scheme="radau3", accuracy=1e-2, max_step_size=0.05)}
    chosen = None
    for label, setting in settings.items():
        result, cpu = run("circle", 60.0, setting, params=params)
        chosen = chosen or result
        ours = metric_values(circle_metrics, result)
        worst, name = max((abs(ours[k] - v) / abs(v), k) for k, v in theirs.items())
        print(f"| {label} | {result.statistics['derivative_evaluations']} | "
              f"{result.statistics['steps']} | {cpu:.2f} | {60.0 / cpu:.1f} | "
              f"{path_gap(result, reference, 15.0) * 1e6:.0f} | "
              f"{path_gap(result, reference) * 1e6:.0f} | {worst * 100:.2f} % ({name}) |",
              flush=True)
    counts, _ = np.histogram(chosen.step_samples["t"], bins=np.arange(0.0, 61.0, 5.0))
    passes = chosen.keyhole_pass_times
    first = f", the first at {passes[0]:.1f} s" if len(passes) else ""
    print(f"\nchosen: steps per 5 s {counts.tolist()}; {len(passes)} keyhole passes{first}")


def spar_rates(duration: float = 30.0) -> None:
    """Each preset's circle (gains from the robot): the RMS actuator rates after 20 s
    against the rolling rate ``v/r`` of the reference, the states whose error sets RK3's
    steps (``step_limit.py``)."""
    print(f"\n## circle {duration:g} s, t >= 20 s\n| preset | radius [m] | v/r [1/s] | "
          "RMS alpha_D_dot [rad/s] | RMS alpha_P_dot [rad/s] |\n|---|---|---|---|---|")
    for name in PRESET_NAMES:
        params = RobotParams.preset(name)
        result = simulate("circle", duration=duration, params=params)
        late = result.t >= 20.0
        rms = np.sqrt(np.mean(result.state[late][:, StateIndex.ALPHA_DOT] ** 2, axis=0))
        rolling = float(np.linalg.norm(result.v_ref[-1])) / params.radius
        print(f"| {name} | {params.radius:g} | {rolling:.2f} | {rms[0]:.2f} | {rms[1]:.2f} |",
              flush=True)


PARTS = {"sweep": sweep, "mapper": mapper, "fixed": fixed, "presets": presets,
         "desk_toy": desk_toy, "saturated": saturated, "saturated_presets": saturated_presets,
         "ripple_model": ripple_model, "desk_toy_settings": desk_toy_settings,
         "spar_rates": spar_rates}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("parts", nargs="*", help=f"any of {', '.join(PARTS)} (default: all)")
    args = parser.parse_args(argv)
    unknown = [part for part in args.parts if part not in PARTS]
    if unknown:
        parser.error(f"unknown parts {unknown}; allowed: {', '.join(PARTS)}")
    for part in args.parts or PARTS:
        PARTS[part]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
