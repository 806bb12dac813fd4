"""Ctrl-C stops ``simulate``: its ``AdvanceTo`` calls skip pydrake's signal check at every
step (``interruptible=False``, ``integrator_choice.advance_watching_rate``), since the
Python run monitor and blocks run at every step and Python handles the signal there."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.primitives import LinearSystem

from spherobot_drake import simulate


class Interrupted(Exception):
    """Raised by the test's SIGINT handler (pytest's own stays out of the way)."""


@contextlib.contextmanager
def _sigint_after(seconds: float):
    def handler(signum, frame):
        raise Interrupted
    previous = signal.signal(signal.SIGINT, handler)
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


def test_ctrl_c_stops_a_long_simulate():
    start = time.perf_counter()
    with pytest.raises(Interrupted), _sigint_after(1.0):
        simulate("circle", duration=3600.0)  # about a minute if not stopped
    assert time.perf_counter() - start < 15.0


def _cpp_simulator() -> Simulator:
    """x' = -x in Drake's C++ LinearSystem, explicit Euler at 10 µs: no Python per step."""
    system = LinearSystem(A=[[-1.0]], B=np.zeros((1, 0)), C=np.zeros((0, 1)),
                          D=np.zeros((0, 0)))
    simulator = Simulator(system)
    simulator.get_mutable_context().SetContinuousState([1.0])
    ResetIntegratorFromFlags(simulator, "explicit_euler", 1e-5)
    simulator.Initialize()
    return simulator


@pytest.mark.parametrize("interruptible", [True, False])
def test_without_python_per_step_only_the_check_stops_the_run(interruptible):
    """The test above can fail: with no Python at the steps, ``interruptible=False`` runs to
    the end with the signal pending; pydrake's check stops the run early."""
    simulator = _cpp_simulator()
    end = 20.0  # 2e6 steps: about 0.6 s here, far longer than the 0.05 s to the signal
    with pytest.raises(Interrupted), _sigint_after(0.05):
        simulator.AdvanceTo(end, interruptible)
        time.sleep(0.2)  # (the handler runs at the next bytecode if the run ended first)
    reached = simulator.get_context().get_time()
    assert (reached < end) if interruptible else (reached == end)
