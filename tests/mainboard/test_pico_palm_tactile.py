"""The palm tactile module (seed eq. 3.4, spec §3: 4 film sensors, range 40 N), read at 1 kHz.

Accuracy figures of the default geometry (struts at ±30 mm, plate 30 mm × 30 mm): combined force
within ±5 % (the seed's module precision) and contact point within ±1 mm wherever every film
stays inside its 10 N range, for forces of 6 N and more (below that the far film of a contact near
an edge falls under the 100 mN threshold: the error there is at most 2a·0.1 N / F).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.assembly.palm_plant import (
    ContactOffPlate,
    PalmTactileGeometry,
    PalmTactileModule,
)
from firmware_sim.firmware.pico.palm_tactile import PalmCalibration, combine_palm
from firmware_sim.plant.tactile import FilmSensor, FilmSensorParams
from tests.mainboard.test_pico_board import Bench

GRID_MM = [-15.0, -12.0, -7.5, -3.0, 0.0, 4.0, 9.0, 13.0, 15.0]


@pytest.fixture(scope="module")
def bench() -> Bench:
    b = Bench(seed=4)
    b.board.power_on()
    b.run(0.05)
    return b


def _read(b: Bench, y_mm: float, z_mm: float, force_n: float) -> tuple[float, float, float]:
    """Press, let the 5-sample filter fill, and apply eq. 3.4 to the channels as read on SPI."""
    b.board.plant.apply_contact(y_mm * 1e-3, z_mm * 1e-3, force_n)
    st_ = b.run(0.008)
    est = combine_palm(tuple(c / 1e3 for c in st_.channels), PalmCalibration())  # type: ignore[arg-type]
    return est.force_n, est.y_m * 1e3, est.z_m * 1e3


@pytest.mark.parametrize("force_n", [6.0, 10.0, 19.0])
def test_force_within_5_percent_and_point_within_1_mm(bench: Bench, force_n: float) -> None:
    for y in GRID_MM:
        for z in GRID_MM:
            # keep every film inside its 10 N range (with its gain tolerance)
            worst_share = force_n * (0.25 + max(abs(y), abs(z)) / 60.0)
            if worst_share > 9.7:
                continue
            f, yc, zc = _read(bench, y, z, force_n)
            assert f == pytest.approx(force_n, rel=0.05), (y, z)
            assert abs(yc - y) <= 1.0 and abs(zc - z) <= 1.0, (y, z, yc, zc)


def test_centred_load_reads_up_to_the_40_n_range(bench: Bench) -> None:
    f, yc, zc = _read(bench, 0.0, 0.0, 38.0)
    assert f == pytest.approx(38.0, rel=0.05)
    assert abs(yc) <= 1.0 and abs(zc) <= 1.0
    f, _, _ = _read(bench, 0.0, 0.0, 60.0)  # beyond the range: each film saturates at 10 N
    assert f < 41.0 and bench.board.palm_contact.saturated


def test_board_reading_matches_the_spi_channels(bench: Bench) -> None:
    f, yc, zc = _read(bench, 5.0, -8.0, 12.0)
    est = bench.board.palm_contact
    assert est.force_n == pytest.approx(f, abs=0.011)
    assert est.y_m * 1e3 == pytest.approx(yc, abs=0.05)
    assert est.z_m * 1e3 == pytest.approx(zc, abs=0.05)


def test_no_contact_reads_zero_and_no_point(bench: Bench) -> None:
    bench.board.plant.clear_contacts()
    bench.run(0.01)
    est = bench.board.palm_contact
    assert est.force_n == 0.0 and math.isnan(est.y_m) and math.isnan(est.z_m)


def test_sampled_at_1_khz_on_the_trigger(bench: Bench) -> None:
    fw = bench.board.firmware
    n0 = fw.samples
    bench.board.plant.clear_contacts()
    bench.run(0.02)
    bench.board.plant.apply_contact(0.0, 0.0, 8.0)
    seen = []
    for _ in range(10):
        bench.clock.advance(0.001)
        seen.append(sum(bench.transfer(bench.command_bytes()).channels))
    assert fw.samples - n0 == 30  # one sample per 1 ms tick
    # the status of a transfer carries the sample of that tick; the 5-sample filter fills in 5 ms
    assert seen[0] > 0.0
    assert seen[4] == pytest.approx(8000.0, rel=0.05)
    assert seen[3] < seen[4]


def test_tare_zeroes_a_resting_load(bench: Bench) -> None:
    from protocol.spi import CommandFlags

    bench.board.plant.apply_contact(0.0, 0.0, 2.0)  # e.g. a cover resting on the palm
    bench.run(0.01)
    bench.run(0.001, flags=CommandFlags.TARE)
    bench.board.plant.apply_contact(0.0, 0.0, 12.0)
    st_ = bench.run(0.01)
    assert sum(st_.channels) == pytest.approx(10_000.0, rel=0.05)
    bench.board.firmware.film_offsets_n = [0.0, 0.0, 0.0, 0.0]


def test_contact_off_the_plate_is_refused_and_changes_nothing(bench: Bench) -> None:
    plant = bench.board.plant
    plant.apply_contact(0.0, 0.0, 5.0)
    with pytest.raises(ContactOffPlate, match="off the force plate"):
        plant.apply_contact(0.016, 0.0, 5.0)
    with pytest.raises(ValueError, match="≥ 0 N"):
        plant.apply_contact(0.0, 0.0, -1.0)
    assert plant.contacts[0].force_n == 5.0


def _module() -> PalmTactileModule:
    p = FilmSensorParams()
    films = tuple(FilmSensor(p, 0, f"f{i}") for i in range(4))
    return PalmTactileModule(PalmTactileGeometry(), films)  # type: ignore[arg-type]


@settings(max_examples=200, deadline=None)
@given(
    y=st.floats(-0.015, 0.015),
    z=st.floats(-0.015, 0.015),
    force=st.floats(0.0, 40.0),
)
def test_strut_shares_balance_the_load_and_eq_3_4_inverts_them(
    y: float, z: float, force: float
) -> None:
    g = PalmTactileGeometry()
    s0, s1, s2, s3 = _module().strut_shares(y, z, force)
    assert min(s0, s1, s2, s3) >= -1e-12  # films are never pulled on the plate
    assert s0 + s1 + s2 + s3 == pytest.approx(force, abs=1e-9)
    # moment balance about both axes, with the struts at (±a, 0) and (0, ±b)
    assert g.strut_y_m * (s0 - s2) == pytest.approx(force * y, abs=1e-12)
    assert g.strut_z_m * (s3 - s1) == pytest.approx(force * z, abs=1e-12)
    if force > 1e-6:
        est = combine_palm((s0, s1, s2, s3), PalmCalibration())
        assert est.force_n == pytest.approx(force)
        assert est.y_m == pytest.approx(y, abs=1e-9)
        assert est.z_m == pytest.approx(z, abs=1e-9)
