"""Plant physics of the finger module: motors, gears, plunger clutches, joints, sensors, contacts.

Everything here is SI (rad, N·m, A, V, s, N, m, °C). The board's firmware never touches these
objects directly: it reads and drives them through :mod:`firmware_sim.peripherals`.
"""

from firmware_sim.plant.clutch import (
    JOINT0_CLUTCH,
    JOINT1_CLUTCH,
    PlungerClutch,
    PlungerClutchParams,
)
from firmware_sim.plant.contact import Contact, ContactSource, SpringObstacle
from firmware_sim.plant.finger import FingerPlant, FingerPlantParams, FixedVoltage, MotorTerminals
from firmware_sim.plant.gears import JOINT0_GEAR, JOINT1_GEAR, PlanetaryBevelGear, WormGear
from firmware_sim.plant.hall import HallAngleSensor, HallSensorParams
from firmware_sim.plant.joint import JOINT0_AXIS, JOINT1_AXIS, JointAxis, JointAxisParams
from firmware_sim.plant.motor import JOINT0_MOTOR, JOINT1_MOTOR, DcMotor, DcMotorParams
from firmware_sim.plant.tactile import Face, FilmSensor, FilmSensorParams, KnuckleModule
from firmware_sim.plant.thermal import MotorThermal, MotorThermalParams, NtcThermistor

__all__ = [
    "JOINT0_AXIS",
    "JOINT0_CLUTCH",
    "JOINT0_GEAR",
    "JOINT0_MOTOR",
    "JOINT1_AXIS",
    "JOINT1_CLUTCH",
    "JOINT1_GEAR",
    "JOINT1_MOTOR",
    "Contact",
    "ContactSource",
    "DcMotor",
    "DcMotorParams",
    "Face",
    "FilmSensor",
    "FilmSensorParams",
    "FingerPlant",
    "FingerPlantParams",
    "FixedVoltage",
    "HallAngleSensor",
    "HallSensorParams",
    "JointAxis",
    "JointAxisParams",
    "KnuckleModule",
    "MotorTerminals",
    "MotorThermal",
    "MotorThermalParams",
    "NtcThermistor",
    "PlanetaryBevelGear",
    "PlungerClutch",
    "PlungerClutchParams",
    "SpringObstacle",
    "WormGear",
]
