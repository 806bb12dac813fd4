"""The step recorder (``step_log.py``): ``simulate``'s default logging taken at every step's
first stage gives the loggers' samples bit for bit, and falls back where it cannot."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import LeafSystem

import spherobot_drake.closed_loop as closed_loop
import spherobot_drake.simulation as simulation
from spherobot_drake.context_views import hold_context_views
from spherobot_drake.monitor import MonitorConfig, RunMonitor
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import Scenario
from spherobot_drake.sensors import SensorConfig
from spherobot_drake.step_log import FIRST_STAGE_SCHEMES, RECORDER_NAME

ARRAYS = ("t", "state", "gamma", "gamma_dot", "beta", "acceleration_desired", "alpha_desired",
          "torque", "p_ref", "v_ref", "a_ref", "torque_demanded", "pointing_error")


def _with_loggers(monkeypatch, **options):
    """``simulate(**options)`` with Drake's loggers at every step (no step recorder)."""
    with monkeypatch.context() as patch:
        patch.setattr(simulation, "records_at_first_stage", lambda *args, **kwargs: False)
        return simulation.simulate(**options)


def _assert_same_run(recorded, logged):
    assert recorded.statistics["step_log"] == "first stage"
    assert recorded.statistics["step_log_fallbacks"] == 0
    assert logged.statistics["step_log"] == "loggers"
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(recorded, name), getattr(logged, name),
                                      err_msg=name)
    for name in ("t", "beta", "torque"):
        np.testing.assert_array_equal(recorded.step_samples[name], logged.step_samples[name])
    for key in ("steps", "derivative_evaluations", "final_time", "rate_watch"):
        assert recorded.statistics[key] == logged.statistics[key], key
    assert recorded.keyhole_pass_times == logged.keyhole_pass_times
    assert recorded.gimbal_lock_time == logged.gimbal_lock_time
    assert recorded.saturation == logged.saturation
    assert (recorded.completed, recorded.message) == (logged.completed, logged.message)


def test_the_default_run_logs_at_first_stages_as_the_loggers_bit_for_bit(monkeypatch):
    # 4 s: two pieces of the rate watch (the pending sample is taken before it measures).
    calls = {"recorded": [], "logged": []}
    recorded = simulation.simulate("circle", duration=4.0,
                                   progress=lambda t, total: calls["recorded"].append(t))
    logged = _with_loggers(monkeypatch, scenario="circle", duration=4.0,
                           progress=lambda t, total: calls["logged"].append(t))
    _assert_same_run(recorded, logged)
    assert recorded.statistics["rate_watch"]["times"] == [3.0]
    assert not recorded.statistics["rate_watch"]["note"]  # the recorder converts to AD
    assert calls["recorded"] == calls["logged"] and len(calls["logged"]) > 100
    assert len(recorded.step_samples["t"]) == recorded.statistics["steps"] + 1
    assert recorded.step_samples["t"][0] == 0.0
    assert recorded.step_samples["t"][-1] == recorded.statistics["final_time"] == 4.0


@pytest.mark.parametrize("scheme", FIRST_STAGE_SCHEMES)
def test_every_first_stage_scheme_takes_every_sample_at_its_first_stage(scheme, monkeypatch):
    fixed = scheme == "explicit_euler"
    config = SimulatorConfig(integration_scheme=scheme, max_step_size=0.002 if fixed else 0.02,
                             accuracy=1e-3, use_error_control=not fixed)
    options = dict(scenario="circle", duration=0.3 if fixed else 1.0, simulator_config=config)
    _assert_same_run(simulation.simulate(**options), _with_loggers(monkeypatch, **options))


def test_implicit_schemes_discrete_loops_and_added_blocks_keep_the_loggers():
    radau = simulation.simulate("circle", duration=0.2, simulator_config=SimulatorConfig(
        integration_scheme="radau3", max_step_size=0.02, accuracy=1e-2))
    assert radau.statistics["step_log"] == "loggers" and len(radau.step_samples["t"]) > 5
    contact = simulation.simulate("circle", duration=0.05, plant="contact", log_period=0.0105)
    assert contact.statistics["log_scheme"] == "resample"
    assert contact.statistics["step_log"] == "loggers"
    added = simulation.simulate("circle", duration=0.2, add_systems=lambda builder, plant: None)
    assert added.statistics["step_log"] == "loggers"
    sensed = simulation.simulate("circle", duration=0.2, sensor=SensorConfig())
    assert sensed.statistics["step_log"] == "loggers"
    waypoints = simulation.simulate(Scenario(name="waypoints", reference="waypoints",
                                             waypoints=[[0.5, 0.0]], duration=0.2))
    assert waypoints.statistics["step_log"] == "loggers"
    assert waypoints.statistics["log_scheme"] == "resample"


def test_runs_the_monitor_stops_report_as_with_the_loggers(monkeypatch):
    for options in (dict(scenario="gimbal_lock", duration=30.0,
                         monitor=MonitorConfig(stop_at_gimbal_lock=True)),
                    dict(scenario="circle", duration=1.0,
                         monitor=MonitorConfig(quaternion_norm_tolerance=1e-7))):
        recorded = simulation.simulate(**options)
        assert not recorded.completed and recorded.message
        _assert_same_run(recorded, _with_loggers(monkeypatch, **options))


class _NanAfter(LeafSystem):
    """Stage 2 whose logged-only output (the torque before saturation) turns NaN after
    ``t_bad``, or, with ``actuation``, its torque."""

    def __init__(self, t_bad: float, actuation: bool) -> None:
        super().__init__()
        self.t_bad, self.bad_port = t_bad, "actuation" if actuation else "actuation_demanded"
        for name in ("alpha_desired", "alpha_rate_desired"):
            self.DeclareVectorInputPort(name, 2)
        self.DeclareVectorInputPort("state", 13)
        for name in ("actuation", "actuation_demanded"):
            self.DeclareVectorOutputPort(name, 2, lambda context, output, name=name:
                                         self._calc(context, output, name))

    def _calc(self, context, output, name) -> None:
        from spherobot_drake.validation import check_finite  # noqa: PLC0415
        t = context.get_time()
        value = np.array([np.nan if t > self.t_bad and name == self.bad_port else 0.0, 0.0])
        check_finite(name, value, t, ("tau_D [N*m]", "tau_P [N*m]"))
        output.SetFromVector(value)


@pytest.mark.parametrize("actuation", [True, False], ids=["actuation", "logged_only"])
def test_a_non_finite_signal_stops_the_run_as_with_the_loggers(actuation, monkeypatch):
    original = closed_loop.build_closed_loop

    def with_bad_stage2(*args, **kwargs):
        return original(*args, actuator_controller=_NanAfter(0.5, actuation), **kwargs)

    monkeypatch.setattr(closed_loop, "build_closed_loop", with_bad_stage2)
    options = dict(scenario="direction", duration=1.0)
    recorded = simulation.simulate(**options)
    logged = _with_loggers(monkeypatch, **options)
    assert not recorded.completed and "non-finite" in recorded.message
    _assert_same_run(recorded, logged)
    assert 0.45 <= recorded.t[-1] <= 0.5


def _armed_loop():
    scenario = simulation.resolve_scenario("circle", 1.0)
    controller = closed_loop.controller_with_mode(None, "trajectory")
    diagram = closed_loop.build_closed_loop(RobotParams(),
                                            reference=closed_loop.make_reference(scenario),
                                            controller=controller, step_recorder=True)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulation.default_simulator_config(), simulator)
    context = simulator.get_mutable_context()
    recorder = diagram.GetSubsystemByName(RECORDER_NAME)
    recorder.start(diagram, context)
    return diagram, simulator, context, recorder


def test_a_first_stage_elsewhere_is_not_taken_the_sample_is_computed_at_the_step_end():
    diagram, simulator, context, recorder = _armed_loop()
    simulator.set_monitor(RunMonitor(diagram.GetSubsystemByName("plant"), recorder=recorder))
    simulator.Initialize()
    simulator.AdvanceTo(0.5)
    end_time, end_state = context.get_time(), context.get_continuous_state_vector().CopyToVector()
    # The loop evaluated at another state first, in the simulator's context and in another.
    expected = recorder.logged.Eval(recorder.GetMyContextFromRoot(context)).copy()
    moved = end_state.copy()
    moved[0] += 1e-3
    other = diagram.CreateDefaultContext()
    other.SetTimeAndContinuousState(end_time, end_state)
    diagram.EvalTimeDerivatives(other)
    assert recorder.fallbacks == 1
    np.testing.assert_array_equal(recorder.rows[-1], expected)
    recorder.arm()
    context.SetContinuousState(moved)
    diagram.EvalTimeDerivatives(context)
    assert recorder.fallbacks == 2 and recorder.times[-1] == end_time
    np.testing.assert_array_equal(recorder.rows[-1], expected)
    count = len(recorder.times)
    recorder.take_now()  # nothing pending: no sample
    assert len(recorder.times) == len(recorder.rows) == count


def test_the_recorder_converts_to_autodiff_and_records_nothing_there():
    diagram, simulator, context, recorder = _armed_loop()
    converted = diagram.ToAutoDiffXd()
    copy = converted.GetSubsystemByName(RECORDER_NAME)
    assert copy.signals == recorder.signals and copy.logged.size() == 30
    converted.EvalTimeDerivatives(converted.CreateDefaultContext())
    assert copy.times == [] and recorder.times == []


def test_only_an_armed_recorder_has_a_derivative_callback():
    """Idle, the recorder's class has no ``DoCalcTimeDerivatives`` (Drake makes no Python
    call for it at a stage); ``arm`` gives it one, the sample taken removes it again."""
    diagram, simulator, context, recorder = _armed_loop()
    idle = type(recorder)
    assert "DoCalcTimeDerivatives" not in vars(idle)
    simulator.set_monitor(RunMonitor(diagram.GetSubsystemByName("plant"), recorder=recorder))
    simulator.Initialize()
    simulator.AdvanceTo(0.2)  # the monitor armed it at the last step's end
    armed = type(recorder)
    assert "DoCalcTimeDerivatives" in vars(armed) and armed.__name__ == idle.__name__
    count = len(recorder.times)
    diagram.EvalTimeDerivatives(context)
    assert len(recorder.times) == count + 1 and type(recorder) is idle
    # A pending sample without the armed class is not seen by an evaluation (no callback).
    recorder._pending = (context.get_time(),
                         context.get_continuous_state_vector().CopyToVector().tobytes(), None)
    context.SetTime(context.get_time())  # (invalidates: the loop is evaluated again)
    diagram.EvalTimeDerivatives(context)
    assert len(recorder.times) == count + 1
    recorder.take_now()
    assert len(recorder.times) == count + 2 and recorder.fallbacks == 0
    assert recorder._pending is None and type(recorder) is idle


def test_the_monitor_reads_the_state_once_for_its_checks_and_the_recorder():
    """``StepRecorder.state_slice``: where a subsystem's state sits in the root's vector
    (q, v, z stacked; here all z: the plant's 13, then the mapper's 4); the run monitor
    then reads the root's state once a step and hands the copy to ``arm``."""
    diagram, simulator, context, recorder = _armed_loop()
    plant, mapper = (diagram.GetSubsystemByName(name) for name in ("plant", "angle_mapper"))
    assert recorder.state_slice(plant) == slice(0, 13)
    assert recorder.state_slice(mapper) == slice(13, 17)
    # (Stateless, added between the two: an empty slice there.)
    assert recorder.state_slice(diagram.GetSubsystemByName("task_space")) == slice(13, 13)
    assert recorder.state_slice(closed_loop.SphericalRobotPlant()) is None  # not in it
    monitor = RunMonitor(plant, recorder=recorder)
    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(0.2)
    assert monitor._plant_slice == slice(0, 13) and recorder.records_in(context)
    # The pending sample is at the state the monitor read: the root's whole state, now.
    np.testing.assert_array_equal(np.frombuffer(recorder._pending[1]),
                                  context.get_continuous_state_vector().CopyToVector())
    assert recorder.fallbacks == 0


def test_the_mappers_derivative_takes_its_calcs_rates_at_every_stage_with_the_recorder():
    """At a first stage the recorder's pass evaluates the mapper's pointing error before
    stage 2 asks for ``alpha_acceleration_desired``: the memo serves that calc in the pass,
    with a copy of the pass's key state (``InputMemo.key_state``), so the mapper's
    derivative needs no port Evals there either."""
    diagram, simulator, context, recorder = _armed_loop()
    mapper = diagram.GetSubsystemByName("angle_mapper")
    fallbacks = []
    evaluated = mapper._rates
    mapper._rates = lambda context, state=None: fallbacks.append(1) or evaluated(context, state)
    simulator.set_monitor(RunMonitor(diagram.GetSubsystemByName("plant"), recorder=recorder))
    views = hold_context_views(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.3)
    assert simulator.get_num_steps_taken() > 10 and len(recorder.times) > 10
    assert fallbacks == []
    views.release()
