"""Commands: every motion and settings command is acknowledged (Ack with its ref_type), takes
effect where the stream shows it, and a command naming a slot that is not there is refused as a
whole. The hand moves during these checks (a reset to zero, a short grasp): clear its workspace.
"""

from __future__ import annotations

import time

from host_sdk.conformance.checks._motion import assert_unmoved, hold_here, settle, snapshot
from host_sdk.conformance.registry import CheckFailed, CheckSkipped, Context, check, describe
from protocol import params as catalogue
from protocol.host import JointMode, Posture, RejectCode, WatchdogBehaviour
from protocol.host import messages as m
from protocol.host.limits import JOINT_CURRENT_LIMIT_MA

RESET_FROM_DEG = 15.0
"""Where joint 0 of each finger is sent before the Reset check, °."""

RESET_TOLERANCE_DEG = 1.0
"""How close to 0° a joint must come to rest after Reset, ° (ten times the ±0.1° precision:
this checks the command, not the accuracy)."""

NO_REPLY_WAIT_S = 0.2
"""How long a message that must not be answered is watched, s."""


def _fingers(ctx: Context) -> tuple[int, ...]:
    if not ctx.finger_slots:
        raise CheckSkipped("no finger is present")
    return ctx.finger_slots


@check(
    "commands", "heartbeat_not_answered", "A Heartbeat is not answered (it only feeds the watchdog)"
)
def heartbeat_not_answered(ctx: Context) -> str:
    seq = ctx.link.send(m.Heartbeat(12345))
    got = ctx.link.wait_reply(seq, NO_REPLY_WAIT_S)
    if got is not None:
        raise CheckFailed(describe(got), "no answer")
    return f"no answer within {NO_REPLY_WAIT_S:g} s"


@check("commands", "configure_watchdog", "ConfigureWatchdog (arm, disarm) is acknowledged")
def configure_watchdog(ctx: Context) -> str:
    ctx.expect_ack(m.ConfigureWatchdog(0))
    return ctx.expect_ack(m.ConfigureWatchdog(1000, WatchdogBehaviour.HOLD))


@check(
    "commands",
    "set_report_rate",
    "SetReportRate is acknowledged and QueryReportRate then reports the new rate",
)
def set_report_rate(ctx: Context) -> str:
    original = ctx.welcome.report_rate_hz
    try:
        ctx.expect_ack(m.SetReportRate(30))
        r = ctx.expect_reply(m.QueryReportRate(), m.ReportRate)
        if r.rate_hz != 30:
            raise CheckFailed(f"{r.rate_hz} Hz after SetReportRate(30)", "30 Hz")
    finally:
        ctx.reply(m.SetReportRate(original))
    return f"30 Hz set and read back; {original} Hz restored"


@check("commands", "set_speed", "SetSpeed for every present joint is acknowledged")
def set_speed(ctx: Context) -> str:
    speeds = tuple(m.JointSpeed(s, j, 70.0) for s in ctx.present_slots for j in (0, 1))
    if not speeds:
        raise CheckSkipped("no board is present")
    return ctx.expect_ack(m.SetSpeed(speeds))


@check("commands", "set_max_current", "SetMaxCurrent for every present joint is acknowledged")
def set_max_current(ctx: Context) -> str:
    limits = tuple(
        m.JointCurrentLimit(s, j, JOINT_CURRENT_LIMIT_MA[j])
        for s in ctx.present_slots
        for j in (0, 1)
    )
    if not limits:
        raise CheckSkipped("no board is present")
    return ctx.expect_ack(m.SetMaxCurrent(limits))


@check(
    "commands",
    "joint_control",
    "JointControl in position mode is acknowledged and the joints report POSITION mode",
)
def joint_control(ctx: Context) -> str:
    _fingers(ctx)
    state = settle(ctx.link)
    got = hold_here(ctx.link, state, ctx.reply_timeout_s)
    if not isinstance(got, m.Ack):
        raise CheckFailed(describe(got), "Ack")
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        s = ctx.link.next_state(0.5)
        if s is not None and all(
            js.mode is JointMode.POSITION for f in s.fingers for js in f.joints
        ):
            return f"Ack; {2 * len(s.fingers)} finger joints in POSITION mode"
    raise CheckFailed("joints not in POSITION mode 1 s after the Ack", "POSITION in the stream")


@check("commands", "stop", "Stop (all, one finger, one joint) is acknowledged")
def stop(ctx: Context) -> str:
    slot = _fingers(ctx)[0]
    ctx.expect_ack(m.Stop(slot, 1))
    ctx.expect_ack(m.Stop(slot))
    return ctx.expect_ack(m.Stop())


@check("commands", "reset", "Reset is acknowledged and every finger joint comes to rest at 0°")
def reset(ctx: Context) -> str:
    slots = _fingers(ctx)
    away = tuple(m.JointTarget(s, 0, JointMode.POSITION, RESET_FROM_DEG) for s in slots)
    ctx.expect_ack(m.JointControl(away))
    settle(ctx.link, 3.0)
    ack = ctx.expect_ack(m.Reset())
    state = settle(ctx.link, 5.0)
    worst = max(abs(js.position_deg) for f in state.fingers for js in f.joints)
    if worst > RESET_TOLERANCE_DEG:
        raise CheckFailed(f"a joint rests at {worst:.2f}° after Reset", "every joint at 0°")
    return f"{ack}; from {RESET_FROM_DEG:g}° to rest within {worst:.2f}° of zero"


@check("commands", "set_posture", "SetPosture (three fingers) is acknowledged")
def set_posture(ctx: Context) -> str:
    if 0 not in ctx.present_slots:
        raise CheckSkipped("no palm board")
    return ctx.expect_ack(m.SetPosture(Posture.THREE_FINGERS))


@check(
    "commands",
    "grasp_and_release",
    "GraspCurrent, GraspDistance and Release are acknowledged",
)
def grasp_and_release(ctx: Context) -> str:
    _fingers(ctx)
    if 0 not in ctx.present_slots:
        raise CheckSkipped("no palm board")
    posture = Posture.THREE_FINGERS if len(ctx.finger_slots) >= 3 else Posture.TWO_FINGERS
    ctx.expect_ack(m.GraspCurrent(posture, 50, 30))
    time.sleep(0.1)
    ctx.expect_ack(m.Release())
    ctx.expect_ack(m.GraspDistance(posture, 100.0))
    time.sleep(0.1)
    ctx.expect_ack(m.Release())
    ctx.expect_ack(m.Stop())
    return f"{posture.name}: grasp by current and by distance, released"


@check(
    "commands",
    "absent_slot_refused",
    "JointControl naming an empty slot is refused as a whole and nothing moves",
)
def absent_slot_refused(ctx: Context) -> str:
    slot = ctx.absent_slot()
    if slot is None:
        raise CheckSkipped("every slot 1…6 is present")
    present = _fingers(ctx)[0]
    before = snapshot(settle(ctx.link))
    targets = (
        m.JointTarget(present, 0, JointMode.POSITION, 20.0),
        m.JointTarget(slot, 0, JointMode.POSITION, 20.0),
    )
    rej = ctx.expect_reject(
        m.JointControl(targets), (RejectCode.UNKNOWN_JOINT, RejectCode.FINGER_ABSENT)
    )
    time.sleep(0.2)
    after = ctx.link.next_state(1.0)
    if after is None:
        raise CheckFailed("no state after the command", "the stream goes on")
    unmoved = assert_unmoved(before, snapshot(after), "the refused command")
    return f"slot {slot}: Reject {rej.code.name}; slot {present} not moved ({unmoved})"


@check("commands", "rtkp_record", "RtkpRecord is acknowledged")
def rtkp_record(ctx: Context) -> str:
    return ctx.expect_ack(m.RtkpRecord(_fingers(ctx)[0]))


@check(
    "commands",
    "config_write",
    "ConfigWrite of a value it already has (no commit) is acknowledged",
)
def config_write(ctx: Context) -> str:
    slot = _fingers(ctx)[0]
    page = ctx.expect_reply(m.ConfigRead(slot, 0), m.ConfigPage)
    writable = [p for p in page.params if p.param.access is catalogue.Access.RW]
    if not writable:
        raise CheckSkipped("page 0 holds no writable parameter")
    p = writable[0]
    ack = ctx.expect_ack(m.ConfigWrite(slot, (m.ParamValue(p.param_id, p.value),), False))
    return f"{p.param.name} = {p.value:g} written back: {ack}"


@check(
    "commands",
    "set_network",
    "SetNetwork with the settings the hand has is acknowledged",
)
def set_network(ctx: Context) -> str:
    r = ctx.expect_reply(m.QueryNetwork(), m.NetworkSettings)
    return ctx.expect_ack(m.SetNetwork(r.ip, r.netmask, r.gateway))
