"""A finger plant closed directly by the control library (no board, no CAN): plant and control
tests.

The sensors are read as the board reads them (Hall counts at 0.01°, the motor currents as the plant
gives them to the shunt, the module forces as the films sense them), speeds come from the board's
α-β tracker, and the duties drive the plant through H-bridges. Gains are the board's factory gains.
A joint left without a command coasts (bridge off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from firmware_sim.firmware.control import AlphaBetaTracker, ControlMode, JointCascade
from firmware_sim.firmware.finger.tuning import factory_cascade
from firmware_sim.peripherals.hbridge import HBridge
from firmware_sim.plant import FingerPlant
from firmware_sim.plant.hall import RAD_PER_COUNT

DT = 1e-3


@dataclass
class Trace:
    t: list[float] = field(default_factory=list)
    angle_deg: list[float] = field(default_factory=list)
    velocity_deg_s: list[float] = field(default_factory=list)
    current_a: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)


class DirectLoop:
    def __init__(self, *, separation: bool = True, seed: int = 3) -> None:
        self.plant = FingerPlant(seed=seed)
        self.bridges = (HBridge(), HBridge())
        self.ctl: tuple[JointCascade, JointCascade] = (
            factory_cascade(0, separation=separation),
            factory_cascade(1, separation=separation),
        )
        self.trackers = (AlphaBetaTracker(DT), AlphaBetaTracker(DT))
        for j in (0, 1):
            self.bridges[j].powered = True
            self.plant.connect_drive(j, self.bridges[j])
            self.trackers[j].reset(self.angle(j))
        self.traces = (Trace(), Trace())

    def angle(self, j: int) -> float:
        return (self.plant.hall_counts(j) - 18_000) * RAD_PER_COUNT

    def module_force(self, j: int) -> float:
        return sum(f.sensed_force() for f in self.plant.modules[j].sensors)

    def command(self, j: int, mode: ControlMode, target: float) -> None:
        self.bridges[j].enabled = mode is not ControlMode.OFF
        self.ctl[j].set_mode(
            mode,
            target,
            angle=self.angle(j),
            velocity=self.trackers[j].velocity,
            force=self.module_force(j),
        )

    def run(self, seconds: float) -> tuple[Trace, Trace]:
        p = self.plant
        for _ in range(round(seconds / DT)):
            for j in (0, 1):
                q = self.angle(j)
                w = self.trackers[j].update(q)
                f = self.module_force(j)
                self.bridges[j].set_duty(self.ctl[j].update(q, w, p.motor_current_a(j), f))
            p.step(DT)
            for j in (0, 1):
                tr = self.traces[j]
                tr.t.append(p.time_s)
                tr.angle_deg.append(math.degrees(p.joints[j].angle_rad))
                tr.velocity_deg_s.append(math.degrees(p.joints[j].velocity_rad_s))
                tr.current_a.append(p.motor_current_a(j))
                tr.force_n.append(self.module_force(j))
        return self.traces
