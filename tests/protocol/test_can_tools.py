"""`dorahand dbc`, the generated docs section and the construct layouts agree with the catalogue."""

from pathlib import Path
from typing import Any

import cantools
import pytest

from host_sdk.cli import main
from protocol.can import MESSAGES, decode, encode
from protocol.can.dbc import dbc_string
from protocol.can.doc import markdown_section
from protocol.can.layouts import construct_codecs
from protocol.can.vectors import load


def test_dorahand_dbc_writes_a_file_cantools_loads(tmp_path: Path) -> None:
    out = tmp_path / "hand.dbc"
    assert main(["dbc", "-o", str(out)]) == 0
    db: Any = cantools.database.load_file(str(out))
    assert db.get_message_by_frame_id(0x083).name == "TELEMETRY_POS_3"


def test_dorahand_dbc_writes_to_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dbc"]) == 0
    assert capsys.readouterr().out == dbc_string()


def test_docs_section_lists_every_message_signal_and_parameter_group() -> None:
    text = markdown_section()
    assert text.startswith("## Internal CAN bus")
    for m in MESSAGES:
        assert f"#### {m.name}" in text
        for s in m.signals:
            assert f"`{s.name}`" in text
    for name in (
        "j0.position.kp",
        "force.3.max_force",
        "mr_fit.j1_angle.slope.{0…15}",
        "rtkp.j1.max_temperature_last_10",
        "config.state",
    ):
        assert f"`{name}`" in text


def test_construct_layouts_give_the_same_bytes_as_the_codec() -> None:
    codecs = construct_codecs()
    checked = 0
    for v in load():
        codec = codecs.get(v["message"])
        if codec is None:
            continue
        data = bytes.fromhex(v["data"])
        assert codec.encode(v["signals"]) == data
        assert codec.decode(data) == decode(v["id"], data).signals
        checked += 1
    assert checked >= 30
    assert encode("TACTILE", {f"force_{i}": 100 * i for i in range(4)}, 1)[1] == codecs[
        "TACTILE"
    ].encode({f"force_{i}": 100 * i for i in range(4)})
