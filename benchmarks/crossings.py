"""Python <-> Drake crossings of the circle's closed loop (issue 17): how many, and what each costs.

Run from the repository root::

    python benchmarks/crossings.py                 # counts per evaluation and per step (~10 s)
    python benchmarks/crossings.py --instructions  # also each kind's cost (valgrind, ~2 min)

Counts: ``sys.setprofile`` sees every Python function that C++ calls (Drake calling a block:
an output port's calc, ``DoCalcTimeDerivatives``, the run monitor) and every C function a
block calls (a port's ``Eval``, ``SetFromVector``...), counted per fresh derivative evaluation
(``evaluation_cost.py``'s ``fresh`` mode, its 40 states) and per integrator step of the
circle from 1 to 3 s (``simulate``'s integrator, run monitor and step recorder). A stateless
Python block's ``DoCalcTimeDerivatives`` that Drake asks for and finds not defined runs no
Python and is not counted here (``--instructions``: its cost per stage).

``--instructions`` counts, under ``valgrind --tool=callgrind``, 2000 of each kind of
crossing on a two-block diagram, with the context's wrappers held as ``simulate`` holds them
(``spherobot_drake/context_views.py``) and with none held (pybind then makes and frees the
wrappers at each call), and prints instructions per crossing.
"""

from __future__ import annotations

import argparse
import collections
import pathlib
import sys

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import evaluation_cost  # noqa: E402 (benchmarks/evaluation_cost.py)
from callgrind import callgrind_instructions, instrumented  # noqa: E402

from spherobot_drake.context_views import hold_context_views  # noqa: E402

_CHILD = "SPHEROBOT_CROSSINGS_CHILD"


class Tally:
    """A ``sys.setprofile`` hook: ``calls_in`` counts ``(C caller, Python function)`` entered
    from C++, ``calls_out`` the ``(Python caller, C function)`` calls of Drake's bindings."""

    def __init__(self) -> None:
        self.calls_in: collections.Counter = collections.Counter()
        self.calls_out: collections.Counter = collections.Counter()
        self._stack: list = []

    def __call__(self, frame, event, arg) -> None:
        stack = self._stack
        if event == "call":
            if stack and stack[-1] is not None:
                self.calls_in[_name(frame)] += 1
            stack.append(None)
        elif event == "c_call":
            name = getattr(arg, "__qualname__", "")
            stack.append(name)
            if name.startswith("PyCapsule."):  # a pybind11 function: Drake's bindings
                self.calls_out[f"{_name(frame)} -> {name[10:]}"] += 1
        elif event in ("return", "c_return", "c_exception") and stack:
            stack.pop()

    def __enter__(self) -> Tally:
        self._stack = ["<C++>"]  # the outermost call comes from C++ (the simulator)
        sys.setprofile(self)
        return self

    def __exit__(self, *exc) -> None:
        sys.setprofile(None)


def _name(frame) -> str:
    return f"{pathlib.Path(frame.f_code.co_filename).stem}.{frame.f_code.co_qualname}"


def per_evaluation(count: int = 40) -> tuple[Tally, int]:
    """The crossings of ``count`` fresh evaluations (``evaluation_cost.evaluate``)."""
    diagram, context, states = evaluation_cost.circle_loop_and_states()
    evaluation_cost.evaluate(diagram, context, states, "fresh", 5)
    with Tally() as tally:
        evaluation_cost.evaluate(diagram, context, states, "fresh", count)
    for name in [name for name in tally.calls_out if name.startswith("evaluation_cost.")]:
        del tally.calls_out[name]  # the harness's own calls (set the state, evaluate)
    return tally, count


def per_step(start: float = 1.0, end: float = 3.0) -> tuple[Tally, int]:
    """The crossings of the circle's integrator steps from ``start`` to ``end`` [s]."""
    simulator = evaluation_cost.circle_simulator("first stage", end + 1.0)
    simulator.AdvanceTo(start)
    steps = simulator.get_num_steps_taken()
    with Tally() as tally:
        simulator.AdvanceTo(end)
    return tally, simulator.get_num_steps_taken() - steps


def print_tally(title: str, tally: Tally, count: int) -> None:
    print(f"\n# {title}")
    for label, counter in (("Drake calls Python", tally.calls_in),
                           ("Python calls Drake", tally.calls_out)):
        print(f"{label}: {sum(counter.values()) / count:.2f}")
        for name, calls in counter.most_common():
            print(f"  {calls / count:6.2f}  {name}")


# --- what one crossing costs -----------------------------------------------------------
class _Source(LeafSystem):
    """Two time-dependent 13-vector outputs: one writes an entry, one does nothing."""

    def __init__(self) -> None:
        super().__init__()
        time = {self.time_ticket()}
        self.DeclareContinuousState(13)
        self.written = self.DeclareVectorOutputPort("written", 13, self._write, time)
        self.empty = self.DeclareVectorOutputPort("empty", 13, lambda context, output: None,
                                                  time)

    def _write(self, context, output) -> None:
        output.SetAtIndex(0, 1.0)


class _Sink(LeafSystem):
    def __init__(self) -> None:
        super().__init__()
        self.written = self.DeclareVectorInputPort("written", 13)
        self.empty = self.DeclareVectorInputPort("empty", 13)


#: Each kind of crossing: a loop body of 2000 repetitions (see :func:`_kind_child`).
KINDS = ("loop", "SetTime", "Eval (cached)", "SetTime + Eval (empty calc)",
         "get_time", "get_continuous_state_vector", "CopyToVector", "SetFromVector (13)",
         "SetAtIndex", "is_out_of_date")


def _kind_child(kind: str, count: int, held: bool) -> None:
    """Run under callgrind: ``count`` crossings of ``kind``, instrumented; ``held``: the
    context's wrappers held (``context_views``)."""
    builder = DiagramBuilder()
    source, sink = builder.AddSystem(_Source()), builder.AddSystem(_Sink())
    builder.Connect(source.written, sink.written)
    builder.Connect(source.empty, sink.empty)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    views = hold_context_views(diagram, root) if held else None  # noqa: F841 (kept)
    sink_context = sink.GetMyContextFromRoot(root)
    if kind in ("loop", "SetTime", "Eval (cached)", "SetTime + Eval (empty calc)"):
        # (No wrapper of the source's context here: only what the views hold, if any.)
        bodies = {
            "loop": lambda k: None,
            "SetTime": lambda k: root.SetTime(k * 1e-3),
            "Eval (cached)": lambda k: sink.written.Eval(sink_context),
            "SetTime + Eval (empty calc)": lambda k: (root.SetTime(k * 1e-3),
                                                      sink.empty.Eval(sink_context)),
        }
    else:
        source_context = source.GetMyContextFromRoot(root)
        vector = source_context.get_continuous_state_vector()
        output = source.written.Allocate().get_mutable_value()
        values, entry = np.zeros(13), source.written.cache_entry()
        bodies = {
            "get_time": lambda k: sink_context.get_time(),
            "get_continuous_state_vector":
                lambda k: source_context.get_continuous_state_vector(),
            "CopyToVector": lambda k: vector.CopyToVector(),
            "SetFromVector (13)": lambda k: output.SetFromVector(values),
            "SetAtIndex": lambda k: output.SetAtIndex(0, 1.0),
            "is_out_of_date": lambda k: entry.is_out_of_date(source_context),
        }
    body = bodies[kind]
    for k in range(100):
        body(k)
    with instrumented():
        for k in range(count):
            body(k)


def instructions_per_crossing(kind: str, count: int = 2000, held: bool = True) -> float:
    """Instructions per repetition of ``kind`` (:data:`KINDS`; ``held``: the context's
    wrappers held), NaN without valgrind."""
    instructions, _ = callgrind_instructions(
        __file__, ["--kind-child", kind, str(count), "held" if held else "none"], _CHILD)
    return float("nan") if instructions is None else instructions / count


class _Stateless(LeafSystem):
    """A Python block with no state and no ports: what Drake's derivative evaluation of a
    diagram costs for it is pybind's trampoline (the GIL, the override look-up)."""


def _stateless_child(blocks: int, steps: int) -> None:
    """Run under callgrind: ``steps`` fixed steps of Drake's default integrator (RK3) on a
    diagram of one C++ integrator and ``blocks`` stateless Python blocks, as a ``Simulator``
    makes them (the GIL released), instrumented; prints the derivative evaluations."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource, Integrator

    builder = DiagramBuilder()
    integrator = builder.AddSystem(Integrator(1))
    builder.Connect(builder.AddSystem(ConstantVectorSource([1.0])).get_output_port(),
                    integrator.get_input_port())
    for _ in range(blocks):
        builder.AddSystem(_Stateless())
    simulator = Simulator(builder.Build())
    integrator_object = simulator.get_mutable_integrator()
    integrator_object.set_fixed_step_mode(True)
    integrator_object.set_maximum_step_size(1e-3)
    simulator.AdvanceTo(0.01)
    before = integrator_object.get_num_derivative_evaluations()
    with instrumented():
        simulator.AdvanceTo(0.01 + 1e-3 * steps)
    print(integrator_object.get_num_derivative_evaluations() - before)


def stateless_block_instructions(steps: int = 700) -> float:
    """Instructions per derivative evaluation that one stateless Python block adds (10
    blocks against none, ``steps`` fixed RK3 steps), NaN without valgrind."""
    counts, evaluations = [], []
    for blocks in (0, 10):
        count, stdout = callgrind_instructions(
            __file__, ["--stateless-child", str(blocks), str(steps)], _CHILD)
        if count is None:
            return float("nan")
        counts.append(count)
        evaluations.append(int(stdout.split()[-1]))
    return (counts[1] - counts[0]) / 10 / evaluations[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instructions", action="store_true",
                        help="also each crossing's instructions (valgrind, ~2 min)")
    parser.add_argument("--kind-child", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--stateless-child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.stateless_child:
        _stateless_child(int(args.stateless_child[0]), int(args.stateless_child[1]))
        return 0
    if args.kind_child:
        _kind_child(args.kind_child[0], int(args.kind_child[1]), args.kind_child[2] == "held")
        return 0
    print_tally("one fresh derivative evaluation of the circle's loop",
                *per_evaluation())
    print_tally("one integrator step of the circle (1 to 3 s, simulate's integrator, run "
                "monitor and step recorder)", *per_step())
    if args.instructions:
        print("\n# instructions per crossing (callgrind, 2000 each, the loop's own cost "
              "included): the context's wrappers held / none held")
        for kind in KINDS:
            held, free = (instructions_per_crossing(kind, held=held) / 1e3
                          for held in (True, False))
            print(f"  {kind:32s} {held:6.2f} k / {free:6.2f} k", flush=True)
        print(f"  {'a stateless Python block':32s} {stateless_block_instructions() / 1e3:6.2f} k "
              "per derivative evaluation in a Simulator (its DoCalcTimeDerivatives trampoline)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
