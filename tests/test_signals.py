"""The signal descriptions (``signals.py``) and everything derived from them."""

import ast
import pathlib

import numpy as np
import pytest

from spherobot_drake import signals
from spherobot_drake.analysis.models import ALPHA_DESIRED_NAMES, REFERENCE_NAMES, TORQUE_NAMES
from spherobot_drake.cli import signal_columns
from spherobot_drake.closed_loop import LOGGED_SIGNALS
from spherobot_drake.dynamics import NUM_POSITIONS, NUM_VELOCITIES, STATE_SIZE, StateIndex
from spherobot_drake.plant import STATE_NAMES

#: The CSV header before the signals were described once (it may change only in units).
CSV_HEADER = [
    "t [s]", "x [m]", "y [m]", "phi [rad]", "theta [rad]", "psi [rad]", "alpha_D [rad]",
    "alpha_P [rad]", "x_dot [m/s]", "y_dot [m/s]", "phi_dot [rad/s]", "theta_dot [rad/s]",
    "psi_dot [rad/s]", "alpha_D_dot [rad/s]", "alpha_P_dot [rad/s]", "beta1 [rad]",
    "beta2 [rad]", "a_desired_x [m/s^2]", "a_desired_y [m/s^2]", "alpha_D_desired [rad]",
    "alpha_P_desired [rad]", "tau_D [N*m]", "tau_P [N*m]", "p_ref_x [m]", "p_ref_y [m]",
    "v_ref_x [m/s]", "v_ref_y [m/s]", "a_ref_x [m/s^2]", "a_ref_y [m/s^2]", "state.x [m]",
    "state.y [m]", "state.qw [-]", "state.qx [-]", "state.qy [-]", "state.qz [-]",
    "state.alpha_D [rad]", "state.alpha_P [rad]", "state.omega_x [rad/s]",
    "state.omega_y [rad/s]", "state.omega_z [rad/s]", "state.alpha_D_dot [rad/s]",
    "state.alpha_P_dot [rad/s]"]


def test_state_index_and_names_follow_the_state_signal():
    assert (STATE_SIZE, NUM_POSITIONS, NUM_VELOCITIES) == (13, 8, 5)
    expected = {"X": 0, "Y": 1, "QUATERNION": slice(2, 6), "ALPHA_D": 6, "ALPHA_P": 7,
                "ALPHA": slice(6, 8), "OMEGA": slice(8, 11), "ALPHA_D_DOT": 11,
                "ALPHA_P_DOT": 12, "ALPHA_DOT": slice(11, 13), "POSITIONS": slice(0, 8),
                "VELOCITIES": slice(8, 13)}
    assert {k: getattr(StateIndex, k) for k in expected} == expected
    assert STATE_NAMES == ("x [m]", "y [m]", "qw", "qx", "qy", "qz", "alpha_D [rad]",
                           "alpha_P [rad]", "omega_x [rad/s]", "omega_y [rad/s]",
                           "omega_z [rad/s]", "alpha_D_dot [rad/s]", "alpha_P_dot [rad/s]")
    assert STATE_NAMES[StateIndex.ALPHA_P] == "alpha_P [rad]"


def test_csv_columns_are_the_signal_labels_in_one_unit_spelling():
    n = 3
    widths = {"t": 0, "gamma": 7, "gamma_dot": 7, "beta": 2, "acceleration_desired": 2,
              "alpha_desired": 2, "torque": 2, "p_ref": 2, "v_ref": 2, "a_ref": 2, "state": 13}
    result = type("Result", (), {})()
    for offset, (name, width) in enumerate(widths.items()):
        setattr(result, name, np.full((n, width) if width else n, float(offset)))
    columns = signal_columns(result)
    assert [name for name, _ in columns] == CSV_HEADER
    by_name = dict(columns)
    assert by_name["a_ref_y [m/s^2]"][0] == list(widths).index("a_ref")
    assert by_name["p_ref_x [m]"][0] == list(widths).index("p_ref")


def test_analysis_names_and_logged_signals():
    assert REFERENCE_NAMES == ("p_ref_x [m]", "p_ref_y [m]", "v_ref_x [m/s]", "v_ref_y [m/s]",
                               "a_ref_x [m/s^2]", "a_ref_y [m/s^2]")
    assert TORQUE_NAMES == ("tau_D [N*m]", "tau_P [N*m]")
    assert ALPHA_DESIRED_NAMES == ("alpha_D_desired [rad]", "alpha_P_desired [rad]")
    assert LOGGED_SIGNALS == {
        "state": ("plant", "state"), "reference": ("reference", "reference"),
        "beta": ("task_space", "tilt"),
        "acceleration_desired": ("task_space", "acceleration_desired"),
        "alpha_desired": ("angle_mapper", "alpha_desired"),
        "pointing_error": ("angle_mapper", "pointing_error"),
        "torque": ("actuator_controller", "actuation"),
        "torque_demanded": ("actuator_controller", "actuation_demanded"),
        "slip_velocity": ("plant", "slip_velocity"),
        "normal_force": ("plant", "normal_force")}


def test_one_unit_spelling_and_clear_lookup_errors():
    allowed = {"", "s", "m", "m/s", "m/s^2", "rad", "rad/s", "rad/s^2", "N*m", "N"}
    units = {e.unit for s in signals.SIGNALS.values() for e in s.entries}
    assert units <= allowed, units - allowed
    assert signals.signal("torque").labels == ("tau_D [N*m]", "tau_P [N*m]")
    with pytest.raises(KeyError, match="unknown signal 'tau'.*torque"):
        signals.signal("tau")
    with pytest.raises(KeyError, match="no entry 'z'.*alpha_P_dot"):
        signals.STATE.index("z")


def test_signals_module_is_pure_python():
    tree = ast.parse(pathlib.Path(signals.__file__).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add((node.module or "").split(".")[0])
    assert imported <= {"__future__", "dataclasses", "functools"}, imported
