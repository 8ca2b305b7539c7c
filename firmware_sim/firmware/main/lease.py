"""The control lease: which host connection may command the hand.

Several hosts may be connected at once (TCP clients, the pty); one of them controls, the others
watch. The rules (this emulator's; the vendor's hand has one host):

* a command that moves or reconfigures the hand from a client while **nobody** holds the lease
  gives that client the lease (so a vendor-style script that just commands works);
* while another client holds it, such a command is refused with ``NOT_LEASE_HOLDER``;
  ``LeaseAcquire`` is refused with ``LEASE_HELD``; ``LeaseTakeOver`` takes it explicitly;
* ``Stop`` is accepted from every client (an emergency stop must never be refused);
* queries are open to every client;
* the lease is freed when its holder releases it, says Hello again, or disconnects.

Every change is reported to every client with ``LeaseChanged`` (the role it now has).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from protocol.host import LeaseRole

C = TypeVar("C")


class ControlLease(Generic[C]):
    """Holder bookkeeping; ``on_change(old, new)`` runs after every change of holder."""

    def __init__(self, on_change: Callable[[C | None, C | None], None]) -> None:
        self._holder: C | None = None
        self._on_change = on_change
        self.changes = 0

    @property
    def holder(self) -> C | None:
        """The client holding the lease (None: free)."""
        return self._holder

    def role(self, client: C) -> LeaseRole:
        """``client``'s role."""
        if self._holder is None:
            return LeaseRole.NONE
        return LeaseRole.HOLDER if self._holder is client else LeaseRole.OTHER

    def may_command(self, client: C) -> bool:
        """True if ``client`` holds the lease or nobody does."""
        return self._holder is None or self._holder is client

    def give(self, client: C | None) -> None:
        """Make ``client`` the holder (None frees it)."""
        if client is self._holder:
            return
        old, self._holder = self._holder, client
        self.changes += 1
        self._on_change(old, client)

    def drop(self, client: C) -> bool:
        """Free the lease if ``client`` holds it; True if it did."""
        if self._holder is client:
            self.give(None)
            return True
        return False
