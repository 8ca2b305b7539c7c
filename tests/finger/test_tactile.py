"""Tactile figures: IMS-C10 film sensors and knuckle modules (spec §3, seed 3.2.2, eq. 3.3)."""

import functools
import math

import pytest

from firmware_sim.peripherals.adc import Adc
from firmware_sim.plant import Face, FilmSensor, FilmSensorParams, FingerPlant, KnuckleModule

FILM = FilmSensorParams()


def _adc_newtons(adc: Adc, channel: int) -> float:
    return adc.convert(channel) * adc.volts_per_code() / FILM.volts_per_newton


def _plant_and_adc(seed: int) -> tuple[FingerPlant, Adc]:
    plant = FingerPlant(seed=seed)
    adc = Adc()
    adc.powered = True
    for ch in range(4):
        adc.connect(ch, functools.partial(plant.film_voltage, ch))
    return plant, adc


def test_one_adc_step_is_the_films_10_mn_resolution() -> None:
    adc = Adc()
    assert adc.volts_per_code() / FILM.volts_per_newton == pytest.approx(0.010)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_knuckle_module_recovers_force_and_position_within_spec(seed: int) -> None:
    plant, adc = _plant_and_adc(seed)
    x0, x1 = plant.modules[0].geometry.strut_positions_m
    for force in (2.0, 5.0, 10.0, 18.0):
        for pos_mm in (2.0, 6.0, 11.0, 16.0, 20.0):
            s0, s1 = plant.modules[0].strut_shares(pos_mm * 1e-3, force)
            if max(s0, s1) > 0.97 * FILM.range_n:
                continue  # one film saturates: the 20 N module range holds for central loads
            plant.apply_contact(0, pos_mm * 1e-3, force)
            plant.step(1e-3)
            forces = (_adc_newtons(adc, 0), _adc_newtons(adc, 1))
            fc, xc = KnuckleModule.combine(forces, (x0, x1))
            assert fc == pytest.approx(force, rel=0.05), (force, pos_mm)
            assert abs(xc * 1e3 - pos_mm) <= 1.0, (force, pos_mm)


def test_position_is_worst_at_the_edges_where_a_share_falls_below_threshold() -> None:
    plant, adc = _plant_and_adc(0)
    plant.apply_contact(0, 0.5e-3, 1.0)  # far strut carries 23 mN < 100 mN threshold
    plant.step(1e-3)
    assert adc.convert(1) == 0
    _, xc = KnuckleModule.combine((_adc_newtons(adc, 0), 0.0), (0.0, 0.022))
    assert xc == 0.0  # reported at the strut: 0.5 mm off


def test_film_threshold_and_range() -> None:
    s = FilmSensor(FILM, seed=0, name="t")
    s.force_n = 0.05
    assert s.sensed_force() == 0.0
    s.force_n = 0.5
    assert s.sensed_force() == pytest.approx(0.5, rel=0.04)
    s.force_n = 15.0
    assert s.sensed_force() == FILM.range_n


def test_film_precision_within_3_percent_across_parts() -> None:
    for seed in range(40):
        s = FilmSensor(FILM, seed=seed, name="film0")
        s.force_n = 5.0
        assert s.sensed_force() == pytest.approx(5.0, rel=0.03)


def test_creep_is_about_1_5_percent_over_ten_minutes_and_recovers() -> None:
    s = FilmSensor(FilmSensorParams(noise_sigma_n=0.0), seed=0, name="creep")
    s.force_n = 5.0
    first = s.sensed_force()
    dt = 0.5
    for _ in range(round(600.0 / dt)):
        s.step(dt)
    drift = s.sensed_force() / first - 1.0
    assert drift == pytest.approx(0.015, abs=0.001)
    s.force_n = 0.0
    for _ in range(round(1200.0 / dt)):
        s.step(dt)
    s.force_n = 5.0
    assert s.sensed_force() / first - 1.0 < 0.002


def test_fingertip_senses_on_both_faces() -> None:
    plant, adc = _plant_and_adc(0)
    for face in (Face.FRONT, Face.BACK):
        plant.clear_contacts()
        plant.apply_contact(1, 0.036, 6.0, face=face)
        plant.step(1e-3)
        assert _adc_newtons(adc, 2) + _adc_newtons(adc, 3) == pytest.approx(6.0, rel=0.05)


def test_contacts_off_the_plate_or_on_a_missing_face_are_refused() -> None:
    plant = FingerPlant()
    with pytest.raises(ValueError, match="off the force plate"):
        plant.apply_contact(0, 0.030, 1.0)
    with pytest.raises(ValueError, match="back face"):
        plant.apply_contact(0, 0.010, 1.0, face=Face.BACK)
    with pytest.raises(ValueError, match="≥ 0 N"):
        plant.apply_contact(0, 0.010, -1.0)
    with pytest.raises(ValueError, match="finite"):
        plant.apply_external_torque(0, math.nan)
    with pytest.raises(ValueError, match="joints 0 and 1"):
        plant.apply_external_torque(2, 0.1)


def test_hall_sensor_accuracy_and_resolution() -> None:
    from firmware_sim.plant.hall import RAD_PER_COUNT, HallAngleSensor, HallSensorParams

    for seed in range(5):
        h = HallAngleSensor(HallSensorParams(), seed, "hall0")
        for deg in range(-90, 91, 3):
            q = math.radians(deg + 0.003)
            err = math.degrees((h.read_counts(q) - 18_000) * RAD_PER_COUNT - q)
            assert abs(err) <= 0.1
    assert math.degrees(RAD_PER_COUNT) == pytest.approx(0.01)
