"""DoraHand Studio in a real headless Chromium against the hand under test (the emulator in real
time, or a real hand with ``--hand-url``).

The studio's server runs in this process over ``host_sdk`` only; Playwright drives Debian's
``chromium``. These are the serial HIL phase's browser tests: live values follow a joint, a finger
pulled out disappears from the page and comes back, STOP stops (from a page that only watches),
an out-of-range target is refused in the page with the SDK's message and nothing goes on the
wire, and a CPA step test shows the figures that the same computation in Python gives from its
recorded samples. They also save the screenshots docs/studio.md uses: set
``DORAHAND_STUDIO_SHOTS=docs/img`` to write them there (a temporary folder otherwise).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("fastapi", reason="the studio extra (fastapi, uvicorn) is not installed")

from host_sdk.studio.browser import browser_unavailable

pytestmark = [
    pytest.mark.studio,
    pytest.mark.skipif(browser_unavailable() is not None, reason=str(browser_unavailable())),
]

SHOTS_ENV = "DORAHAND_STUDIO_SHOTS"
WAIT_MS = 8000
"""Longest wait for the page to show something, ms (a wait, not a timing check: generous for a
loaded CI machine)."""


@pytest.fixture(scope="module")
def studio_server(hand_url: str) -> Iterator[Any]:
    from host_sdk.studio.server import StudioServer

    server = StudioServer.connect(hand_url, port=0)
    server.start()
    yield server
    server.stop()
    server.hand.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from host_sdk.studio.browser import headless

    with headless() as context:
        yield context


@pytest.fixture(scope="module")
def shots(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = os.environ.get(SHOTS_ENV)
    path = Path(folder) if folder else tmp_path_factory.mktemp("studio-shots")
    path.mkdir(parents=True, exist_ok=True)
    return path


class StudioPage:
    """One browser page on the studio, with the helpers the tests share."""

    def __init__(self, page: Any, server: Any) -> None:
        self.page = page
        self.server = server
        self.errors: list[str] = []
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.goto(server.url)
        page.wait_for_function(
            "window.studio.page && window.studio.stats.received > 5", timeout=WAIT_MS
        )

    def js(self, expr: str) -> Any:
        return self.page.evaluate(expr)

    def wait(self, expr: str, timeout_ms: int = WAIT_MS) -> None:
        self.page.wait_for_function(expr, timeout=timeout_ms)

    def tab(self, name: str) -> None:
        self.page.click(f"#tabs button[data-tab={name}]")

    def take_control(self) -> None:
        self.page.click("#btn-acquire")
        self.wait("window.studio.controls === true")

    def position(self, alias: str) -> float:
        v = self.page.get_attribute(f"#joint-{alias} td.pos", "data-value")
        return float(v) if v else math.nan


@pytest.fixture
def open_page(browser: Any, studio_server: Any) -> Iterator[Any]:
    pages: list[StudioPage] = []

    def opener() -> StudioPage:
        p = StudioPage(browser.new_page(), studio_server)
        pages.append(p)
        return p

    yield opener
    for p in pages:
        p.page.close()
        assert p.errors == [], f"the page raised: {p.errors}"
    deadline = time.monotonic() + 5.0
    studio = studio_server.studio
    while (studio.controller or studio.hand.lease.held) and time.monotonic() < deadline:
        time.sleep(0.02)  # the closed page's lease goes back on the server's side


def test_live_values_follow_a_joint_moved_by_another_client(
    open_page: Any, hand_url: str, shots: Path
) -> None:
    from host_sdk.hand import Hand

    page = open_page()
    assert page.js("window.studio.info.product") in ("3F", "2F")
    with Hand.connect(hand_url, control="take_over", client_name="hil-mover") as mover:
        page.wait("document.querySelector('#lease-banner').textContent.includes('hil-mover')")
        assert page.page.is_disabled("#btn-acquire")  # another client holds the lease
        start = page.position("L0")
        mover.move({"L0": 30}, wait=True, timeout=5.0)
        page.wait("Math.abs(+document.querySelector('#joint-L0 td.pos').dataset.value - 30) < 1")
        assert abs(page.position("L0") - 30) < 1 and abs(start - 30) > 5
        page.page.screenshot(path=str(shots / "studio-live.png"), full_page=True)
        mover.move({"L0": 0}, wait=True, timeout=5.0)
    stats = page.js("window.studio.stats")
    assert stats["gapsN"] == 0  # every state the studio received reached the page
    assert stats["received"] > 60


@pytest.mark.emulator
def test_an_unplugged_finger_disappears_and_returns(open_page: Any, sim: Any, shots: Path) -> None:
    page = open_page()
    page.wait("document.querySelector('#finger-right').dataset.present === '1'")
    sim.contact_force(1, 1, 0.015, 3.0)  # something pressing on the left distal knuckle
    finger = sim.unplug(2)
    page.wait("document.querySelector('#finger-right').dataset.present === '0'")
    page.wait("document.querySelector('#joint-R0').dataset.absent === '1'")
    assert page.js("document.querySelector('#touch-right').classList.contains('absent')")
    assert page.js("document.querySelector('#joint-L0').dataset.absent") == "0"
    page.wait("+document.querySelector('#marker-left_distal').getAttribute('r') > 3")
    assert "finger_left" in page.js("document.querySelector('#events').textContent")
    page.page.screenshot(path=str(shots / "studio-unplugged.png"), full_page=True)
    sim.plug(2, finger)
    page.wait("document.querySelector('#finger-right').dataset.present === '1'")
    page.wait("document.querySelector('#joint-R0').dataset.absent === '0'")
    assert "finger_joined" in page.js("document.querySelector('#events').textContent")


def test_stop_from_a_watching_page_stops_a_moving_joint(open_page: Any) -> None:
    driver, watcher = open_page(), open_page()
    driver.take_control()
    watcher.wait(
        "document.querySelector('#lease-banner').textContent.includes('another studio page')"
    )
    assert watcher.js("window.studio.controls") is False
    driver.tab("control")
    driver.page.select_option("#mode", "velocity")
    driver.page.fill("#target-R0 .value", "25")
    driver.page.click("#target-R0 .send")
    driver.wait("document.querySelector('#joint-R0 td.mode').textContent === 'velocity'")
    r0 = "window.studio.layout.joints.findIndex((j) => j.alias === 'R0')"
    driver.wait(f"Math.abs(window.studio.last.vel[{r0}]) > 10")
    watcher.page.click("#btn-stop")  # the emergency stop needs no lease
    # a stopped joint holds where it is (the hand's STOP: position mode at the current angle)
    driver.wait("document.querySelector('#joint-R0 td.mode').textContent !== 'velocity'")
    time.sleep(0.3)  # let it come to rest, then it must stay there
    before = driver.position("R0")
    time.sleep(0.5)
    assert abs(driver.position("R0") - before) < 1.0
    driver.page.select_option("#mode", "position")
    driver.page.fill("#target-R0 .value", "0")
    driver.page.click("#target-R0 .send")


def test_an_out_of_range_target_is_refused_in_the_page_and_nothing_is_sent(
    open_page: Any, studio_server: Any, shots: Path
) -> None:
    from host_sdk.commands import JointCommand

    sent: list[Any] = []
    remove = studio_server.hand.add_command_listener(sent.append)
    try:
        page = open_page()
        page.take_control()
        page.tab("control")
        before = page.position("L0")
        page.page.fill("#target-L0 .value", "120")
        page.page.click("#target-L0 .send")
        page.wait("document.querySelector('#control-error').textContent.length > 0")
        with pytest.raises(ValueError) as sdk:
            JointCommand.create("position", {"L0": 120})
        assert page.page.inner_text("#control-error") == str(sdk.value)
        page.page.screenshot(path=str(shots / "studio-control.png"), full_page=True)
        # the group slider: ticked joints together, 'rev' ones mirrored, within every one's range
        page.page.select_option("#mode", "current")
        page.page.check("#target-L0 .grp")
        page.page.check("#target-L1 .grp")
        page.page.check("#target-L1 .rev")
        assert page.page.get_attribute("#group-slider", "max") == "400"  # L1: ≤ 400 mA
        page.page.eval_on_selector(
            "#group-slider", "(e) => { e.value = 150; e.dispatchEvent(new Event('input')); }"
        )
        assert page.page.input_value("#target-L0 .value") == "150.0"
        assert page.page.input_value("#target-L1 .value") == "-150.0"
        time.sleep(0.3)
        kinds = {type(x).__name__ for x in sent}
        assert "LeaseAcquire" in kinds
        moving = {k for k in kinds if not k.startswith("Lease")} - {"ConfigureWatchdog"}
        assert not [k for k in moving if not k.startswith("Query")], f"sent: {kinds}"
        assert abs(page.position("L0") - before) < 1.0
    finally:
        remove()


def test_cpa_step_test_shows_the_metrics_python_computes_from_its_samples(
    open_page: Any, shots: Path
) -> None:
    import numpy as np

    from host_sdk.studio.stepresponse import step_metrics

    page = open_page()
    page.take_control()
    page.tab("cpa")
    page.page.select_option("#cpa-joint", "L0")
    page.page.select_option("#cpa-loop", "position")
    page.page.fill("#cpa-target", "25")
    page.page.fill("#cpa-duration", "1.5")
    page.page.click("#btn-cpa-run")
    page.wait("document.querySelectorAll('#cpa-runs tbody tr').length > 0", 25000)
    row = page.page.query_selector("#cpa-runs tbody tr")
    run_id = row.get_attribute("data-run")
    shown = {
        k: row.query_selector(f"td.{k}").get_attribute("data-value")
        for k in ("rise", "peak", "overshoot", "settling", "static")
    }
    run = page.page.evaluate(f"fetch('/api/cpa/runs/{run_id}').then(r => r.json())")
    assert run["error"] == ""
    ours = step_metrics(run["t"], run["y"], t0=run["t0"], y0=run["y0"], target=25.0)
    assert float(shown["rise"]) == pytest.approx(ours.rise_time_s)
    if ours.peak_time_s is None:
        assert shown["peak"] == ""
    else:
        assert float(shown["peak"]) == pytest.approx(ours.peak_time_s)
    assert float(shown["overshoot"]) == pytest.approx(ours.overshoot_pct)
    assert float(shown["static"]) == pytest.approx(ours.static_error)
    if ours.settling_time_s is None:
        assert shown["settling"] == ""
    else:
        assert float(shown["settling"]) == pytest.approx(ours.settling_time_s)
    # the same figures once more, written out with numpy from the same samples
    t = np.array(run["t"]) - run["t0"]
    y = np.array(run["y"])
    keep = t >= 0
    t, y = np.concatenate([[0.0], t[keep]]), y[keep]
    r = np.concatenate([[0.0], (y - run["y0"]) / (25.0 - run["y0"])])

    def crossing(level: float) -> float:
        i = int(np.argmax(r >= level))
        assert r[i] >= level, f"the response never reached {level:.0%} of the step"
        return float(t[i - 1] + (level - r[i - 1]) / (r[i] - r[i - 1]) * (t[i] - t[i - 1]))

    assert float(shown["rise"]) == pytest.approx(crossing(0.9) - crossing(0.1), abs=1e-9)
    tail = y[-max(3, math.ceil(0.1 * len(y))) :]
    assert float(shown["static"]) == pytest.approx(25.0 - tail.mean(), abs=1e-9)
    assert float(shown["overshoot"]) == pytest.approx(max(0.0, (r.max() - 1) * 100), abs=1e-9)
    page.wait("document.querySelector('#cpa-plot canvas') !== null")
    page.page.screenshot(path=str(shots / "studio-cpa.png"), full_page=True)
    page.tab("control")
    page.page.fill("#target-L0 .value", "0")
    page.page.click("#target-L0 .send")


def test_bus_page_says_not_available_and_stability_is_a_placeholder(open_page: Any) -> None:
    page = open_page()
    page.tab("bus")
    page.wait("document.querySelector('#bus-status').textContent.length > 3")
    assert "not available for this target" in page.page.inner_text("#bus-status")
    page.tab("stability")
    assert "does not exist yet" in page.page.inner_text("#stability-status")
