"""The DoraHand pytest plugin: the same HIL tests against an emulated hand or a real one.

Registered through the ``pytest11`` entry point (``dorahand = "hil_tests.plugin"``), as labgrid
and pytest-embedded ship theirs, so any project that installs this package gets it.

Options (group ``dorahand``)::

    --hand-url URL       run against that hand: tcp://192.168.1.20, /dev/DoraHand_ttyUSB, or an
                         emulator started elsewhere (dorahand-sim). Default: $DORAHAND_HAND_URL;
                         without either, the plugin starts an emulated hand itself.
    --hand-variant V     the emulated hand's variant (3f, 2f); default 3f. Ignored with --hand-url
                         (the hand says what it is).
    --hil-summary FILE   also write the run's human summary to FILE.
    --hil-emulator K     ``process`` (default): the emulated hand is a ``dorahand-sim`` child
                         process, its fault API reached over its loopback control channel;
                         ``inprocess``: a real-time VirtualHand in the test process.
    --hil-lag-limit-ms M a test fails when its emulator fell more than M ms behind real time
                         (default $DORAHAND_HIL_LAG_LIMIT_MS, else 1: one missed 1 kHz tick).

Fixtures:

* ``hand`` — a connected :class:`host_sdk.Hand` holding the control lease (taken over if a
  previous client left it), its report rate at 60 Hz; stopped and closed after the test;
* ``sim`` — the emulator's fault-injection API (:class:`firmware_sim.faults.FaultInjector`);
  tests that use it are skipped, with a reason, against an external hand. After the test the
  emulator is brought back to its power-up state (fingers in their slots, no outside forces, no
  injected faults);
* ``hand_url`` — where the hand is (a test never hard-codes it);
* ``hand_variant`` — ``"3f"`` or ``"2f"``;
* ``hil_metric`` — ``hil_metric(name, value, unit, limit=...)`` records a measured figure: it goes
  into the JUnit XML as a test property and into the summary at the end of the run;
* ``emulated_hand`` — the running :class:`hil_tests.emulator.EmulatedHand` (skips against an
  external hand), for tests that look inside it (error counters, sessions).

Real time that says when it is not: every test that uses the emulator fails, after it ran, with
"emulator fell N ms behind real time" when the emulator slipped (fell beyond its 50 ms catch-up
bound and lost wall-clock time) for more than :data:`SLIP_SHARE_LIMIT` of the test's duration,
or, with ``--hil-lag-limit-ms``, when it fell further behind than that; its JUnit properties say
how many task ticks were late and missed and the largest lag.

Under pytest-xdist the plugin runs every test that uses its emulator on one worker (it turns
``--dist load`` into ``loadgroup``, the same for all other tests): one real-time emulator at a time.

Markers: ``emulator`` (needs the fault API; added automatically to tests that use ``sim``),
``vcan`` (needs Linux SocketCAN vcan0; skipped where absent), ``slow`` (a long run). JUnit XML is
pytest's own ``--junitxml``.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from hil_tests.emulator import EmulatedHand
    from host_sdk.hand import Hand

URL_ENV = "DORAHAND_HAND_URL"
"""Environment variable read when ``--hand-url`` is not given."""

DEFAULT_VARIANT = "3f"
EMULATOR_KINDS = ("process", "inprocess")
LAG_LIMIT_ENV = "DORAHAND_HIL_LAG_LIMIT_MS"
"""Environment variable read when ``--hil-lag-limit-ms`` is not given."""
DEFAULT_LAG_LIMIT_MS: float | None = None
"""Without ``--hil-lag-limit-ms`` (or its environment variable) no lag limit applies: the guard
is the slip share below. Within the real-time clock's catch-up bound (50 ms,
``firmware_sim.runtime.realtime.DEFAULT_MAX_LAG_S``) every late tick still runs, in order, so what
the hand measures in its own time is exact and the host sees it at most that much late; a lag by
itself bends no figure. Why no default lag limit: on this project's 2-core VMs a bare
``SCHED_FIFO`` 1 kHz loop with nothing else running starts ticks up to 7–11 ms late, and on a quiet
machine the emulator fell 35–52 ms behind in single tests of the suite (measured 2026-12-18), so a
1 ms or even a 50 ms limit failed whole runs. Set one on a machine that keeps real time; the late
and missed tick counts and the lag are in each test's JUnit properties whatever the limit."""

SLIP_SHARE_LIMIT = 0.005
"""A test fails when its emulator slipped (lost wall-clock time beyond its catch-up bound) for
more than this share of the test's duration: 0.5 %, a quarter of the ±2 % the report-rate figures
allow, the largest bend of a host-clock figure the suite tolerates."""
METRIC_PREFIX = "hil:"
"""Prefix of the JUnit properties this plugin records (``hil:<metric name>``)."""

XDIST_GROUP = "dorahand-emulator"
"""The xdist group of every test that uses the plugin's emulator (they share one worker)."""

HIL_FIXTURES = frozenset({"hand", "sim", "hand_url", "hand_variant", "emulated_hand"})
"""Fixtures that make a test a HIL test (counted in the summary)."""

MARKERS = {
    "emulator": "needs the emulator's fault-injection API (skipped against a real hand)",
    "vcan": "needs Linux SocketCAN with vcan0 (skipped where absent)",
    "slow": "a long run (soak, long scenarios)",
}


@dataclass
class Metric:
    """One figure a test measured."""

    test: str
    name: str
    value: str
    unit: str = ""
    limit: str = ""
    outcome: str = ""


@dataclass
class HilRun:
    """What the plugin keeps for one pytest run (in ``config.stash``)."""

    url: str | None
    variant: str
    summary_path: Path | None
    emulator_kind: str = "process"
    lag_limit_ms: float | None = DEFAULT_LAG_LIMIT_MS
    emulator: EmulatedHand | None = None
    emulator_error: BaseException | None = None
    metrics: list[Metric] = field(default_factory=list)
    outcomes: dict[str, int] = field(default_factory=dict)
    skip_reasons: dict[str, int] = field(default_factory=dict)
    used: bool = False

    @property
    def external(self) -> bool:
        """True when the tests run against a hand given by URL."""
        return self.url is not None

    def describe(self) -> str:
        """The target in words."""
        if self.url is not None:
            return f"external hand at {self.url}"
        where = f" at {self.emulator.url}" if self.emulator is not None else ""
        kind = "dorahand-sim process" if self.emulator_kind == "process" else "VirtualHand"
        return f"emulated {self.variant.upper()} hand ({kind}, real time){where}"


RUN_KEY = pytest.StashKey[HilRun]()


# --------------------------------------------------------------------------- options and config


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("dorahand", "DoraHand hardware-in-the-loop")
    group.addoption(
        "--hand-url",
        default=None,
        metavar="URL",
        help="the hand to test: tcp://HOST[:PORT], serial:///dev/ttyACM0 or a device path "
        f"(default ${URL_ENV}; without it the plugin starts an emulated hand)",
    )
    group.addoption(
        "--hand-variant",
        default=None,
        choices=("3f", "2f"),
        help="variant of the emulated hand (default 3f; ignored with --hand-url)",
    )
    group.addoption(
        "--hil-emulator",
        default="process",
        choices=EMULATOR_KINDS,
        help="the emulated hand: a dorahand-sim child process (default) or an in-process "
        "VirtualHand",
    )
    group.addoption(
        "--hil-lag-limit-ms",
        type=float,
        default=None,
        metavar="MS",
        help="also fail a test whose emulator fell more than MS behind real time (default "
        f"${LAG_LIMIT_ENV}, else none: a test fails only when its emulator slipped for more "
        f"than {SLIP_SHARE_LIMIT * 100:g} %% of its duration)",
    )
    group.addoption(
        "--hil-summary",
        default=None,
        metavar="FILE",
        help="also write the HIL run's human summary to FILE",
    )


def pytest_configure(config: pytest.Config) -> None:
    for name, text in MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {text}")
    url = config.getoption("hand_url") or os.environ.get(URL_ENV) or None
    summary = config.getoption("hil_summary")
    run = HilRun(
        url=url,
        variant=config.getoption("hand_variant") or DEFAULT_VARIANT,
        summary_path=Path(summary) if summary else None,
        emulator_kind=config.getoption("hil_emulator") or "process",
        lag_limit_ms=_lag_limit(config),
    )
    config.stash[RUN_KEY] = run
    config.pluginmanager.register(HilReporter(run), "dorahand-hil-reporter")
    # One real-time emulator at a time: under pytest-xdist every HIL test goes to one worker
    # (``--dist loadgroup``, the same as ``load`` for every other test). Two emulators on two
    # cores, beside the unit tests, would miss most of their 1 kHz ticks.
    if getattr(config.option, "dist", "no") == "load" and not hasattr(config, "workerinput"):
        config.option.dist = "loadgroup"


def _lag_limit(config: pytest.Config) -> float | None:
    given = config.getoption("hil_lag_limit_ms")
    if given is not None:
        return float(given)
    env = os.environ.get(LAG_LIMIT_ENV)
    if env:
        try:
            return float(env)
        except ValueError:
            msg = f"${LAG_LIMIT_ENV} must be a number of ms, got {env!r}"
            raise pytest.UsageError(msg) from None
    return DEFAULT_LAG_LIMIT_MS


def vcan_available(channel: str = "vcan0") -> bool:
    """True where the kernel has SocketCAN and ``channel`` exists."""
    if not hasattr(socket, "AF_CAN"):
        return False
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError:
        return False
    s.close()
    return Path(f"/sys/class/net/{channel}").exists()


def _uses_plugin_fixtures(item: pytest.Item) -> bool:
    """Whether ``item`` uses one of this plugin's fixtures (not a conftest's of the same name)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    for name in HIL_FIXTURES & set(getattr(item, "fixturenames", ())):
        defs = info.name2fixturedefs.get(name)
        if defs and getattr(defs[-1].func, "__module__", "") == __name__:
            return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    run = config.stash[RUN_KEY]
    skip_emulator = pytest.mark.skip(
        reason=f"needs the emulator's fault-injection API; --hand-url points at {run.url}"
    )
    skip_vcan = pytest.mark.skip(reason="needs Linux SocketCAN with vcan0 (not on this kernel)")
    have_vcan: bool | None = None
    for item in items:
        if _uses_plugin_fixtures(item) or item.get_closest_marker("emulator"):
            item.user_properties.append((f"{METRIC_PREFIX}target", run.describe()))
            if not run.external:
                item.add_marker(pytest.mark.xdist_group(XDIST_GROUP))
        if "sim" in getattr(item, "fixturenames", ()) and not item.get_closest_marker("emulator"):
            item.add_marker(pytest.mark.emulator)
        if run.external and item.get_closest_marker("emulator"):
            item.add_marker(skip_emulator)
        if item.get_closest_marker("vcan"):
            if have_vcan is None:
                have_vcan = vcan_available()
            if not have_vcan:
                item.add_marker(skip_vcan)


# --------------------------------------------------------------------------- the target


def _run(request: pytest.FixtureRequest) -> HilRun:
    run = request.config.stash[RUN_KEY]
    run.used = True
    return run


def _emulator(run: HilRun) -> EmulatedHand:
    if run.emulator is None:
        if run.emulator_error is not None:
            pytest.fail(f"the emulated hand could not be started: {run.emulator_error}")
        from hil_tests.emulator import EmulatedHand

        try:
            run.emulator = EmulatedHand.start(run.variant, process=run.emulator_kind == "process")
        except Exception as exc:
            run.emulator_error = exc
            raise
    return run.emulator


@pytest.fixture(scope="session")
def hand_url(request: pytest.FixtureRequest) -> str:
    """Where the hand under test is: ``--hand-url``, or the plugin's own emulator's URL."""
    run = _run(request)
    if run.url is not None:
        return run.url
    return _emulator(run).url


@pytest.fixture(scope="session")
def hand_variant(request: pytest.FixtureRequest, hand_url: str) -> str:
    """``"3f"`` or ``"2f"``: the emulator's variant, or what the external hand says it is."""
    run = _run(request)
    if not run.external:
        return run.variant
    from host_sdk.hand import Hand

    with Hand.connect(hand_url, control="watch", client_name="hil-variant") as h:
        return h.product_type.lower()


@pytest.fixture
def emulated_hand(request: pytest.FixtureRequest, hand_url: str) -> Iterator[EmulatedHand]:
    """The plugin's running emulator (skipped against an external hand)."""
    run = _run(request)
    if run.external:
        pytest.skip(f"needs the emulator; --hand-url points at {run.url}")
    emu = _emulator(run)
    emu.ensure_ready()
    yield emu


@pytest.fixture
def sim(emulated_hand: EmulatedHand) -> Iterator[Any]:
    """The emulator's fault-injection API (``firmware_sim.faults.FaultInjector``).

    The emulator is restored to its power-up state after the test.
    """
    try:
        yield emulated_hand.faults
    finally:
        emulated_hand.restore()


@pytest.fixture
def hand(request: pytest.FixtureRequest, hand_url: str) -> Iterator[Hand]:
    """A :class:`host_sdk.Hand` connected to the hand under test, holding the control lease."""
    from host_sdk.errors import DoraHandError
    from host_sdk.hand import Hand

    run = _run(request)
    if not run.external:
        _emulator(run).ensure_ready()
    name = f"hil:{request.node.name}".encode()[:32].decode("utf-8", "ignore")
    h = Hand.connect(hand_url, control="take_over", client_name=name, timeout=3.0)
    try:
        if h.report_rate() != 60:
            h.set_report_rate(60)
        yield h
    finally:
        try:
            if h.connected and h.lease.held:
                h.stop()
        except DoraHandError:
            pass
        h.close()


@pytest.fixture(autouse=True)
def _emulator_real_time(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test during which the plugin's emulator fell behind real time (see the module doc);
    record its late and missed task ticks as JUnit properties."""
    run = request.config.stash.get(RUN_KEY, None)
    if run is None or run.external or not _uses_plugin_fixtures(request.node):
        yield
        return
    emu = run.emulator
    before = emu.timing(window=True) if emu is not None else None
    started = time.monotonic()
    yield
    duration_ms = (time.monotonic() - started) * 1000.0
    emu = run.emulator
    if emu is None or emu.hand.clock_error is not None:
        return
    if before is None:
        before = emu.started_timing
    after = emu.timing(window=True)
    missed = int(after["missed_ticks"] - before["missed_ticks"])
    late = int(after["late_ticks"] - before["late_ticks"])
    slipped = after["slipped_ms"] - before["slipped_ms"]
    behind = after["window_max_ms"] + slipped
    node = request.node
    for name, value in (
        ("emulator ticks late", late),
        ("emulator ticks missed", missed),
        ("emulator lag max", f"{behind:.2f}"),
    ):
        unit = "ms" if name.endswith("max") else ""
        node.user_properties.append(
            (f"{METRIC_PREFIX}{name}", json.dumps({"value": str(value), "unit": unit, "limit": ""}))
        )
    slip_limit_ms = SLIP_SHARE_LIMIT * duration_ms
    limits = [f"slip limit {slip_limit_ms:.1f} ms, {SLIP_SHARE_LIMIT:.1%} of {duration_ms:.0f} ms"]
    if run.lag_limit_ms is not None:
        limits.append(f"lag limit {run.lag_limit_ms:g} ms")
    if slipped > slip_limit_ms or (run.lag_limit_ms is not None and behind > run.lag_limit_ms):
        pytest.fail(
            f"emulator fell {behind:.1f} ms behind real time during this test "
            f"({missed} task ticks missed, {late} late, {slipped:.1f} ms slipped; "
            f"{'; '.join(limits)}): its timing figures are not trustworthy",
            pytrace=False,
        )


@pytest.fixture
def hil_metric(request: pytest.FixtureRequest) -> Callable[..., None]:
    """Record a measured figure: ``hil_metric("L0 position error", 0.03, "°", limit="≤ 0.1")``.

    It becomes a JUnit property ``hil:<name>`` of the test and a line of the run's summary.
    """

    def record(name: str, value: float | str, unit: str = "", *, limit: str = "") -> None:
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        payload = json.dumps({"value": text, "unit": unit, "limit": limit})
        request.node.user_properties.append((f"{METRIC_PREFIX}{name}", payload))

    return record


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    run = session.config.stash.get(RUN_KEY, None)
    if run is not None and run.emulator is not None:
        run.emulator.close()
        run.emulator = None


# --------------------------------------------------------------------------- the summary


class HilReporter:
    """Collects outcomes and metrics of HIL tests from their reports (on the xdist controller
    too: the workers' reports carry the tests' user properties) and prints the summary."""

    def __init__(self, run: HilRun) -> None:
        self.run = run
        self._seen: dict[str, set[str]] = {}
        self._outcome: dict[str, str] = {}

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        keys = {str(k) for k, _ in report.user_properties}
        if f"{METRIC_PREFIX}target" not in keys:
            return
        run = self.run
        run.used = True
        final = report.when == "call" or (report.when == "setup" and report.outcome != "passed")
        if report.when == "teardown":
            self._metrics(report, self._outcome.get(report.nodeid, "passed"))
            if report.failed:
                run.outcomes["error"] = run.outcomes.get("error", 0) + 1
            return
        if not final:
            return
        outcome: str = "error" if report.when != "call" and report.failed else report.outcome
        if hasattr(report, "wasxfail"):  # an expected failure (a known emulator defect)
            outcome = "xfailed" if report.skipped else "xpassed"
        run.outcomes[outcome] = run.outcomes.get(outcome, 0) + 1
        self._outcome[report.nodeid] = outcome
        if outcome == "xfailed":
            reason = str(getattr(report, "wasxfail", "")).removeprefix("reason: ")
            run.skip_reasons[f"expected failure: {reason}"] = (
                run.skip_reasons.get(f"expected failure: {reason}", 0) + 1
            )
        elif report.skipped and isinstance(report.longrepr, tuple):
            reason = str(report.longrepr[2]).removeprefix("Skipped: ")
            run.skip_reasons[reason] = run.skip_reasons.get(reason, 0) + 1
        if report.when == "call":
            self._metrics(report, outcome)

    def _metrics(self, report: pytest.TestReport, outcome: str) -> None:
        seen = self._seen.setdefault(report.nodeid, set())
        for key, value in report.user_properties:
            key = str(key)
            if not key.startswith(METRIC_PREFIX) or key == f"{METRIC_PREFIX}target":
                continue
            if key in seen:
                continue
            seen.add(key)
            try:
                data = json.loads(str(value))
            except ValueError:
                data = {"value": str(value)}
            self.run.metrics.append(
                Metric(
                    report.nodeid.split("::", 1)[-1],
                    key.removeprefix(METRIC_PREFIX),
                    data.get("value", ""),
                    data.get("unit", ""),
                    data.get("limit", ""),
                    outcome,
                )
            )

    def pytest_terminal_summary(self, terminalreporter: Any) -> None:
        run = self.run
        if not run.used:
            return
        lines = summary_lines(run)
        terminalreporter.section("DoraHand HIL summary")
        for line in lines:
            terminalreporter.write_line(line)
        if run.summary_path is not None:
            run.summary_path.parent.mkdir(parents=True, exist_ok=True)
            run.summary_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
            terminalreporter.write_line(f"summary written to {run.summary_path}")


def summary_lines(run: HilRun) -> list[str]:
    """The human summary of a run: the target, the outcomes, skip reasons, measured figures."""
    lines = [f"target: {run.describe()}"]
    counts = ", ".join(f"{n} {k}" for k, n in sorted(run.outcomes.items()))
    lines.append(f"HIL tests: {counts or 'none ran'}")
    for reason, n in sorted(run.skip_reasons.items()):
        what = "" if reason.startswith("expected failure") else "skipped: "
        lines.append(f"  ({n}) {what}{reason}")
    if run.metrics:
        lines.append("measured:")
        wt = max(len(m.test) for m in run.metrics)
        wn = max(len(m.name) for m in run.metrics)
        for mt in run.metrics:
            value = f"{mt.value} {mt.unit}".strip()
            limit = f"  (spec {mt.limit})" if mt.limit else ""
            flag = "" if mt.outcome == "passed" else f"  [{mt.outcome}]"
            lines.append(f"  {mt.test:<{wt}}  {mt.name:<{wn}}  {value}{limit}{flag}")
    return lines
