"""Drive measurements under load (issue 20), in virtual time through the host link and fault API.

Each function is one experiment on a fresh :class:`~tools.characterize.rig.Rig` (a pure function
of its arguments and the seed) and returns what a host saw, plus the plant's truth where the host
cannot see it (the clutch's slip count).

Sign convention of the outside torque: negative = extension, against a flexed hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_sim.plant.clutch import JOINT0_CLUTCH, JOINT1_CLUTCH
from firmware_sim.plant.joint import JOINT0_AXIS, JOINT1_AXIS
from protocol.host import FaultBits, JointMode, messages
from tools.characterize.rig import Rig, RigError

SLOT = 1
"""The finger the drive experiments use (the left one of the 3F hand)."""
HOLD_DEG = 20.0
"""Where a joint holds while an outside torque pushes it back, °."""
CURRENT_LIMIT_MA = (700.0, 400.0)
"""The vendor's current limits (hand-spec §2), mA."""
OVERLOAD_FLAGS = (FaultBits.OVERLOAD_J0, FaultBits.OVERLOAD_J1)


def t_max(joint: int) -> float:
    """The clutch's T_max (seed eq. 3.2 with the emulator's parameters), N·m."""
    return (JOINT0_CLUTCH, JOINT1_CLUTCH)[joint].max_torque_nm


def stall_torque(joint: int, current_ma: float) -> float:
    """Documented forward stall torque N·η_f·(k_t·i − τ_c) at ``current_ma``, N·m."""
    return (JOINT0_AXIS, JOINT1_AXIS)[joint].stall_torque_nm(current_ma / 1000.0)


def _reported_deg(rig: Rig, joint: int) -> float:
    return rig.finger_state(SLOT).joints[joint].position_deg


def _hold(rig: Rig, joint: int, angle_deg: float, settle_s: float = 1.0) -> None:
    rig.command({(SLOT, joint): (JointMode.POSITION, angle_deg)})
    rig.run(settle_s)


@dataclass(frozen=True)
class HoldResult:
    """An outside torque below T_max on a held joint."""

    joint: int
    fraction: float
    profile: str
    torque_nm: float
    max_deflection_deg: float
    """Largest |reported angle − hold| while the torque acted."""
    final_deflection_deg: float
    """|reported angle − hold| at the end of the push (a load above the stall torque is held
    where it left the joint: the gear's static band)."""
    overload_events: int
    slips: int
    """The clutch's own slip count (plant truth)."""


def hold_under_torque(
    joint: int, fraction: float, profile: str = "step", *, seed: int = 1, push_s: float = 1.0
) -> HoldResult:
    """Hold at :data:`HOLD_DEG`, then push with ``fraction × T_max`` (a step, or a ramp over
    0.5 s) for ``push_s``; deflection from the state stream, events from the link."""
    torque = -fraction * t_max(joint)
    ramp_s = 0.5 if profile == "ramp" else 0.0
    with Rig(seed) as rig:
        _hold(rig, joint, HOLD_DEG)
        axis = rig.truth_axis(SLOT, joint)
        slips0 = axis.clutch.slip_count
        rig.clear()
        worst = [0.0]

        def push(t: float) -> None:
            k = 1.0 if ramp_s == 0.0 else min(1.0, t / ramp_s)
            rig.faults.external_torque(SLOT, joint, torque * k)

        def watch(t: float) -> None:
            push(t)
            if rig.inbox and isinstance(rig.inbox[-1][1], messages.HandState):
                worst[0] = max(worst[0], abs(_reported_deg(rig, joint) - HOLD_DEG))

        rig.run(push_s + ramp_s, watch)
        final = abs(_reported_deg(rig, joint) - HOLD_DEG)
        rig.faults.external_torque(SLOT, joint, 0.0)
        rig.run(0.2)
        events = len(rig.take(messages.Overload))
        return HoldResult(
            joint,
            fraction,
            profile,
            torque,
            worst[0],
            final,
            events,
            axis.clutch.slip_count - slips0,
        )


@dataclass(frozen=True)
class OverloadResult:
    """An outside torque above T_max: the clutch slips, the hand reports it, the joint returns."""

    joint: int
    fraction: float
    overload_events: int
    flag_raised: int
    """Fault events that raised the joint's OVERLOAD flag."""
    flag_cleared: int
    """Fault events that cleared it again (the re-seat)."""
    slips: int
    """The clutch's own slip count (plant truth)."""
    release_after_ms: float
    """From the torque's application to the plunger leaving its groove (plant truth), ms."""
    latency_ms: float
    """From the plunger leaving its groove to the Overload event's device timestamp, ms."""
    return_error_deg: float
    """|reported angle − target| 3 s after the torque is gone."""


def overload(joint: int, fraction: float, *, seed: int = 1, push_s: float = 0.3) -> OverloadResult:
    """Hold at :data:`HOLD_DEG`; ``fraction × T_max`` against it for ``push_s``; then nothing."""
    torque = -fraction * t_max(joint)
    with Rig(seed) as rig:
        _hold(rig, joint, HOLD_DEG)
        axis = rig.truth_axis(SLOT, joint)
        slips0 = axis.clutch.slip_count
        rig.clear()
        t0 = rig.now
        released = [math.nan]

        def watch(_t: float) -> None:
            if math.isnan(released[0]) and not axis.clutch.engaged:
                released[0] = rig.now

        rig.faults.external_torque(SLOT, joint, torque)
        rig.run(push_s, watch)
        rig.faults.external_torque(SLOT, joint, 0.0)
        rig.run(3.0)
        ovl = [m for _, m in rig.take(messages.Overload) if m.slot == SLOT and m.joint == joint]
        flag = OVERLOAD_FLAGS[joint]
        raised = cleared = 0
        had = False
        for _, f in rig.take(messages.Fault):
            if f.slot != SLOT:
                continue
            has = bool(f.bits & flag)
            raised += has and not had
            cleared += had and not has
            had = has
        first = ovl[0].timestamp_us * 1e-6 if ovl else math.nan
        return OverloadResult(
            joint,
            fraction,
            len(ovl),
            raised,
            cleared,
            axis.clutch.slip_count - slips0,
            (released[0] - t0) * 1e3,
            (first - released[0]) * 1e3,
            abs(_reported_deg(rig, joint) - HOLD_DEG),
        )


def advance_against(
    joint: int, current_ma: float, load_nm: float, *, seed: int = 1, run_s: float = 1.0
) -> float:
    """From rest at −30°, current mode at ``current_ma`` against a constant ``load_nm``
    (opposing flexion): how far the joint advances in ``run_s``, ° (reported)."""
    with Rig(seed) as rig:
        _hold(rig, joint, -30.0)
        rig.faults.external_torque(SLOT, joint, -load_nm)
        rig.run(0.3)
        start = _reported_deg(rig, joint)
        rig.command({(SLOT, joint): (JointMode.CURRENT, current_ma)})
        rig.run(run_s)
        return _reported_deg(rig, joint) - start


ADVANCED_DEG = 1.0
"""A joint that moved on by more than this in 1 s against a constant load was not stalled."""


def measured_stall_torque(joint: int, current_ma: float, *, seed: int = 1, steps: int = 5) -> float:
    """The load at which a current-mode joint stops advancing, by bisection over 0.8…1.2 × the
    documented stall torque (to 0.4 / 2^(steps−1) of it), N·m."""
    tau = stall_torque(joint, current_ma)
    lo, hi = 0.8 * tau, 1.2 * tau
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if advance_against(joint, current_ma, mid, seed=seed) > ADVANCED_DEG:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class GraspResult:
    """A current-mode close on the 62 mm cylinder."""

    currents_ma: tuple[float, float]
    slips: int
    """Clutch slips over all fingers and joints (plant truth)."""
    overload_events: int
    module_forces_n: tuple[tuple[float, float], ...]
    """(proximal, distal) reported module force per finger at the end, N."""
    peak_coupling_nm: tuple[float, float]
    """Largest torque each joint kind's clutch carried (plant truth), N·m."""


def cylinder_grasp(
    current_j0_ma: float, current_j1_ma: float, *, seed: int = 1, hold_s: float = 2.0
) -> GraspResult:
    """The demo's grasp: pre-grasp 10°/30° in position mode, then close in current mode."""
    slots = (1, 2, 3)
    with Rig(seed) as rig:
        rig.faults.place_object("cylinder", diameter_mm=62)
        pre = {(s, j): (JointMode.POSITION, v) for s in slots for j, v in ((0, 10.0), (1, 30.0))}
        rig.command(pre)
        rig.run(1.0)
        axes = [rig.truth_axis(s, j) for s in slots for j in (0, 1)]
        slips0 = sum(a.clutch.slip_count for a in axes)
        rig.clear()
        close = {
            (s, j): (JointMode.CURRENT, v)
            for s in slots
            for j, v in ((0, current_j0_ma), (1, current_j1_ma))
        }
        rig.command(close)
        peak = [0.0, 0.0]

        def watch(_t: float) -> None:
            for k, a in enumerate(axes):
                peak[k % 2] = max(peak[k % 2], abs(a.coupling_torque_nm))

        rig.run(hold_s, watch)
        forces = tuple(
            (
                rig.finger_state(s).modules[0].force_mn / 1000.0,
                rig.finger_state(s).modules[1].force_mn / 1000.0,
            )
            for s in slots
        )
        return GraspResult(
            (current_j0_ma, current_j1_ma),
            sum(a.clutch.slip_count for a in axes) - slips0,
            len(rig.take(messages.Overload)),
            forces,
            (peak[0], peak[1]),
        )


def coasting_push(torque_nm: float, *, seed: int = 1, run_s: float = 1.5) -> tuple[int, int]:
    """Joint 0 stopped (``Stop``: its bridge off, coasting) pushed by ``torque_nm`` into its end
    stop: (Overload events, clutch slips)."""
    with Rig(seed) as rig:
        _hold(rig, 0, 20.0)
        reply = rig.request(messages.Stop(slot=SLOT, joint=0))
        if not isinstance(reply, messages.Ack):
            raise RigError(f"Stop refused: {reply!r}")
        rig.run(0.1)
        axis = rig.truth_axis(SLOT, 0)
        slips0 = axis.clutch.slip_count
        rig.clear()
        rig.faults.external_torque(SLOT, 0, -torque_nm)
        rig.run(run_s)
        return len(rig.take(messages.Overload)), axis.clutch.slip_count - slips0


def backdriven_into_stop(
    fraction: float, current_ma: float, *, seed: int = 1, run_s: float = 1.5
) -> tuple[int, int, float]:
    """Joint 0 holding at 20° with its current limit lowered to ``current_ma``, back-driven by
    ``fraction × T_max`` into its end stop: (Overload events, clutch slips, final reported °)."""
    with Rig(seed) as rig:
        rig.set_max_current(SLOT, 0, current_ma)
        _hold(rig, 0, 20.0)
        axis = rig.truth_axis(SLOT, 0)
        slips0 = axis.clutch.slip_count
        rig.clear()
        rig.faults.external_torque(SLOT, 0, -fraction * t_max(0))
        rig.run(run_s)
        return (
            len(rig.take(messages.Overload)),
            axis.clutch.slip_count - slips0,
            _reported_deg(rig, 0),
        )
