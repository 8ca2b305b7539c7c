"""Control library of the boards: integral-separated PID, the joint cascade, filters."""

from firmware_sim.firmware.control.cascade import (
    CascadeGains,
    ControlMode,
    JointCascade,
    JointLimits,
)
from firmware_sim.firmware.control.filters import AlphaBetaTracker, MovingAverage
from firmware_sim.firmware.control.pid import IntegralSeparatedPid, PidGains

__all__ = [
    "AlphaBetaTracker",
    "CascadeGains",
    "ControlMode",
    "IntegralSeparatedPid",
    "JointCascade",
    "JointLimits",
    "MovingAverage",
    "PidGains",
]
