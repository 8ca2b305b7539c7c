"""The studio's server: API, lease between pages, the SDK's validation, STOP, token and guard,
bad input (a clear error, nothing sent). Against a FakeHandPeer over real TCP: fast, no browser."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from host_sdk.commands import JointCommand
from host_sdk.hand import Hand
from host_sdk.studio.app import TOKEN_HEADER, create_app
from host_sdk.studio.server import StudioServer, is_loopback
from host_sdk.studio.studio import Studio
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer
from tests.studio.conftest import wait_until


def sdk_message(mode: str, targets: dict[str, Any]) -> str:
    with pytest.raises(ValueError) as info:
        JointCommand.create(mode, targets)
    return str(info.value)


def test_import_host_sdk_does_not_import_the_web_stack() -> None:
    code = (
        "import sys, host_sdk, host_sdk.hand, host_sdk.studio, host_sdk.cli;"
        "host_sdk.cli.build_parser();"
        "print(sorted(m for m in ('fastapi', 'uvicorn', 'starlette') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_info_gives_product_layout_limits_versions_and_gestures(client: TestClient) -> None:
    info = client.get("/api/info").json()
    assert info["product"] == "3F"
    assert info["fingers_present"] == ["palm", "left", "right", "middle"]
    assert set(info["versions"]["boards"]) == {"palm", "left", "right", "middle"}
    joints = {j["alias"]: j for j in info["layout"]["joints"]}
    assert len(joints) == 8
    assert joints["L0"]["limits"]["position"] == {"min": -90.0, "max": 90.0, "unit": "°"}
    assert joints["L0"]["limits"]["current"]["max"] == 700.0  # hand-spec §2: joint 0 ≤ 700 mA
    assert joints["L1"]["limits"]["current"]["max"] == 400.0
    assert set(joints["LP"]["limits"]) == {"position"}  # palm bases: position only
    names = [g["name"] for g in info["gestures"]["valid"]]
    assert names == ["RESET", "OPEN", "HOLD", "CATCH", "PITCH", "YEAH", "POINTER"]
    assert "ROCK" in info["gestures"]["invalid"]


def test_the_latest_state_is_plain_json(client: TestClient) -> None:
    state = client.get("/api/state").json()["state"]
    assert state["present"] == ["palm", "left", "right", "middle"] and len(state["pos"]) == 8


def test_every_state_reaches_the_page_in_order(open_page: Any) -> None:
    with open_page() as page:
        states: list[dict[str, Any]] = []
        while len(states) < 20:
            msg = page.ws.receive_json()
            if msg["type"] == "state":
                states.append(msg)
    ns = [s["n"] for s in states]
    seqs = [s["seq"] for s in states]
    assert ns == list(range(ns[0], ns[0] + 20))  # nothing dropped by the hub
    assert seqs == list(range(seqs[0], seqs[0] + 20))
    s = states[-1]
    assert len(s["pos"]) == 8 and s["present"] == ["palm", "left", "right", "middle"]
    assert s["force"][0] is None  # palm joints carry no tactile module


def test_a_page_watches_until_it_takes_control(open_page: Any, peer: FakeHandPeer) -> None:
    with open_page() as page:
        r = page.post("/api/command", {"mode": "position", "targets": {"L0": 20}})
        assert r.status_code == 409
        assert "watching" in r.json()["error"]
        assert peer.received_of(m.JointControl) == []
        assert page.post("/api/lease/acquire").json()["controller"] == page.id
        assert page.post("/api/command", {"mode": "position", "targets": {"L0": 20}}).json() == {
            "ok": True
        }
        (sent,) = peer.received_of(m.JointControl)
        assert [(t.slot, t.joint, t.value) for t in sent.targets] == [(1, 0, 20.0)]


@pytest.mark.parametrize(
    ("mode", "targets"),
    [
        ("position", {"L0": 120}),
        ("current", {"L1": 450}),  # joint 1 ≤ 400 mA
        ("current", {"LP": 10}),  # palm: position only
        ("velocity", {"M0": 5000}),
        ("force", {"R1": -5}),
        ("position", {"XX": 1}),
        ("position", {"L0": "abc"}),
        ("position", {"L0": None}),
        ("sideways", {"L0": 1}),
    ],
)
def test_out_of_range_is_refused_with_the_sdk_message_and_nothing_sent(
    open_page: Any, peer: FakeHandPeer, mode: str, targets: dict[str, Any]
) -> None:
    with open_page() as page:
        page.post("/api/lease/acquire")
        r = page.post("/api/command", {"mode": mode, "targets": targets})
        assert r.status_code == 400
        assert r.json()["error"] == sdk_message(mode, targets)
        v = page.post("/api/validate", {"mode": mode, "targets": targets})
        assert v.status_code == 400 and v.json()["error"] == r.json()["error"]
    assert peer.received_of(m.JointControl) == []


def test_a_second_page_watches_and_its_stop_still_stops(
    open_page: Any, peer: FakeHandPeer, studio: Studio
) -> None:
    with open_page() as a, open_page() as b:
        assert a.post("/api/lease/acquire").status_code == 200
        r = b.post("/api/lease/acquire")
        assert r.status_code == 409 and "another studio page" in r.json()["error"]
        r = b.post("/api/command", {"mode": "position", "targets": {"L0": 20}})
        assert r.status_code == 409 and "another studio page controls" in r.json()["error"]
        assert b.post("/api/reset").status_code == 409
        assert b.post("/api/gesture", {"name": "OPEN"}).status_code == 409
        assert peer.received_of(m.JointControl) == [] and peer.received_of(m.Reset) == []
        assert b.post("/api/stop").json() == {"ok": True}  # the emergency stop: any page
        assert len(peer.received_of(m.Stop)) == 1
        lease = b.receive_until(lambda x: x["type"] == "lease" and x["controller"] == a.id)
        assert lease["hand_role"] == "holder"
        # b takes over explicitly; a now watches
        assert b.post("/api/lease/acquire", {"take_over": True}).json()["controller"] == b.id
        assert a.post("/api/command", {"mode": "position", "targets": {"L0": 5}}).status_code == 409
        assert b.post("/api/command", {"mode": "position", "targets": {"L0": 5}}).status_code == 200
    wait_until(lambda: studio.controller is None)


def test_a_controlling_page_that_goes_away_stops_the_hand_and_frees_the_lease(
    open_page: Any, peer: FakeHandPeer, studio: Studio
) -> None:
    with open_page() as page:
        page.post("/api/lease/acquire")
        page.post("/api/command", {"mode": "velocity", "targets": {"M0": 10}})
    wait_until(lambda: studio.controller is None and not studio.hand.lease.held)
    assert len(peer.received_of(m.Stop)) == 1
    assert len(peer.received_of(m.LeaseRelease)) == 1


def test_another_client_holding_the_lease_is_named_and_take_over_is_explicit(
    open_page: Any, peer: FakeHandPeer
) -> None:
    with Hand.connect(peer.url, client_name="script-42") as other, open_page() as page:
        r = page.post("/api/lease/acquire")
        assert r.status_code == 409 and "script-42" in r.json()["error"]
        assert page.post("/api/lease/acquire", {"take_over": True}).status_code == 200
        assert not other.lease.held or other.lease.role.name == "OTHER"


def test_gesture_is_the_vendor_gesture_and_5f_gestures_are_refused(
    open_page: Any, peer: FakeHandPeer
) -> None:
    with open_page() as page:
        page.post("/api/lease/acquire")
        r = page.post("/api/gesture", {"name": "ROCK"})
        assert r.status_code == 400 and "5-finger" in r.json()["error"]
        assert page.post("/api/gesture", {"name": "POINTER"}).status_code == 200
    (sent,) = peer.received_of(m.JointControl)
    assert {(t.slot, t.joint): t.value for t in sent.targets}[(3, 0)] == 90.0


@pytest.mark.parametrize(
    "body",
    [
        "not json",
        json.dumps({"targets": {"L0": 1}}),  # no mode
        json.dumps({"mode": "position", "targets": [1, 2]}),
        json.dumps([1, 2, 3]),
    ],
)
def test_malformed_bodies_get_a_clear_400_and_nothing_is_sent(
    open_page: Any, peer: FakeHandPeer, body: str
) -> None:
    with open_page() as page:
        page.post("/api/lease/acquire")
        r = page.client.post(
            "/api/command",
            content=body,
            headers={"x-studio-page": page.id, "content-type": "application/json"},
        )
        assert r.status_code == 400
        assert r.json()["error"]
    assert peer.received_of(m.JointControl) == []


def test_an_unknown_page_cannot_take_control(client: TestClient) -> None:
    r = client.post("/api/lease/acquire", json={}, headers={"x-studio-page": "forged"})
    assert r.status_code == 400 and "unknown page" in r.json()["error"]
    r = client.post("/api/lease/acquire", json={})
    assert r.status_code == 400 and "X-Studio-Page" in r.json()["error"]


# ------------------------------------------------------------------ token and guard


def test_a_token_is_required_on_every_request_and_websocket(studio: Studio) -> None:
    with TestClient(create_app(studio, token="s3cret")) as c:
        assert c.get("/api/info").status_code == 401
        assert c.get("/static/studio.js").status_code == 401
        assert c.get("/api/info", headers={TOKEN_HEADER: "wrong"}).status_code == 401
        assert c.get("/api/info", headers={TOKEN_HEADER: "s3cret"}).status_code == 200
        assert c.get("/api/info?token=s3cret").status_code == 200
        page = c.get("/?token=s3cret")
        assert page.status_code == 200 and "studio_token" in page.headers["set-cookie"]
        assert c.get("/api/info").status_code == 200  # the cookie the page got
        c.cookies.clear()
        with pytest.raises(WebSocketDisconnect) as closed, c.websocket_connect("/ws") as ws:
            ws.receive_json()
        assert closed.value.code == 4401
        with c.websocket_connect("/ws?token=s3cret") as ws:
            assert ws.receive_json()["type"] == "hello"


def test_host_and_origin_are_checked(studio: Studio) -> None:
    app = create_app(studio, allowed_hosts={"127.0.0.1:8020"})
    with TestClient(app, base_url="http://127.0.0.1:8020") as c:
        assert c.get("/api/info").status_code == 200
        assert c.get("/api/info", headers={"host": "evil.example:8020"}).status_code == 403
        r = c.post("/api/stop", json={}, headers={"origin": "http://evil.example"})
        assert r.status_code == 403 and "another site" in r.json()["error"]
        assert c.post("/api/stop", json={}, headers={"origin": "http://127.0.0.1:8020"}).is_success


def test_a_non_loopback_address_needs_a_token(peer: FakeHandPeer) -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    with (
        Hand.connect(peer.url, control="watch") as hand,
        pytest.raises(ValueError, match="needs a token"),
    ):
        StudioServer(hand, host="0.0.0.0", port=0)


def test_the_server_serves_the_page_and_its_vendored_plot_library(peer: FakeHandPeer) -> None:
    import httpx

    with Hand.connect(peer.url, control="watch") as hand, StudioServer(hand, port=0) as server:
        assert server.url.startswith("http://127.0.0.1:")
        r = httpx.get(server.url)
        assert r.status_code == 200 and "DoraHand Studio" in r.text
        lib = httpx.get(server.url + "static/vendor/uplot/uPlot.iife.min.js")
        assert lib.status_code == 200 and "uPlot" in lib.text
        # a DNS-rebinding page reaches the socket with its own host name
        assert httpx.get(server.url, headers={"host": "rebind.example"}).status_code == 403


# ------------------------------------------------------------------ strategies, config, CPA


PINCH = {
    "state_0": {
        "control_num": 2,
        "finger_id": [1, 3],
        "joint_id": [0, 0],
        "target_type": "position",
        "target_value": [40, 40],
        "duration_time": 50,
    },
    "state_1": {
        "control_num": 1,
        "finger_id": [1],
        "joint_id": [1],
        "target_type": "current",
        "target_value": [100],
        "duration_time": 50,
    },
}


def test_strategy_load_checks_the_file_and_run_needs_control(
    open_page: Any, peer: FakeHandPeer, studio: Studio
) -> None:
    with open_page() as page:
        bad = {"state_0": {**PINCH["state_0"], "target_value": [40, 400]}}
        r = page.post("/api/strategy/load", {"document": bad})
        assert r.status_code == 400 and "state_0" in r.json()["error"]
        s = page.post("/api/strategy/load", {"document": PINCH, "name": "pinch.json"}).json()
        assert [x["name"] for x in s["steps"]] == ["state_0", "state_1"]
        assert page.post("/api/strategy/run", {"repeat": 1}).status_code == 409
        page.post("/api/lease/acquire")
        assert page.post("/api/strategy/run", {"repeat": -1}).status_code == 400
        assert page.post("/api/strategy/run", {"repeat": 2}).status_code == 200
        page.receive_until(lambda x: x["type"] == "strategy" and x["state"] == "done")
    sent = peer.received_of(m.JointControl)
    assert len(sent) == 4  # two nodes, two passes
    assert sent[1].targets[0].mode.name == "CURRENT"


def test_strategy_pause_holds_and_stop_ends_the_run(open_page: Any, peer: FakeHandPeer) -> None:
    slow = {"state_0": {**PINCH["state_0"], "duration_time": 400}, "state_1": PINCH["state_1"]}
    with open_page() as page:
        page.post("/api/lease/acquire")
        page.post("/api/strategy/load", {"document": slow})
        page.post("/api/strategy/run", {"repeat": 0})
        page.receive_until(lambda x: x["type"] == "strategy" and x["step"] == 0)  # sent, acked
        assert page.post("/api/strategy/pause").json()["state"] == "paused"
        n = len(peer.received_of(m.JointControl))
        assert page.post("/api/strategy/stop").json()["state"] == "stopped"
        assert len(peer.received_of(m.JointControl)) == n
        assert len(peer.received_of(m.Stop)) == 1


def test_config_read_diff_write_and_load(open_page: Any, peer: FakeHandPeer) -> None:
    with open_page() as page:
        cfg = page.get("/api/config/left").json()
        name = "j0.current.max_current"
        assert name in cfg["values"] and cfg["params"][name]["unit"] == "mA"
        diff = page.post("/api/config/left/diff", {"values": {name: 650}}).json()
        assert diff["changes"] == [
            {"name": name, "unit": "mA", "was": cfg["values"][name], "value": 650}
        ]
        r = page.post("/api/config/left/write", {"values": {name: 650}})
        assert r.status_code == 409  # watching
        page.post("/api/lease/acquire")
        r = page.post("/api/config/left/write", {"values": {name: 99999}})
        assert r.status_code == 400 and name in r.json()["error"]
        r = page.post("/api/config/left/write", {"values": {"no.such": 1}})
        assert r.status_code == 400 and "unknown parameter" in r.json()["error"]
        assert peer.received_of(m.ConfigWrite) == []
        assert page.post("/api/config/left/write", {"values": {name: 650}}).status_code == 200
        assert page.get("/api/config/left").json()["values"][name] == 650
        doc = page.post("/api/config/left/document", {"values": {name: 600}}).json()
        assert doc["format"] == "dorahand-finger-config/1"
        back = page.post("/api/config/parse", {"document": doc}).json()
        assert back == {"finger": "left", "values": {name: 600}}
        r = page.post("/api/config/parse", {"document": {"values": {name: -1}}})
        assert r.status_code == 400 and "/tmp" not in r.json()["error"]


def test_runtime_key_parameters_are_read(client: TestClient) -> None:
    r = client.get("/api/rtkp/left")
    assert r.status_code == 200 and r.json()["finger"] == "left"
    assert client.get("/api/rtkp/thumb").status_code == 400


def test_cpa_step_test_records_computes_and_exports(open_page: Any, peer: FakeHandPeer) -> None:
    from host_sdk.studio.stepresponse import step_metrics

    with open_page() as page:
        body = {"joint": "L0", "loop": "position", "target": 30, "duration_s": 0.4}
        assert page.post("/api/cpa/run", body).status_code == 409
        page.post("/api/lease/acquire")
        r = page.post("/api/cpa/run", {**body, "target": 95})
        assert r.status_code == 400 and "out of range" in r.json()["error"]
        run = page.post("/api/cpa/run", body).json()
        assert run["error"] == "" and run["metrics"] is not None
        again = step_metrics(run["t"], run["y"], t0=run["t0"], y0=run["y0"], target=30.0)
        assert run["metrics"] == again.as_json()
        assert abs(run["metrics"]["static_error"]) < 0.5  # the fake joint slews onto its target
        csv = page.get(f"/api/cpa/runs/{run['id']}.csv")
        assert csv.headers["content-type"].startswith("text/csv")
        rows = [line for line in csv.text.splitlines() if not line.startswith("#")]
        assert rows[0] == "time_s,position_°" and len(rows) - 1 == len(run["t"])
        gains = page.get("/api/cpa/gains?joint=L0&loop=position").json()["gains"]
        assert set(gains) == {"kp", "ki", "kd", "i_band"}
        r = page.post("/api/cpa/gains", {"joint": "L0", "loop": "position", "gains": {"kp": 9.5}})
        assert r.json()["gains"]["kp"] == 9.5
        r = page.post("/api/cpa/gains", {"joint": "L0", "loop": "position", "gains": {"kx": 1}})
        assert r.status_code == 400
        assert (
            page.post("/api/cpa/run", {**body, "joint": "LP", "loop": "current"}).status_code == 400
        )


def test_bus_and_stability_say_they_are_not_available(client: TestClient) -> None:
    bus = client.get("/api/bus").json()
    assert bus["available"] is False and "not available for this target" in bus["reason"]
    assert client.get("/api/stability").json()["available"] is False


def test_the_page_keeps_control_across_a_reconnect_and_is_told(peer: FakeHandPeer) -> None:
    hand = Hand.connect(peer.url, control="watch", reconnect=True, client_name="dorahand-studio")
    studio = Studio(hand)
    try:
        with TestClient(create_app(studio)) as c, c.websocket_connect("/ws") as ws:
            page = ws.receive_json()["page"]
            headers = {"x-studio-page": page}
            assert c.post("/api/lease/acquire", json={}, headers=headers).status_code == 200
            peer.drop_connections()
            kinds = set()
            while "reconnected" not in kinds:
                msg = ws.receive_json()
                if msg["type"] == "event":
                    kinds.add(msg["kind"])
            assert "connection_lost" in kinds
            wait_until(lambda: hand.lease.held)
            body = {"mode": "position", "targets": {"L0": 10}}
            assert c.post("/api/command", json=body, headers=headers).status_code == 200
    finally:
        studio.close()
        hand.close()


def test_stop_during_a_strategy_is_the_last_word(open_page: Any, peer: FakeHandPeer) -> None:
    fast = {k: {**v, "duration_time": 5} for k, v in PINCH.items()}
    with open_page() as page:
        page.post("/api/lease/acquire")
        page.post("/api/strategy/load", {"document": fast})
        page.post("/api/strategy/run", {"repeat": 0})
        wait_until(lambda: len(peer.received_of(m.JointControl)) >= 6)
        assert page.post("/api/stop").json() == {"ok": True}
        assert page.get("/api/strategy").json()["state"] == "stopped"
        n = len(peer.received)
        time.sleep(0.1)  # no more motion after the stop
        motion = [x for x in peer.received if isinstance(x, m.JointControl | m.Stop)]
        assert isinstance(motion[-1], m.Stop)
        assert not any(isinstance(x, m.JointControl) for x in peer.received[n:])
