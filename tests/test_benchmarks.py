"""The benchmark scripts stay runnable (they are not timed here: speed is measured, not
asserted); their accuracy arithmetic is checked on short runs."""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig
from xdist_groups import SHARED_RUNS

from spherobot_drake.simulation import default_simulator_config, simulate

BENCHMARKS = pathlib.Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_run_helpers_measure_every_block_and_the_framework_floor():
    run = _load("run")
    costs = {**run.core_costs(3, 1), **run.block_costs(3, 1)}
    assert len(costs) == 7 and all(np.isfinite(v) for v in costs.values())
    floor = run.framework_floor_us(1)
    assert len(floor) == 1 and floor[0] > 0.0
    # The empty-block diagram has the closed loop's five blocks and wiring (and the split of
    # the mapper's state to stage 2).
    empty = run.empty_blocks_diagram()
    assert len(empty.GetSystems()) == 6
    assert empty.GetSystems()[-1].get_name() == "angle_mapper_state_split"
    plain, logged = run.publish_reevaluation_counts(None), run.publish_reevaluation_counts(0.1)
    assert plain["publishes"] == 0 and plain["outputs"] == plain["derivatives"]
    assert logged["outputs"] == logged["derivatives"] + logged["publishes"] > 0


def test_run_measures_the_contact_plant(monkeypatch):
    contact = _load("contact_speed")
    monkeypatch.setattr(contact, "CONTACT_DURATION", 0.2)
    walls, cpus, result = contact.contact_circle_runs(1)
    assert len(walls) == len(cpus) == 1 and walls[0] > 0.0 and cpus[0] > 0.0
    assert result.statistics["plant_updates"] == 200  # 0.2 s at 1 ms
    assert contact.contact_plant_alone_us(1)[0] > 0.0
    # The allocator tunable joins any the caller set.
    tunable = contact.TCACHE_TUNABLE
    assert contact._with_tunable({})["GLIBC_TUNABLES"] == tunable
    assert contact._with_tunable({"GLIBC_TUNABLES": "a=1", "X": "y"}) == {
        "GLIBC_TUNABLES": f"a=1:{tunable}", "X": "y"}
    # The fresh-process circle (the allocator rows and --compare), with the tunable.
    child = contact._circle_in_child(True, 1e-3, 0.05)
    assert child["updates"] == 50 and child["cpu"] > 0.0


def test_contact_rows_say_whether_issue_14s_target_is_met(monkeypatch, capsys):
    """``run.py --contact`` / ``contact_speed.py``: the 1 ms row says whether the real-time
    factor by CPU reaches 3x (runs faked: 20 s simulated in the given CPU seconds)."""
    contact = _load("contact_speed")

    class Result:
        statistics = {"plant_updates": 20000, "steps": 0, "derivative_evaluations": 0,
                      "log_scheme": "periodic"}
        position = np.zeros((3, 2))

    for cpu, verdict in ((6.5, "met"), (7.0, "not met")):
        monkeypatch.setattr(contact, "contact_circle_runs",
                            lambda runs, step=1e-3, *a, cpu=cpu, **k: ([cpu], [cpu], Result()))
        monkeypatch.setattr(contact, "contact_plant_alone_us", lambda runs: [100.0])
        contact.print_contact_rows(1)
        out = capsys.readouterr().out
        assert (f"issue 14's target, >= 3x at 1 ms (<= 333 µs per update): {verdict} by "
                f"this process's CPU ({20.0 / cpu:.2f}x;") in out
        assert out.count("issue 14's target") == 1  # the 1 ms row only


def test_contact_speed_compare_pairs_both_checkouts_at_each_time_step(monkeypatch, capsys,
                                                                     tmp_path):
    """``contact_speed.py --compare``: per time step, this checkout and the other one
    alternately (fresh processes, faked here), the CPU ratio per pair and its median."""
    contact = _load("contact_speed")
    calls = []

    def fake_child(tunable, step, duration=None, tree=contact.ROOT):
        calls.append((tree, step, duration))
        cpu = 0.5 if tree == contact.ROOT else 0.6  # the other checkout 1.2x slower
        return {"cpu": cpu * step / 1e-3, "updates": round(duration / step)}

    monkeypatch.setattr(contact, "_circle_in_child", fake_child)
    contact.print_comparison(tmp_path, pairs=2, duration=1.0)
    assert calls == [(contact.ROOT, 1e-3, 1.0), (tmp_path, 1e-3, 1.0)] * 2 + [
        (contact.ROOT, 2e-3, 1.0), (tmp_path, 2e-3, 1.0)] * 2
    out = capsys.readouterr().out
    assert out.count("x); other / this 1.200") == 4  # one line per pair
    assert "this 500.0 µs (2.00x), other 600.0 µs (1.67x)" in out  # 1 ms: 1000 updates
    assert "2 ms, median of 2: other / this 1.200; real-time factor by CPU this 1.00x" in out


def test_contact_speed_breakdown_reads_the_outermost_inclusive_counts():
    """``contact_speed.py --instructions``' parts: each part's function's first (largest)
    inclusive count in ``callgrind_annotate``'s listing, recursive entries (``'2``) skipped,
    0 for a function that is missing."""
    contact = _load("contact_speed")
    profile = "\n".join([
        "--------------------------------------------------------------------------------",
        "9,000 (100.0%)  PROGRAM TOTALS",
        "8,000 (88.89%)  ???:drake::systems::Simulator<double>::AdvanceTo(double const&) "
        "[/lib/libdrake.so]",
        "3,500 (38.89%)  ???:drake::multibody::MultibodyPlant<double>::EvalActuationInput("
        "drake::systems::Context<double> const&, bool) const'2 [/lib/libdrake.so]",
        "3,000 (33.33%)  ???:drake::multibody::MultibodyPlant<double>::EvalActuationInput("
        "drake::systems::Context<double> const&, bool) const [/lib/libdrake.so]",
        "2,900 (32.22%)  ???:drake::multibody::MultibodyPlant<double>::EvalActuationInput("
        "drake::systems::Context<double> const&, bool) const [/lib/libdrake.so]",
        "1,234 (13.71%)  ./malloc/./malloc/malloc.c:malloc [/usr/lib/libc.so.6]",
        "   77 ( 0.86%)  ./malloc/./malloc/malloc.c:malloc_consolidate [/usr/lib/libc.so.6]",
    ])
    parts = contact.parts_of_profile(profile)
    assert set(parts) == set(contact.PROFILE_FUNCTIONS)
    assert parts["step"] == 8000
    assert parts["blocks (the plant's actuation)"] == 3000
    assert parts["malloc"] == 1234  # not malloc_consolidate
    assert parts["SAP solve"] == parts["free"] == 0


def test_accuracy_study_deviation_is_zero_against_itself_and_grows_when_looser():
    study = _load("integrator_accuracy")
    scenario = "direction"
    tight = simulate(scenario, duration=2.0, simulator_config=SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=0.02, accuracy=1e-4))
    again = simulate(scenario, duration=2.0, simulator_config=SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=0.02, accuracy=1e-4))
    loose = simulate(scenario, duration=2.0, simulator_config=default_simulator_config())
    assert all(v == 0.0 for v in study.deviation(again, tight).values())
    d = study.deviation(loose, tight)
    assert 0.0 < d["position_m"] < 1e-4 and 0.0 < d["velocity_m_s"] < 1e-3
    assert set(study.CANDIDATES) >= {"rk3 1e-2 (default)", "rk3 1e-3 (previous default)"}
    default = default_simulator_config()
    labelled = study.CANDIDATES["rk3 1e-2 (default)"]
    assert (labelled.integration_scheme, labelled.accuracy, labelled.max_step_size) == (
        default.integration_scheme, default.accuracy, default.max_step_size)


@pytest.mark.slow
@SHARED_RUNS
def test_check_targets_passes_at_the_default_integrator(capsys):
    """The script's check on the runs test_closed_loop makes: without options the script,
    like those runs, passes no config, so ``simulate`` chooses (explicit RK3 for the paper
    robot, asserted); they are the runs the script would make."""
    from achieved_levels import cached_run

    def the_tests_runs(name, *, duration, simulator_config):
        assert simulator_config is None
        result = cached_run(name)
        used = result.statistics
        assert used["integrator"] == "runge_kutta3" and used["error_control"]
        assert used["integrator_reason"].startswith("explicit RK3")
        assert result.completed and result.t[-1] == pytest.approx(duration)
        return result

    assert _load("check_targets").main([], simulate=the_tests_runs) == 0
    assert "ALL TARGETS MET" in capsys.readouterr().out


def test_evaluation_cost_runs_both_modes_and_the_step_serves_from_the_memo(monkeypatch):
    from spherobot_drake.control import task_space

    cost = _load("evaluation_cost")
    calls = []
    tilt = task_space.tilt_vector_pair  # once per computation of the law
    monkeypatch.setattr(task_space, "tilt_vector_pair",
                        lambda *args: (calls.append(1), tilt(*args))[1])
    diagram, context, states = cost.circle_loop_and_states(count=3)
    assert len(states) == 3
    calls.clear()
    cost.evaluate(diagram, context, states, "fresh", 3)
    assert len(calls) == 3
    # The step's second evaluation, at the state Drake marked changed, is served.
    cost.evaluate(diagram, context, states, "step", 3)
    assert len(calls) == 6
    # The logged signals read after a fresh evaluation at the same state: the law once each.
    cost.evaluate(diagram, context, states, "logged", 3)
    assert len(calls) == 9
    assert cost.cpu_us("fresh", count=3, repeats=1) > 0.0
    ports = cost.logged_port_cpu_us(count=2, repeats=1)
    assert list(ports) == ["none"] + [f"{name}.{port}" for name, port in cost.LOGGED_ONLY]
    assert all(us > 0.0 for us in ports.values())
    in_pass = cost.logged_port_cpu_us(count=2, repeats=1, in_pass=True)
    assert list(in_pass) == list(ports) and all(us > 0.0 for us in in_pass.values())
    # --compare's fresh-process circle, on a preset.
    child = cost.circle_in_child(robot="desk_toy", duration=0.1)
    assert child["cpu"] > 0.0 and child["evaluations"] > 0


def test_evaluation_cost_steps_are_the_same_with_and_without_loggers():
    """--instructions' per-step rows compare the same steps: the loggers at every step only
    add a publish to each (the resampled logging does not cut steps), the step recorder
    takes the same samples at the first stages."""
    cost = _load("evaluation_cost")
    runs = {}
    for logging in cost.LOGGING:
        simulator = cost.circle_simulator(logging, duration=0.5)
        simulator.AdvanceTo(0.3)
        diagram = simulator.get_system()
        runs[logging] = (simulator.get_num_steps_taken(),
                         simulator.get_context().get_continuous_state_vector().CopyToVector(),
                         diagram, simulator)
    steps, state, logged, logged_simulator = runs["loggers"]
    assert steps > 10 and logged.HasSubsystemNamed("state_log")
    for logging in cost.LOGGING[1:]:
        assert runs[logging][0] == steps
        assert np.array_equal(runs[logging][1], state)
        assert not runs[logging][2].HasSubsystemNamed("state_log")
    recorder = runs["first stage"][2].GetSubsystemByName("step_recorder")
    recorder.take_now()  # the last step's end
    log = logged.GetSubsystemByName("torque_log").FindLog(logged_simulator.get_context())
    assert len(recorder.times) == steps + 1 and recorder.fallbacks == 0
    np.testing.assert_array_equal(recorder.times, log.sample_times())
    np.testing.assert_array_equal(recorder.logs()["torque"][1], log.data().T)
    with pytest.raises(ValueError, match="logging = 'sometimes'"):
        cost.circle_simulator("sometimes")


def test_step_limit_names_the_states_that_set_the_steps(capsys):
    """benchmarks/step_limit.py on 2 s of the circle at the former fixed 20 ms max step: the
    replay is Drake's step, and the steps below the max step are set by actuator rates."""
    assert _load("step_limit").main(["--scenario", "circle", "--duration", "2",
                                     "--accuracy", "0.01", "--max-step", "0.02",
                                     "--samples", "2"]) == 0
    out = capsys.readouterr().out
    mismatch = float(out.split("hand step vs Drake: ")[1].split()[0])
    assert mismatch < 1e-11
    set_by = out.split("the others set by: ")[1].splitlines()[0]
    assert set_by.split(" ")[0] in ("alpha_D_dot", "alpha_P_dot")
    assert "start (integrator_choice) 50.0" in out


def test_step_limit_replays_drakes_rk5_at_its_loosest_accuracy(capsys):
    """``--scheme runge_kutta5``: Drake's RK5 replayed (Dormand–Prince), asked for 1e-2 and
    working at 1e-3; the rejected tries are counted and replayed at the max step."""
    assert _load("step_limit").main(["--scenario", "circle", "--duration", "1.5",
                                     "--scheme", "runge_kutta5", "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "runge_kutta5 accuracy 0.01 (in use 0.001), max step 0.022 s" in out
    assert float(out.split("hand step vs Drake: ")[1].split()[0]) < 1e-11
    assert "(32 for a smooth error of order 5)" in out
    assert "steps followed a rejected try" in out


def test_integrator_study_rejects_unknown_parts():
    with pytest.raises(SystemExit):
        _load("integrator_study").main(["no_such_part"])


def test_speed_table_overheads_count_the_parts_and_restore_them(capsys):
    """``speed_table.py --only overheads`` times each part of a run outside its steps: on a
    7 s circle the rate is re-measured twice (every 3 s), the loop built twice (the run's and
    the integrator choice's own); the timed functions are put back afterwards."""
    from spherobot_drake import integrator_choice, simulation
    table = _load("speed_table")
    originals = (simulation.collect_logs, integrator_choice.RateWatch.__call__)
    table.overhead_rows(robots=("paper",), duration=7.0, repeats=1)
    out = capsys.readouterr().out
    assert "| re-measure the rate (RateWatch calls) | 2 |" in out
    assert "| build the loop (closed_loop.build_closed_loop) | 2 |" in out
    assert "| everything outside the integrator's steps | |" in out
    assert (simulation.collect_logs, integrator_choice.RateWatch.__call__) == originals


def test_crossings_counts_every_evaluation_alike_and_the_monitor_once_a_step():
    crossings = _load("crossings")
    tally, count = crossings.per_evaluation(count=6)
    plant = "plant.SphericalRobotPlant_.<locals>.Impl.DoCalcTimeDerivatives"
    # Every fresh evaluation makes the same calls: each kind a whole number per evaluation.
    assert tally.calls_in[plant] == count
    assert all(calls % count == 0 for calls in tally.calls_in.values())
    assert all(calls % count == 0 for calls in tally.calls_out.values())
    assert sum(tally.calls_out.values()) > sum(tally.calls_in.values()) > 2 * count
    steps_tally, steps = crossings.per_step(1.0, 1.2)
    assert steps > 5 and steps_tally.calls_in["monitor.RunMonitor.__call__"] == steps
    # RK3: three stages a step, the recorder armed once a step.
    assert steps_tally.calls_in[plant] >= 3 * steps
    assert steps_tally.calls_in["step_log.StepRecorder_.<locals>.Armed.DoCalcTimeDerivatives"] \
        == steps
    assert crossings.KINDS[0] == "loop" and len(set(crossings.KINDS)) == len(crossings.KINDS)
