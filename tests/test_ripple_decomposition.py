"""``benchmarks/ripple_decomposition.py`` (issue 17: what sets the 22 ms cap): its split of the
direction run's ripple error adds up and puts each error where it belongs, its ripple period
is the sinusoid's, and its scheduled max step is the integrator's."""

from __future__ import annotations

import numpy as np
import pytest
from benchmark_modules import load_benchmark

from spherobot_drake import simulation


@pytest.fixture(scope="module")
def decomposition():
    return load_benchmark("ripple_decomposition")


#: A ripple like the paper robot's direction run's: 0.7 mm/s at the rolling period [s].
AMPLITUDE, PERIOD = 7e-4, 5.92


def _ripple(t: np.ndarray, scale: float = 1.0, phase: float = 0.0) -> np.ndarray:
    wave = scale * AMPLITUDE * np.sin(2 * np.pi * t / PERIOD + phase)
    return np.column_stack([0.15 + wave, 0.15 - 0.5 * wave])


def test_the_parts_add_up_and_a_state_error_is_the_states(decomposition):
    dense_t = np.arange(0.0, 20.0 + 1e-9, 1e-3)
    dense = (dense_t, _ripple(dense_t))
    step_t = np.arange(0.0, 20.0, 0.022)
    steps = (step_t, _ripple(step_t, scale=0.97))  # the run's ripple 3 % too small
    grid = np.arange(0.0, step_t[-1], 0.02)
    resampled = (grid, decomposition.at(grid, *steps))
    parts = decomposition.decompose(resampled, steps, dense)
    assert parts["reference"] == pytest.approx(AMPLITUDE, rel=1e-7)
    assert parts["logging"] + parts["state"] + parts["sampling"] == pytest.approx(
        parts["total"], abs=1e-15)
    # The state's part is the 3 % (the reference at the same instants is 1/0.97 the run's).
    assert parts["state"] == pytest.approx(-0.03, abs=1e-4)
    # Sampling a sinusoid 22 ms apart misses its crest by at most 1 - cos(pi h / T).
    assert -(1 - np.cos(np.pi * 0.022 / PERIOD)) <= parts["sampling"] <= 0.0
    assert -(1 - np.cos(np.pi * 0.022 / PERIOD)) <= parts["logging"] <= 0.0
    assert parts["velocity_gap"] == pytest.approx(0.03 * AMPLITUDE * np.hypot(1, 0.5),
                                                  rel=1e-3)
    # Against itself: nothing to split.
    same = decomposition.decompose(dense, dense, dense)
    assert all(same[key] == 0.0 for key in ("total", "logging", "state", "sampling"))


def test_the_ripple_period_is_the_sinusoids(decomposition):
    t = np.arange(0.0, 20.0, 0.02)
    velocity = _ripple(t, phase=0.7) + 1e-5 * np.sin(2 * np.pi * t / 0.9)[:, None]
    assert decomposition.ripple_period(t, velocity) == pytest.approx(PERIOD, abs=0.02)


def test_the_scheduled_max_step_is_the_integrators(decomposition):
    original = simulation.advance_watching_rate
    with decomposition.schedule_of_steps([(1.0, 0.005)]):
        assert simulation.advance_watching_rate is not original
        result = decomposition.run(decomposition.rk3(1e-2, 0.022), "periodic", 0.0,
                                   duration=2.0)
    assert simulation.advance_watching_rate is original
    steps = np.diff(result.t)
    before, after = steps[result.t[1:] <= 1.0], steps[result.t[:-1] >= 1.0]
    assert before.max() == pytest.approx(0.022, rel=1e-9)
    assert after.max() == pytest.approx(0.005, rel=1e-9) and after.size >= 200
    assert result.statistics["rate_watch"]["max_steps"] == [0.005]
    assert result.t[-1] == pytest.approx(2.0)


def test_the_paper_robots_ripple_error_at_40_ms_is_the_states_and_the_steps_in_force(
        decomposition):
    """README, issue 17, "Session 11: what sets the 22 ms cap": at a 40 ms max step the
    direction run's ripple metric is 8 % off, all of it the integrated state's (logging and
    sampling below 0.05 %), and the same with 22 ms steps until 9 s. The reference here is
    RK3 at fixed 4 ms steps (its own error ~ (4/40)³ of the 40 ms run's)."""
    from pydrake.systems.analysis import SimulatorConfig  # noqa: PLC0415
    reference = decomposition.run(SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=0.004, use_error_control=False),
        "periodic", 0.004)
    dense = (reference.t, reference.velocity)
    config = decomposition.rk3(1e-2, 0.04)
    resampled = decomposition.run(config)
    every = decomposition.run(config, "periodic", 0.0)
    # The same steps under both logging schemes (the split compares them step for step).
    assert every.statistics["steps"] == resampled.statistics["steps"]
    assert resampled.statistics["steps"] == pytest.approx(525, abs=2)
    parts = decomposition.decompose((resampled.t, resampled.velocity),
                                    (every.t, every.velocity), dense)
    assert parts["reference"] == pytest.approx(6.944e-4, rel=1e-3)
    assert parts["total"] == pytest.approx(-0.080, abs=0.002)
    assert parts["state"] == pytest.approx(parts["total"], abs=1e-3)
    assert abs(parts["logging"]) < 5e-4 and abs(parts["sampling"]) < 5e-4
    with decomposition.schedule_of_steps([(9.0, 0.04)]):
        switched = decomposition.run(decomposition.rk3(1e-2, 0.022))
    m_ref = parts["reference"]
    later = decomposition.steady_max(switched.t, switched.velocity) / m_ref - 1.0
    assert later == pytest.approx(parts["total"], abs=0.002)


def test_the_state_rows_give_each_states_swing_and_the_runs_error(decomposition, capsys):
    t = np.arange(0.0, 20.0 + 1e-9, 0.01)
    state = np.zeros((t.size, 13))
    state[:, decomposition.StateIndex.ALPHA_P] = 0.8 * np.sin(t)
    reference = decomposition.types.SimpleNamespace(t=t, state=state)
    shifted = state.copy()
    shifted[:, decomposition.StateIndex.ALPHA_P] += 4e-3  # 0.25 % of the 1.6 rad swing
    runs = [decomposition.types.SimpleNamespace(t=t, state=s) for s in (state, shifted)]
    decomposition.state_rows(reference, runs, (0.02, 0.04))
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.startswith("| α_P"))
    mean, swing, *cells = (cell.strip() for cell in row.strip("|").split("|")[1:])
    assert float(swing) == pytest.approx(1.6, rel=1e-3)
    assert float(mean) == pytest.approx(np.mean(0.8 * np.sin(t[t >= 10.0])), rel=1e-3)
    assert cells == ["0.00e+00 (0 %)", "4.00e-03 (0.25 %)"]
