"""The contact plant's speed (issue 14): the circle's real-time factor at 1 and 2 ms steps.

Run from the repository root::

    python benchmarks/contact_speed.py                  # 3 runs each (also: run.py --contact)
    python benchmarks/contact_speed.py --quick          # 1 run each
    python benchmarks/contact_speed.py --instructions   # also callgrind's count (~5 min)
    python benchmarks/contact_speed.py --compare /tmp/old   # against another checkout (1, 2 ms)

Prints the machine calibration (``run.py``'s), then for the paper's circle (20 s, point contact,
SAP) the real-time factor by wall clock and by this process's CPU time (the machine is
shared: CPU time moves ±40 % with the load, see the load average printed with the
calibration), the CPU per plant update, the contact plant alone per step, and the same run
with the controllers' states continuous (the loop before they were sampled). On glibc (Linux)
also the same circle in fresh processes, alternately with Drake's default allocator settings
and with :data:`TCACHE_TUNABLE` (glibc's per-thread cache of freed blocks enlarged: SAP builds
and frees a small system and context at every step, see :func:`print_tcache_rows`). With
``--instructions``: the instructions per 1 ms update of the whole run (``simulate``, loggers
and monitor included) counted by valgrind's callgrind, which does not depend on the load
(both settings on glibc), and where they go (:func:`instructions_breakdown`: the SAP solve,
the blocks, the log samples, the rest of the step, the allocator).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from pydrake.systems.analysis import Simulator, SimulatorConfig

import spherobot_drake
from spherobot_drake.contact_plant import ContactPlantConfig, ContactRobotPlant
from spherobot_drake.plants import PlantConfig

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from run import PLANT_TORQUE, print_calibration, spread  # noqa: E402, I001  (benchmarks/run.py)

CONTACT_DURATION = 20.0
#: Issue 14's speed target: the contact plant's circle at 1 ms at least this many times real
#: time (by CPU time).
TARGET_FACTOR = 3.0

#: glibc keeps up to 7 freed blocks of each small size per thread for reuse (its "tcache");
#: SAP's step allocates and frees more than that (drake 1.51's SapSolver builds a SapModel
#: system and two contexts per solve), so most of them go through malloc's slower bins.
#: ``GLIBC_TUNABLES`` must be set before the process starts; the physics is the same (the
#: allocator only changes where blocks live). It lets each thread hold up to 1000 freed
#: blocks per size (at most ~64 MB if every size class filled up).
TCACHE_TUNABLE = "glibc.malloc.tcache_count=1000"


def contact_circle_runs(repeats: int, time_step: float = 1e-3,
                        simulator_config: SimulatorConfig | None = None, *,
                        sample_controllers: bool = True, log_period: float = 0.02,
                        ) -> tuple[list[float], list[float], object]:
    """Wall and CPU seconds of the circle on the contact plant (point contact, SAP), and the
    last run's result. ``simulator_config``: the integrator (default: the run's own choice);
    ``sample_controllers``: ``ContactPlantConfig.sample_controllers``; ``log_period`` [s]
    (0: a sample at every update)."""
    plant = PlantConfig(kind="contact", contact=ContactPlantConfig(
        time_step=time_step, sample_controllers=sample_controllers))
    walls, cpus, result = [], [], None
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = spherobot_drake.simulate("circle", duration=CONTACT_DURATION, plant=plant,
                                          simulator_config=simulator_config,
                                          log_period=log_period)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - start_cpu)
        if not result.completed:
            raise RuntimeError(f"contact circle run did not complete: {result.message}")
    return walls, cpus, result


def contact_plant_alone_us(repeats: int) -> list[float]:
    """µs per 1 ms step of the contact plant alone under a fixed torque (CPU time)."""
    values = []
    for _ in range(repeats):
        plant = ContactRobotPlant()
        simulator = Simulator(plant)
        plant.GetInputPort("actuation").FixValue(simulator.get_mutable_context(),
                                                 np.array(PLANT_TORQUE))
        simulator.Initialize()
        start = time.process_time()
        simulator.AdvanceTo(2.0)
        values.append((time.process_time() - start) / 2000 * 1e6)
    return values


def print_contact_rows(runs: int) -> None:
    """The contact plant's rows (``python benchmarks/contact_speed.py``, ``run.py --contact``).

    Per plant step the loop does one ``MultibodyPlant`` (SAP) step and one evaluation of the
    controllers: their own states (stage 1's integral, the angle mapper's) are sampled at the
    plant's step (``ContactPlantConfig.sample_controllers``, the default;
    ``control/sampled_state.py``), so the integrator has no state to carry. Before
    (``sample_controllers=False``) the run's explicit RK3 integrated them between the updates:
    3 derivative evaluations per step, each evaluating stage 1 and the mapper, and the log
    took a sample at every update (the resampled logging's every step). The rows give the
    real-time factors, the CPU per plant update, the plant alone's share of it, and the
    before/after ratio and path difference of the same run."""
    print(f"\n# contact plant (issue 14): circle, {CONTACT_DURATION:g} s simulated, point "
          f"contact, SAP, {runs} runs")
    per_step, results, cpu = {}, {}, {}
    for step in (1e-3, 2e-3):
        walls, cpus, result = contact_circle_runs(runs, step)
        stats = result.statistics
        updates = stats["plant_updates"]
        per_step[step] = statistics.median(cpus) / updates * 1e6
        results[step], cpu[step] = result, statistics.median(cpus)
        print(f"time step {1e3 * step:g} ms (controllers sampled at the plant's step): wall "
              f"[s] {spread(walls)}")
        print(f"  real-time factor, wall [x]: {spread([CONTACT_DURATION / w for w in walls])}")
        print(f"  real-time factor, CPU time of this process [x]: "
              f"{spread([CONTACT_DURATION / c for c in cpus])}")
        print(f"  {updates} plant updates, {stats['steps']} integrator steps, "
              f"{stats['derivative_evaluations']} derivative evaluations; CPU per plant "
              f"update {per_step[step]:.0f} µs; log {stats['log_scheme']}")
        if step == 1e-3:
            factor = CONTACT_DURATION / statistics.median(cpus)
            print(f"  issue 14's target, >= {TARGET_FACTOR:g}x at 1 ms (<= "
                  f"{1e3 / TARGET_FACTOR:.0f} µs per update): "
                  f"{'met' if factor >= TARGET_FACTOR else 'not met'} by this process's CPU "
                  f"({factor:.2f}x; CPU time moves with the machine's load: see the "
                  f"calibration above)")
    alone = contact_plant_alone_us(runs)
    share = 100 * statistics.median(alone) / per_step[1e-3]
    print(f"contact plant alone, µs (CPU) per 1 ms step: {spread(alone)}; its share of the "
          f"closed loop's CPU per 1 ms step: {share:.0f} %")
    print("before, at 1 ms: controllers' states continuous (sample_controllers=False, RK3 "
          "between the updates), against the default of the same run:")
    for label, log_period in (("logged every 20 ms", 0.02),
                              ("logged at every update (as the resampled log did)", 0.0)):
        walls, cpus, result = contact_circle_runs(runs, 1e-3, sample_controllers=False,
                                                  log_period=log_period)
        stats = result.statistics
        line = (f"  {label}: real-time factor, CPU [x] "
                f"{spread([CONTACT_DURATION / c for c in cpus])}; "
                f"{stats['derivative_evaluations'] / stats['plant_updates']:g} derivative "
                f"evaluations per update; CPU before/after "
                f"{statistics.median(cpus) / cpu[1e-3]:.2f}")
        if log_period > 0.0:
            gap = np.linalg.norm(result.position - results[1e-3].position, axis=1)
            line += f"; largest distance from the default's path {gap.max() * 1e6:.1f} µm"
        print(line)

def glibc() -> bool:
    """Whether this Python runs on glibc (where ``GLIBC_TUNABLES`` applies)."""
    return platform.libc_ver()[0] == "glibc"


def _with_tunable(env: dict[str, str]) -> dict[str, str]:
    present = env.get("GLIBC_TUNABLES", "")
    return {**env, "GLIBC_TUNABLES": f"{present}:{TCACHE_TUNABLE}" if present
            else TCACHE_TUNABLE}


#: One circle on the contact plant in a fresh process, with whatever ``spherobot_drake`` is on
#: its path (this checkout's or another's: :func:`print_comparison`), after a short warm-up run;
#: prints CPU [s] and plant updates as JSON. Arguments: time step [s], duration [s].
_CHILD_CIRCLE = """
import json, sys, time
import spherobot_drake
from spherobot_drake.contact_plant import ContactPlantConfig
from spherobot_drake.plants import PlantConfig
step, duration = float(sys.argv[1]), float(sys.argv[2])
plant = PlantConfig(kind="contact", contact=ContactPlantConfig(time_step=step))
spherobot_drake.simulate("circle", duration=0.05, plant=plant)
start = time.process_time()
result = spherobot_drake.simulate("circle", duration=duration, plant=plant)
print(json.dumps({"cpu": time.process_time() - start,
                  "updates": result.statistics["plant_updates"]}))
"""
ROOT = pathlib.Path(__file__).resolve().parents[1]


def _circle_in_child(tunable: bool, time_step: float, duration: float | None = None,
                     tree: pathlib.Path = ROOT) -> dict:
    """One circle (``duration`` [s], default :data:`CONTACT_DURATION`) in a fresh process on
    the checkout ``tree``: ``{"cpu": s, "updates": n}``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    completed = subprocess.run(
        [sys.executable, "-c", _CHILD_CIRCLE, str(time_step),
         str(CONTACT_DURATION if duration is None else duration)], check=True,
        capture_output=True, text=True, cwd=tree, env=_with_tunable(env) if tunable else env)
    return json.loads(completed.stdout.splitlines()[-1])


def print_comparison(other: pathlib.Path, pairs: int, duration: float = 10.0,
                     steps: tuple[float, ...] = (1e-3, 2e-3)) -> None:
    """This checkout against ``other`` (e.g. ``git worktree add /tmp/old <commit>``): the
    circle at each time step in ``steps`` [s], ``duration`` [s], in fresh processes, the two
    alternately (``pairs`` pairs per step; the load drifts, so compare within a pair): CPU
    per update, the real-time factors and the ratio."""
    print(f"\n# this checkout against {other}: circle {duration:g} s, fresh processes, "
          f"alternately, {pairs} pairs per time step")
    for step in steps:
        ratios, mine_rtf, theirs_rtf = [], [], []
        print(f"time step {1e3 * step:g} ms:")
        for _ in range(pairs):
            mine = _circle_in_child(False, step, duration)
            theirs = _circle_in_child(False, step, duration, other)
            ratios.append(theirs["cpu"] / mine["cpu"])
            mine_rtf.append(duration / mine["cpu"])
            theirs_rtf.append(duration / theirs["cpu"])
            print(f"  CPU per update: this {mine['cpu'] / mine['updates'] * 1e6:.1f} µs "
                  f"({mine_rtf[-1]:.2f}x), other "
                  f"{theirs['cpu'] / theirs['updates'] * 1e6:.1f} µs ({theirs_rtf[-1]:.2f}x)"
                  f"; other / this {ratios[-1]:.3f}")
        print(f"  {1e3 * step:g} ms, median of {pairs}: other / this "
              f"{statistics.median(ratios):.3f}; real-time factor by CPU this "
              f"{statistics.median(mine_rtf):.2f}x, other {statistics.median(theirs_rtf):.2f}x")


def print_tcache_rows(runs: int) -> None:
    """The circle at 1 and 2 ms in fresh processes, default allocator settings and
    :data:`TCACHE_TUNABLE` alternately (``runs`` pairs; the load drifts, so compare within
    a pair): real-time factors by CPU and the CPU ratio default / tunable."""
    if not glibc():
        print("(no glibc: the tcache rows are skipped)")
        return
    print(f"same circle in fresh processes, alternately with default allocator settings and "
          f"GLIBC_TUNABLES={TCACHE_TUNABLE} ({runs} pairs):")
    for step in (1e-3, 2e-3):
        default, tuned = [], []
        for _ in range(runs):
            default.append(_circle_in_child(False, step))
            tuned.append(_circle_in_child(True, step))
        updates = tuned[-1]["updates"]
        ratios = [a["cpu"] / b["cpu"] for a, b in zip(default, tuned)]
        print(f"  {1e3 * step:g} ms: real-time factor, CPU [x] default "
              f"{spread([CONTACT_DURATION / r['cpu'] for r in default])}; with the tunable "
              f"{spread([CONTACT_DURATION / r['cpu'] for r in tuned])}; CPU per update "
              f"{statistics.median(r['cpu'] for r in default) / updates * 1e6:.0f} -> "
              f"{statistics.median(r['cpu'] for r in tuned) / updates * 1e6:.0f} µs; CPU "
              f"default / tunable per pair {', '.join(f'{x:.2f}' for x in ratios)}")


_CHILD = "SPHEROBOT_CONTACT_SPEED_CHILD"


def _instrumented_circle(duration: float) -> None:
    """Run under callgrind: instrumentation on around one ``simulate`` of ``duration`` [s]
    (after a warm-up run)."""
    spherobot_drake.simulate("circle", duration=0.01, plant="contact")
    control = ["callgrind_control", "-i"]
    subprocess.run([*control, "on", str(os.getpid())], check=True, capture_output=True)
    spherobot_drake.simulate("circle", duration=duration, plant="contact")
    subprocess.run([*control, "off", str(os.getpid())], check=True, capture_output=True)


def _instructions(duration: float, tunable: bool, parts: bool = False):
    """Instructions of one instrumented ``simulate`` of ``duration`` [s]; with ``parts``
    also ``{part: instructions}`` (:func:`parts_of_profile`)."""
    env = {**os.environ, _CHILD: "1"}
    with tempfile.TemporaryDirectory() as folder:
        out = f"{folder}/callgrind.out"
        completed = subprocess.run(
            ["valgrind", "--tool=callgrind", "--instr-atstart=no",
             f"--callgrind-out-file={out}", sys.executable, __file__, "--child", str(duration)],
            capture_output=True, text=True, env=_with_tunable(env) if tunable else env,
            check=True)
        total = int(re.search(r"Collected : (\d+)", completed.stderr).group(1))
        if not parts:
            return total
        profile = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100",
                                  out], capture_output=True, text=True, check=True).stdout
    return total, parts_of_profile(profile)


#: Where an update's instructions go: part -> the function whose inclusive count it is (the
#: first, outermost entry of ``callgrind_annotate --inclusive=yes`` whose name starts so).
PROFILE_FUNCTIONS = {
    "step": "drake::systems::Simulator<double>::AdvanceTo(",
    "discrete updates": "drake::systems::Simulator<double>::HandleDiscreteUpdate(",
    "MultibodyPlant step": "drake::multibody::MultibodyPlant<double>::CalcStepDiscrete(",
    "SAP solve": "drake::multibody::contact_solvers::internal::SapSolver<double>::"
                 "SolveWithGuess(",
    "blocks (the plant's actuation)": "drake::multibody::MultibodyPlant<double>::"
                                      "EvalActuationInput(",
    "log samples": "drake::systems::Simulator<double>::HandlePublish(",
    "malloc": "./malloc/./malloc/malloc.c:malloc ",
    "free": "./malloc/./malloc/malloc.c:free ",
}


def parts_of_profile(profile: str) -> dict[str, int]:
    """``{part: inclusive instructions}`` of :data:`PROFILE_FUNCTIONS` in the text of
    ``callgrind_annotate --inclusive=yes`` (0 for a function that is not there). A name
    followed by ``'2`` (a recursive entry, counted in the outer one) is skipped."""
    counts = {}
    for line in profile.splitlines():
        match = re.match(r"\s*([\d,]+) \([ \d.]+%\)\s+(?:\?\?\?:)?(.*)$", line)
        if match is None:
            continue
        name = match.group(2)
        for part, function in PROFILE_FUNCTIONS.items():
            if part not in counts and name.startswith(function) and "'" not in name.split(
                    ")")[-1].split("[")[0]:
                counts[part] = int(match.group(1).replace(",", ""))
    return {part: counts.get(part, 0) for part in PROFILE_FUNCTIONS}


def instructions_breakdown(short: float = 0.1, long: float = 0.5) -> dict[str, float]:
    """Instructions per 1 ms update of the contact circle (as :func:`instructions_per_update`:
    a ``long`` run minus a ``short`` one [s]) and of its parts: ``"total"``, the simulator's
    step (``AdvanceTo``) and in it the discrete updates, the ``MultibodyPlant``'s step, its
    SAP solve, the blocks' evaluation pulled by the plant's actuation (at a log sample the
    loggers pull it first: that share is in the log samples'), the log samples;
    ``"rest of the step"``: the step outside the updates and the log samples (the run
    monitor, the next update time, the time advance); ``"malloc + free"``: glibc's
    allocator, wherever it is called (overlaps the others). Empty without valgrind."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        return {}
    (total_long, long_parts), (total_short, short_parts) = (
        _instructions(long, False, parts=True), _instructions(short, False, parts=True))
    updates = round((long - short) / 1e-3)
    per = {part: (long_parts[part] - short_parts[part]) / updates for part in long_parts}
    return {"total": (total_long - total_short) / updates,
            "step": per["step"], "discrete updates": per["discrete updates"],
            "MultibodyPlant step": per["MultibodyPlant step"], "SAP solve": per["SAP solve"],
            "blocks (the plant's actuation)": per["blocks (the plant's actuation)"],
            "log samples": per["log samples"],
            "rest of the step": per["step"] - per["discrete updates"] - per["log samples"],
            "malloc + free": per["malloc"] + per["free"]}


def print_breakdown() -> None:
    """The rows of :func:`instructions_breakdown` (``--instructions``)."""
    parts = instructions_breakdown()
    if parts:
        print("  per update (k instructions): " + "; ".join(
            f"{part} {value / 1e3:.0f}" for part, value in parts.items()))


def instructions_per_update(short: float = 0.1, long: float = 0.5,
                            tunable: bool = False) -> float:
    """Instructions per 1 ms update of the circle on the contact plant, the whole run
    (``simulate``: loggers, monitor and the run's bookkeeping): the difference of a ``long``
    and a ``short`` run [s] over the updates between them (so the fixed costs cancel);
    ``tunable``: with :data:`TCACHE_TUNABLE` (callgrind runs the program's own allocator).
    NaN without valgrind."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        return float("nan")
    return ((_instructions(long, tunable) - _instructions(short, tunable))
            / round((long - short) / 1e-3))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one run each")
    parser.add_argument("--instructions", action="store_true",
                        help="also count instructions per update under valgrind (minutes)")
    parser.add_argument("--child", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--compare", type=pathlib.Path, metavar="CHECKOUT",
                        help="only: this checkout against another one (its repository root), "
                             "alternating 10 s circles at 1 and 2 ms in fresh processes")
    parser.add_argument("--pairs", type=int, default=7, help="pairs for --compare (7)")
    args = parser.parse_args(argv)
    if args.child is not None and os.environ.get(_CHILD):
        _instrumented_circle(args.child)
        return 0
    runs = 1 if args.quick else 3
    print_calibration()
    if args.compare is not None:
        print_comparison(args.compare.resolve(), args.pairs)
        return 0
    print_contact_rows(runs)
    print_tcache_rows(runs)
    if args.instructions:
        line = (f"instructions per 1 ms update (callgrind, the whole run): "
                f"{instructions_per_update() / 1e3:.0f} k")
        if glibc():
            line += f"; with the tunable {instructions_per_update(tunable=True) / 1e3:.0f} k"
        print(line)
        print_breakdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
