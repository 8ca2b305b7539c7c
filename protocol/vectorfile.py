"""The golden-vector files of ``protocol/vectors/``: one format and one command line for all three.

Each of :mod:`protocol.can.vectors`, :mod:`protocol.host.vectors` and :mod:`protocol.spi.vectors`
generates its vectors from its catalogue; this module writes them as a JSON list with one vector
per line (so a diff shows which vector changed), reads them back, and gives each the same
``python -m protocol.<part>.vectors [--check]`` command.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

Vector = dict[str, Any]

VECTORS_DIR = Path(__file__).resolve().parent / "vectors"
"""Where the committed vector files live (shipped as package data)."""


def render(vectors: list[Vector]) -> str:
    """A vector file's text: a JSON list, one vector per line (UTF-8, not escaped)."""
    return "[\n" + ",\n".join(json.dumps(v, ensure_ascii=False) for v in vectors) + "\n]\n"


def load(path: Path) -> list[Vector]:
    """The vectors committed in ``path``."""
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, list):
        raise ValueError(f"{path} does not hold a JSON list of vectors")
    return data


def main(
    argv: list[str] | None, *, module: str, path: Path, generate: Callable[[], list[Vector]]
) -> int:
    """``python -m MODULE [--check]``: write the vector file, or (``--check``) only compare."""
    parser = argparse.ArgumentParser(
        prog=f"python -m {module}", description=f"Regenerate {path.name} from the catalogue."
    )
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if stale")
    args = parser.parse_args(argv)
    vectors = generate()
    text = render(vectors)
    if args.check:
        current = path.read_text(encoding="utf-8") if path.exists() else ""
        if current != text:
            print(f"{path} is out of date; run python -m {module}")
            return 1
        return 0
    path.write_text(text, encoding="utf-8")
    print(f"wrote {len(vectors)} vectors to {path}")
    return 0
