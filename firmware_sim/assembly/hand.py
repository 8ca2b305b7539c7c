"""The whole virtual hand: main board, pico board, finger boards, power, CAN, host-link servers.

::

    from firmware_sim.assembly.hand import VirtualHand

    with VirtualHand.start({"variant": "3f", "plugged": [1, 2]}) as hand:  # slot 3 empty
        print(hand.urls)                           # {'tcp': 'tcp://127.0.0.1:40123', 'serial': …}
        hand.advance(0.5)                          # fingers detected, soft-started, booted
        finger = hand.faults.unplug(2)             # hot swap out …
        hand.advance(0.1)
        hand.faults.plug(3, finger)                # … and into another slot

Wiring (seed 3.3.2–3.3.3, hand-spec §4):

* the palm's :class:`~firmware_sim.power.PowerModule` (24 V → 12 V, 5 V) feeds the main board, the
  pico board and, through each slot's soft-start switch, the fingers;
* each finger slot is a :class:`~firmware_sim.power.SlotConnector`: a finger plugged in closes the
  slot's detection divider (its voltage from :mod:`firmware_sim.assembly.slots`), the main board
  measures it, debounces it, ramps the slot supply, and only then closes the slot's CAN switch,
  which attaches the finger's MCP2515 to the bus;
* one CAN bus (:class:`~firmware_sim.bus.medium.CanMedium`, in process) joins the main board's
  MCP2515 and the fingers'; the main board drives the 1 kHz hardware trigger line every board
  samples on;
* the pico board hangs off the main board's SPI bus;
* the host link is served over a pty (emulated USB CDC) and TCP (emulated Ethernet).

Time: virtual (:meth:`VirtualHand.advance`) or real (a thread runs the clock; the fault API and
the other methods marshal their work onto it).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from mypy_extensions import mypyc_attr

from firmware_sim.assembly.background import BackgroundClock
from firmware_sim.assembly.finger_board import FingerBoard
from firmware_sim.assembly.pico_board import PicoBoard
from firmware_sim.assembly.variants import HandConfig, as_config
from firmware_sim.bus.medium import CanMedium
from firmware_sim.bus.port import CanController, CanWire
from firmware_sim.firmware.drivers.mcp2515 import Mcp2515Driver
from firmware_sim.firmware.main.can_master import CanMaster
from firmware_sim.firmware.main.firmware import MainBoardConfig, MainBoardFirmware
from firmware_sim.firmware.main.host_watchdog import SafeBehaviour
from firmware_sim.firmware.main.hotswap import HotSwapManager, SlotState
from firmware_sim.firmware.main.mcp2515_port import Mcp2515Port
from firmware_sim.firmware.main.pico_master import PicoMaster
from firmware_sim.hostlink import PtyServer, TcpServer, parse_host_port
from firmware_sim.peripherals.gpio import GpioLine, TriggerGenerator
from firmware_sim.peripherals.mcp2515 import Mcp2515
from firmware_sim.power import DetectionAdc, PowerModule, SlotConnector, SlotPins, SlotPowerSwitch
from firmware_sim.runtime import Clock, LatenessSummary, RealTimeClock, VirtualClock
from firmware_sim.runtime.crossthread import call_and_wait

if TYPE_CHECKING:
    from host_sdk.hand import Hand

log = logging.getLogger(__name__)

T = TypeVar("T")

TRIGGER_PERIOD_S = 0.001
"""The hardware trigger: every board samples on its edge, 1 kHz (seed 3.3.2's sampling rate)."""

TRIGGER_PRIORITY = -5
"""Clock priority of the trigger pulse (after the plants' steps at -10, before the firmware)."""

CALL_TIMEOUT_S = 5.0
"""How long a call from another thread waits for the real-time clock's thread to run it."""


BOOT_TIMEOUT_S = 5.0
"""Longest hand time :meth:`VirtualHand.connect` runs for the plugged fingers to come up, s (they
take about 0.3 s: detection, soft start, boot)."""


@mypyc_attr(native_class=False)
class HandStateError(RuntimeError):
    """A hand method called in the wrong state (e.g. ``advance`` on a real-time hand)."""


def _slot_table() -> tuple[dict[int, float], Callable[[float], int | None]]:
    from firmware_sim.assembly import slots

    return dict(slots.SLOT_DETECTION_V), slots.slot_for_voltage


FINGER_LOGIC_CURRENT_A = 0.05
"""A finger board's logic draw from the slot supply (MCU, ADC, amplifiers, CAN transceiver),
in A. Assumption (not given): added to its motor currents for the slot switch's load."""


class FingerPlug:
    """A finger module's pogo pins: which slot they touch, and what they read there.

    A :class:`~firmware_sim.assembly.finger_board.FingerBoard` is built with this plug's
    :meth:`supply` and :meth:`detection` as its supply and detection inputs, so the same finger
    can be moved from slot to slot and sees each slot's own supply and voltage.
    """

    def __init__(self) -> None:
        self.connector: SlotConnector | None = None

    def supply(self) -> float:
        """The supply volts on the finger's power pins (0 V when not plugged)."""
        c = self.connector
        return c.supply_voltage if c is not None else 0.0

    def detection(self) -> float:
        """The volts on the finger's detection pin (0 V when not plugged)."""
        c = self.connector
        return c.detection_voltage if c is not None else 0.0


class SlotWiring:
    """What joins a plugged finger to its slot: the pogo pins and the slot's CAN switch.

    The finger board follows its supply by itself (it boots above its power-good level and dies
    below its brown-out level). A clock task at 1 kHz (physics, not firmware) follows the slot's
    CAN switch: the finger's MCP2515 is on the wire only while the pins touch, the supply is good,
    the main board has closed the slot's switch (:attr:`SlotConnector.bus_connected`) and the
    board is powered.

    :param connector: the slot.
    :param medium: the CAN bus.
    """

    PERIOD_S = 0.001
    PRIORITY = -20

    def __init__(self, clock: Clock, connector: SlotConnector, medium: CanWire) -> None:
        self.clock = clock
        self.connector = connector
        self.medium = medium
        self.finger: FingerBoard | None = None
        self.bus_name = f"slot{connector.slot}"
        self._on_bus = False
        self._task = clock.call_every(
            self.PERIOD_S, self.update, name=f"slot{connector.slot}-wiring", priority=self.PRIORITY
        )

    def insert(self, finger: FingerBoard, plug: FingerPlug) -> None:
        """Push ``finger`` into the slot (its pins bounce, then the main board takes over)."""
        self.connector.plug(finger)
        plug.connector = self.connector
        self.finger = finger
        plant = finger.plant

        bridges = finger.bridges
        rail_v = self.connector.switch.rail.nominal_v

        def draw() -> float:
            # Power balance of the H-bridges: each motor's terminal power comes from the supply
            # (regenerated power is not returned: the bridges' diodes and the bulk capacitor).
            if not finger.powered:
                return 0.0
            p = 0.0
            for j in (0, 1):
                p += max(0.0, bridges[j].terminal_voltage_v * plant.motor_current_a(j))
            return p / rail_v + FINGER_LOGIC_CURRENT_A

        self.connector.switch.set_load(draw)
        self.update()

    def remove(self, plug: FingerPlug) -> FingerBoard | None:
        """Pull the finger out: it loses power and leaves the bus at once."""
        finger = self.finger
        self.connector.unplug()
        plug.connector = None
        self.connector.switch.set_load(lambda: 0.0)
        self._leave_bus()
        if finger is not None and finger.powered:
            finger.power_off()  # its pins left the supply: it dies now, not at the next tick
        self.finger = None
        return finger

    def update(self) -> None:
        """Follow the slot's CAN switch."""
        finger = self.finger
        want = finger is not None and finger.powered and self.connector.bus_connected
        if want and not self._on_bus:
            assert finger is not None
            self.medium.attach(finger.mcp2515, name=self.bus_name)
            self._on_bus = True
        elif not want:
            self._leave_bus()

    def _leave_bus(self) -> None:
        if self._on_bus:
            self.medium.detach(self.bus_name)
            self._on_bus = False

    @property
    def on_bus(self) -> bool:
        """True while the finger's controller is attached to the CAN wire."""
        return self._on_bus

    def close(self) -> None:
        """Stop following (the hand is shut down)."""
        self._task.cancel()
        self._leave_bus()


class PythonCanWire:
    """The hand's CAN bus on a python-can interface instead of the modelled medium.

    Every board's MCP2515 gets its own python-can bus on ``channel`` (through
    :class:`~firmware_sim.bus.pycan.PythonCanLink`), so the traffic is what ``candump vcan0`` or
    any python-can tool sees. Attaching and detaching follow the slots' CAN switches as on the
    modelled medium. What python-can's ``virtual`` and ``vcan`` lack, this lacks too: no
    arbitration, acknowledgement or error confinement, and no bus fault injection.

    :param interface: python-can interface (``"socketcan"``, ``"virtual"``, …).
    :param channel: its channel (``"vcan0"``).
    :param bitrate: the bit rate the boards configure.
    """

    def __init__(self, clock: Clock, interface: str, channel: str, bitrate: int) -> None:
        self.clock = clock
        self.interface = interface
        self.channel = channel
        self.bitrate = bitrate
        self.name = f"{interface}:{channel}"
        self._links: dict[str, Any] = {}
        self._notifiers: list[Any] = []
        from firmware_sim.bus.pycan import open_bus

        probe = open_bus(interface, channel)  # fail here, with a clear error, not later
        probe.shutdown()

    def attach(self, controller: CanController, *, name: str) -> None:
        """Put ``controller`` on the python-can channel."""
        from firmware_sim.bus.pycan import PythonCanLink

        if name in self._links:
            raise ValueError(f"a node called {name!r} is already on {self.name}")
        self._links[name] = PythonCanLink.open(self.clock, controller, self.interface, self.channel)

    def detach(self, name: str) -> None:
        """Take node ``name`` off the channel."""
        self._links.pop(name).close()

    def add_listener(self, listener: object, *, error_frames: bool = False) -> Callable[[], None]:
        """Give ``listener`` (a :class:`can.Listener`, e.g. ``can.Logger``) every frame on the
        channel, from a python-can :class:`can.Notifier` of its own."""
        import can

        from firmware_sim.bus.pycan import open_bus

        bus = open_bus(self.interface, self.channel)
        notifier = can.Notifier(bus, [listener])  # type: ignore[list-item]
        self._notifiers.append((notifier, bus))

        def remove() -> None:
            notifier.stop()
            bus.shutdown()

        return remove

    @property
    def faults(self) -> Any:
        """Not available: bus faults need the modelled medium."""
        raise HandStateError(
            "CAN fault injection needs the in-process modelled bus (no --interface/--channel)"
        )

    def close(self) -> None:
        """Close every link."""
        for name in list(self._links):
            self.detach(name)


class MainBoard:
    """The main board's hardware and firmware, with the power module, the slots and the pico.

    :param clock: the hand's clock.
    :param config: the hand's configuration.
    :param medium: the CAN bus the main board's MCP2515 is attached to.
    """

    def __init__(self, clock: Clock, config: HandConfig, medium: CanWire) -> None:
        self.clock = clock
        self.config = config
        self.medium = medium
        self.power = PowerModule(config.supply_v)
        self.trigger_line = GpioLine("trigger")
        volts, lookup = _slot_table()
        adc = DetectionAdc(clock.child_rng("main-detection-adc"))
        self.connectors: dict[int, SlotConnector] = {}
        pins: dict[int, SlotPins] = {}
        for slot in config.finger_slots:
            switch = SlotPowerSwitch(self.power.rail_12v, clock)
            connector = SlotConnector(
                slot, volts[slot], switch, clock, clock.child_rng(f"slot{slot}")
            )
            self.connectors[slot] = connector
            pins[slot] = SlotPins(connector, adc)
        self.hotswap = HotSwapManager(pins, lookup)
        self.wiring = {
            slot: SlotWiring(clock, connector, medium)
            for slot, connector in self.connectors.items()
        }
        self.mcp2515 = Mcp2515(clock, name="main")
        medium.attach(self.mcp2515, name="main")
        chip = self.mcp2515
        self.driver = Mcp2515Driver(chip, int_pin=lambda: chip.int_asserted, name="main-can")
        self.driver.configure(medium.bitrate)
        self.can = CanMaster(clock, Mcp2515Port(self.driver, lambda: chip.int_asserted))
        can_master = self.can
        chip.on_int(lambda asserted: can_master.on_interrupt() if asserted else None)
        self.pico = PicoBoard(
            clock, seed=int(clock.child_rng("pico").integers(1 << 31)), trigger=self.trigger_line
        )
        self.spi = PicoMaster(clock, self.pico.spi_transfer)
        self.firmware = MainBoardFirmware(
            clock,
            MainBoardConfig(
                product=config.product,
                finger_slots=config.finger_slots,
                report_rate_hz=config.report_rate_hz,
                watchdog_timeout_s=config.watchdog_timeout_s,
                watchdog_behaviour=SafeBehaviour(config.watchdog_behaviour),
            ),
            self.hotswap,
            self.can,
            self.spi,
        )
        self._trigger: TriggerGenerator | None = None

    def power_on(self) -> None:
        """Rails up: the pico boots, the main board starts its tick, trigger, SPI and CAN."""
        self.pico.power_on()
        self._trigger = TriggerGenerator(
            self.clock, self.trigger_line, period_s=TRIGGER_PERIOD_S, priority=TRIGGER_PRIORITY
        )
        self.spi.start()
        self.firmware.start()

    def power_off(self) -> None:
        """Everything off (the hand is shut down)."""
        self.firmware.stop()
        self.spi.stop()
        if self._trigger is not None:
            self._trigger.stop()
        self.pico.close()
        for wiring in self.wiring.values():
            wiring.close()
        for connector in self.connectors.values():
            connector.switch.disable()
            connector.comm_enabled = False


class VirtualHand:
    """A complete virtual DoraHand and the servers a host connects to.

    :param config: a :class:`HandConfig`, a variant name (``"3f"``, ``"2f"``) or a dict.
    :param realtime: pace the hand to the wall clock (a thread runs it) instead of virtual time.
    :param seed: seeds every random figure of the hand (part tolerances, noise, bounce).
    :param tcp: ``HOST:PORT`` to serve TCP on (port 0: a free one); None: no TCP server.
    :param pty: serve the host link on a pseudo-terminal.
    :param pty_link: a stable path made a symlink to the pty's slave.
    :param can_log: record every CAN frame to this python-can log file (.asc, .blf, .log, …).
    :param can_interface: put the boards on this python-can interface instead of the in-process
        modelled bus (e.g. ``"socketcan"``); needs ``can_channel``.
    :param can_channel: the python-can channel (e.g. ``"vcan0"``).
    :param rt_priority: real time only: the ``SCHED_FIFO`` priority the clock thread asks for
        (:class:`~firmware_sim.runtime.RealTimeClock`); None: normal scheduling.
    :param spin_s: real time only: the clock's busy-wait before each deadline, s (None: the
        clock's default, :data:`~firmware_sim.runtime.realtime.DEFAULT_SPIN_S`).
    """

    def __init__(
        self,
        config: HandConfig | str | dict[str, Any] | None = None,
        *,
        realtime: bool = False,
        seed: int = 0,
        tcp: str | None = "127.0.0.1:0",
        pty: bool = True,
        pty_link: str | Path | None = None,
        can_log: str | Path | None = None,
        can_interface: str | None = None,
        can_channel: str | None = None,
        rt_priority: int | None = None,
        spin_s: float | None = None,
    ) -> None:
        self.config = as_config(config)
        if (can_interface is None) != (can_channel is None):
            raise HandStateError("give both can_interface and can_channel (or neither)")
        self.realtime = realtime
        self.seed = seed
        # Which clock, kept by type: this module is interpreted (for help()), and isinstance()
        # from interpreted code on the compiled clocks goes through ABCMeta, whose caches the
        # compiled subclasses of the abstract Clock share (one answer for all of them).
        self._realtime_clock: RealTimeClock | None = None
        self._virtual_clock: VirtualClock | None = None
        if realtime:
            self._realtime_clock = RealTimeClock(seed, priority=rt_priority)
            if spin_s is not None:
                self._realtime_clock.set_spin(spin_s)
        else:
            self._virtual_clock = VirtualClock(seed)
        self.clock: Clock = self._realtime_clock or self._virtual_clock  # type: ignore[assignment]
        self.medium: Any
        if can_interface is not None and can_channel is not None:
            self.medium = PythonCanWire(
                self.clock, can_interface, can_channel, self.config.can_bitrate
            )
        else:
            self.medium = CanMedium(self.clock, self.config.can_bitrate, name="dorahand")
        self.main = MainBoard(self.clock, self.config, self.medium)
        self._can_logger: Any = None
        self._remove_logger: Callable[[], None] | None = None
        if can_log is not None:
            import can

            self._can_logger = can.Logger(str(can_log))
            self._remove_logger = self.medium.add_listener(self._can_logger, error_frames=True)
        self._tcp_address = tcp
        self._want_pty = pty
        self._pty_link = pty_link
        self.tcp_server: TcpServer | None = None
        self.pty_server: PtyServer | None = None
        self._clock_thread: threading.Thread | None = None
        self._clock_thread_id: int | None = None
        self._thread_error: BaseException | None = None
        self._started = False
        self._stopped = False
        self._background: BackgroundClock | None = None
        self._background_users = 0
        from firmware_sim.faults import FaultInjector

        self.faults = FaultInjector(self)
        """The fault-injection API (see :class:`firmware_sim.faults.FaultInjector`)."""

    # ---- life cycle ----

    @classmethod
    def start(
        cls, config: HandConfig | str | dict[str, Any] | None = None, **kwargs: Any
    ) -> VirtualHand:
        """Build a hand, power it on and open its servers (see the constructor's parameters)."""
        hand = cls(config, **kwargs)
        try:
            hand.power_on()
        except BaseException:
            hand.stop()
            raise
        return hand

    def power_on(self) -> None:
        """Power the hand, plug the configured fingers, open the servers, start the clock."""
        if self._started:
            return
        self._started = True
        self.main.power_on()
        self.faults._plug_initial()
        firmware = self.main.firmware
        if self._tcp_address is not None:
            host, port = parse_host_port(self._tcp_address)
            self.tcp_server = TcpServer(firmware.new_session, self.clock, host, port)
            self.tcp_server.start()
        if self._want_pty:
            self.pty_server = PtyServer(firmware.new_session, self.clock, link=self._pty_link)
            self.pty_server.start()
        if self.realtime:
            self._clock_thread = threading.Thread(
                target=self._run_clock, name="dorahand-clock", daemon=True
            )
            self._clock_thread.start()

    def _run_clock(self) -> None:
        clock = self._realtime_clock
        assert clock is not None
        self._clock_thread_id = threading.get_ident()
        try:
            clock.run_forever()
        except BaseException as exc:  # reported by stop() and wait(); the thread must not vanish
            log.exception("the hand's clock thread stopped on an error")
            self._thread_error = exc

    def stop(self) -> None:
        """Close the servers, stop the clock, power everything down (idempotent)."""
        if self._stopped:
            return
        self._stopped = True
        if self._background is not None:
            self._background.stop()
            self._background = None
        if self._realtime_clock is not None and self._clock_thread is not None:
            self._realtime_clock.stop()
            self._clock_thread.join(timeout=5.0)
        for server in (self.tcp_server, self.pty_server):
            if server is not None:
                server.close()
        if self._realtime_clock is not None:
            # deliver the sessions' on_close calls queued by the servers
            self._realtime_clock.run(0)
        self.faults._close()
        if self._started:
            self.main.power_off()
        if self._remove_logger is not None:
            self._remove_logger()
        if self._can_logger is not None:
            self._can_logger.stop()
        if isinstance(self.medium, PythonCanWire):
            self.medium.close()

    def __enter__(self) -> VirtualHand:
        if not self._started:
            self.power_on()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def clock_error(self) -> BaseException | None:
        """The error that stopped a real-time hand's clock thread (None while it runs)."""
        return self._thread_error

    def lateness(self) -> LatenessSummary | None:
        """Tick lateness of a real-time hand (None in virtual time)."""
        clock = self._realtime_clock
        return clock.lateness.summary() if clock is not None else None

    # ---- where a host connects ----

    @property
    def urls(self) -> dict[str, str]:
        """The URLs a host uses: ``{"tcp": "tcp://127.0.0.1:2020", "serial": "serial:///dev/pts/7"}``."""
        out: dict[str, str] = {}
        if self.tcp_server is not None:
            out["tcp"] = self.tcp_server.url
        if self.pty_server is not None:
            out["serial"] = self.pty_server.url
        return out

    @property
    def url(self) -> str:
        """The first URL (TCP if served, else the serial device)."""
        urls = self.urls
        if not urls:
            raise HandStateError("the hand serves no host link (no TCP and no pty)")
        return next(iter(urls.values()))

    # ---- time ----

    @property
    def now(self) -> float:
        """The hand's clock, s since power-up."""
        return self.clock.now

    def advance(self, seconds: float) -> None:
        """Run the hand for ``seconds`` of virtual time.

        :raises HandStateError: on a real-time hand (its clock runs by itself).
        """
        clock = self._virtual_clock
        if clock is None:
            raise HandStateError("advance() is for virtual time; a real-time hand runs by itself")
        background = self._live_background()
        if background is not None and not background.on_clock_thread():
            background.sleep_hand_time(seconds)  # its thread runs the clock: wait for it
            return
        clock.advance(seconds)

    def run_until(
        self, predicate: Callable[[], bool], timeout_s: float, *, step_s: float = 0.001
    ) -> bool:
        """Advance virtual time in steps until ``predicate()`` holds or ``timeout_s`` passes.

        :returns: whether the predicate held.
        """
        clock = self.clock
        end_ns = clock.now_ns + round(timeout_s * 1e9)
        step_ns = max(1, round(step_s * 1e9))
        background = self._live_background()
        if background is not None and not background.on_clock_thread():
            while not background.call(predicate):
                if clock.now_ns >= end_ns:
                    return False
                background.sleep_hand_time(step_s)
            return True
        while not predicate():
            left = end_ns - clock.now_ns
            if left <= 0:
                return False
            if self._virtual_clock is None:
                raise HandStateError("run_until() is for virtual time")
            self._virtual_clock.advance_ns(min(step_ns, left))
        return True

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` on the hand's clock thread and return its result (direct in virtual time).

        :raises TimeoutError: when the real-time clock's thread does not run it in time.
        """
        background = self._live_background()
        if background is not None:
            return background.call(fn)
        rt = self._realtime_clock
        if rt is None or not rt.running:
            return fn()
        if threading.get_ident() == self._clock_thread_id:
            return fn()
        return call_and_wait(rt.call_soon_threadsafe, fn, CALL_TIMEOUT_S, "the hand's clock thread")

    # ---- a host client in the same process ----

    def _live_background(self) -> BackgroundClock | None:
        background = self._background
        return background if background is not None and background.running else None

    def run_in_background(self) -> BackgroundClock:
        """Let a thread run this virtual-time hand's clock, following the wall clock.

        For a host client in the same process (:meth:`connect` does it for you). Meanwhile
        :meth:`advance` waits for the hand's time to pass, and the fault API and the other
        methods run their work on the clock's thread. Stop it with its ``stop()``; the hand
        stays powered, and :meth:`advance` drives it again.

        :raises HandStateError: on a real-time hand (its clock already runs by itself).
        """
        virtual = self._virtual_clock
        if virtual is None:
            raise HandStateError("a real-time hand's clock already runs by itself")
        if self._background is None or not self._background.running:
            self._background = BackgroundClock(virtual.advance, lambda: virtual.now).start()
        return self._background

    def connect(self, **kwargs: Any) -> Hand:
        """A :class:`host_sdk.Hand` connected to this hand, its clock run in the background.

        ``with sim.connect() as hand:`` is the way to drive an in-process hand with the SDK:
        the hand's clock follows the wall clock on a thread (:meth:`run_in_background`) while
        the returned client is open, so its waits and timeouts see the hand's time pass. Closing
        the last client stops the thread. The plugged fingers are booted first (in virtual time,
        as fast as the CPU allows), so they are operational when it returns. ``kwargs`` go to
        :meth:`host_sdk.Hand.connect`.
        """
        from host_sdk.hand import Hand

        if not self._started:
            self.power_on()
        if self.realtime:
            return Hand.connect(self.url, **kwargs)
        if self._live_background() is None:  # first boot the plugged fingers, as fast as it goes
            wanted = set(self.config.plugged_slots)
            self.run_until(
                lambda: wanted <= set(self.main.hotswap.operational_slots()), BOOT_TIMEOUT_S
            )
        background = self.run_in_background()
        self._background_users += 1

        def done() -> None:
            self._background_users -= 1
            if self._background_users <= 0 and self._background is background:
                background.stop()
                self._background = None

        try:
            hand = Hand.connect(self.url, **kwargs)
        except BaseException:
            done()
            raise
        hand.on_close(done)
        return hand

    # ---- looking inside (for tests and scripts) ----

    @property
    def firmware(self) -> MainBoardFirmware:
        """The main board's firmware."""
        return self.main.firmware

    def slot_state(self, slot: int) -> SlotState:
        """A finger slot's hot-swap state."""
        return self.call(lambda: self.main.hotswap.state(slot))

    def operational_slots(self) -> list[int]:
        """Slots whose finger is operational."""
        return self.call(self.main.hotswap.operational_slots)

    @property
    def hotswap(self) -> HotSwapManager:
        """The main board's hot-swap manager."""
        return self.main.hotswap

    def __repr__(self) -> str:
        mode = "real time" if self.realtime else "virtual time"
        return f"<VirtualHand {self.config.variant.upper()} {mode} t={self.clock.now:.3f} s>"
