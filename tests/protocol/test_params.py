"""The finger parameter catalogue: vendor defaults, id layout, validation and raw round trips."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol import params
from protocol.errors import RangeError, UnknownMessage
from protocol.params import (
    PARAMETERS,
    RUNTIME_KEY_PARAMETERS,
    Access,
    ConfigState,
    ParamType,
    check_value,
    factory_defaults,
    from_raw,
    param_by_id,
    param_by_name,
    to_raw,
)


def test_vendor_factory_defaults() -> None:
    d = factory_defaults()
    for j in (0, 1):
        assert d[f"j{j}.motor.deadband"] == 0
        assert d[f"j{j}.motor.pwm_period"] == 5000
        assert d[f"j{j}.motor.safety_duty"] == 200
        assert d[f"j{j}.current.max_current"] == 1000
        assert d[f"j{j}.current.safe_current"] == 700
        assert d[f"j{j}.velocity.max_speed"] == 1000
        assert d[f"j{j}.position.angle_min"] == 0
        assert d[f"j{j}.position.angle_max"] == 360
        for what in ("position", "velocity", "current"):
            assert d[f"j{j}.{what}.filter"] == 5
        assert d[f"mr_fit.j{j}_angle.number"] == 12
        assert d[f"mr_fit.j{j}_force_position.number"] == 4
    for ch in range(4):
        assert d[f"force.{ch}.max_force"] == 5000
        assert d[f"force.{ch}.filter"] == 5
    assert d["config.state"] == ConfigState.NORMAL == 2


def test_every_loop_of_every_joint_has_pid_gains() -> None:
    for j in (0, 1):
        for loop in ("position", "velocity", "current", "force"):
            for gain in ("kp", "ki", "kd", "i_band"):
                p = param_by_name(f"j{j}.{loop}.{gain}")
                assert p.type is ParamType.FLOAT32 and p.access is Access.RW
                assert p.assumption


def test_fit_tables_have_sixteen_slots() -> None:
    for j in (0, 1):
        for table in ("angle", "force_position"):
            for field in ("range", "slope", "offset"):
                names = [f"mr_fit.j{j}_{table}.{field}.{k}" for k in range(16)]
                assert all(param_by_name(n) for n in names)
    assert param_by_name("mr_fit.j0_angle.slope.7").id == 0x1127


def test_ids_are_unique_u16_and_grouped() -> None:
    ids = [p.id for p in PARAMETERS + RUNTIME_KEY_PARAMETERS]
    assert len(set(ids)) == len(ids)
    assert all(0 <= i <= 0xFFFF for i in ids)
    assert all(
        p.name.startswith("j0.") or p.name.startswith("mr_fit.j0")
        for p in PARAMETERS
        if p.id >> 12 == 1
    )
    assert all(p.id >> 12 == 8 and p.access is Access.RO for p in RUNTIME_KEY_PARAMETERS)


def test_runtime_key_parameters_have_every_vendor_field() -> None:
    names = {p.name for p in RUNTIME_KEY_PARAMETERS}
    assert {"rtkp.flash_sector", "rtkp.record_count", "rtkp.can_error_count"} <= names
    for j in (0, 1):
        for field in (
            "max_temperature",
            "max_temperature_last",
            "max_temperature_last_10",
            "total_angle",
            "total_power",
            "total_reach_angle_limit_count",
            "total_reach_current_limit_count",
        ):
            assert f"rtkp.j{j}.{field}" in names


def test_defaults_lie_in_range_and_survive_the_wire() -> None:
    for p in PARAMETERS + RUNTIME_KEY_PARAMETERS:
        assert p.minimum <= p.default <= p.maximum, p.name
        assert check_value(p, p.default) == p.default
        assert from_raw(p, to_raw(p, p.default)) == p.default


def test_lookups_fail_with_protocol_errors() -> None:
    with pytest.raises(UnknownMessage, match="no parameter named"):
        param_by_name("j9.position.kp")
    with pytest.raises(UnknownMessage):
        param_by_id(0xFFFF)
    assert param_by_id(param_by_name("config.version").id).name == "config.version"


def test_check_value_rejects_out_of_range_fractions_and_nan() -> None:
    p = param_by_name("j1.current.max_current")
    with pytest.raises(RangeError, match=r"j1.current.max_current.*\[0, 2000\] mA"):
        check_value(p, 2001)
    with pytest.raises(RangeError, match="whole number"):
        check_value(p, 10.5)
    assert check_value(p, 400.0) == 400 and isinstance(check_value(p, 400.0), int)
    kp = param_by_name("j0.position.kp")
    with pytest.raises(RangeError):
        check_value(kp, math.nan)
    with pytest.raises(RangeError):
        check_value(kp, -1.0)
    with pytest.raises(RangeError, match="expected a number"):
        check_value(kp, "1")  # type: ignore[arg-type]
    assert check_value(kp, 0.1) == pytest.approx(0.1, rel=1e-7)


@given(st.sampled_from(PARAMETERS + RUNTIME_KEY_PARAMETERS), st.data())
def test_raw_round_trip(p: params.Param, data: st.DataObject) -> None:
    if p.type is ParamType.FLOAT32:
        value = data.draw(st.floats(p.minimum, p.maximum, width=32))
    else:
        value = data.draw(st.integers(int(p.minimum), int(p.maximum)))
    raw = to_raw(p, value)
    assert 0 <= raw <= 0xFFFF_FFFF
    assert from_raw(p, raw) == check_value(p, value)
