"""A ``dorahand-sim`` child process with the in-process API's face, over its control channel.

:meth:`RemoteHand.spawn` starts ``dorahand-sim --control 127.0.0.1:0`` (real time, in its own
process, so nothing in the caller's process can take its 1 kHz), waits for its ready line and
connects to the control channel (:mod:`firmware_sim.sim_control`). ``hand.faults`` is a
:class:`RemoteFaults` with the methods of :class:`firmware_sim.faults.FaultInjector`
(``unplug``, ``plug``, ``finger(slot).plant.add_contact_source(SpringObstacle(...))``,
``can.corrupt(...)`` → a handle with ``cancel()``, …), so a test written against the in-process
emulator runs unchanged; ``hand.call(fn)`` simply runs ``fn`` here (every proxy call it makes is
already one request on the channel). Refusals raise :class:`firmware_sim.faults.FaultError` as
in-process.
"""

from __future__ import annotations

import logging
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from firmware_sim.assembly.variants import HandConfig
from firmware_sim.faults import FaultError
from firmware_sim.firmware.main.hotswap import SlotState
from firmware_sim.runtime.lateness import LatenessSummary
from firmware_sim.sim_control import ControlClient, ControlError, RemoteError

log = logging.getLogger(__name__)

T = TypeVar("T")

START_TIMEOUT_S = 30.0
"""How long the child may take to print its ready line, s (imports, boot, a loaded machine)."""

READY_RE = re.compile(r"dorahand-sim ready: .*")
TCP_RE = re.compile(r"tcp://[\d.]+:\d+")
SERIAL_RE = re.compile(r"serial://\S+")
CONTROL_RE = re.compile(r"control ([\d.]+:\d+)")


class EmulatorProcessError(ControlError):
    """The ``dorahand-sim`` child did not start or stopped (the message has its last words)."""


def _call(client: ControlClient, op: str, **args: Any) -> Any:
    try:
        return client.call(op, **args)
    except RemoteError as exc:
        if exc.kind in ("FaultError", "ValueError", "HandStateError"):
            raise FaultError(exc.message) from None
        raise


class RemoteThermal:
    """A remote joint's thermal model: ``temperature_c`` and ``ambient_c`` (read and set)."""

    def __init__(self, joint: RemoteJoint) -> None:
        object.__setattr__(self, "_joint", joint)

    def __getattr__(self, name: str) -> Any:
        if name in ("temperature_c", "ambient_c"):
            return self._joint.read()[name]
        raise AttributeError(name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name not in ("temperature_c", "ambient_c"):
            raise AttributeError(f"{name} cannot be set over the control channel")
        p = self._joint.plant
        p.do("set_thermal", joint=self._joint.index, field=name, value=float(value))


class RemoteJoint:
    """A remote joint: ``angle_rad``, ``velocity_rad_s`` (read) and ``thermal``."""

    def __init__(self, plant: RemotePlant, index: int) -> None:
        self.plant = plant
        self.index = index
        self.thermal = RemoteThermal(self)

    def read(self) -> dict[str, float]:
        out: dict[str, float] = self.plant.do("joint", joint=self.index)
        return out

    @property
    def angle_rad(self) -> float:
        return self.read()["angle_rad"]

    @property
    def velocity_rad_s(self) -> float:
        return self.read()["velocity_rad_s"]


class RemotePlant:
    """A remote finger's plant: the methods of :class:`firmware_sim.plant.finger.FingerPlant`
    that tests use to touch the world (obstacles, contacts, torques, air temperature)."""

    def __init__(self, client: ControlClient, finger: str) -> None:
        self._client = client
        self.finger = finger
        self._sources: dict[int, tuple[Any, str]] = {}
        self.joints = (RemoteJoint(self, 0), RemoteJoint(self, 1))

    def do(self, action: str, **kw: Any) -> Any:
        return _call(self._client, "plant", finger=self.finger, action=action, **kw)

    def add_contact_source(self, source: Any) -> None:
        """Add a :class:`~firmware_sim.plant.contact.SpringObstacle` (the one kind of contact
        source the channel carries)."""
        from firmware_sim.plant.contact import SpringObstacle

        if not isinstance(source, SpringObstacle):
            raise FaultError(
                f"only SpringObstacle sources go over the control channel, not {source!r}"
            )
        handle = self.do(
            "add_obstacle",
            module=source.module,
            position_m=source.position_m,
            touch_angles_rad=list(source.touch_angles_rad),
            stiffness_n_per_m=source.stiffness_n_per_m,
            damping_n_s_per_m=source.damping_n_s_per_m,
            face=source.face.value,
        )
        self._sources[id(source)] = (source, handle)

    def remove_contact_source(self, source: Any) -> None:
        entry = self._sources.pop(id(source), None)
        if entry is not None:
            self.do("remove_source", handle=entry[1])

    def apply_contact(self, module: int, position_m: float, force_n: float) -> None:
        self.do("apply_contact", module=module, position_m=position_m, force_n=force_n)

    def apply_external_torque(self, joint: int, torque_nm: float) -> None:
        self.do("apply_external_torque", joint=joint, nm=torque_nm)

    def set_ambient(self, temperature_c: float) -> None:
        self.do("set_ambient", celsius=temperature_c)

    def set_joint_angle(self, joint: int, angle_rad: float) -> None:
        self.do("set_joint_angle", joint=joint, rad=angle_rad)

    def motor_current_a(self, joint: int) -> float:
        return float(self.joints[joint].read()["motor_current_a"])


class RemoteFinger:
    """A finger module in the remote emulator, known by its name."""

    def __init__(self, client: ControlClient, name: str) -> None:
        self.name = name
        self.plant = RemotePlant(client, name)

    def __repr__(self) -> str:
        return f"<RemoteFinger {self.name}>"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RemoteFinger) and other.name == self.name

    def __hash__(self) -> int:
        return hash(self.name)


class RemoteFaultHandle:
    """A CAN fault in the remote emulator: :meth:`cancel`, ``active``, ``hits``."""

    def __init__(self, client: ControlClient, handle: str) -> None:
        self._client = client
        self.handle = handle

    def _state(self, cancel: bool = False) -> dict[str, Any]:
        out: dict[str, Any] = _call(self._client, "can_handle", handle=self.handle, cancel=cancel)
        return out

    def cancel(self) -> None:
        self._state(cancel=True)

    @property
    def active(self) -> bool:
        return bool(self._state()["active"])

    @property
    def hits(self) -> int:
        return int(self._state()["hits"])

    @property
    def description(self) -> str:
        return str(self._state()["description"])


class RemoteBusFaults:
    """The remote CAN medium's faults (:class:`firmware_sim.bus.medium.BusFaults`' methods;
    ``match`` is a CAN id or None over the channel)."""

    def __init__(self, client: ControlClient) -> None:
        self._client = client

    def _h(self, method: str, **kw: Any) -> RemoteFaultHandle:
        return RemoteFaultHandle(self._client, _call(self._client, "can", method=method, **kw))

    def drop(
        self,
        match: int | None = None,
        *,
        sender: str | None = None,
        count: int | None = 1,
        receivers: list[str] | None = None,
    ) -> RemoteFaultHandle:
        return self._h("drop", match=match, sender=sender, count=count, receivers=receivers)

    def corrupt(
        self,
        match: int | None = None,
        *,
        sender: str | None = None,
        count: int | None = 1,
        kind: Any = None,
    ) -> RemoteFaultHandle:
        kw: dict[str, Any] = {} if kind is None else {"kind": getattr(kind, "value", kind)}
        return self._h("corrupt", match=match, sender=sender, count=count, **kw)

    def disconnect(self, name: str) -> None:
        _call(self._client, "can", method="disconnect", name=name)

    def reconnect(self, name: str) -> None:
        _call(self._client, "can", method="reconnect", name=name)

    def babble(
        self,
        arbitration_id: int = 0,
        data: bytes = bytes(8),
        *,
        extended: bool = False,
        name: str = "babbler",
    ) -> RemoteFaultHandle:
        return self._h(
            "babble", arbitration_id=arbitration_id, data=data.hex(), extended=extended, name=name
        )

    def stick_dominant(self, duration_s: float | None = None) -> RemoteFaultHandle:
        return self._h("stick_dominant", duration_s=duration_s)


class RemoteCorruptor:
    """A host-link corruption in the remote emulator (its counters)."""

    def __init__(self, client: ControlClient, handle: str) -> None:
        self._client = client
        self.handle = handle

    @property
    def bits_flipped(self) -> int:
        return int(_call(self._client, "host_corruptor", handle=self.handle)["bits_flipped"])

    @property
    def bytes_dropped(self) -> int:
        return int(_call(self._client, "host_corruptor", handle=self.handle)["bytes_dropped"])


class RemoteFaults:
    """:class:`firmware_sim.faults.FaultInjector`'s API, each call one control-channel request."""

    def __init__(self, client: ControlClient) -> None:
        self._client = client
        self._fingers: dict[str, RemoteFinger] = {}
        self.can = RemoteBusFaults(client)

    def _finger(self, name: str | None) -> RemoteFinger | None:
        if name is None:
            return None
        finger = self._fingers.get(name)
        if finger is None:
            finger = self._fingers[name] = RemoteFinger(self._client, name)
        return finger

    def _req(self, op: str, **kw: Any) -> Any:
        return _call(self._client, op, **kw)

    def finger(self, slot: int) -> RemoteFinger | None:
        return self._finger(self._req("finger", slot=slot))

    def new_finger(self) -> RemoteFinger:
        finger = self._finger(self._req("new_finger"))
        assert finger is not None
        return finger

    def unplug(self, slot: int) -> RemoteFinger:
        finger = self._finger(self._req("unplug", slot=slot))
        assert finger is not None
        return finger

    def plug(self, slot: int, finger: RemoteFinger | None = None) -> RemoteFinger:
        name = None if finger is None else finger.name
        out = self._finger(self._req("plug", slot=slot, finger=name))
        assert out is not None
        return out

    def external_torque(self, slot: int, joint: int, nm: float) -> None:
        self._req("external_torque", slot=slot, joint=joint, nm=nm)

    def contact_force(self, slot: int, module: int, position_m: float, force_n: float) -> None:
        self._req("contact_force", slot=slot, module=module, position_m=position_m, force_n=force_n)

    def palm_contact(self, y_m: float, z_m: float, force_n: float) -> None:
        self._req("palm_contact", y_m=y_m, z_m=z_m, force_n=force_n)

    def motor_temperature(self, slot: int, joint: int, celsius: float) -> None:
        if not math.isfinite(celsius):
            raise FaultError(f"temperature must be finite, got {celsius!r}")
        self._req("motor_temperature", slot=slot, joint=joint, celsius=celsius)

    def supply_voltage(self, volts: float) -> None:
        self._req("supply_voltage", volts=volts)

    def place_object(self, kind: str = "cylinder", **kw: float) -> dict[str, float]:
        out: dict[str, float] = self._req("place_object", kind=kind, **kw)
        return out

    def remove_object(self) -> None:
        self._req("remove_object")

    def corrupt_host_link(
        self,
        transport: str = "all",
        *,
        direction: str = "both",
        bit_error_rate: float = 1e-3,
        drop_rate: float = 0.0,
        duration_s: float | None = None,
    ) -> RemoteCorruptor:
        handle = self._req(
            "corrupt_host_link",
            transport=transport,
            direction=direction,
            bit_error_rate=bit_error_rate,
            drop_rate=drop_rate,
            duration_s=duration_s,
        )
        return RemoteCorruptor(self._client, handle)

    def clear_host_link(self) -> None:
        self._req("clear_host_link")

    def disconnect_host(self, transport: str = "tcp") -> int:
        return int(self._req("disconnect_host", transport=transport))


class _Counters:
    def __init__(self, session: RemoteSession) -> None:
        self._session = session

    def as_dict(self) -> dict[str, int]:
        out: dict[str, int] = self._session._read()["counters"]
        return out


class _Decoder:
    def __init__(self, session: RemoteSession) -> None:
        self.counters = _Counters(session)


class RemoteSession:
    """A host session in the remote emulator (read live: ``client_name``, ``closed``,
    ``rejects_sent``, ``frames_in``, ``decoder.counters.as_dict()``)."""

    def __init__(self, hand: RemoteHand, sid: int, client_name: str) -> None:
        self._hand = hand
        self.id = sid
        self.client_name = client_name
        self.decoder = _Decoder(self)

    def _read(self) -> dict[str, Any]:
        for s in self._hand.session_records():
            if s["id"] == self.id:
                return s
        return {"closed": True, "counters": {}, "rejects_sent": 0, "frames_in": 0}

    @property
    def closed(self) -> bool:
        return bool(self._read()["closed"])

    @property
    def rejects_sent(self) -> int:
        return int(self._read()["rejects_sent"])

    @property
    def frames_in(self) -> int:
        return int(self._read()["frames_in"])


class _Main:
    def __init__(self, slots: list[int]) -> None:
        self.connectors: dict[int, None] = dict.fromkeys(slots)


class RemoteHand:
    """A ``dorahand-sim`` child process and its control channel.

    :param proc: the running child; :param ready: its ready line; :param client: the channel.
    """

    def __init__(self, proc: subprocess.Popen[str], ready: str, client: ControlClient) -> None:
        self.proc = proc
        self.ready_line = ready
        self.client = client
        info = client.call("hello")
        self.info = info
        self.config = HandConfig(variant=info["variant"], plugged=tuple(info["plugged"]))
        self.main = _Main(list(info["finger_slots"]))
        self.faults = RemoteFaults(client)
        self.realtime = True
        self._urls: dict[str, str] = {}
        if m := TCP_RE.search(ready):
            self._urls["tcp"] = m.group(0)
        if m := SERIAL_RE.search(ready):
            self._urls["serial"] = m.group(0)
        self._stderr: list[str] = []
        for target in (self._read_stderr, self._read_stdout):
            threading.Thread(target=target, name="dorahand-sim-output", daemon=True).start()

    @classmethod
    def spawn(
        cls,
        variant: str = "3f",
        *,
        seed: int = 0,
        pty: bool = True,
        extra_args: list[str] | None = None,
        timeout_s: float = START_TIMEOUT_S,
        env: dict[str, str] | None = None,
    ) -> RemoteHand:
        """Start ``dorahand-sim`` (TCP on a free loopback port, a pty unless ``pty=False``, the
        control channel) and connect to it.

        :raises EmulatorProcessError: it exited or printed no ready line in ``timeout_s``.
        """
        cmd = [
            sys.executable,
            "-m",
            "firmware_sim.sim_cli",
            "--variant",
            variant,
            "--seed",
            str(seed),
            "--tcp",
            "127.0.0.1:0",
            "--control",
            "127.0.0.1:0",
        ]
        if not pty:
            cmd.append("--no-pty")
        cmd += extra_args or []
        root = Path(__file__).resolve().parent.parent
        proc = subprocess.Popen(
            cmd,
            cwd=root,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env if env is not None else dict(os.environ),
        )
        assert proc.stdout is not None
        box: list[str] = []
        reader = threading.Thread(target=lambda: box.append(proc.stdout.readline()), daemon=True)  # type: ignore[union-attr]
        reader.start()
        reader.join(timeout_s)
        line = box[0] if box else ""
        control = CONTROL_RE.search(line)
        if not READY_RE.search(line) or control is None:
            proc.kill()
            _out, err = proc.communicate(timeout=5)
            raise EmulatorProcessError(
                f"dorahand-sim did not get ready in {timeout_s:g} s "
                f"(exit {proc.returncode}): {line.strip()!r} {err.strip()[-1500:]}"
            )
        try:
            client = ControlClient(control.group(1))
        except ControlError:
            proc.kill()
            raise
        log.info("dorahand-sim child pid %d: %s", proc.pid, line.strip())
        return cls(proc, line, client)

    def _read_stdout(self) -> None:
        stream = self.proc.stdout
        if stream is not None:
            for line in stream:
                log.debug("dorahand-sim: %s", line.rstrip())

    def _read_stderr(self) -> None:
        stream = self.proc.stderr
        if stream is None:
            return
        for line in stream:
            self._stderr.append(line.rstrip())
            del self._stderr[:-50]
            log.debug("dorahand-sim: %s", line.rstrip())

    # ---- the VirtualHand face ----

    @property
    def urls(self) -> dict[str, str]:
        return dict(self._urls)

    @property
    def url(self) -> str:
        return next(iter(self._urls.values()))

    @property
    def clock_error(self) -> BaseException | None:
        """An :class:`EmulatorProcessError` once the child has exited (None while it runs)."""
        code = self.proc.poll()
        if code is None:
            return None
        return EmulatorProcessError(
            f"dorahand-sim exited with status {code}: {' | '.join(self._stderr[-5:])}"
        )

    def timing(self, window: bool = False, percentiles: bool = False) -> dict[str, float]:
        """The child's real-time counters (``sim_control``'s ``timing``)."""
        out: dict[str, float] = self.client.call("timing", window=window, percentiles=percentiles)
        return out

    def lateness(self) -> LatenessSummary:
        """All the counters as :class:`LatenessSummary` (with percentiles: call it rarely)."""
        t = self.timing(percentiles=True)
        return LatenessSummary(
            int(t["count"]),
            t["p50_ms"] / 1e3,
            t["p99_ms"] / 1e3,
            t["max_ms"] / 1e3,
            int(t["missed_ticks"]),
            t["slipped_ms"] / 1e3,
            int(t["late_ticks"]),
        )

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` here: the proxies it uses make their own requests."""
        return fn()

    def slot_state(self, slot: int) -> SlotState:
        return SlotState[_call(self.client, "slot_state", slot=slot)]

    def operational_slots(self) -> list[int]:
        return list(self.client.call("operational_slots"))

    def session_records(self) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = self.client.call("sessions")
        return out

    def sessions(self) -> list[RemoteSession]:
        return [RemoteSession(self, s["id"], s["client_name"]) for s in self.session_records()]

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGINT the child, wait for it (kill after ``timeout_s``), close the channel."""
        self.client.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)

    def __enter__(self) -> RemoteHand:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __repr__(self) -> str:
        return f"<RemoteHand {self.config.variant.upper()} pid {self.proc.pid} {self._urls}>"


def wait_for(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.02) -> bool:
    """Poll ``predicate`` until it holds or ``timeout_s`` passes (wall clock)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(step_s)
    return True
