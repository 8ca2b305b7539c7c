"""Eagle Shoal layout: reading the public dataset's files as they are, writing the same bytes."""

from pathlib import Path

import numpy as np
import pytest

from host_sdk.dataset import (
    DATASET_STEP_S,
    AttemptKey,
    DatasetError,
    GraspLabel,
    GraspRecord,
    RecordBuilder,
    find_attempts,
    iter_records,
    load_record,
    write_record,
)

FIXTURE = Path(__file__).parent / "data" / "eagle_shoal"
CHEEZ = FIXTURE / "Cheez" / "100_432" / "right" / "5"


def test_reads_a_public_dataset_folder_as_it_is() -> None:
    r = load_record(CHEEZ)
    assert r.tactile_mn.shape == (12, 16)
    assert r.positions_deg is not None and r.positions_deg.shape == (12, 8)
    assert r.tactile_mn[3, 4] == r.tactile_mn[3, 7] > 0
    assert r.positions_deg[0, 0] == -25.0
    assert r.label == GraspLabel(3, 6, 9, True)
    assert r.key == AttemptKey("Cheez", 100, 432, "right", 5)
    assert r.step_s == pytest.approx(0.06)


def test_empty_set_folder_without_pos_and_label() -> None:
    r = load_record(FIXTURE / "Cola" / "150_26" / "right" / "8")
    assert r.positions_deg is None and r.label is None
    assert r.key is not None and (r.key.current_ma, r.key.weight_g) == (150, 26)


def test_finds_and_iterates_every_attempt() -> None:
    folders = find_attempts(FIXTURE)
    assert [f.relative_to(FIXTURE).as_posix() for f in folders] == [
        "Cheez/100_432/right/5",
        "Cola/150_26/right/8",
    ]
    assert len(list(iter_records(FIXTURE))) == 2


def test_writer_reproduces_the_dataset_bytes_exactly(tmp_path: Path) -> None:
    r = load_record(CHEEZ)
    out = write_record(r, tmp_path)
    assert out == tmp_path / "Cheez" / "100_432" / "right" / "5"
    for name in ("tactile.txt", "pos.txt", "label.txt"):
        assert (out / name).read_bytes() == (CHEEZ / name).read_bytes(), name


def test_full_size_400_step_file_in_the_published_format(tmp_path: Path) -> None:
    folder = tmp_path / "Scrub" / "150_866" / "top" / "5"
    folder.mkdir(parents=True)
    rng = np.random.default_rng(1)
    rows = rng.integers(0, 400, size=(400, 16)).astype(float)
    text = "".join(" ".join(f"{v:.18e}" for v in row) + "\n" for row in rows)
    (folder / "tactile.txt").write_text(text)
    (folder / "label.txt").write_text(
        "6.900000000000000000e+01\n1.030000000000000000e+02\n"
        "1.530000000000000000e+02\n0.000000000000000000e+00\n"
    )
    r = load_record(folder)
    assert r.tactile_mn.shape == (400, 16)
    np.testing.assert_array_equal(r.tactile_mn, rows)
    assert r.label == GraspLabel(69, 103, 153, False)
    assert r.times_s[-1] == pytest.approx(399 * 0.06)


@pytest.mark.parametrize(
    ("name", "content", "hint"),
    [
        ("tactile.txt", "1 2 3\n", "3 columns, expected 16"),
        ("tactile.txt", "a b\n", "not a table of numbers"),
        ("label.txt", "1\n2\n", "2 values, expected 4"),
        ("label.txt", "1\n2\n3\n7\n", "1 \\(success\\) or 0"),
        ("label.txt", "1.5\n2\n3\n1\n", "whole numbers"),
    ],
)
def test_malformed_files_are_named(tmp_path: Path, name: str, content: str, hint: str) -> None:
    (tmp_path / "tactile.txt").write_text(" ".join(["0"] * 16) + "\n")
    (tmp_path / name).write_text(content)
    with pytest.raises(DatasetError, match=hint) as exc:
        load_record(tmp_path)
    assert name in str(exc.value)


def test_not_an_attempt_folder(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"no tactile\.txt"):
        load_record(tmp_path)


def test_attempt_key_round_trip_and_bad_paths() -> None:
    k = AttemptKey.from_path("x/Cheez/100_432/right/5")
    assert k.relpath.as_posix() == "Cheez/100_432/right/5"
    with pytest.raises(DatasetError, match=r"e\.g\. Cheez/100_432/right/5"):
        AttemptKey.from_path("Cheez/heavy/right/5")


def test_record_builder_resamples_60hz_states_to_dataset_steps() -> None:
    b = RecordBuilder()
    for i in range(121):  # 2 s at 60 Hz
        t = 10.0 + i / 60
        b.add(t, [float(i)] * 16, [float(i)] * 8)
    b.mark("position", 10.0)
    b.mark("current", 10.5)
    b.mark("lift", 11.2)
    r = b.build(success=True)
    assert r.steps == 34  # 0 … 1.98 s in 0.06 s steps
    assert r.step_s == DATASET_STEP_S
    # step k holds the latest sample at or before k·0.06 s: sample index floor(k·0.06·60)
    assert [int(v) for v in r.tactile_mn[:6, 0]] == [0, 3, 7, 10, 14, 18]
    assert r.label == GraspLabel(0, 8, 20, True)


def test_record_builder_without_marks_has_no_label_and_refuses_time_travel() -> None:
    b = RecordBuilder()
    b.add(0.0, [0.0] * 16, [0.0] * 8)
    assert b.build(success=True).label is None
    with pytest.raises(ValueError, match="before the previous"):
        b.add(-1.0, [0.0] * 16, [0.0] * 8)
    with pytest.raises(ValueError, match="nothing recorded"):
        RecordBuilder().build()
    with pytest.raises(ValueError, match="unknown mark"):
        b.mark("grab", 0.0)


def test_write_refuses_mismatched_shapes(tmp_path: Path) -> None:
    bad = GraspRecord(np.zeros((5, 16)), np.zeros((4, 8)))
    with pytest.raises(DatasetError, match="positions_deg must be"):
        write_record(bad, tmp_path)
