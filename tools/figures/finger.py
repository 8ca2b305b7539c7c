"""Figure of the finger board: simulated seconds per wall second for one board with its plant.

``finger_board_rtf``: one :class:`~firmware_sim.assembly.finger_board.FingerBoard` (plant stepped
at 1 kHz, firmware sampling and controlling on every 1 kHz trigger edge, its MCP2515 model on a
modelled 500 kbit/s CAN medium sending its default traffic: telemetry at 100 Hz free-running, STATUS
at 20 Hz, TEMPERATURE at 5 Hz, HEARTBEAT at 1 Hz) in virtual time, both joints moving through
position steps. The only other node is an ideal gateway that acknowledges frames and sends the
commands, so the figure counts the finger's cost, not a bus master's.

Baseline, measured in the same run, interleaved: the plant alone stepping at 1 kHz (the physics
without firmware, peripherals or bus) — the ratio says what the board costs on top of its physics;
``extra`` gives the real-time ratio (value / 1.0) and ``pure_python_rtf``, the same board on the
pure-Python simulator in a process of its own (the value is the build that runs: compiled by mypyc
where ``make setup`` built it, see :mod:`dorahand_native`).
"""

from __future__ import annotations

import statistics
import time

from tools.benchkit import Measurement, figure, pure_python_value

SIM_SECONDS = 3.0
ROUNDS = 3


def _board_rtf(seconds: float) -> float:
    from firmware_sim.assembly.finger_board import FingerBoard
    from firmware_sim.bus.frame import CanFrame
    from firmware_sim.bus.medium import CanMedium
    from firmware_sim.bus.nodes import GatewayNode
    from firmware_sim.runtime import VirtualClock
    from protocol import can

    clock = VirtualClock(seed=1)
    medium = CanMedium(clock, bitrate=500_000)
    gateway = GatewayNode("bench")
    medium.attach(gateway, name="bench")
    board = FingerBoard(clock, medium, slot=1, seed=1)
    board.power_on()
    clock.advance(0.05)
    targets = (40.0, -30.0, 10.0, 60.0, -50.0, 0.0)
    t0 = time.perf_counter()
    steps = round(seconds / 0.5)
    for k in range(steps):
        signals = {
            "mode": int(can.JointMode.POSITION),
            "apply_j0": 1,
            "apply_j1": 1,
            "seq": k & 0xFF,
            "target_angle_j0": targets[k % len(targets)],
            "target_angle_j1": -targets[k % len(targets)],
        }
        gateway.send(CanFrame(*can.encode("COMMAND", signals, 1)))
        clock.advance(0.5)
    wall = time.perf_counter() - t0
    board.close()
    return steps * 0.5 / wall


def _plant_rtf(seconds: float) -> float:
    from firmware_sim.plant import FingerPlant

    plant = FingerPlant(seed=1)
    plant.set_motor_voltage(0, 6.0)
    plant.set_motor_voltage(1, -6.0)
    n = round(seconds / 1e-3)
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(1e-3)
    return seconds / (time.perf_counter() - t0)


@figure("finger_board_rtf", unit="sim s / wall s", higher_is_better=True, aim=">= 50")
def finger_board_rtf() -> Measurement:
    """Median over interleaved rounds of board and plant-alone runs."""
    boards, plants = [], []
    for _ in range(ROUNDS):
        boards.append(_board_rtf(SIM_SECONDS))
        plants.append(_plant_rtf(SIM_SECONDS))
    value = statistics.median(boards)
    pure = pure_python_value(__name__, f"_board_rtf({SIM_SECONDS})")
    return Measurement(
        value=value,
        baseline=statistics.median(plants),
        baseline_label="plant alone at 1 kHz",
        extra={"x_real_time": value / 1.0, "pure_python_rtf": pure},
    )
