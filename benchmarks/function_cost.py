"""Instructions of the blocks' functions in one fresh evaluation of the circle (issue 17).

Run from the repository root::

    python benchmarks/function_cost.py     # the table (valgrind, 1-3 min)

The circle's closed loop of ``benchmarks/evaluation_cost.py`` is evaluated once at a new
state while a profile hook records each call of the functions of :data:`FUNCTIONS` and the
block methods of :data:`METHODS`, with its arguments. Then each function's calls are made
again with those arguments, ``count`` times over under ``valgrind --tool=callgrind``
(instrumentation on around the calls only), and the table prints, largest first, the
instructions per evaluation (the empty loop's subtracted), the calls per evaluation and
the mean per call. The whole fresh evaluation is measured the same way (at two states
taken alternately, so no cache can help).

Caveats: a function's count includes the functions it calls (the rows overlap) and the
replay's own call with keyword arguments (a few hundred instructions); a replayed
block method reads cached values where the loop computes them (the plant's
``DoCalcTimeDerivatives`` gets its actuation from Drake's cache): those rows say
"(inputs cached)". ``_equations_at`` is measured both as a miss (the model's cache
cleared before the call: the evaluation's first call) and as a hit (its later calls).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pathlib
import re
import shutil
import subprocess
import sys

from spherobot_drake.control import port_values

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import evaluation_cost  # noqa: E402 (benchmarks/: the circle's loop and its states)

_CHILD = "SPHEROBOT_FUNCTION_COST_CHILD"

#: The numerical core and the blocks' laws: ``(module, function)``.
FUNCTIONS = (
    ("spherobot_drake.dynamics", "_equations_at"),
    ("spherobot_drake.reduced_equations", "reduced_equations"),
    ("spherobot_drake.reduced_equations", "actuator_reduction"),
    ("spherobot_drake.reduced_equations", "body_load"),
    ("spherobot_drake.reduced_equations", "joint_friction_scalar"),
    ("spherobot_drake.rotations", "rotation_rows"),
    ("spherobot_drake.dynamics", "state_derivatives"),
    ("spherobot_drake.dynamics", "_accelerations"),
    ("spherobot_drake.dynamics", "pfl_torque"),
    ("spherobot_drake.control.actuator_loop", "pd_command"),
    ("spherobot_drake.control.actuator_loop", "saturate_torque"),
    ("spherobot_drake.control.pointing", "pointing_law"),
    ("spherobot_drake.control.pointing", "sweep_damping"),
    ("spherobot_drake.control.tilt", "tilt_vector_pair"),
    ("spherobot_drake.control.tilt", "_tilt_pair"),
    ("spherobot_drake.control.port_values", "finite_scalars"),
    ("spherobot_drake.control.port_values", "shared_finite_scalars"),
)

#: Block methods (by name, any block that has one): the memos' computations (``_calc_law``,
#: ``_calc_mapping``, ``_demanded``) and the plant's derivative.
METHODS = ("_calc_law", "_calc_mapping", "_demanded", "DoCalcTimeDerivatives")

#: Functions with a one-entry cache that the evaluation's first call fills and its later
#: calls hit: label -> what empties it (given the first call's keyword arguments).
_ONE_ENTRY_CACHES = {
    "dynamics._equations_at": lambda kwargs: setattr(kwargs["model"], "_last_equations", None),
    "port_values.shared_finite_scalars": lambda kwargs: port_values.forget_shared_scalars(),
}

#: Rows whose replay reads values the loop computes (Drake's caches, the block memos).
_CACHED = ("DoCalcTimeDerivatives",)


def _functions() -> dict:
    """code object -> ``"module.function"`` for :data:`FUNCTIONS`."""
    codes = {}
    for module, name in FUNCTIONS:
        codes[getattr(importlib.import_module(module), name).__code__] = (
            f"{module.rsplit('.', 1)[-1]}.{name}")
    return codes


def captured_calls(diagram, context, derivatives, state) -> dict[str, list]:
    """One fresh evaluation of ``diagram`` at ``state = (time, x)`` into ``derivatives``
    (which must outlive the replays: the plant's captured argument is part of it): label ->
    ``[callable, [keyword arguments of each call]]`` for every function of
    :data:`FUNCTIONS` and block method of :data:`METHODS` it called."""
    codes = _functions()
    calls: dict[str, list] = {}

    def hook(frame, event, arg) -> None:
        if event != "call":
            return
        code = frame.f_code
        label = codes.get(code)
        if label is not None:
            function = getattr(importlib.import_module(frame.f_globals["__name__"]),
                               code.co_name)
            names = code.co_varnames[:code.co_argcount + code.co_kwonlyargcount]
        elif code.co_name in METHODS and "self" in frame.f_locals:
            owner = frame.f_locals["self"]
            label = f"{owner.get_name()}.{code.co_name}"
            function = getattr(owner, code.co_name)
            names = code.co_varnames[1:code.co_argcount]
        else:
            return
        calls.setdefault(label, [function, []])[1].append(
            {n: frame.f_locals[n] for n in names})

    context.SetTimeAndContinuousState(*state)
    sys.setprofile(hook)
    try:
        diagram.CalcTimeDerivatives(context, derivatives)
    finally:
        sys.setprofile(None)
    return calls


def _replays(diagram, context, states) -> list[tuple[str, int, object]]:
    """``(label, calls per evaluation, a callable of no arguments)`` for each measured row,
    the fresh evaluation first."""
    derivatives = diagram.AllocateTimeDerivatives()
    (t0, x0), (t1, x1) = states[0], states[1]
    flip = [False]

    def fresh() -> None:
        flip[0] = not flip[0]
        context.SetTimeAndContinuousState(*((t0, x0) if flip[0] else (t1, x1)))
        diagram.CalcTimeDerivatives(context, derivatives)

    rows = [("fresh evaluation (whole loop)", 1, fresh)]
    for label, (function, arguments) in captured_calls(diagram, context, derivatives,
                                                       states[2]).items():
        forget = _ONE_ENTRY_CACHES.get(label)
        if forget is not None:  # the first call misses the cache, the later ones hit it
            (first, *later) = arguments

            def miss(function=function, kwargs=first, forget=forget) -> None:
                forget(kwargs)
                function(**kwargs)

            rows.append((f"{label} (miss)", 1, miss))
            arguments, label = later, f"{label} (hit)"
        cached = " (inputs cached)" if label.endswith(_CACHED) else ""
        rows.append((label + cached, len(arguments), _every_call(function, arguments)))
    return rows


def _every_call(function, arguments: list[dict]):
    """A callable of no arguments that calls ``function`` once with each of ``arguments``
    (the evaluation's calls, in their order)."""
    def replay() -> None:
        for kwargs in arguments:
            function(**kwargs)
    return replay


def _child(count: int) -> None:
    """Run under callgrind: one dump per row (``row<i>``), the empty loop as ``row-1``; the
    rows' labels and calls printed as lines ``<i>\\t<calls>\\t<label>``."""
    diagram, context, states = evaluation_cost.circle_loop_and_states(4)
    rows = [("empty loop", 0, lambda: None), *_replays(diagram, context, states)]
    control = ["callgrind_control"]
    pid = str(os.getpid())
    for index, (label, calls, replay) in enumerate(rows, start=-1):
        for _ in range(10):
            replay()
        subprocess.run([*control, "-i", "on", pid], check=True, capture_output=True)
        for _ in range(count):
            replay()
        subprocess.run([*control, "-i", "off", pid], check=True, capture_output=True)
        subprocess.run([*control, "-d", f"row{index}", pid], check=True, capture_output=True)
        print(f"{index}\t{calls}\t{label}", flush=True)


def function_instructions(count: int = 300) -> list[tuple[str, int, float]]:
    """``(label, calls per evaluation, instructions per evaluation)`` of every row, counted
    by callgrind (empty without valgrind)."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        return []
    out = pathlib.Path(f"/tmp/function_cost.{os.getpid()}.callgrind")
    try:
        completed = subprocess.run(
            ["valgrind", "--tool=callgrind", "--instr-atstart=no",
             f"--callgrind-out-file={out}", sys.executable, __file__, "--child", str(count)],
            capture_output=True, text=True, env={**os.environ, _CHILD: "1"}, check=True)
        totals = {}
        for dump in out.parent.glob(out.name + ".*"):
            text = dump.read_text()
            row = re.search(r"^desc: Trigger: .*?row(-?\d+)\s*$", text, re.M)
            total = re.search(r"^totals: (\d+)", text, re.M)
            if row and total:
                totals[int(row.group(1))] = int(total.group(1))
    finally:
        for dump in out.parent.glob(out.name + "*"):
            dump.unlink()
    empty = totals[-1]
    rows = []
    for line in completed.stdout.splitlines():
        index, calls, label = line.split("\t")
        if int(index) >= 0:
            rows.append((label, int(calls), (totals[int(index)] - empty) / count))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=300, help="calls per row (300)")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child)
        return 0
    rows = function_instructions(args.count)
    if not rows:
        print("valgrind (callgrind) is not installed: nothing to count")
        return 0
    (label, _, whole), rest = rows[0], rows[1:]
    print(f"# one fresh evaluation of the circle's loop: {whole / 1e3:.1f} k instructions")
    print(f"{'function':58s} {'k / call':>9s} {'calls':>6s} {'k / evaluation':>15s}")
    for label, calls, per_evaluation in sorted(rest, key=lambda row: -row[2]):
        print(f"{label:58s} {per_evaluation / calls / 1e3:9.2f} {calls:6d} "
              f"{per_evaluation / 1e3:15.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
