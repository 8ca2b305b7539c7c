"""The other figures the emulator claims, measured through the host link and the fault API.

Each function is one experiment on a fresh :class:`~tools.characterize.rig.Rig` in virtual time.
Reported quantities come from the state stream (0.01° angle steps, mN forces); the plant's truth
(the true joint angle) only where a figure is about the gap between the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.host import JointMode, messages
from tools.characterize.rig import Rig

SLOT = 1


@dataclass(frozen=True)
class StepResponse:
    """A position step of one joint."""

    joint: int
    step_deg: float
    times_s: tuple[float, ...]
    angles_deg: tuple[float, ...]
    """Reported angle, one value per state report (60 Hz)."""
    peak_speed_dps: float
    """Largest reported speed."""
    mean_speed_dps: float
    """Travel between 10 % and 90 % of the step over its time (the joint speed figure)."""
    overshoot_deg: float
    settle_s: float
    """From the command to staying inside ±0.1° of the target (reported)."""
    final_error_deg: float
    """|reported − target| at the end."""
    true_error_deg: float
    """|true − target| at the end (plant truth: what the Hall sensor's error hides)."""


def step_response(
    joint: int,
    step_deg: float = 60.0,
    *,
    seed: int = 1,
    run_s: float = 3.0,
    slot: int = SLOT,
    load_nm: float = 0.0,
) -> StepResponse:
    """From 0° to ``step_deg`` in position mode (``load_nm``: an outside torque throughout)."""
    with Rig(seed) as rig:
        rig.command({(slot, joint): (JointMode.POSITION, 0.0)})
        if load_nm:
            rig.faults.external_torque(slot, joint, load_nm)
        rig.run(1.0)
        rig.clear()
        t0 = rig.now
        rig.command({(slot, joint): (JointMode.POSITION, step_deg)})
        rig.run(run_s)
        samples: list[tuple[float, float, float]] = []
        for t, m in rig.inbox:
            if isinstance(m, messages.HandState):
                js = _joint_state(m, slot, joint)
                samples.append((t - t0, js.position_deg, js.velocity_dps))
        times = tuple(s[0] for s in samples)
        angles = tuple(s[1] for s in samples)
        sign = 1.0 if step_deg >= 0 else -1.0
        overshoot = max([0.0, *(sign * (a - step_deg) for a in angles)])
        outside = [t for t, a in zip(times, angles, strict=True) if abs(a - step_deg) > 0.1]
        settle = outside[-1] if outside else 0.0
        lo = next(t for t, a in zip(times, angles, strict=True) if sign * a >= 0.1 * abs(step_deg))
        hi = next(t for t, a in zip(times, angles, strict=True) if sign * a >= 0.9 * abs(step_deg))
        true_deg = math.degrees(_true_angle(rig, slot, joint))
        return StepResponse(
            joint,
            step_deg,
            times,
            angles,
            max(abs(s[2]) for s in samples),
            0.8 * abs(step_deg) / (hi - lo),
            overshoot,
            settle,
            abs(angles[-1] - step_deg),
            abs(true_deg - step_deg),
        )


def _joint_state(m: messages.HandState, slot: int, joint: int) -> messages.JointState:
    if slot == 0:
        if m.palm is None:
            raise LookupError("no palm in the state report")
        return m.palm.joints[joint]
    f = m.finger(slot)
    if f is None:
        raise LookupError(f"no finger in slot {slot}")
    return f.joints[joint]


def _true_angle(rig: Rig, slot: int, joint: int) -> float:
    if slot == 0:
        return rig.hand.main.pico.plant.joints[joint].angle_rad
    return rig.truth_axis(slot, joint).angle_rad


def velocity_stop(joint: int, speed_dps: float = 70.0, *, seed: int = 1) -> float:
    """Velocity mode towards the +90° soft limit from 0°: where the joint comes to rest, °."""
    with Rig(seed) as rig:
        rig.command({(SLOT, joint): (JointMode.VELOCITY, speed_dps)})
        rig.run(2.5)
        return math.degrees(rig.truth_axis(SLOT, joint).angle_rad)


def report_rate(*, seed: int = 1, seconds: float = 2.0) -> float:
    """State reports per second at the default rate, Hz (device timestamps)."""
    with Rig(seed) as rig:
        rig.run(0.1)
        rig.clear()
        rig.run(seconds)
        stamps = [m.timestamp_us for _, m in rig.take(messages.HandState)]
        return (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-6)


@dataclass(frozen=True)
class ModuleReading:
    """One contact on a knuckle module and what the hand reported."""

    module: int
    position_mm: float
    force_n: float
    reported_force_n: float
    reported_position_mm: float

    @property
    def force_error(self) -> float:
        """Relative force error."""
        return self.reported_force_n / self.force_n - 1.0

    @property
    def position_error_mm(self) -> float:
        """Contact point error, mm."""
        return self.reported_position_mm - self.position_mm


def module_map(
    module: int,
    positions_mm: tuple[float, ...],
    forces_n: tuple[float, ...],
    *,
    seed: int = 1,
) -> list[ModuleReading]:
    """Press each force at each position on a module (fault API); what the state reports."""
    out: list[ModuleReading] = []
    with Rig(seed) as rig:
        rig.run(0.2)
        for x in positions_mm:
            for f in forces_n:
                rig.faults.contact_force(SLOT, module, x / 1000.0, f)
                rig.run(0.15)
                c = rig.finger_state(SLOT).modules[module]
                out.append(ModuleReading(module, x, f, c.force_mn / 1000.0, c.position_mm))
            rig.faults.contact_force(SLOT, module, x / 1000.0, 0.0)
        return out


def palm_rest(joint: int, target_deg: float = 40.0, *, seed: int = 1) -> tuple[float, float]:
    """A palm base stepped to ``target_deg``: (|reported − target|, |true − target|) at rest, °."""
    r = step_response(joint, target_deg, seed=seed, run_s=3.0, slot=0)
    return r.final_error_deg, r.true_error_deg
