"""What the main board needs from its link to the pico (palm) board.

The pico board sits on the main board's SPI bus, not on CAN (seed 3.3.3). The SPI master that
implements this interface (:mod:`firmware_sim.firmware.main.pico_master`) runs the transfers; the
host-link layer only sees this interface, so a hand without a palm board (or with the palm's board
not answering) is handled in one place.
"""

from __future__ import annotations

from typing import Protocol

from protocol.host import messages


class PalmLink(Protocol):
    """The palm's two rotation joints (position only) and its tactile module, as seen by the
    main board."""

    @property
    def present(self) -> bool:
        """True while the pico board answers on SPI."""
        ...

    @property
    def version(self) -> str:
        """The pico firmware's version text (empty while absent)."""
        ...

    @property
    def transfers(self) -> int:
        """Transfers made so far (a command is taken or refused within two)."""
        ...

    @property
    def refusals(self) -> int:
        """Commands the pico refused so far (the previous targets were kept)."""
        ...

    @property
    def settled(self) -> bool:
        """True once the latest change was taken or refused."""
        ...

    def position(self, joint: int, angle_deg: float) -> None:
        """Move palm joint ``joint`` (0 left base, 1 right base) to ``angle_deg``."""
        ...

    def hold(self, joints: tuple[int, ...]) -> None:
        """Hold the given joints where they are."""
        ...

    def release(self) -> None:
        """Switch both palm motors off."""
        ...

    def set_limits(
        self, joint: int, *, max_current_ma: float | None = None, speed_dps: float | None = None
    ) -> None:
        """Runtime limits of a palm joint (None: unchanged)."""
        ...

    def state(self) -> messages.PalmState | None:
        """The palm's latest state (None while absent)."""
        ...
