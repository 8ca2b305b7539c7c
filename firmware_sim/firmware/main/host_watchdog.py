"""The main board's host watchdog: a silent controlling host puts the hand in a safe state.

When the host that holds control sends nothing for longer than :attr:`HostWatchdog.timeout_s`, the
main board applies the configured :class:`SafeBehaviour` once and reports it; when that host (or a
new controller) speaks again, the watchdog reports the recovery, so the host learns what happened
while it was away. The seed and the vendor SDK give no timeout; see :data:`DEFAULT_TIMEOUT_S`.
"""

from __future__ import annotations

import enum

DEFAULT_TIMEOUT_S = 1.0
"""Host silence before the safe behaviour, in s. Assumption: 60 missed 60 Hz control periods; long
enough for a host's garbage-collection pause, short enough that a crashed script does not leave
fingers squeezing for long."""


class SafeBehaviour(enum.Enum):
    """What the hand does when its controlling host falls silent.

    * ``HOLD`` — every joint holds its present position (position mode, target = where it is);
    * ``STOP`` — every motor is switched off (drives disabled; the worm-geared joint 1 still holds
      by self-locking, joint 0 may be back-driven).
    """

    HOLD = "hold"
    STOP = "stop"


class HostWatchdog:
    """Silence detector for the controlling host.

    :param timeout_s: allowed silence in s (> 0).
    :param behaviour: what the hand does on expiry.

    The watchdog is armed by the first :meth:`feed` (a hand that no host ever commanded has nothing
    to protect) and disarmed by :meth:`disarm` (the host released control on purpose).
    """

    def __init__(
        self, timeout_s: float = DEFAULT_TIMEOUT_S, behaviour: SafeBehaviour = SafeBehaviour.HOLD
    ) -> None:
        self.configure(timeout_s, behaviour)
        self._last_fed: float | None = None
        self.expired = False
        """True from expiry until the next :meth:`feed`."""
        self.expiries = 0
        """How often the watchdog has expired."""
        self.expired_at: float | None = None

    def configure(self, timeout_s: float, behaviour: SafeBehaviour) -> None:
        """Set the timeout (s) and the safe behaviour.

        :raises ValueError: for a timeout that is not positive.
        """
        if not timeout_s > 0:
            raise ValueError(f"host watchdog timeout must be > 0 s, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.behaviour = behaviour

    @property
    def armed(self) -> bool:
        """True once a controlling host has spoken (and not released control)."""
        return self._last_fed is not None

    def feed(self, now: float) -> float | None:
        """The controlling host spoke at ``now``.

        :returns: if the watchdog had expired, how long (s) the host was silent; else None.
        """
        silent_for = None
        if self.expired and self._last_fed is not None:
            silent_for = now - self._last_fed
        self._last_fed = now
        self.expired = False
        self.expired_at = None
        return silent_for

    def disarm(self) -> None:
        """Stop watching (the host released control)."""
        self._last_fed = None
        self.expired = False
        self.expired_at = None

    def check(self, now: float) -> bool:
        """Call on every main-board tick; True exactly once, at the tick the watchdog expires."""
        if self._last_fed is None or self.expired:
            return False
        if now - self._last_fed > self.timeout_s:
            self.expired = True
            self.expired_at = now
            self.expiries += 1
            return True
        return False
