"""RobotParams: validation (every invalid value is a ValueError naming the field and the allowed
range), the YAML round trip through Drake's yaml_load_typed / yaml_dump_typed, and properties
of random valid parameter sets (hypothesis)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spherobot_drake.params import RobotParams

INERTIA_FIELDS = ("shell_inertia", "spar_inertia", "pendulum_inertia")
FLOAT_FIELDS = tuple(f.name for f in dataclasses.fields(RobotParams)
                     if f.name not in INERTIA_FIELDS)
POSITIVE_FIELDS = ("radius", "shell_mass", "spar_mass", "pendulum_mass", "gravity",
                   "coulomb_smoothing", "spar_torque_limit", "pendulum_torque_limit")
# Fields that must be >= 0: joint friction and the motors' rated speeds (0 = not rated).
FRICTION_FIELDS = ("spar_viscous", "pendulum_viscous", "spar_coulomb", "pendulum_coulomb",
                   "spar_max_speed", "pendulum_max_speed")

NON_DEFAULT = RobotParams(
    radius=0.31, shell_mass=2.25, shell_inertia=(0.051, 0.067, 0.089), spar_mass=0.375,
    spar_inertia=(0.0013, 0.0041, 0.0047), pendulum_mass=3.1, pendulum_offset=0.2345,
    pendulum_inertia=(0.0009, 0.0017, 0.0021), gravity=1.62, spar_viscous=0.0,
    pendulum_viscous=0.125, spar_coulomb=0.03, pendulum_coulomb=0.07, coulomb_smoothing=0.002,
    spar_torque_limit=7.5, pendulum_torque_limit=3.25, spar_max_speed=12.0,
    pendulum_max_speed=0.0)


def _raises_naming(field: str, *fragments: str, **changes):
    """Construct with ``changes``; the ValueError must name ``field`` and each fragment."""
    with pytest.raises(ValueError) as info:
        RobotParams(**changes)
    message = str(info.value)
    assert f"RobotParams.{field} " in message
    for fragment in fragments:
        assert fragment in message
    return message


def test_field_lists_cover_the_dataclass():
    assert set(FLOAT_FIELDS) == set(POSITIVE_FIELDS) | set(FRICTION_FIELDS) | {"pendulum_offset"}
    assert len(FLOAT_FIELDS) + len(INERTIA_FIELDS) == len(dataclasses.fields(RobotParams)) == 18


def test_defaults_are_valid_and_as_documented():
    params = RobotParams()
    assert params.radius == 0.2 and params.pendulum_offset == 0.12
    assert params.total_mass == pytest.approx(1.5 + 0.5 + 2.0, rel=1e-15)
    assert NON_DEFAULT.total_mass == pytest.approx(2.25 + 0.375 + 3.1, rel=1e-15)
    for name in INERTIA_FIELDS:
        assert isinstance(getattr(params, name), tuple)


# --- Invalid floats ---------------------------------------------------------------------------

@pytest.mark.parametrize("field", FLOAT_FIELDS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_non_finite_float_is_rejected(field, value):
    _raises_naming(field, "finite", **{field: value})


@pytest.mark.parametrize("field", FLOAT_FIELDS)
@pytest.mark.parametrize("value", ["0.1", "abc", b"0.1", None, True, False, np.True_, [0.1],
                                   (0.1,), {"value": 0.1}, 1j, np.array([0.1])])
def test_non_number_float_is_rejected(field, value):
    _raises_naming(field, "a finite number", **{field: value})


@pytest.mark.parametrize("field", POSITIVE_FIELDS)
@pytest.mark.parametrize("value", [0.0, -0.0, -1e-12, -3.0])
def test_non_positive_is_rejected(field, value):
    # A radius <= 0 is caught before pendulum_offset is compared with it.
    _raises_naming(field, "> 0", **{field: value})


@pytest.mark.parametrize("field", FRICTION_FIELDS)
@pytest.mark.parametrize("value", [-1e-15, -0.5])
def test_negative_friction_is_rejected(field, value):
    _raises_naming(field, ">= 0", **{field: value})


@pytest.mark.parametrize("field", FRICTION_FIELDS)
def test_zero_friction_is_allowed(field):
    assert getattr(RobotParams(**{field: 0.0}), field) == 0.0


@pytest.mark.parametrize("offset", [0.0, -0.01, 0.2, 0.2000001, 0.5])
def test_pendulum_offset_outside_the_shell_is_rejected(offset):
    message = _raises_naming("pendulum_offset", "0 < pendulum_offset < radius = 0.2",
                             radius=0.2, pendulum_offset=offset)
    assert repr(offset) in message


def test_shrinking_the_radius_below_the_offset_is_rejected():
    _raises_naming("pendulum_offset", "radius = 0.1", radius=0.1)  # default offset 0.12
    with pytest.raises(ValueError, match=r"pendulum_offset"):
        RobotParams().replace(radius=0.12)


def test_pendulum_offset_just_inside_the_shell_is_allowed():
    params = RobotParams(radius=0.2, pendulum_offset=0.2 * (1 - 1e-12))
    assert params.pendulum_offset == 0.2 * (1 - 1e-12)
    assert RobotParams(pendulum_offset=1e-9).pendulum_offset == 1e-9


# --- Invalid inertias -------------------------------------------------------------------------

@pytest.mark.parametrize("field", INERTIA_FIELDS)
@pytest.mark.parametrize("value", [
    (), (0.01,), (0.01, 0.01), (0.01, 0.01, 0.01, 0.01),               # wrong length
    (0.0, 0.01, 0.01), (0.01, -0.01, 0.01), (0.01, 0.01, -0.0),        # non-positive
    (math.nan, 0.01, 0.01), (0.01, math.inf, 0.01), (0.01, 0.01, -math.inf),  # non-finite
    ("0.01", 0.01, 0.01), (True, 1.0, 1.0), (None, 0.01, 0.01), ([0.01], 0.01, 0.01),
    "0.01", "abc", None, True, 0.01, np.array(0.01), {0.01, 0.02, 0.025},
    {"Ixx": 0.01, "Iyy": 0.01, "Izz": 0.01},
])
def test_invalid_inertia_is_rejected(field, value):
    _raises_naming(field, "three finite principal moments > 0", **{field: value})


@pytest.mark.parametrize("field", INERTIA_FIELDS)
@pytest.mark.parametrize("moments", [(3.0, 1.0, 1.0), (1.0, 2.5, 1.0), (1.0, 1.0, 2.0 + 1e-9),
                                     (0.001, 0.001, 0.1)])
def test_triangle_inequality_violation_is_rejected(field, moments):
    _raises_naming(field, "triangle inequality", **{field: moments})


@pytest.mark.parametrize("moments", [(1.0, 1.0, 2.0), (2.0, 1.0, 1.0), (0.5, 0.3, 0.2)])
def test_triangle_inequality_limit_is_allowed(moments):
    # A thin rod or flat plate: Izz = Ixx + Iyy exactly is physical.
    assert RobotParams(shell_inertia=moments).shell_inertia == moments


def test_numbers_are_normalised_to_float_and_tuples():
    params = RobotParams(radius=1, shell_mass=np.float32(2.5), shell_inertia=[1, 2, 2],
                         spar_inertia=np.array([0.001, 0.002, 0.0025]), pendulum_offset=0.5)
    assert type(params.radius) is float and params.radius == 1.0
    assert type(params.shell_mass) is float and params.shell_mass == 2.5
    assert params.shell_inertia == (1.0, 2.0, 2.0)
    assert all(type(m) is float for m in params.spar_inertia)
    assert params.spar_inertia == (0.001, 0.002, 0.0025)


def test_frozen_replace_and_scaled_validate():
    params = RobotParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.radius = 0.3
    assert params.replace(gravity=3.0).gravity == 3.0
    with pytest.raises(ValueError, match=r"RobotParams\.gravity .*> 0"):
        params.replace(gravity=-3.0)
    scaled = NON_DEFAULT.scaled(2.0)
    assert scaled.pendulum_mass == 6.2 and scaled.shell_inertia == (0.102, 0.134, 0.178)
    assert scaled.radius == NON_DEFAULT.radius and scaled.gravity == NON_DEFAULT.gravity
    with pytest.raises(ValueError, match=r"RobotParams\.shell_(mass|inertia) "):
        params.scaled(0.0)


# --- YAML -------------------------------------------------------------------------------------

@pytest.mark.parametrize("params", [RobotParams(), NON_DEFAULT], ids=["defaults", "non_default"])
def test_yaml_round_trip_is_exact(params):
    text = params.to_yaml()
    for field in dataclasses.fields(RobotParams):
        assert f"{field.name}:" in text
    assert RobotParams.from_yaml(text) == params


def test_yaml_from_file_and_child_name(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(NON_DEFAULT.to_yaml())
    assert RobotParams.from_yaml(filename=str(path)) == NON_DEFAULT
    nested = tmp_path / "scenario.yaml"
    nested.write_text("robot:\n  radius: 0.5\n  pendulum_offset: 0.4\nother: 1\n")
    loaded = RobotParams.from_yaml(filename=str(nested), child_name="robot")
    assert loaded == RobotParams(radius=0.5, pendulum_offset=0.4)
    with pytest.raises(ValueError, match="'nope'"):
        RobotParams.from_yaml(filename=str(nested), child_name="nope")
    with pytest.raises(OSError):
        RobotParams.from_yaml(filename=str(tmp_path / "missing.yaml"))


def test_partial_yaml_keeps_defaults():
    loaded = RobotParams.from_yaml("pendulum_mass: 4.5\nspar_inertia: [0.003, 0.004, 0.005]\n")
    assert loaded == RobotParams(pendulum_mass=4.5, spar_inertia=(0.003, 0.004, 0.005))
    assert RobotParams.from_yaml("{}") == RobotParams()
    assert RobotParams.from_yaml("radius: 3").radius == 3.0  # ints are coerced


def test_yaml_needs_exactly_one_source(tmp_path):
    with pytest.raises(ValueError, match="exactly one"):
        RobotParams.from_yaml()
    with pytest.raises(ValueError, match="exactly one"):
        RobotParams.from_yaml("{}", filename=str(tmp_path / "x.yaml"))


def test_yaml_unknown_key_is_named():
    with pytest.raises(ValueError, match=r"\['pendulum_lenght'\]"):
        RobotParams.from_yaml("radius: 0.3\npendulum_lenght: 0.1\n")


@pytest.mark.parametrize("text, key", [
    ("radius: fast", "radius"),
    ("radius: true", "radius"),
    ("radius: null", "radius"),
    ("radius: [0.3]", "radius"),
    ("gravity: {g: 9.81}", "gravity"),
    ("shell_inertia: 0.04", "shell_inertia"),
    ("shell_inertia: [a, b, c]", "shell_inertia"),
    ("shell_inertia: [true, 1, 1]", "shell_inertia"),
    ("pendulum_inertia: [0.001, 0.001]", "pendulum_inertia"),
    ("radius: .nan", "radius"),
    ("spar_coulomb: -1", "spar_coulomb"),
    ("radius: 0.1", "pendulum_offset"),
])
def test_yaml_wrong_type_or_value_is_a_value_error_naming_the_key(text, key):
    with pytest.raises(ValueError) as info:
        RobotParams.from_yaml(text)
    assert key in str(info.value)


@pytest.mark.parametrize("text", ["", "  \n", "- 1\n- 2", "just a string", "null"])
def test_yaml_that_is_not_a_mapping_is_a_value_error(text):
    with pytest.raises(ValueError, match="robot parameters YAML"):
        RobotParams.from_yaml(text)


# --- Properties of random valid parameter sets ------------------------------------------------

_POSITIVE = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)
_FRICTION = st.one_of(st.just(0.0), st.floats(min_value=0.0, max_value=1e3))


@st.composite
def _principal_moments(draw):
    """Moments of a mass distribution with second moments (x, y, z) > 0 along its axes:
    ``(y + z, x + z, x + y)``, which satisfy the triangle inequality by construction."""
    x, y, z = draw(_POSITIVE), draw(_POSITIVE), draw(_POSITIVE)
    return (y + z, x + z, x + y)


@st.composite
def valid_params(draw):
    radius = draw(st.floats(min_value=1e-3, max_value=10.0))
    offset = radius * draw(st.floats(min_value=1e-6, max_value=1 - 1e-6))
    return RobotParams(
        radius=radius, pendulum_offset=offset,
        shell_mass=draw(_POSITIVE), spar_mass=draw(_POSITIVE), pendulum_mass=draw(_POSITIVE),
        shell_inertia=draw(_principal_moments()), spar_inertia=draw(_principal_moments()),
        pendulum_inertia=draw(_principal_moments()), gravity=draw(_POSITIVE),
        spar_viscous=draw(_FRICTION), pendulum_viscous=draw(_FRICTION),
        spar_coulomb=draw(_FRICTION), pendulum_coulomb=draw(_FRICTION),
        coulomb_smoothing=draw(_POSITIVE))


@settings(max_examples=150, deadline=None)
@given(valid_params())
def test_random_valid_params_round_trip_exactly_through_yaml(params):
    loaded = RobotParams.from_yaml(params.to_yaml())
    assert loaded == params
    for field in dataclasses.fields(RobotParams):  # bit-exact, not just ==
        assert np.array_equal(np.asarray(getattr(loaded, field.name)).view(np.int64),
                              np.asarray(getattr(params, field.name)).view(np.int64))
    assert RobotParams(**dataclasses.asdict(params)) == params


@settings(max_examples=100, deadline=None)
@given(valid_params(), st.sampled_from(FLOAT_FIELDS), st.sampled_from([math.nan, math.inf]))
def test_any_non_finite_field_is_rejected_in_any_valid_set(params, field, bad):
    with pytest.raises(ValueError, match=rf"RobotParams\.{field} .*finite"):
        params.replace(**{field: bad})
