"""The finger board's parameter catalogue: what it keeps in flash, and its runtime key parameters.

Plain data. Every parameter has a numeric id (u16, the id carried by the CAN frames
``PARAM_REQUEST`` / ``PARAM_RESPONSE`` and by the host link's config lists), a dotted name, a wire
type (uint32, int32 or float32: 4 bytes on every wire), a unit, a range, a factory default and an
access mode. The layout follows the vendor's ``dexterous_finger_config.proto`` (vendor-and-peers.md
§2.4): per joint the position sensor (slope, offset, filter, angle window), the current sensor
(filter, max and safe current), the speed sensor (filter, max speed), the motor (dead band, safety
duty, PWM period), the PID gains of its four loops, and two piecewise-linear ("mr_fit") calibration
tables; per force channel its calibration and max force; and the config's version and state.

Id ranges (``id >> 12`` is the group):

| ids | group |
| --- | --- |
| ``0x0000–0x00FF`` | config and communication (``config.*``, ``comm.*``) |
| ``0x1000–0x1FFF`` | joint 0 (``j0.*``, ``mr_fit.j0_*``) |
| ``0x2000–0x2FFF`` | joint 1 (``j1.*``, ``mr_fit.j1_*``) |
| ``0x3000–0x30FF`` | force channels (``force.N.*``, ``N`` = 0…3) |
| ``0x8000–0x8FFF`` | runtime key parameters (``rtkp.*``, read-only) |

Inside a joint's block: ``+0x00`` position sensor, ``+0x10`` velocity (the vendor's "speed")
sensor, ``+0x20`` current sensor, ``+0x30`` motor, ``+0x40`` / ``+0x50`` / ``+0x60`` / ``+0x70``
the PID gains of the position / velocity / current / force loops, ``+0x100`` the angle fit table,
``+0x200`` the force-position fit table (in each table ``+0`` the number of segments used,
``+0x10+k`` range, ``+0x20+k`` slope, ``+0x30+k`` offset of segment ``k`` = 0…15).

Values travel as 32 raw bits (:func:`to_raw` / :func:`from_raw`); float32 defaults are stored
already rounded to float32, so a value read back equals the value written. The vendor's
``version_name`` string is not carried (no string parameters on the bus).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum, StrEnum

from protocol.errors import RangeError, UnknownMessage

__all__ = [
    "PARAMETERS",
    "RUNTIME_KEY_PARAMETERS",
    "Access",
    "ConfigState",
    "Param",
    "ParamType",
    "check_value",
    "factory_defaults",
    "from_raw",
    "param_by_id",
    "param_by_name",
    "to_raw",
]


class ParamType(IntEnum):
    """Wire type of a parameter value (4 bytes, little-endian); also the CAN ``value_type`` code."""

    UINT32 = 0
    INT32 = 1
    FLOAT32 = 2


class Access(StrEnum):
    """Who may change a parameter."""

    RW = "rw"
    RO = "ro"


class ConfigState(IntEnum):
    """``config.state`` (vendor ``config_common.state``; 3 is the GUI manual's debug mode)."""

    UPDATE = 0
    """The config is being rewritten (between 'enter config state' and 'save')."""
    BROKEN = 1
    """The stored config failed its check; the board runs factory defaults and reports it."""
    NORMAL = 2
    """The factory value."""
    DEBUG = 3
    """Debug mode: position protection (angle window) is disabled (vendor GUI manual, table 5)."""


@dataclass(frozen=True)
class Param:
    """One parameter of a finger board.

    ``minimum``/``maximum``/``default`` are in ``unit``; ``assumption`` marks values that no source
    gives (chosen plausibly, see ``description``).
    """

    id: int
    name: str
    type: ParamType
    unit: str
    minimum: int | float  # an int for integer types, also compiled (dorahand_native)
    maximum: int | float
    default: int | float
    access: Access
    description: str
    assumption: bool = False


_F32_MAX = 3.4028234663852886e38
_U32_MAX = 0xFFFF_FFFF


def _f32(value: float) -> float:
    """``value`` rounded to the nearest float32."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _p(  # noqa: PLR0917 - the catalogue rows read best as positional tuples
    pid: int,
    name: str,
    ptype: ParamType,
    unit: str,
    minimum: int | float,  # ints stay ints for integer parameters (compiled or not)
    maximum: int | float,
    default: int | float,
    description: str,
    *,
    access: Access = Access.RW,
    assumption: bool = False,
) -> Param:
    if ptype is ParamType.FLOAT32:
        minimum, maximum, default = _f32(minimum), _f32(maximum), _f32(default)
    else:
        minimum, maximum, default = int(minimum), int(maximum), int(default)
    return Param(pid, name, ptype, unit, minimum, maximum, default, access, description, assumption)


U32, I32, F32 = ParamType.UINT32, ParamType.INT32, ParamType.FLOAT32

FIT_SLOTS = 16
"""Segments in each piecewise-linear fit table (vendor template v0.1.0: 16 slots)."""

LOOPS = ("position", "velocity", "current", "force")
"""The four control loops of a joint, in the vendor's PID index order."""

_PID_ASSUMED: dict[str, tuple[float, float, float, float, str, str]] = {
    # loop: kp, ki, kd, i_band, gain unit, error unit
    "position": (8.0, 0.5, 0.05, 2.0, "(°/s)/°", "°"),
    "velocity": (1.5, 0.2, 0.0, 30.0, "mA/(°/s)", "°/s"),
    "current": (0.4, 0.05, 0.0, 50.0, "duty/mA", "mA"),
    "force": (0.023, 0.0029, 0.00057, 1000.0, "(°/s)/mN", "mN"),
}
"""Assumed PID gains: the vendor's values are not public. The cascade is position → velocity →
current (→ PWM duty counts); force → speed
(admittance: the force loop asks the velocity loop). Tune per plant; the CPA service adjusts
them."""

_FIT_TABLES = {
    # table: (default segments, input span, range unit, offset unit, what it maps)
    "angle": (12, 360.0, "°", "°", "Hall sensor angle → joint angle"),
    "force_position": (4, 1.0, "1", "1", "raw contact position → calibrated position (0…1)"),
}


def _joint_params(j: int) -> list[Param]:
    base = 0x1000 * (j + 1)
    jn = f"j{j}"
    out = [
        _p(
            base + 0x00,
            f"{jn}.position.slope",
            F32,
            "°/°",
            -10.0,
            10.0,
            1.0,
            "joint angle = slope × sensor angle + offset (factory calibration)",
            assumption=True,
        ),
        _p(
            base + 0x01,
            f"{jn}.position.offset",
            F32,
            "°",
            -360.0,
            360.0,
            0.0,
            "offset of the sensor calibration",
            assumption=True,
        ),
        _p(
            base + 0x02,
            f"{jn}.position.filter",
            U32,
            "samples",
            0,
            100,
            5,
            "angle filter length at 1 kHz (vendor default 5)",
        ),
        _p(
            base + 0x03,
            f"{jn}.position.angle_min",
            F32,
            "°",
            0.0,
            360.0,
            0.0,
            "low end of the sensor angle window (vendor default 0)",
        ),
        _p(
            base + 0x04,
            f"{jn}.position.angle_max",
            F32,
            "°",
            0.0,
            360.0,
            360.0,
            "high end of the sensor angle window (vendor default 360)",
        ),
        _p(
            base + 0x10,
            f"{jn}.velocity.filter",
            U32,
            "samples",
            0,
            100,
            5,
            "speed filter length at 1 kHz (vendor default 5)",
        ),
        _p(
            base + 0x11,
            f"{jn}.velocity.max_speed",
            F32,
            "°/s",
            0.0,
            3000.0,
            1000.0,
            "speed limit (vendor manual default 1000; its template says 180)",
        ),
        _p(
            base + 0x20,
            f"{jn}.current.filter",
            U32,
            "samples",
            0,
            100,
            5,
            "current filter length at 1 kHz (vendor default 5)",
        ),
        _p(
            base + 0x21,
            f"{jn}.current.max_current",
            U32,
            "mA",
            0,
            2000,
            1000,
            "hard current limit (vendor default 1000)",
        ),
        _p(
            base + 0x22,
            f"{jn}.current.safe_current",
            U32,
            "mA",
            0,
            2000,
            700,
            "current held without time limit (vendor default 700)",
        ),
        _p(
            base + 0x30,
            f"{jn}.motor.deadband",
            U32,
            "counts",
            0,
            1000,
            0,
            "PWM dead band in timer counts (vendor default 0)",
        ),
        _p(
            base + 0x31,
            f"{jn}.motor.safety_duty",
            U32,
            "counts",
            0,
            65535,
            200,
            "duty applied in safe states, in timer counts (vendor default 200)",
        ),
        _p(
            base + 0x32,
            f"{jn}.motor.pwm_period",
            U32,
            "counts",
            100,
            65535,
            5000,
            "PWM period in timer counts (vendor default 5000)",
        ),
    ]
    for k, loop in enumerate(LOOPS):
        kp, ki, kd, band, gain_unit, err_unit = _PID_ASSUMED[loop]
        lb = base + 0x40 + 0x10 * k
        out += [
            _p(
                lb + 0,
                f"{jn}.{loop}.kp",
                F32,
                gain_unit,
                0.0,
                1e6,
                kp,
                f"{loop} loop proportional gain",
                assumption=True,
            ),
            _p(
                lb + 1,
                f"{jn}.{loop}.ki",
                F32,
                f"{gain_unit}/s",
                0.0,
                1e6,
                ki,
                f"{loop} loop integral gain",
                assumption=True,
            ),
            _p(
                lb + 2,
                f"{jn}.{loop}.kd",
                F32,
                f"{gain_unit}·s",
                0.0,
                1e6,
                kd,
                f"{loop} loop derivative gain",
                assumption=True,
            ),
            _p(
                lb + 3,
                f"{jn}.{loop}.i_band",
                F32,
                err_unit,
                0.0,
                1e6,
                band,
                f"{loop} loop integral separation: the integral acts only while |error| < i_band "
                "(seed 3.3.3; not in the vendor config)",
                assumption=True,
            ),
        ]
    for t, (table, (segments, span, range_unit, offset_unit, what)) in enumerate(
        _FIT_TABLES.items()
    ):
        tb = base + 0x100 * (t + 1)
        tn = f"mr_fit.{jn}_{table}"
        out.append(
            _p(
                tb,
                f"{tn}.number",
                U32,
                "segments",
                0,
                FIT_SLOTS,
                segments,
                f"segments used in the {what} fit (vendor template: {segments})",
            )
        )
        for k in range(FIT_SLOTS):
            upper = span * min(k + 1, segments) / segments
            out.append(
                _p(
                    tb + 0x10 + k,
                    f"{tn}.range.{k}",
                    F32,
                    range_unit,
                    -1e6,
                    1e6,
                    upper,
                    f"upper input bound of segment {k} ({what})",
                    assumption=True,
                )
            )
        for k in range(FIT_SLOTS):
            out.append(
                _p(
                    tb + 0x20 + k,
                    f"{tn}.slope.{k}",
                    F32,
                    "1",
                    -1e6,
                    1e6,
                    1.0,
                    f"slope of segment {k} ({what})",
                    assumption=True,
                )
            )
        for k in range(FIT_SLOTS):
            out.append(
                _p(
                    tb + 0x30 + k,
                    f"{tn}.offset.{k}",
                    F32,
                    offset_unit,
                    -1e6,
                    1e6,
                    0.0,
                    f"offset of segment {k} ({what})",
                    assumption=True,
                )
            )
    return out


FORCE_CHANNELS = 4
"""Tactile channels per finger board: 0, 1 on the joint-0 knuckle module, 2, 3 on the joint-1
(fingertip) module (hand-spec §4). The vendor config has 8 slots (4 per motor); a 3F finger
samples 4."""


def _force_params(ch: int) -> list[Param]:
    base = 0x3000 + 0x10 * ch
    fn = f"force.{ch}"
    return [
        _p(
            base + 0,
            f"{fn}.slope",
            F32,
            "mN/count",
            -1000.0,
            1000.0,
            10.0,
            "force = slope × ADC counts + offset (10-bit ADC; 10 mN per count spans the "
            "film's 10 N range)",
            assumption=True,
        ),
        _p(
            base + 1,
            f"{fn}.offset",
            F32,
            "mN",
            -10000.0,
            10000.0,
            0.0,
            "offset of the force calibration",
            assumption=True,
        ),
        _p(
            base + 2,
            f"{fn}.filter",
            U32,
            "samples",
            0,
            100,
            5,
            "force filter length at 1 kHz (vendor default 5)",
        ),
        _p(
            base + 3,
            f"{fn}.max_force",
            U32,
            "mN",
            0,
            65535,
            5000,
            "force cap (vendor default 5000; the vendor's unit is not given, mN assumed)",
        ),
    ]


def _common_params() -> list[Param]:
    return [
        _p(
            0x0000,
            "config.version",
            U32,
            "1",
            0,
            0xFFFF,
            1,
            "config version number (vendor config_common.version_num; 16 bits on the CAN "
            "heartbeat)",
        ),
        _p(
            0x0001,
            "config.state",
            U32,
            "ConfigState",
            0,
            3,
            ConfigState.NORMAL,
            "config state: 0 update, 1 broken, 2 normal, 3 debug (position protection off)",
        ),
        _p(
            0x0010,
            "comm.telemetry_rate_hz",
            U32,
            "Hz",
            0,
            1000,
            100,
            "rate of the telemetry set (TELEMETRY_POS, TELEMETRY_CUR, TACTILE): one set per SYNC "
            "when the main board sends SYNC, else free-running at this rate; 0 = off",
            assumption=True,
        ),
        _p(
            0x0011,
            "comm.status_rate_hz",
            U32,
            "Hz",
            0,
            1000,
            20,
            "rate of STATUS frames; 0 = only on change",
            assumption=True,
        ),
        _p(
            0x0012,
            "comm.temperature_rate_hz",
            U32,
            "Hz",
            0,
            100,
            5,
            "rate of TEMPERATURE frames; 0 = off",
            assumption=True,
        ),
        _p(
            0x0013,
            "comm.heartbeat_period_ms",
            U32,
            "ms",
            0,
            60000,
            1000,
            "period of HEARTBEAT frames; 0 = off (the boot heartbeat is always sent)",
            assumption=True,
        ),
    ]


def _rtkp_params() -> list[Param]:
    ro = Access.RO
    out = [
        _p(
            0x8000,
            "rtkp.flash_sector",
            U32,
            "1",
            0,
            _U32_MAX,
            0,
            "flash sector holding the current record",
            access=ro,
        ),
        _p(
            0x8001,
            "rtkp.record_count",
            U32,
            "1",
            0,
            _U32_MAX,
            0,
            "records written since the last clear",
            access=ro,
        ),
        _p(
            0x8002,
            "rtkp.can_error_count",
            U32,
            "1",
            0,
            _U32_MAX,
            0,
            "CAN errors counted (transmit and receive) since the last clear",
            access=ro,
        ),
    ]
    for j in range(2):
        base = 0x8100 + 0x100 * j
        jn = f"rtkp.j{j}"
        out += [
            _p(
                base + 0,
                f"{jn}.max_temperature",
                F32,
                "°C",
                -273.0,
                1000.0,
                0.0,
                f"highest motor {j} temperature ever recorded",
                access=ro,
            ),
            _p(
                base + 1,
                f"{jn}.max_temperature_last",
                F32,
                "°C",
                -273.0,
                1000.0,
                0.0,
                f"highest motor {j} temperature of the last record",
                access=ro,
            ),
            _p(
                base + 2,
                f"{jn}.max_temperature_last_10",
                F32,
                "°C",
                -273.0,
                1000.0,
                0.0,
                f"highest motor {j} temperature over the last ten records",
                access=ro,
            ),
            _p(
                base + 3,
                f"{jn}.total_angle",
                F32,
                "°",
                0.0,
                _F32_MAX,
                0.0,
                f"joint {j} travel summed over its life (Σ|Δangle|)",
                access=ro,
            ),
            _p(
                base + 4,
                f"{jn}.total_power",
                F32,
                "J",
                0.0,
                _F32_MAX,
                0.0,
                f"electrical energy into motor {j} over its life (unit assumed: the vendor's "
                "field is named total_power)",
                access=ro,
                assumption=True,
            ),
            _p(
                base + 5,
                f"{jn}.total_reach_angle_limit_count",
                U32,
                "1",
                0,
                _U32_MAX,
                0,
                f"times joint {j} reached its angle limit",
                access=ro,
            ),
            _p(
                base + 6,
                f"{jn}.total_reach_current_limit_count",
                U32,
                "1",
                0,
                _U32_MAX,
                0,
                f"times motor {j} reached its current limit",
                access=ro,
            ),
        ]
    return out


PARAMETERS: tuple[Param, ...] = tuple(
    _common_params()
    + _joint_params(0)
    + _joint_params(1)
    + [p for ch in range(FORCE_CHANNELS) for p in _force_params(ch)]
)
"""Every config parameter (kept in flash), in id order."""

RUNTIME_KEY_PARAMETERS: tuple[Param, ...] = tuple(_rtkp_params())
"""The vendor's ``rt_key_parameter`` fields (read-only; reset by RTKP_CLEAR), in id order."""

ALL_PARAMETERS: tuple[Param, ...] = PARAMETERS + RUNTIME_KEY_PARAMETERS

_BY_NAME = {p.name: p for p in ALL_PARAMETERS}
_BY_ID = {p.id: p for p in ALL_PARAMETERS}
if len(_BY_NAME) != len(ALL_PARAMETERS) or len(_BY_ID) != len(ALL_PARAMETERS):
    raise RuntimeError("parameter catalogue has a duplicate name or id")


def param_by_name(name: str) -> Param:
    """The parameter called ``name``; :class:`UnknownMessage` if there is none."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise UnknownMessage(f"no parameter named {name!r}") from None


def param_by_id(param_id: int) -> Param:
    """The parameter with id ``param_id``; :class:`UnknownMessage` if there is none."""
    try:
        return _BY_ID[param_id]
    except (KeyError, TypeError):
        raise UnknownMessage(f"no parameter with id {param_id!r}") from None


def factory_defaults(params: Iterable[Param] = PARAMETERS) -> dict[str, float]:
    """Name → factory value of every config parameter (ints for integer types)."""
    return {p.name: p.default for p in params}


def check_value(param: Param, value: int | float) -> int | float:
    """``value`` checked against ``param``'s type and range, returned as stored.

    Integer types need a whole number (``3.0`` is taken as ``3``); float32 values come back
    rounded to float32. Raises :class:`RangeError` (naming the parameter and its range) for a value
    outside the range, a non-finite float, or a fraction given to an integer parameter.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RangeError(f"{param.name}: expected a number, got {value!r}")
    stored: int | float
    if param.type is ParamType.FLOAT32:
        stored = _f32(float(value)) if math.isfinite(value) else math.nan
    else:
        if isinstance(value, float) and not value.is_integer():
            raise RangeError(f"{param.name}: {value!r} is not a whole number ({param.type.name})")
        stored = int(value)
    if not (param.minimum <= stored <= param.maximum):
        raise RangeError(
            f"{param.name}: {value!r} {param.unit} is outside "
            f"[{param.minimum}, {param.maximum}] {param.unit}"
        )
    return stored


def to_raw(param: Param, value: float) -> int:
    """The 32 wire bits (unsigned) of ``value`` for ``param``, after :func:`check_value`."""
    stored = check_value(param, value)
    if param.type is ParamType.FLOAT32:
        return int.from_bytes(struct.pack("<f", stored), "little")
    return int(stored) & _U32_MAX


def from_raw(param: Param, raw: int) -> float:
    """The value of ``param`` held in 32 wire bits ``raw`` (not range-checked)."""
    raw &= _U32_MAX
    if param.type is ParamType.FLOAT32:
        return float(struct.unpack("<f", raw.to_bytes(4, "little"))[0])
    if param.type is ParamType.INT32 and raw & 0x8000_0000:
        return raw - (1 << 32)
    return raw
