"""Value limits of the host link: part of the protocol's definition, so both ends reject the same.

Each figure names its source. These are the limits every hand variant shares; a device may refuse
more (a narrower joint range of one variant) with ``RejectCode.OUT_OF_RANGE`` and a reason.
"""

from __future__ import annotations

FINGER_ANGLE_LIMIT_DEG = 90.0
"""|angle| of a finger joint target (hand-spec §1: ±90° for every joint; vendor host check)."""

PALM_ANGLE_MIN_DEG = -90.0
PALM_ANGLE_MAX_DEG = 150.0
"""Palm joint target range: the union of the 3F's ±90° (robot model) and the 5F's palm
differential joints pj, mj ∈ [−60°, 150°] (vendor demo ``main.cc`` command 20)."""

JOINT_CURRENT_LIMIT_MA = (700, 400)
"""|current| per joint index: joint 0 ≤ 700 mA, joint 1 ≤ 400 mA (vendor SDK, hand-spec §2)."""

VELOCITY_LIMIT_DPS = 1000.0
"""|velocity| target and speed setting, °/s: the config's max_speed factory default of 1000 °/s
(GUI manual table 5; the vendor SDK itself sets no host limit). The joints reach about 70 °/s."""

FORCE_TARGET_MAX_MN = 29_419
"""Force target ceiling, mN: the vendor demo refuses 3000 or more on a GUI axis in grams-force,
and 3000 gf = 29.42 N. Force targets travel in mN (press only: 0 and up)."""

GRASP_DISTANCE_MAX_MM = 200.0
"""Parallel grasp target distance (vendor demo: distance ≤ 200 mm)."""

REPORT_RATE_MAX_HZ = 60
"""State stream rate ceiling (hand-spec §5: settable, never above 60 Hz)."""
REPORT_RATE_MIN_HZ = 1
"""Slowest state stream rate; an assumption (the vendor gives none): 0 would mean "off", which
the vendor does not offer either."""

WATCHDOG_MIN_TIMEOUT_MS = 50
"""Shortest host watchdog timeout; an assumption: three 60 Hz state periods, and the vendor's rule
that every joint command should last longer than 50 ms."""
WATCHDOG_MAX_TIMEOUT_MS = 60_000
"""Longest host watchdog timeout; an assumption (one minute)."""

CLIENT_NAME_MAX_BYTES = 32
VERSION_TEXT_MAX_BYTES = 32
REASON_MAX_BYTES = 200

PARAMS_PER_PAGE = 128
"""Parameter entries per configuration page: 128 × 7 bytes + header fits MAX_PAYLOAD (1024)."""
