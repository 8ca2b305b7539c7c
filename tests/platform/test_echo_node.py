"""The echo-node board program (what the vcan test runs as two processes), here on python-can's
in-process ``virtual`` interface with the two boards in two threads."""

import json
import threading

import pytest

from firmware_sim.bus import echo_node


def test_ping_and_echo_nodes_exchange_frames(capsys: pytest.CaptureFixture[str]) -> None:
    bus = ["-i", "virtual", "-c", "echo-node-test"]
    results: dict[str, int] = {}

    def run(role: str) -> None:
        results[role] = echo_node.main([*bus, "--role", role, "--count", "3", "--timeout", "10"])

    echo = threading.Thread(target=run, args=("echo",))
    echo.start()
    run("ping")
    echo.join(timeout=15)
    assert results == {"ping": 0, "echo": 0}
    summaries = [json.loads(line) for line in capsys.readouterr().out.splitlines() if "{" in line]
    by_role = {s["role"]: s for s in summaries}
    assert by_role["ping"]["sent"] == ["100#00A5FF", "100#01A5FE", "100#02A5FD"]
    assert by_role["ping"]["received"] == [
        f.replace("100#", "180#") for f in by_role["ping"]["sent"]
    ]
    assert by_role["echo"]["received"] == by_role["ping"]["sent"]


def test_a_bus_that_cannot_be_opened_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_sim.bus import socketcan_available

    if socketcan_available("vcan0")[0]:
        pytest.skip("SocketCAN is available here")
    assert echo_node.main(["-i", "socketcan", "-c", "vcan0", "--role", "echo"]) == 2
    assert "SocketCAN" in capsys.readouterr().err
