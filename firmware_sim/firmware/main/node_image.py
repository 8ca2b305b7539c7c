"""The main board's picture of one finger node, kept up to date from its CAN frames.

The main board does not see a finger's plant; it sees TELEMETRY_POS / TELEMETRY_CUR / TACTILE
(one set per SYNC), STATUS, TEMPERATURE, FAULT and HEARTBEAT frames (:mod:`protocol.can`). A
:class:`FingerImage` holds the latest value of every signal and turns it into the host link's
:class:`~protocol.host.messages.FingerState`, applying eq. 3.3 to the tactile channels.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from protocol.can import FaultFlag, NodeState
from protocol.can import JointMode as CanMode
from protocol.host import FaultBits, JointMode, messages
from protocol.params import ConfigState

MODULE_STRUTS_MM: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 22.0), (0.0, 22.0))
"""Strut positions of knuckle module 0 (proximal) and 1 (distal) along the knuckle, mm from the
module origin: the finger's geometry as the main board's firmware is built with it (a build
constant of the firmware, as on the real board; equal to the plant's
:data:`firmware_sim.plant.tactile.PROXIMAL_MODULE` / ``DISTAL_MODULE``, checked by a test)."""


_CAN_TO_HOST_MODE = {
    CanMode.POSITION: JointMode.POSITION,
    CanMode.CURRENT: JointMode.CURRENT,
    CanMode.VELOCITY: JointMode.VELOCITY,
    CanMode.FORCE: JointMode.FORCE,
    CanMode.HOLD: JointMode.POSITION,  # holding is a position loop on the present angle
    CanMode.OFF: JointMode.IDLE,
}

_FAULT_MAP: tuple[tuple[FaultFlag, FaultBits], ...] = (
    (FaultFlag.OVERLOAD_J0, FaultBits.OVERLOAD_J0),
    (FaultFlag.OVERLOAD_J1, FaultBits.OVERLOAD_J1),
    (FaultFlag.OVER_CURRENT_J0, FaultBits.OVERCURRENT_J0),
    (FaultFlag.OVER_CURRENT_J1, FaultBits.OVERCURRENT_J1),
    (FaultFlag.OVER_TEMPERATURE_J0, FaultBits.OVERTEMP_J0),
    (FaultFlag.OVER_TEMPERATURE_J1, FaultBits.OVERTEMP_J1),
    (FaultFlag.ANGLE_LIMIT_J0, FaultBits.POSITION_LIMIT),
    (FaultFlag.ANGLE_LIMIT_J1, FaultBits.POSITION_LIMIT),
    (FaultFlag.CAN_ERROR_PASSIVE, FaultBits.CAN_ERROR),
    (FaultFlag.CAN_BUS_OFF, FaultBits.CAN_ERROR),
    (FaultFlag.SUPPLY_LOW, FaultBits.POWER),
    (FaultFlag.CONFIG_BROKEN, FaultBits.CONFIG_BROKEN),
    (FaultFlag.SENSOR_FAULT, FaultBits.ANGLE_SENSOR),
)


CAN_STATE_FLAGS = FaultFlag.CAN_ERROR_WARNING | FaultFlag.CAN_ERROR_PASSIVE | FaultFlag.CAN_BUS_OFF
"""The FaultFlag bits that mirror a node's CAN error state. They are taken from FAULT frames
only: each state change comes in a FAULT frame of its own, in order, while a STATUS frame that
waited in a TX buffer through a bus-off can arrive after the FAULT frame of the recovery and would
bring back a state the node has left."""


@functools.lru_cache(maxsize=256)
def host_fault_bits(flags: int) -> FaultBits:
    """CAN :class:`FaultFlag` bits → the host link's :class:`FaultBits`.

    Cached: the state report maps every finger's flags 60 times a second, and the flag enums'
    ``&``/``|`` cost ~1 µs each (a handful of distinct values occur in practice).
    """
    out = FaultBits.NONE
    for can_bit, host_bit in _FAULT_MAP:
        if flags & can_bit:
            out |= host_bit
    return out


def knuckle_contact(f0_mn: float, f1_mn: float, module: int) -> messages.KnuckleContact:
    """Eq. 3.3 on one knuckle module: F_c = ΣF_si, x_c = ΣF_si·x_si / F_c (0 mm with no force)."""
    x0, x1 = MODULE_STRUTS_MM[module]
    fc = f0_mn + f1_mn
    xc = (f0_mn * x0 + f1_mn * x1) / fc if fc > 0 else 0.0
    return messages.KnuckleContact.trusted(min(fc, 65535.0), round(xc, 2))  # in range: eq. 3.3


@dataclass
class JointImage:
    """One joint as last reported (wire units of :mod:`protocol.can`)."""

    mode: CanMode = CanMode.OFF
    angle_deg: float = 0.0
    velocity_dps: float = 0.0
    current_ma: float = 0.0
    duty_pct: float = 0.0
    temperature_c: float = 25.0
    at_target: bool = False


@dataclass
class FingerImage:
    """The main board's view of the finger node in one slot."""

    node: int
    joints: tuple[JointImage, JointImage] = field(
        default_factory=lambda: (JointImage(), JointImage())
    )
    channels_mn: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    state: NodeState = NodeState.BOOT
    config_state: ConfigState = ConfigState.NORMAL
    config_version: int = 0
    firmware: tuple[int, int, int] = (0, 0, 0)
    faults: int = 0
    """CAN FaultFlag bits active now."""
    tec: int = 0
    rec: int = 0
    supply_mv: float = 0.0
    board_temperature_c: float = 25.0
    sync_seq: int = -1
    """SYNC.sequence of the last complete telemetry set."""
    command_seq: int = -1
    last_heard: float = -math.inf
    status_at: float = -math.inf
    """When the last STATUS frame came (a finger answers every COMMAND with one, taken or not)."""
    frames: int = 0
    uptime_s: int = 0

    def apply(self, name: str, s: dict[str, float], now: float) -> None:
        """Take in one decoded frame from this node."""
        self.last_heard = now
        self.frames += 1
        j0, j1 = self.joints
        if name == "TELEMETRY_POS":
            j0.angle_deg, j1.angle_deg = s["angle_j0"], s["angle_j1"]
            j0.velocity_dps, j1.velocity_dps = s["velocity_j0"], s["velocity_j1"]
        elif name == "TELEMETRY_CUR":
            j0.current_ma, j1.current_ma = s["current_j0"], s["current_j1"]
            j0.duty_pct, j1.duty_pct = s["duty_j0"], s["duty_j1"]
            self.sync_seq = int(s["sync_seq"])
        elif name == "TACTILE":
            self.channels_mn = [float(s[f"force_{ch}"]) for ch in range(4)]
        elif name == "STATUS":
            j0.mode, j1.mode = CanMode(int(s["mode_j0"])), CanMode(int(s["mode_j1"]))
            j0.at_target, j1.at_target = bool(s["at_target_j0"]), bool(s["at_target_j1"])
            self.state = NodeState(int(s["state"]))
            self.config_state = ConfigState(int(s["config_state"]))
            self.faults = int(s["faults"]) & ~CAN_STATE_FLAGS | self.faults & CAN_STATE_FLAGS
            self.command_seq = int(s["command_seq"])
            self.status_at = now
        elif name == "TEMPERATURE":
            j0.temperature_c, j1.temperature_c = s["temperature_j0"], s["temperature_j1"]
            self.board_temperature_c = s["temperature_board"]
            self.supply_mv = s["supply_voltage"]
        elif name == "FAULT":
            self.faults = int(s["faults"])
            self.tec, self.rec = int(s["tec"]), int(s["rec"])
            self.supply_mv = s["supply_voltage"]
        elif name == "HEARTBEAT":
            self.firmware = (
                int(s["firmware_major"]),
                int(s["firmware_minor"]),
                int(s["firmware_patch"]),
            )
            self.state = NodeState(int(s["state"]))
            self.config_state = ConfigState(int(s["config_state"]))
            self.config_version = int(s["config_version"])
            self.uptime_s = int(s["uptime"])

    @property
    def firmware_text(self) -> str:
        """``"major.minor.patch"``."""
        return ".".join(str(v) for v in self.firmware)

    def host_faults(self, *, silent: bool) -> FaultBits:
        """The slot's host-link fault bits (COMM_TIMEOUT added while the node is silent)."""
        bits = host_fault_bits(self.faults)
        if silent:
            bits |= FaultBits.COMM_TIMEOUT
        return bits

    def finger_state(self, slot: int, *, silent: bool = False) -> messages.FingerState:
        """This node as the host link's FingerState.

        Built with ``trusted`` (quantised, not range-checked again, 60 times a second): every
        value is clipped to its host range here, or comes from a CAN signal whose range lies
        inside it.
        """
        joints = tuple(
            messages.JointState.trusted(
                _CAN_TO_HOST_MODE[j.mode],
                _clip(j.angle_deg, 327.67),
                _clip(j.velocity_dps, 3276.7),
                _clip(j.current_ma, 32767),
                _clip(j.temperature_c, 3276.7),
            )
            for j in self.joints
        )
        ch = self.channels_mn
        return messages.FingerState.trusted(
            slot,
            self.host_faults(silent=silent),
            (joints[0], joints[1]),
            (ch[0], ch[1], ch[2], ch[3]),
            (knuckle_contact(ch[0], ch[1], 0), knuckle_contact(ch[2], ch[3], 1)),
        )


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
