"""Where the simulator meets python-can: opening buses, a direct link, a bridge to a medium.

* :func:`open_bus` — a python-can bus chosen by interface name and channel with python-can's own
  configuration rules (explicit arguments, then ``CAN_INTERFACE``/``CAN_CHANNEL``/``CAN_CONFIG``,
  then ``~/.canrc`` and friends), with a plain-words error where the kernel has no SocketCAN.
* :class:`PythonCanLink` — a controller with no modelled medium at all: its frames go straight onto
  a python-can bus (``virtual`` in one process, SocketCAN ``vcan0`` across processes, real
  hardware), and what the bus carries arrives in its receive path.
* :class:`PythonCanBridge` — a :class:`~firmware_sim.bus.medium.CanMedium` mirrored to a python-can
  bus (every frame, optionally error frames), and frames from that bus injected into the medium,
  where they arbitrate like any node's.

Both poll the python-can bus from a clock task (``poll_interval_s``), so they work the same on a
virtual clock (deterministic within the process) and on a real-time one.
"""

from __future__ import annotations

import errno
import logging
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import can

from firmware_sim.bus.frame import CanFrame, FrameError
from firmware_sim.bus.nodes import GatewayNode
from firmware_sim.bus.port import CanController, NodeMode, TxOutcome
from firmware_sim.bus.timing import IFS_BITS, bit_time_ns, frame_bits
from firmware_sim.runtime import Clock, Task

if TYPE_CHECKING:
    from collections.abc import Callable

    from firmware_sim.bus.medium import CanMedium

log = logging.getLogger(__name__)

FRAME_LOG_LEVEL = 9
"""Per-frame trace level, below DEBUG (python-can's convention)."""

DEFAULT_POLL_INTERVAL_S = 0.0005
"""How often the python-can bus is drained (an assumption: fast enough for a 1 kHz loop)."""
MAX_FRAMES_PER_POLL = 256


class PythonCanError(Exception):
    """Base of the errors this module raises."""


class SocketCanUnavailable(PythonCanError):
    """The kernel has no SocketCAN (``AF_CAN``), or the named interface does not exist."""


def open_bus(interface: str | None = None, channel: Any = None, **kwargs: Any) -> can.BusABC:
    """A python-can bus, by interface name and channel (python-can's configuration conventions).

    ``interface`` and ``channel`` left as None are taken from the environment or python-can's
    config files, exactly as :func:`can.Bus` does.

    :raises SocketCanUnavailable: for SocketCAN on a kernel without it (``OSError`` errno 97, the
        raw error python-can lets through) or an interface that does not exist.
    :raises can.CanError: for any other failure to open the bus.
    """
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except OSError as exc:
        raise _socketcan_error(exc, channel) from exc
    except can.CanInitializationError as exc:
        cause = exc.__cause__ or exc.__context__
        if isinstance(cause, OSError) and cause.errno in (errno.EAFNOSUPPORT, errno.ENODEV):
            raise _socketcan_error(cause, channel) from exc
        raise


def _socketcan_error(exc: OSError, channel: Any) -> Exception:
    if exc.errno == errno.EAFNOSUPPORT:
        return SocketCanUnavailable(
            "this kernel has no SocketCAN (socket(AF_CAN) fails with errno 97): use the "
            "'virtual' interface, run inside ../shared/tools/vcan-run, or use a Linux machine with "
            "'sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up "
            "vcan0'"
        )
    if exc.errno == errno.ENODEV:
        return SocketCanUnavailable(
            f"CAN interface {channel!r} does not exist: create it with 'sudo ip link add dev "
            f"{channel} type vcan && sudo ip link set up {channel}'"
        )
    return exc


def socketcan_available(channel: str = "vcan0") -> tuple[bool, str]:
    """Whether a SocketCAN raw socket can be bound to ``channel`` here, and why not."""
    import socket

    if not hasattr(socket, "AF_CAN"):
        return False, "this Python has no socket.AF_CAN (not Linux)"
    try:
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as exc:
        return False, f"this kernel has no SocketCAN ({exc})"
    try:
        sock.bind((channel,))
    except OSError as exc:
        return False, f"no CAN interface {channel} ({exc})"
    finally:
        sock.close()
    return True, ""


def _frame_from_message(msg: can.Message, where: str) -> CanFrame | None:
    if msg.is_error_frame:
        return None
    try:
        return CanFrame.from_message(msg)
    except FrameError as exc:
        log.warning("%s: frame %s from python-can ignored: %s", where, msg, exc)
        return None


def _received_frames(bus: can.BusABC, where: str) -> Iterator[CanFrame]:
    """The frames ``bus`` has received by now, without waiting: at most
    :data:`MAX_FRAMES_PER_POLL` messages per call (error frames and malformed ones skipped)."""
    for _ in range(MAX_FRAMES_PER_POLL):
        msg = bus.recv(timeout=0)
        if msg is None:
            return
        frame = _frame_from_message(msg, where)
        if frame is not None:
            yield frame


class PythonCanLink:
    """A controller attached straight to a python-can bus, with no modelled medium.

    A frame the controller starts occupies it for the frame's duration at the controller's own bit
    rate (as the wire would), then goes out with ``bus.send``; frames the bus delivers reach the
    controller's receive path at the next poll. There is no arbitration, acknowledgement or error
    confinement here: python-can's ``virtual`` interface and ``vcan`` have none (a real adapter's
    own controller does that on its side).

    :param clock: the simulation clock.
    :param controller: e.g. an :class:`~firmware_sim.peripherals.Mcp2515`.
    :param bus: an open python-can bus (see :func:`open_bus`).
    :param own_bus: shut the bus down in :meth:`close`.
    :param name: for log messages.
    """

    def __init__(
        self,
        clock: Clock,
        controller: CanController,
        bus: can.BusABC,
        *,
        own_bus: bool = False,
        name: str | None = None,
        poll_interval_s: float = DEFAULT_POLL_INTERVAL_S,
    ) -> None:
        self.clock = clock
        self.controller = controller
        self.bus = bus
        self.name: str = name or str(getattr(controller, "name", "link"))
        self._own_bus = own_bus
        self._tx_task: Task | None = None
        self._closed = False
        self.sent = 0
        self.received = 0
        self.send_failures = 0
        controller.can_link(self)
        self._poll_task = clock.call_every(
            poll_interval_s, self.poll, name=f"{self.name}.python-can-poll", priority=-1
        )

    @classmethod
    def open(
        cls,
        clock: Clock,
        controller: CanController,
        interface: str | None = None,
        channel: Any = None,
        **kwargs: Any,
    ) -> PythonCanLink:
        """Open a python-can bus (:func:`open_bus`) and link ``controller`` to it."""
        return cls(clock, controller, open_bus(interface, channel, **kwargs), own_bus=True)

    # ---- CanLink ---------------------------------------------------------------------------

    def request(self) -> None:
        """The controller has something to send."""
        if self._tx_task is None and not self._closed:
            self._tx_task = self.clock.call_at_ns(
                self.clock.now_ns, self._start, name=f"{self.name}.tx"
            )

    def _bit_ns(self) -> int:
        bt = self.controller.can_bit_time_ns()
        return bt if bt is not None else bit_time_ns(500_000)

    def _start(self) -> None:
        self._tx_task = None
        ctrl = self.controller
        if self._closed or ctrl.can_mode() is not NodeMode.ACTIVE:
            return
        frame = ctrl.can_next_frame()
        if frame is None:
            return
        bit_ns = self._bit_ns()
        end = self.clock.now_ns + (frame_bits(frame) - IFS_BITS) * bit_ns
        self._tx_task = self.clock.call_at_ns(
            end, lambda: self._finish(frame, bit_ns), name=f"{self.name}.tx"
        )

    def _finish(self, frame: CanFrame, bit_ns: int) -> None:
        self._tx_task = None
        ctrl = self.controller
        try:
            self.bus.send(frame.to_message(timestamp=self.clock.now))
        except can.CanError as exc:
            # the host bus refused it (e.g. ENOBUFS): the frame stays pending and is retried
            self.send_failures += 1
            log.warning("%s: python-can send failed (%s); retrying", self.name, exc)
            ctrl.can_tx_outcome(TxOutcome.LOST_ARBITRATION)
            self._tx_task = self.clock.call_later(0.001, self._start, name=f"{self.name}.tx-retry")
            return
        self.sent += 1
        if log.isEnabledFor(FRAME_LOG_LEVEL):
            log.log(FRAME_LOG_LEVEL, "%s -> python-can %s", self.name, frame)
        ctrl.can_tx_outcome(TxOutcome.SUCCESS)
        if ctrl.can_tx_pending():
            self._tx_task = self.clock.call_at_ns(
                self.clock.now_ns + IFS_BITS * bit_ns, self._start, name=f"{self.name}.tx"
            )

    # ---- receive ---------------------------------------------------------------------------

    def poll(self) -> int:
        """Deliver what the python-can bus has received; returns the number of frames."""
        if self._closed:
            return 0
        ctrl = self.controller
        n = 0
        for frame in _received_frames(self.bus, self.name):
            mode = ctrl.can_mode()
            if mode is NodeMode.SLEEP:
                ctrl.can_bus_activity()
                continue
            if mode is NodeMode.ACTIVE or mode is NodeMode.LISTEN:
                ctrl.can_frame_seen(frame)
                n += 1
        self.received += n
        return n

    def close(self) -> None:
        """Detach the controller, stop polling and (if it owns it) shut the bus down."""
        if self._closed:
            return
        self._closed = True
        self._poll_task.cancel()
        if self._tx_task is not None:
            self._tx_task.cancel()
        self.controller.can_link(None)
        if self._own_bus:
            self.bus.shutdown()

    def __enter__(self) -> PythonCanLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PythonCanBridge:
    """Mirror a medium's traffic to a python-can bus and inject that bus's frames into the medium.

    :param medium: the modelled bus.
    :param bus: an open python-can bus; or give ``interface``/``channel`` (and python-can keyword
        arguments) to open one with :func:`open_bus`, which the bridge then owns.
    :param mirror: send every frame completed on the medium to the python-can bus.
    :param inject: put every frame received from the python-can bus on the medium, through a
        gateway node (it arbitrates, so it may wait for the wire).
    :param error_frames: mirror error frames too (SocketCAN encoding); off by default, since not
        every python-can interface accepts them.
    :param name: the gateway node's name on the medium.
    """

    def __init__(
        self,
        medium: CanMedium,
        bus: can.BusABC | None = None,
        *,
        interface: str | None = None,
        channel: Any = None,
        mirror: bool = True,
        inject: bool = True,
        error_frames: bool = False,
        poll_interval_s: float = DEFAULT_POLL_INTERVAL_S,
        name: str = "python-can",
        **bus_kwargs: Any,
    ) -> None:
        self.medium = medium
        self._own_bus = bus is None
        self.bus = bus if bus is not None else open_bus(interface, channel, **bus_kwargs)
        self.name = name
        self.mirrored = 0
        self.injected = 0
        self.send_failures = 0
        self._closed = False
        self._remove_listener: Callable[[], None] | None = None
        self._poll_task: Task | None = None
        self.gateway: GatewayNode | None = None
        if inject:
            self.gateway = GatewayNode(name)
            medium.attach(self.gateway, name=name, internal=True)
            self._poll_task = medium.clock.call_every(
                poll_interval_s, self.poll, name=f"{name}.poll", priority=-1
            )
        if mirror:
            self._remove_listener = medium.add_listener(
                self._mirror, error_frames=error_frames, exclude_senders={name}
            )

    def _mirror(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
        except can.CanError as exc:
            self.send_failures += 1
            log.warning("%s: could not mirror %s to python-can: %s", self.name, msg, exc)
            return
        self.mirrored += 1

    def poll(self) -> int:
        """Inject what the python-can bus has received; returns the number of frames."""
        gateway = self.gateway
        if gateway is None or self._closed:
            return 0
        n = 0
        for frame in _received_frames(self.bus, self.name):
            gateway.send(frame)
            n += 1
        self.injected += n
        return n

    def close(self) -> None:
        """Stop mirroring and injecting; detach the gateway; shut an owned bus down."""
        if self._closed:
            return
        self._closed = True
        if self._remove_listener is not None:
            self._remove_listener()
        if self._poll_task is not None:
            self._poll_task.cancel()
        if self.gateway is not None:
            self.medium.detach(self.name)
        if self._own_bus:
            self.bus.shutdown()

    def __enter__(self) -> PythonCanBridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
