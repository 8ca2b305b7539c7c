"""The committed golden vectors match the catalogue and cover every message."""

from typing import Any

from protocol.can import MESSAGES
from protocol.can.vectors import VECTORS_PATH, load, main, render


def test_vectors_file_is_up_to_date_with_the_catalogue() -> None:
    assert VECTORS_PATH.read_text(encoding="utf-8") == render(), (
        "protocol/vectors/can.json is out of date: run python -m protocol.can.vectors"
    )
    assert main(["--check"]) == 0


def test_vectors_have_the_documented_shape_and_cover_every_message_and_mux() -> None:
    vectors: list[Any] = load()
    for v in vectors:
        assert set(v) >= {"message", "id", "data", "signals"}
        assert isinstance(v["id"], int) and 0 <= v["id"] <= 0x7FF
        bytes.fromhex(v["data"])
    for m in MESSAGES:
        mine = [v for v in vectors if v["message"] == m.name]
        assert len(mine) >= 3
        if m.multiplexer is not None:
            seen = {v["signals"][m.multiplexer.name] for v in mine}
            assert seen == set(m.mux_values)
