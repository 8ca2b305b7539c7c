"""The CAN bus: frames, timing, the modelled medium, fault injection, and python-can at the edges.

* :class:`CanFrame` — the frame type drivers hand to firmware (``can.Message`` at the boundary);
* :class:`CanMedium` (alias ``CanBus``) — the modelled shared wire: arbitration, exact frame
  timing, CAN 2.0 fault confinement, statistics, :class:`BusFaults` fault injection;
* :class:`PythonCanLink` — a controller straight on a python-can bus (``virtual``, ``vcan0``);
* :class:`PythonCanBridge` — a medium mirrored to / fed from a python-can bus;
* :class:`BusRecorder` / :func:`replay` — python-can log files (.asc, .blf, …);
* :mod:`~firmware_sim.bus.timing` — frame bit lengths (nominal, worst case, exact) and bus load.
"""

from firmware_sim.bus.confinement import ErrorState, FaultConfinement
from firmware_sim.bus.frame import CanFrame, FrameError
from firmware_sim.bus.medium import (
    BusEvent,
    BusFaults,
    BusNode,
    CanMedium,
    CorruptionKind,
    ErrorKind,
    FaultHandle,
)
from firmware_sim.bus.nodes import BabblingNode, GatewayNode
from firmware_sim.bus.port import CanController, CanLink, NodeMode, TxOutcome
from firmware_sim.bus.pycan import (
    PythonCanBridge,
    PythonCanError,
    PythonCanLink,
    SocketCanUnavailable,
    open_bus,
    socketcan_available,
)
from firmware_sim.bus.record import BusRecorder, Replay, replay
from firmware_sim.bus.stats import BusStatistics, NodeStatistics
from firmware_sim.bus.timing import Stuffing, frame_bits, frame_duration_s

CanBus = CanMedium
"""The medium under the other name the issue uses."""

__all__ = [
    "BabblingNode",
    "BusEvent",
    "BusFaults",
    "BusNode",
    "BusRecorder",
    "BusStatistics",
    "CanBus",
    "CanController",
    "CanFrame",
    "CanLink",
    "CanMedium",
    "CorruptionKind",
    "ErrorKind",
    "ErrorState",
    "FaultConfinement",
    "FaultHandle",
    "FrameError",
    "GatewayNode",
    "NodeMode",
    "NodeStatistics",
    "PythonCanBridge",
    "PythonCanError",
    "PythonCanLink",
    "Replay",
    "SocketCanUnavailable",
    "Stuffing",
    "TxOutcome",
    "frame_bits",
    "frame_duration_s",
    "open_bus",
    "replay",
    "socketcan_available",
]
