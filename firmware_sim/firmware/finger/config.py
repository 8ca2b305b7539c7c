"""The finger board's configuration and runtime key parameters, and how they live in flash.

**Config** — every parameter of :data:`protocol.params.PARAMETERS` (calibration, limits, PID gains,
config version and state, CAN rates), held in RAM as name → value and kept in flash by
:class:`NvmConfig`. The board's factory image is the catalogue's defaults overridden by this board's
factory calibration (:data:`BOARD_FACTORY`): the Hall zero, the angle window of ±90°, the vendor's
current limits, and loop gains tuned on the plant. The firmware converts the wire units of the
catalogue into SI in one place, :meth:`FingerConfig.joint`.

Unit conventions the catalogue leaves open, chosen here (assumptions):

* joint angle ``= slope × sensor angle + offset`` with the sensor angle = encoder count × 0.01°
  (0…360°); the factory offset −180° puts the joint zero at the encoder's mid count;
* ``angle_min``/``angle_max`` are the sensor-angle window; their joint-angle image is the joint's
  soft position limits (90…270° = ±90°);
* current-loop gains are PWM counts (of ``pwm_period``) per mA;
* force-loop gains are (°/s) per mN: the force loop asks the velocity loop for a speed
  (:mod:`firmware_sim.firmware.control.cascade`); the catalogue's unit text says mA/mN.

**Runtime key parameters** (vendor ``rt_key_parameter``;
:data:`protocol.params.RUNTIME_KEY_PARAMETERS`)
— kept up to date by the firmware in RAM (:class:`RuntimeKeyParameters`) and written as a record to
their own flash banks by :class:`NvmRtkp` on request and periodically.

Both records use :class:`~firmware_sim.peripherals.flash.FlashRecordStore`: two banks each, so a
power cut at any moment leaves the old or the new record. A stored config that fails its check (bad
CRC in both banks is simply "no record"; a value out of range, an unknown id, or ``config.state``
BROKEN are "broken") makes the board refuse to move until factory defaults are restored.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from firmware_sim.firmware.control import CascadeGains, PidGains
from firmware_sim.firmware.finger import tuning
from firmware_sim.peripherals.flash import EmulatedFlash, FlashRecordStore
from protocol import params as P  # noqa: N812 - the catalogue reads best as P.xxx
from protocol import units
from protocol.errors import ProtocolError

DEG = math.pi / 180.0

CONFIG_BANKS = ((0,), (1,))
RTKP_BANKS = ((2,), (3,))
FLASH_SECTOR_SIZE = 2048
FLASH_SECTORS = 8
"""16 KiB of emulated on-chip flash: sectors 0/1 config, 2/3 runtime key parameters, 4–7 spare."""

_ENTRY = struct.Struct("<HI")
_FORMAT = b"CF01"


def _loop_wire(joint: int, loop: str, g: PidGains) -> dict[str, float]:
    """SI gains → the catalogue's wire units for ``loop``."""
    period = tuning.FACTORY_PWM_PERIOD
    if loop == "position":
        k, band = 1.0, math.degrees(g.integral_band)
    elif loop == "velocity":
        k, band = 1000.0 * DEG, math.degrees(g.integral_band)
    elif loop == "current":
        k, band = period / 1000.0, 1000.0 * g.integral_band
    else:  # force: (rad/s)/N → (°/s)/mN
        k, band = 1.0 / DEG / 1000.0, 1000.0 * g.integral_band
    j = f"j{joint}.{loop}"
    return {f"{j}.kp": g.kp * k, f"{j}.ki": g.ki * k, f"{j}.kd": g.kd * k, f"{j}.i_band": band}


def _board_factory() -> dict[str, float]:
    out: dict[str, float] = {}
    for j in (0, 1):
        sheet = tuning.DATASHEETS[j]
        out |= {
            f"j{j}.position.offset": -180.0,
            f"j{j}.position.angle_min": 90.0,
            f"j{j}.position.angle_max": 270.0,
            f"j{j}.velocity.max_speed": tuning.FACTORY_MAX_SPEED_DPS,
            f"j{j}.current.max_current": round(sheet.max_current_a * 1000),
            f"j{j}.current.safe_current": round(sheet.max_current_a * 1000),
            f"j{j}.motor.pwm_period": tuning.FACTORY_PWM_PERIOD,
        }
        gains = tuning.factory_gains(j)
        for loop in P.LOOPS:
            out |= _loop_wire(j, loop, getattr(gains, loop))
    return out


BOARD_FACTORY: dict[str, float] = _board_factory()
"""This board's factory calibration, over the catalogue's defaults."""


def factory_config() -> dict[str, float]:
    """The factory image: every config parameter, checked and stored as the wire keeps it."""
    values = P.factory_defaults()
    values.update(BOARD_FACTORY)
    return {name: P.check_value(P.param_by_name(name), v) for name, v in values.items()}


class ConfigBroken(Exception):
    """A stored config that fails its check (the message says which parameter and why)."""


@dataclass(frozen=True)
class JointSettings:
    """One joint's settings in SI, derived from the config."""

    angle_per_count_rad: float
    angle_offset_rad: float
    soft_min_rad: float
    soft_max_rad: float
    max_speed_rad_s: float
    max_current_a: float
    gains: CascadeGains
    pwm_period: int
    deadband: int
    position_filter: int
    current_filter: int


class FingerConfig:
    """The config in RAM: name → value (wire units), with checked writes."""

    def __init__(self, values: dict[str, float] | None = None) -> None:
        self.values: dict[str, float] = dict(values) if values is not None else factory_config()

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def write(self, param: P.Param, value: float) -> float:
        """Store ``value`` (checked, :class:`~protocol.errors.RangeError` if bad); returns it."""
        stored = P.check_value(param, value)
        self.values[param.name] = stored
        return stored

    @property
    def state(self) -> P.ConfigState:
        """``config.state``."""
        return P.ConfigState(int(self.values["config.state"]))

    @property
    def version(self) -> int:
        """``config.version``."""
        return int(self.values["config.version"])

    # ---- flash image -------------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The flash image: a format tag, then (id, raw value) for every parameter."""
        parts = [_FORMAT]
        for p in P.PARAMETERS:
            parts.append(_ENTRY.pack(p.id, P.to_raw(p, self.values[p.name])))
        return b"".join(parts)

    @classmethod
    def from_bytes(cls, image: bytes) -> FingerConfig:
        """Parse and check a flash image; :class:`ConfigBroken` names what is wrong."""
        if image[:4] != _FORMAT or (len(image) - 4) % _ENTRY.size:
            raise ConfigBroken("config record has an unknown format")
        values = factory_config()
        for off in range(4, len(image), _ENTRY.size):
            pid, raw = _ENTRY.unpack_from(image, off)
            try:
                param = P.param_by_id(pid)
                if param.access is not P.Access.RW or param.name not in values:
                    raise ConfigBroken(f"config record holds non-config parameter {pid:#06x}")
                values[param.name] = P.check_value(param, P.from_raw(param, raw))
            except ProtocolError as exc:
                raise ConfigBroken(f"config record: {exc}") from exc
        cfg = cls(values)
        if cfg.state is P.ConfigState.BROKEN:
            raise ConfigBroken("config.state is BROKEN")
        return cfg

    # ---- SI views ----------------------------------------------------------------------------
    def joint(self, j: int) -> JointSettings:
        """Joint ``j``'s settings converted to SI."""
        v = self.values
        n = f"j{j}"
        slope = v[f"{n}.position.slope"]
        offset = v[f"{n}.position.offset"]
        lo = slope * v[f"{n}.position.angle_min"] + offset
        hi = slope * v[f"{n}.position.angle_max"] + offset
        period = int(v[f"{n}.motor.pwm_period"])

        def pid(loop: str, k: float, band_k: float) -> PidGains:
            return PidGains(
                kp=v[f"{n}.{loop}.kp"] / k,
                ki=v[f"{n}.{loop}.ki"] / k,
                kd=v[f"{n}.{loop}.kd"] / k,
                integral_band=v[f"{n}.{loop}.i_band"] * band_k,
            )

        gains = CascadeGains(
            position=pid("position", 1.0, DEG),
            velocity=pid("velocity", 1000.0 * DEG, DEG),
            current=pid("current", period / 1000.0, 1e-3),
            force=pid("force", 1.0 / DEG / 1000.0, 1e-3),
        )
        return JointSettings(
            angle_per_count_rad=slope * 0.01 * DEG,
            angle_offset_rad=offset * DEG,
            soft_min_rad=min(lo, hi) * DEG,
            soft_max_rad=max(lo, hi) * DEG,
            max_speed_rad_s=v[f"{n}.velocity.max_speed"] * DEG,
            max_current_a=units.wire_to_amp(v[f"{n}.current.max_current"]),
            gains=gains,
            pwm_period=period,
            deadband=int(v[f"{n}.motor.deadband"]),
            position_filter=int(v[f"{n}.position.filter"]),
            current_filter=int(v[f"{n}.current.filter"]),
        )


class NvmConfig:
    """The config's two flash banks."""

    def __init__(self, flash: EmulatedFlash) -> None:
        self.store = FlashRecordStore(flash, *CONFIG_BANKS, name="config")

    def load(self) -> FingerConfig | None:
        """The stored config; None if there is none; :class:`ConfigBroken` if it fails its check."""
        image = self.store.load()
        return None if image is None else FingerConfig.from_bytes(image)

    def save(self, config: FingerConfig) -> int:
        """Commit ``config``; returns the record's sequence number."""
        return self.store.commit(config.to_bytes())


RTKP_NAMES = tuple(p.name for p in P.RUNTIME_KEY_PARAMETERS)
_RTKP_FORMAT = b"RK01"


class RuntimeKeyParameters:
    """The runtime key parameters in RAM, kept up to date by the firmware (SI where it can).

    ``recent_max_c[j]`` holds the maximum temperature of each of the last ten records (for
    ``max_temperature_last_10``); ``period_max_c[j]`` the maximum since the last record.
    """

    def __init__(self) -> None:
        self.values: dict[str, float] = {p.name: 0.0 for p in P.RUNTIME_KEY_PARAMETERS}
        self.recent_max_c: list[list[float]] = [[], []]
        self.period_max_c = [-math.inf, -math.inf]

    def note_temperature(self, j: int, celsius: float) -> None:
        """A temperature reading of motor ``j``."""
        if celsius > self.period_max_c[j]:
            self.period_max_c[j] = celsius
            key = f"rtkp.j{j}.max_temperature"
            self.values[key] = max(self.values[key], celsius)

    def close_period(self) -> None:
        """A record is being written: the period's maxima become the 'last' figures."""
        for j in (0, 1):
            peak = self.period_max_c[j]
            if math.isfinite(peak):
                ring = self.recent_max_c[j]
                ring.append(peak)
                del ring[:-10]
                self.values[f"rtkp.j{j}.max_temperature_last"] = peak
                self.values[f"rtkp.j{j}.max_temperature_last_10"] = max(ring)
            self.period_max_c[j] = -math.inf

    def wire_value(self, name: str) -> float:
        """The value as the parameter's wire type holds it."""
        p = P.param_by_name(name)
        v = self.values[name]
        return float(int(v)) if p.type is not P.ParamType.FLOAT32 else float(v)

    def to_bytes(self) -> bytes:
        """Record image: the 17 values as float64, then each joint's ten-record ring."""
        body = struct.pack(f"<{len(RTKP_NAMES)}d", *(self.values[n] for n in RTKP_NAMES))
        for j in (0, 1):
            ring = self.recent_max_c[j]
            body += struct.pack("<B", len(ring)) + struct.pack(f"<{len(ring)}d", *ring)
        return _RTKP_FORMAT + body

    @classmethod
    def from_bytes(cls, image: bytes) -> RuntimeKeyParameters:
        """Parse a record (a malformed one gives fresh, zeroed parameters)."""
        out = cls()
        n = len(RTKP_NAMES)
        try:
            if image[:4] != _RTKP_FORMAT:
                raise ValueError("format")
            vals = struct.unpack_from(f"<{n}d", image, 4)
            off = 4 + 8 * n
            for j in (0, 1):
                (count,) = struct.unpack_from("<B", image, off)
                off += 1
                out.recent_max_c[j] = list(struct.unpack_from(f"<{count}d", image, off))
                off += 8 * count
        except (struct.error, ValueError):
            return out
        out.values = dict(zip(RTKP_NAMES, vals, strict=True))
        return out


class NvmRtkp:
    """The runtime key parameters' two flash banks."""

    def __init__(self, flash: EmulatedFlash) -> None:
        self.store = FlashRecordStore(flash, *RTKP_BANKS, name="rtkp")

    def load(self) -> RuntimeKeyParameters:
        """The stored parameters (zeros if none)."""
        image = self.store.load()
        return RuntimeKeyParameters() if image is None else RuntimeKeyParameters.from_bytes(image)

    def record(self, rtkp: RuntimeKeyParameters) -> None:
        """Write a record (closes the temperature period, counts the record, notes the sector)."""
        rtkp.close_period()
        rtkp.values["rtkp.record_count"] += 1
        seq_bank = 0 if self.store.active_sector == self.store.banks[1][0] else 1
        rtkp.values["rtkp.flash_sector"] = self.store.banks[seq_bank][0]
        self.store.commit(rtkp.to_bytes())
