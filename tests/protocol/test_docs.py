"""docs/protocol.md is generated from the catalogues and must be up to date."""

from pathlib import Path

from protocol import docgen

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"


def test_protocol_doc_is_generated_from_the_catalogues() -> None:
    assert DOC.exists(), "docs/protocol.md is missing: run python -m protocol.docgen"
    assert DOC.read_text(encoding="utf-8") == docgen.render(), (
        "docs/protocol.md is out of date with the catalogues: "
        "regenerate it with `python -m protocol.docgen > docs/protocol.md`"
    )


def test_every_section_is_present() -> None:
    text = docgen.render()
    for heading in ("CAN", "Host link", "SPI"):
        assert heading in text
