"""What the studio does, without the web: pages, the control lease, commands, events, versions.

:class:`Studio` owns one :class:`~host_sdk.hand.Hand` (connected with ``control="watch"``) and
speaks to the hand only through its public API, so the same page drives the emulator and the real
hand. Pages watch by default. A page that asks for control makes the studio's connection take the
hand's control lease (as any SDK client does, host watchdog and heartbeats included); from then on
that page — and no other — may command. A second page watches and says who controls.

* **Validation is the SDK's**: every target goes through :meth:`JointCommand.create` (the same
  check, the same message as ``hand.move`` …) *before* the lease is even looked at, so an
  out-of-range value is refused with the SDK's message and nothing is sent.
* **STOP is never refused for the lease** (the SDK sends ``Stop`` from watchers too): any page's
  STOP stops the hand, and also a running strategy or step test.
* **A page that goes away** (closed, or its socket lost) while it controls the hand: the studio
  stops the hand and gives the lease back, so no page-less studio keeps driving it. (The hand's
  own watchdog still guards the studio process itself, as for any host.)
"""

from __future__ import annotations

import collections
import logging
import secrets
import threading
import time
from collections.abc import Mapping
from typing import Any

from host_sdk.commands import JointCommand, parse_mode
from host_sdk.errors import DoraHandError, LeaseError
from host_sdk.events import Event, EventKind
from host_sdk.hand import Hand, Versions
from host_sdk.state import HandState
from host_sdk.studio.bus import BusMonitor
from host_sdk.studio.hub import StreamHub
from host_sdk.studio.serialize import layout_json, state_json
from host_sdk.vendor import GESTURES_3F, VENDOR_ONLY_5F_GESTURES, gesture

__all__ = ["EVENT_LOG", "NotInControl", "Studio"]

log = logging.getLogger(__name__)

EVENT_LOG = 200
"""Events kept for a page that opens later (the page's log starts with them)."""

CLIENT_NAME = "dorahand-studio"
"""The studio's client name on the hand (what another client sees as the lease holder)."""


class NotInControl(LeaseError):
    """This page does not hold the control lease (it watches); the message says who does."""


class Studio:
    """The studio's state and actions over one connected hand.

    :param hand: a connected :class:`Hand` (the studio does not take the lease until a page asks).
    :param hub: where states and events go (a new :class:`StreamHub` by default).
    :param bus: the target's CAN bus, where it exposes one (:class:`~.bus.BusMonitor`).
    """

    def __init__(
        self, hand: Hand, hub: StreamHub | None = None, *, bus: BusMonitor | None = None
    ) -> None:
        self.hand = hand
        self.hub = hub or StreamHub()
        self.bus = bus
        self._lock = threading.RLock()
        self.controller: str | None = None
        """The page id that controls the hand through the studio, or None."""
        self.pages: dict[str, float] = {}
        """Open pages: id → time opened (monotonic)."""
        self._index = 0
        self.events: collections.deque[dict[str, Any]] = collections.deque(maxlen=EVENT_LOG)
        self._versions: Versions | None = None
        self._versions_dirty = True
        self._closed = False
        from host_sdk.studio.cpa import StepTester
        from host_sdk.studio.strategies import StrategyRunner

        self.strategy = StrategyRunner(self)
        self.cpa = StepTester(self)
        self._remove_state = hand.on_state(self._on_state)
        self._remove_event = hand.on_event(self._on_event)

    def close(self) -> None:
        """Stop what runs, give the lease back, stop listening (the hand stays open)."""
        if self._closed:
            return
        self._closed = True
        self.strategy.stop()
        self._remove_state()
        self._remove_event()
        with self._lock:
            if self.controller is not None:
                self._give_back(stop=True)

    # ------------------------------------------------------------------ the streams

    def _on_state(self, state: HandState) -> None:
        self._index += 1
        self.hub.publish(state_json(state, self._index))

    def _on_event(self, event: Event) -> None:
        item = {
            "type": "event",
            "kind": event.kind.value,
            "detail": event.detail,
            "t": event.timestamp_s,
            "finger": event.finger,
            "wall": time.time() * 1000.0,
        }
        self.events.append(item)
        self.hub.publish(item)
        if event.kind in (EventKind.FINGER_JOINED, EventKind.FINGER_LEFT):
            self._versions_dirty = True
        if event.kind is EventKind.RECONNECTED and self.controller is None and self.hand.lease.held:
            # the SDK took the lease back on reconnecting, but the page that held it is gone
            try:
                self.hand.lease.release()
            except DoraHandError as exc:
                log.warning("freeing the lease after reconnecting: %s", exc)
        if event.kind in (
            EventKind.LEASE_CHANGED,
            EventKind.CONNECTION_LOST,
            EventKind.RECONNECTED,
        ):
            with self._lock:
                if self.controller is not None and not self.hand.lease.held:
                    log.warning("the studio lost the control lease (%s)", event.detail)
                    self.strategy.stop(send_stop=False)
                    self.controller = None
            self.publish_lease()

    def publish_lease(self) -> None:
        """Tell every page who controls the hand now."""
        self.hub.publish(self.lease_json())

    def publish(self, message: dict[str, Any]) -> None:
        """Send a message to every page."""
        self.hub.publish(message)

    # ------------------------------------------------------------------ pages and the lease

    def open_page(self) -> str:
        """Register a new page (it watches); returns its id."""
        page = secrets.token_urlsafe(9)
        with self._lock:
            self.pages[page] = time.monotonic()
        return page

    def close_page(self, page: str) -> None:
        """A page went away: if it controlled the hand, stop the hand and give the lease back."""
        with self._lock:
            self.pages.pop(page, None)
            if self.controller == page:
                log.warning("the controlling page went away: stopping the hand, freeing the lease")
                self._give_back(stop=True)
        self.publish_lease()

    def lease_json(self) -> dict[str, Any]:
        """``{"type": "lease", "controller": page id or None, "hand_role", "holder"}``."""
        lease = self.hand.lease
        return {
            "type": "lease",
            "controller": self.controller,
            "hand_role": lease.role.name.lower(),
            "holder": lease.holder,
            "studio": CLIENT_NAME,
        }

    def acquire(self, page: str, *, take_over: bool = False) -> None:
        """Give ``page`` control: take the hand's lease (``take_over`` from another client).

        :raises NotInControl: another page of this studio controls the hand.
        :raises LeaseError: another client holds the lease (and ``take_over`` is false).
        """
        self._check_page(page)
        with self._lock:
            if self.controller not in (None, page):
                if not take_over:
                    raise NotInControl(
                        "another studio page controls the hand; this page watches "
                        "(take over to control it from here)"
                    )
                self.strategy.stop(send_stop=False)
            if not self.hand.lease.held:
                if take_over:
                    self.hand.lease.take_over()
                else:
                    try:
                        self.hand.lease.acquire()
                    except LeaseError as exc:
                        holder = self.hand.lease.holder or "another client"
                        raise LeaseError(
                            f"{holder} controls the hand ({exc}); take over to control it "
                            "from this page"
                        ) from exc
            self.controller = page
        self.publish_lease()

    def release(self, page: str) -> None:
        """``page`` gives control back (the hand keeps its targets; nothing is stopped)."""
        with self._lock:
            if self.controller != page:
                raise NotInControl("this page does not control the hand")
            self._give_back(stop=False)
        self.publish_lease()

    def _give_back(self, *, stop: bool) -> None:
        self.strategy.stop(send_stop=False)
        self.controller = None
        try:
            if stop and self.hand.connected:
                self.hand.stop()
            self.hand.lease.release()
        except DoraHandError as exc:
            log.warning("giving the lease back: %s", exc)

    def _check_page(self, page: str | None) -> str:
        if not page:
            raise ValueError("the request names no page (header X-Studio-Page)")
        if page not in self.pages:
            raise ValueError(f"unknown page {page!r}: reload the page")
        return page

    def require_control(self, page: str | None) -> None:
        """:raises NotInControl: ``page`` does not control the hand (it watches)."""
        with self._lock:
            if self.controller is not None and self.controller == page and self.hand.lease.held:
                return
            if self.controller is not None:
                raise NotInControl("this page is watching: another studio page controls the hand")
            lease = self.hand.lease
            who = f"{lease.holder} controls the hand" if lease.holder else "nobody controls it"
            raise NotInControl(f"this page is watching ({who}): take control first")

    # ------------------------------------------------------------------ what the page shows

    def versions(self) -> Versions | None:
        """The hand's versions (asked again after a finger joined or left); None if unreadable."""
        if self._versions_dirty or self._versions is None:
            try:
                self._versions = self.hand.versions()
                self._versions_dirty = False
            except DoraHandError as exc:
                log.warning("reading versions: %s", exc)
        return self._versions

    def info(self) -> dict[str, Any]:
        """Product, layout, versions, report rate, fingers, connection, lease, gestures."""
        hand = self.hand
        versions = self.versions()
        return {
            "type": "info",
            "url": str(hand.url),
            "connected": hand.connected,
            "product": hand.product_type,
            "protocol": hand.protocol_version,
            "main_version": hand.main_version,
            "report_rate_hz": hand.report_rate_hz,
            "fingers_present": list(hand.fingers_present),
            "versions": None if versions is None else versions.as_json(),
            "layout": layout_json(hand.layout),
            "gestures": self.gestures(),
            "lease": self.lease_json(),
            "stats": dict(hand.stats),
        }

    def gestures(self) -> dict[str, Any]:
        """The vendor gestures valid for this product, and those that are not."""
        if self.hand.product_type == "3F":
            return {
                "valid": [
                    {"name": g.name, "description": g.description} for g in GESTURES_3F.values()
                ],
                "invalid": list(VENDOR_ONLY_5F_GESTURES),
                "note": "the 3F hand takes 7 of the vendor's 13 gestures",
            }
        return {
            "valid": [],
            "invalid": [*GESTURES_3F, *VENDOR_ONLY_5F_GESTURES],
            "note": f"the SDK has no gesture table for the {self.hand.product_type} hand",
        }

    # ------------------------------------------------------------------ commands

    def check_command(self, mode: str | int, targets: Mapping[str, Any]) -> JointCommand:
        """The SDK's own check of a command (names, modes, ranges); nothing is sent.

        :raises ValueError: the SDK's message (e.g. "…: position target 120 ° is out of range
            [-90, 90] °").
        """
        return JointCommand.create(parse_mode(mode), dict(targets), self.hand.layout)

    def command(self, page: str | None, mode: str | int, targets: Mapping[str, Any]) -> None:
        """Send targets in one mode: checked by the SDK first, then the lease, then sent."""
        cmd = self.check_command(mode, targets)
        self.require_control(page)
        self.hand.send(cmd)

    def stop(self, joint: str | None = None) -> None:
        """The emergency stop: any page, lease or not; also ends a strategy or a step test.

        The hand's Stop goes out first, without waiting for a running strategy to end; a command
        the strategy was already sending when STOP came is followed by a second Stop.
        """
        self.strategy.signal_stop()
        self.cpa.abort()
        sent = self.strategy.sent
        self.hand.stop(joint)
        self.strategy.stop(send_stop=False)
        if self.strategy.sent != sent:
            self.hand.stop(joint)

    def reset(self, page: str | None) -> None:
        """Every joint to zero (vendor RESET)."""
        self.require_control(page)
        self.hand.reset()

    def release_hand(self, page: str | None) -> None:
        """Open and let go (vendor release)."""
        self.require_control(page)
        self.hand.release()

    def gesture(self, page: str | None, name: str) -> None:
        """A vendor gesture valid for this product."""
        if self.hand.product_type != "3F":
            raise ValueError(f"the SDK has no gesture table for the {self.hand.product_type} hand")
        cmd = gesture(name).command(self.hand.layout)
        self.require_control(page)
        self.hand.send(cmd)

    def set_report_rate(self, page: str | None, rate_hz: int) -> None:
        """The state stream's rate, 1…60 Hz (checked by the SDK)."""
        self.require_control(page)
        self.hand.set_report_rate(rate_hz)
        self.publish({"type": "report_rate", "hz": self.hand.report_rate_hz})
