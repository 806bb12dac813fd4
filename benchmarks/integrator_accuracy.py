"""How accurate is each integrator setting, and what does it cost? (issue 7)

Run from the repository root::

    python benchmarks/integrator_accuracy.py           # ~2 min
    python benchmarks/integrator_accuracy.py --quick   # circle and direction only

For each candidate ``SimulatorConfig`` and scenario, prints Drake's derivative evaluations, the
wall time, and the deviation from a tight reference run at the logged samples: position [m],
velocity [m/s], actuator angles [rad], and the seconds each limit was active
(``SimulationResult.saturation``), and the tightest tracking target as measured (circle: RMS
error; direction: the velocity ripple after 10 s). The scenarios are the two tracking
experiments (reference:
RK5, accuracy 1e-8, max step 5 ms) and two infeasible commands that drive the loop into its
torque and tilt limits, where the right-hand side is only piecewise smooth and the error
control works hardest (reference: RK3, accuracy 1e-5, max step 5 ms; tighter runs take
minutes).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake.metrics import circle_metrics, direction_metrics
from spherobot_drake.scenarios import CircleSpec, Scenario
from spherobot_drake.simulation import default_simulator_config, simulate

SMOOTH_REFERENCE = SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=0.005,
                                   accuracy=1e-8, use_error_control=True)
SATURATED_REFERENCE = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.005,
                                      accuracy=1e-5, use_error_control=True)

CANDIDATES = {
    "rk3 1e-3 (previous default)": SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=0.02, accuracy=1e-3),
    "rk3 3e-3": SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.02,
                                accuracy=3e-3),
    "rk3 1e-2 (default)": SimulatorConfig(integration_scheme="runge_kutta3",
                                          max_step_size=0.022, accuracy=1e-2),
    "rk3 3e-2": SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.02,
                                accuracy=3e-2),
    # simulate's own choice: rk3 1e-2 with the max step following the loop's rate.
    "chosen (rate's max step)": None,
}

#: name -> (scenario, duration [s], reference config)
SCENARIOS = {
    "circle": ("circle", 60.0, SMOOTH_REFERENCE),
    "direction": ("direction", 20.0, SMOOTH_REFERENCE),
    "3 m/s": (Scenario(name="3 m/s", reference="velocity", velocity=[2.1213, 2.1213],
                       duration=5.0), 5.0, SATURATED_REFERENCE),
    "0.2 m circle at 1 Hz": (Scenario(name="tight", reference="circle",
                                      circle=CircleSpec(radius=0.2, frequency=1.0,
                                                        centre=[-0.2, 0.0]),
                                      duration=3.0), 3.0, SATURATED_REFERENCE),
}


def run(scenario, duration: float, config: SimulatorConfig | None):
    start = time.perf_counter()
    result = simulate(scenario, duration=duration, simulator_config=config)
    return result, time.perf_counter() - start


def target_metric(name: str, result) -> str:
    """The scenario's tightest tracking target, as measured (``spherobot_drake.metrics``)."""
    if name == "circle":
        return f"RMS {circle_metrics(result).rms_error * 1e3:.3f} mm"
    if name == "direction":
        return f"ripple {direction_metrics(result).steady_max_error * 1e3:.3f} mm/s"
    return ""


def deviation(result, reference) -> dict[str, float]:
    """Largest differences from the reference at the common sample times."""
    assert np.array_equal(result.t, reference.t), "logs are sampled at the same times"
    return {
        "position_m": float(np.max(np.linalg.norm(result.position - reference.position,
                                                  axis=1))),
        "velocity_m_s": float(np.max(np.linalg.norm(result.velocity - reference.velocity,
                                                    axis=1))),
        "alpha_rad": float(np.max(np.abs(result.alpha - reference.alpha))),
        "saturation_s": max(abs(result.saturation[k] - reference.saturation[k])
                            for k in reference.saturation),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    default = default_simulator_config()
    print(f"default_simulator_config(): {default.integration_scheme}, accuracy "
          f"{default.accuracy}, max step {default.max_step_size} s")
    names = ["circle", "direction"] if args.quick else list(SCENARIOS)
    for name in names:
        scenario, duration, reference_config = SCENARIOS[name]
        reference, wall = run(scenario, duration, reference_config)
        print(f"\n# {name}, {duration:g} s (reference {reference_config.integration_scheme} "
              f"{reference_config.accuracy:g}: "
              f"{reference.statistics['derivative_evaluations']} evaluations, {wall:.1f} s; "
              f"saturation {reference.saturation}) {target_metric(name, reference)}")
        print(f"{'config':30s} {'evals':>7s} {'wall s':>7s} {'dpos m':>9s} {'dvel m/s':>9s} "
              f"{'dalpha rad':>10s} {'dsat s':>7s}  target metric")
        for label, config in CANDIDATES.items():
            result, wall = run(scenario, duration, config)
            d = deviation(result, reference)
            print(f"{label:30s} {result.statistics['derivative_evaluations']:7d} {wall:7.2f} "
                  f"{d['position_m']:9.2e} {d['velocity_m_s']:9.2e} {d['alpha_rad']:10.2e} "
                  f"{d['saturation_s']:7.3f}  {target_metric(name, result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
