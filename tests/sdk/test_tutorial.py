"""docs/tutorial.md runs, every snippet, in order, as a reader following it would run them.

The guide's step 1 starts ``dorahand-sim --object cylinder:62`` in another terminal; here a
:class:`tests.sdk.emulator.PacedHand` with the same 62 mm cylinder stands in for it (over TCP on a
free port, which replaces the guide's ``tcp://127.0.0.1:2020``). Then, in one folder:

* a ``python`` block runs as a script, except one whose first line names a file
  (``# test_my_grasp.py``): that one is written to that file, as the reader would save it;
* an ``sh`` block runs line by line: ``dorahand …`` through the CLI's entry point (its exit
  status must be 0), ``pytest …`` in a child process (it must pass), ``dorahand-sim …`` is the
  stand-in above (its options must be the ones mirrored here).

One test runs them all but the ``pytest`` lines, in order: the steps build on one another (step 6
plots what step 5 recorded). Another runs the guide's own test files with its ``pytest`` lines (on
a hand of its own, so that the two can run on two workers at once).
"""

from __future__ import annotations

import contextlib
import io
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from host_sdk.cli import main as cli_main
from tests.sdk.doc_snippets import Snippet, snippets
from tests.sdk.emulator import PacedHand

GUIDE = "tutorial.md"
GUIDE_URL = "tcp://127.0.0.1:2020"
SIM_COMMAND = ["dorahand-sim", "--object", "cylinder:62"]
"""The emulator the guide starts in step 1, mirrored by the fixture below."""

PYTEST_TIMEOUT_S = 120.0


def _command(line: str) -> list[str]:
    argv = shlex.split(line)
    argv[0] = Path(argv[0]).name  # .venv/bin/dorahand → dorahand
    return argv


def _run_sh(snippet: Snippet, url: str, folder: Path, *, pytest_lines: bool) -> None:
    """Run the block's lines: the ``pytest`` ones only with ``pytest_lines``, the rest without."""
    for raw in snippet.code.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        argv = [a.replace(GUIDE_URL, url) for a in _command(line)]
        where = f"{snippet.where(GUIDE)}: {line}"
        if (argv[0] == "pytest") != pytest_lines:
            continue
        if argv[0] == "dorahand-sim":
            assert argv == SIM_COMMAND, f"{where}: the test's stand-in mirrors {SIM_COMMAND}"
        elif argv[0] == "dorahand":
            out = io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                code = cli_main(argv[1:])
            assert code == 0, f"{where}: exit status {code}\n{out.getvalue()}"
        elif argv[0] == "pytest":
            done = subprocess.run(
                [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *argv[1:]],
                cwd=folder,
                capture_output=True,
                text=True,
                timeout=PYTEST_TIMEOUT_S,
                check=False,
                env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
            )
            assert done.returncode == 0, f"{where}:\n{done.stdout}\n{done.stderr}"
        else:
            pytest.fail(f"{where}: the tutorial runs a command this test does not know")


def _file_name(snippet: Snippet) -> str | None:
    first = snippet.code.splitlines()[0].strip()
    if first.startswith("# ") and first.endswith(".py") and " " not in first[2:]:
        return first[2:]
    return None


def test_every_snippet_of_the_tutorial_runs_in_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocks = snippets(GUIDE)
    assert len(blocks) >= 15
    monkeypatch.chdir(tmp_path)
    with PacedHand("3f", seed=5, tcp="127.0.0.1:0", pty=False) as emulator:
        emulator.call(lambda: emulator.hand.faults.place_object("cylinder", diameter_mm=62))
        url = emulator.urls["tcp"]
        for index, snippet in enumerate(blocks):
            started = time.monotonic()
            try:
                _run_one(index, snippet, url, tmp_path)
            finally:
                print(f"{snippet.where(GUIDE)}: {time.monotonic() - started:.1f} s")
    assert (tmp_path / "data/Cylinder/300_0/top/0/recording.json").is_file()
    assert (tmp_path / "tactile.png").is_file() and (tmp_path / "plots/pos.png").is_file()


def _run_one(index: int, snippet: Snippet, url: str, tmp_path: Path) -> None:
    if snippet.lang == "sh":
        _run_sh(snippet, url, tmp_path, pytest_lines=False)
        return
    assert snippet.lang == "python", f"{snippet.where(GUIDE)}: a {snippet.lang} block"
    name = _file_name(snippet)
    if name is not None:
        (tmp_path / name).write_text(snippet.code.replace(GUIDE_URL, url))
        return
    code = compile(snippet.code.replace(GUIDE_URL, url), snippet.where(GUIDE), "exec")
    exec(code, {"__name__": f"tutorial_{index}"})


def test_the_tutorial_s_own_tests_pass(tmp_path: Path) -> None:
    blocks = snippets(GUIDE)
    files = [b for b in blocks if b.lang == "python" and _file_name(b) is not None]
    runs = [b for b in blocks if b.lang == "sh" and "pytest" in b.code]
    assert len(files) >= 2 and runs
    with PacedHand("3f", seed=5, tcp="127.0.0.1:0", pty=False) as emulator:
        emulator.call(lambda: emulator.hand.faults.place_object("cylinder", diameter_mm=62))
        url = emulator.urls["tcp"]
        for snippet in files:
            name = _file_name(snippet)
            assert name is not None
            (tmp_path / name).write_text(snippet.code.replace(GUIDE_URL, url))
        for snippet in runs:
            _run_sh(snippet, url, tmp_path, pytest_lines=True)
