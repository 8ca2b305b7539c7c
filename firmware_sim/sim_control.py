"""The emulator's control channel: the fault-injection API of a ``dorahand-sim`` process, reached
from another process over a loopback socket.

``dorahand-sim --control 127.0.0.1:0`` opens it (port 0 picks a free one; only loopback
addresses are accepted) and names it in the ready line
(``… control 127.0.0.1:40111 (pid 4242)``). The protocol is JSON lines over TCP: one request
object per line, one answer line per request, in order::

    → {"id": 7, "op": "unplug", "args": {"slot": 2}}
    ← {"id": 7, "ok": true, "result": "finger2"}
    → {"id": 8, "op": "plug", "args": {"slot": 9}}
    ← {"id": 8, "ok": false, "error": "FaultError", "message": "the 3f hand has no finger slot 9 …"}

Operations (``args`` keys in brackets; angles rad, torques N·m, forces N, positions m, °C, V):

* ``hello`` → variant, finger slots, plugged slots at power-up, supply volts, pid, build;
* ``timing`` [``window``, ``percentiles``] → the real-time clock's counters: ``count`` periodic
  task ticks run, ``late_ticks`` (started later than
  :data:`~firmware_sim.runtime.lateness.LATE_TICK_S`), ``missed_ticks`` (more than a period
  late), ``slipped_ms`` (the time the simulation slipped against the wall clock), ``max_ms``
  lateness; with ``percentiles: true`` also ``p50_ms``/``p99_ms`` (costs the emulator a few ms
  of CPU: ask rarely); with ``window: true`` ``window_max_ms``, the largest lateness since the
  previous windowed call;
* ``slot_state`` [slot] → the hot-swap state's name; ``operational_slots`` → list;
* ``finger`` [slot] → the finger's name or null; ``new_finger``; ``unplug`` [slot];
  ``plug`` [slot, finger] (finger: a name, or null for the last one pulled or a new one);
* ``external_torque`` [slot, joint, nm]; ``contact_force`` [slot, module, position_m, force_n];
  ``palm_contact`` [y_m, z_m, force_n]; ``motor_temperature`` [slot, joint, celsius];
  ``supply_voltage`` [volts];
* ``place_object`` [kind, diameter_mm, height_mm, stiffness_n_per_m, damping_n_s_per_m] → its
  figures; ``remove_object``;
* ``plant`` [finger, action, …]: ``add_obstacle`` [module, position_m, touch_angles_rad,
  stiffness_n_per_m, damping_n_s_per_m, face] → a handle; ``remove_source`` [handle];
  ``apply_contact`` [module, position_m, force_n]; ``apply_external_torque`` [joint, nm];
  ``set_ambient`` [celsius]; ``set_joint_angle`` [joint, rad]; ``joint`` [joint] → angle_rad,
  velocity_rad_s, motor_current_a, temperature_c, ambient_c; ``set_thermal`` [joint, field
  (``temperature_c`` or ``ambient_c``), value];
* ``can`` [method, …]: ``drop`` / ``corrupt`` [match (an id or null), sender, count, receivers /
  kind] → a handle; ``disconnect`` / ``reconnect`` [name]; ``babble`` [arbitration_id, data
  (hex), extended, name] → a handle; ``stick_dominant`` [duration_s] → a handle;
  ``can_handle`` [handle, cancel] → active, hits, description;
* ``corrupt_host_link`` [transport, direction, bit_error_rate, drop_rate, duration_s] → a
  handle; ``host_corruptor`` [handle] → bits_flipped, bytes_dropped; ``clear_host_link``;
  ``disconnect_host`` [transport] → connections cut;
* ``sessions`` → each host session: id, client_name, url, closed, counters, rejects_sent,
  frames_in.

A bad request (not JSON, an unknown operation or argument, a refused fault) gets an answer with
``ok: false`` and the error's name and message; the connection and the emulator go on.
:class:`ControlClient` speaks it; :mod:`firmware_sim.sim_remote` puts the in-process API's face
on it.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from firmware_sim.hostlink import is_loopback, parse_host_port

if TYPE_CHECKING:
    from firmware_sim.assembly.hand import VirtualHand

log = logging.getLogger(__name__)

MAX_LINE_BYTES = 64 * 1024
"""The longest request line accepted, bytes (a request is a few hundred)."""

MAX_CLIENTS = 4
"""Control connections served at once (a test process needs one)."""


class ControlError(RuntimeError):
    """The control channel failed or refused a request (the message says what and why)."""


class RemoteError(ControlError):
    """The emulator refused a request: ``kind`` is the error's name there
    (``FaultError``, ``ValueError``, …)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(f"{kind}: {message}")
        self.kind = kind
        self.message = message


def _to_jsonable(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_to_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _to_jsonable(v) for k, v in value.items()}
    raise TypeError(f"cannot send a {type(value).__name__} over the control channel")


class ControlServer:
    """Serves one hand's fault-injection API on a loopback TCP socket (see the module doc).

    :param hand: a running real-time :class:`VirtualHand`.
    :param address: ``HOST:PORT``, loopback only (port 0: a free one).
    :raises ValueError: for an address that is not loopback.
    """

    def __init__(self, hand: VirtualHand, address: str = "127.0.0.1:0") -> None:
        host, port = parse_host_port(address)
        if not is_loopback(host):
            raise ValueError(
                f"the control channel listens on loopback only (127.0.0.1 or ::1), not {host}"
            )
        self.hand = hand
        self._sock = socket.create_server((host, port))
        self._sock.settimeout(0.2)
        self._closed = threading.Event()
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()
        self._handles: dict[str, Any] = {}
        self._fingers: dict[str, Any] = {}
        self._next = 0
        self._thread = threading.Thread(target=self._accept, name="dorahand-control", daemon=True)
        self.ops: dict[str, Callable[..., Any]] = {
            name.removeprefix("op_"): getattr(self, name)
            for name in dir(self)
            if name.startswith("op_")
        }

    @property
    def address(self) -> str:
        """``HOST:PORT`` it listens on."""
        host, port = self._sock.getsockname()[:2]
        return f"{host}:{port}"

    def start(self) -> None:
        """Accept connections on a thread of its own."""
        self._thread.start()

    def close(self) -> None:
        """Stop accepting and close every connection (idempotent)."""
        self._closed.set()
        self._sock.close()
        with self._lock:
            for c in self._clients:
                with contextlib.suppress(OSError):
                    c.shutdown(socket.SHUT_RDWR)
                c.close()
            self._clients.clear()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(2.0)

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                conn, _peer = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                if len(self._clients) >= MAX_CLIENTS:
                    conn.sendall(
                        b'{"id": null, "ok": false, "error": "ControlError", '
                        b'"message": "too many control connections"}\n'
                    )
                    conn.close()
                    continue
                self._clients.append(conn)
            threading.Thread(
                target=self._serve, args=(conn,), name="dorahand-control-client", daemon=True
            ).start()

    def _serve(self, conn: socket.socket) -> None:
        buf = b""
        try:
            while True:
                data = conn.recv(65536)
                if not data:
                    return
                buf += data
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    conn.sendall(self.handle_line(line) + b"\n")
                if len(buf) > MAX_LINE_BYTES:
                    conn.sendall(self._error(None, "ControlError", "request line too long") + b"\n")
                    return
        except OSError:
            return
        finally:
            with self._lock:
                if conn in self._clients:
                    self._clients.remove(conn)
            conn.close()

    @staticmethod
    def _error(rid: Any, kind: str, message: str) -> bytes:
        return json.dumps({"id": rid, "ok": False, "error": kind, "message": message}).encode()

    def handle_line(self, line: bytes) -> bytes:
        """Answer one request line (never raises)."""
        try:
            req = json.loads(line)
        except (ValueError, UnicodeDecodeError) as exc:
            return self._error(None, "ControlError", f"not a JSON request: {exc}")
        if not isinstance(req, dict):
            return self._error(None, "ControlError", "a request is a JSON object")
        rid = req.get("id")
        op = req.get("op")
        args = req.get("args", {})
        fn = self.ops.get(op) if isinstance(op, str) else None
        if fn is None:
            known = ", ".join(sorted(self.ops))
            return self._error(rid, "ControlError", f"unknown operation {op!r}; known: {known}")
        if not isinstance(args, dict):
            return self._error(rid, "ControlError", "args must be a JSON object")
        try:
            result = _to_jsonable(fn(**args))
        except TypeError as exc:
            return self._error(rid, "TypeError", f"{op}: {exc}")
        except Exception as exc:  # noqa: BLE001 - every refusal goes back to the client
            log.info("control request %s refused: %s", op, exc)
            return self._error(rid, type(exc).__name__, str(exc))
        return json.dumps({"id": rid, "ok": True, "result": result}).encode()

    # ---- handles -------------------------------------------------------------------------------

    def _handle(self, obj: Any) -> str:
        self._next += 1
        key = f"h{self._next}"
        self._handles[key] = obj
        return key

    def _get(self, handle: str) -> Any:
        try:
            return self._handles[handle]
        except KeyError:
            raise ControlError(f"no such handle {handle!r}") from None

    def _name(self, finger: Any) -> str | None:
        if finger is None:
            return None
        name = str(finger.name)
        self._fingers[name] = finger
        return name

    def _finger(self, name: str) -> Any:
        from firmware_sim.faults import FaultError

        finger = self._fingers.get(name)
        if finger is None:
            raise FaultError(f"no finger named {name!r} (known: {sorted(self._fingers)})")
        return finger

    # ---- operations ----------------------------------------------------------------------------

    def op_hello(self) -> dict[str, Any]:
        from dorahand_native import native_status

        cfg = self.hand.config
        return {
            "variant": cfg.variant,
            "finger_slots": list(cfg.finger_slots),
            "plugged": list(cfg.plugged_slots),
            "supply_v": cfg.supply_v,
            "pid": os.getpid(),
            "build": native_status().describe(),
            "scheduling": getattr(self.hand.clock, "scheduling", "virtual time"),
        }

    def op_timing(self, window: bool = False, percentiles: bool = False) -> dict[str, Any]:
        clock = self.hand.clock
        stats = getattr(clock, "lateness", None)
        if stats is None:
            raise ControlError("the hand runs in virtual time: no real-time counters")
        out: dict[str, Any] = {
            "count": stats.count,
            "late_ticks": stats.late_ticks,
            "missed_ticks": stats.missed_ticks,
            "slipped_ms": stats.slipped_ns / 1e6,
            "max_ms": stats.max * 1e3,
        }
        if window:  # before the percentiles, whose own cost must not land in the window
            out["window_max_ms"] = stats.take_window_max() * 1e3
        if percentiles:  # tens of thousands of samples: about a millisecond of this process
            s = stats.summary()
            out["p50_ms"] = s.p50 * 1e3
            out["p99_ms"] = s.p99 * 1e3
        return out

    def op_slot_state(self, slot: int) -> str:
        return self.hand.slot_state(slot).name

    def op_operational_slots(self) -> list[int]:
        return self.hand.operational_slots()

    def op_finger(self, slot: int) -> str | None:
        return self._name(self.hand.faults.finger(slot))

    def op_new_finger(self) -> str | None:
        return self._name(self.hand.call(self.hand.faults.new_finger))

    def op_unplug(self, slot: int) -> str | None:
        return self._name(self.hand.faults.unplug(slot))

    def op_plug(self, slot: int, finger: str | None = None) -> str | None:
        board = None if finger is None else self._finger(finger)
        return self._name(self.hand.faults.plug(slot, board))

    def op_external_torque(self, slot: int, joint: int, nm: float) -> None:
        self.hand.faults.external_torque(slot, joint, nm)

    def op_contact_force(self, slot: int, module: int, position_m: float, force_n: float) -> None:
        self.hand.faults.contact_force(slot, module, position_m, force_n)

    def op_palm_contact(self, y_m: float, z_m: float, force_n: float) -> None:
        self.hand.faults.palm_contact(y_m, z_m, force_n)

    def op_motor_temperature(self, slot: int, joint: int, celsius: float) -> None:
        self.hand.faults.motor_temperature(slot, joint, celsius)

    def op_supply_voltage(self, volts: float) -> None:
        self.hand.faults.supply_voltage(volts)

    def op_place_object(self, kind: str = "cylinder", **kwargs: float) -> dict[str, float]:
        cyl = self.hand.faults.place_object(kind, **kwargs)
        return {
            "diameter_mm": cyl.diameter_m * 1e3,
            "height_mm": cyl.height_m * 1e3,
            "stiffness_n_per_m": cyl.stiffness_n_per_m,
            "damping_n_s_per_m": cyl.damping_n_s_per_m,
        }

    def op_remove_object(self) -> None:
        self.hand.faults.remove_object()

    def op_plant(self, finger: str, action: str, **kw: Any) -> Any:
        from firmware_sim.faults import FaultError

        plant = self._finger(finger).plant
        call = self.hand.call
        if action == "add_obstacle":
            from firmware_sim.plant.contact import SpringObstacle
            from firmware_sim.plant.tactile import Face

            touch = kw.pop("touch_angles_rad")
            face = Face(kw.pop("face", Face.FRONT.value))
            source = SpringObstacle(
                kw.pop("module"),
                kw.pop("position_m"),
                touch_angles_rad=(float(touch[0]), float(touch[1])),
                face=face,
                **kw,
            )
            call(lambda: plant.add_contact_source(source))
            return self._handle(source)
        if action == "remove_source":
            source = self._handles.pop(kw["handle"], None)
            if source is not None:
                call(lambda: plant.remove_contact_source(source))
            return None
        if action == "apply_contact":
            call(lambda: plant.apply_contact(kw["module"], kw["position_m"], kw["force_n"]))
        elif action == "apply_external_torque":
            call(lambda: plant.apply_external_torque(kw["joint"], kw["nm"]))
        elif action == "set_ambient":
            call(lambda: plant.set_ambient(kw["celsius"]))
        elif action == "set_joint_angle":
            call(lambda: plant.set_joint_angle(kw["joint"], kw["rad"]))
        elif action == "joint":

            def read() -> dict[str, float]:
                j = plant.joints[kw["joint"]]
                return {
                    "angle_rad": j.angle_rad,
                    "velocity_rad_s": j.velocity_rad_s,
                    "motor_current_a": j.motor.current_a,
                    "temperature_c": j.thermal.temperature_c,
                    "ambient_c": j.thermal.ambient_c,
                }

            return call(read)
        elif action == "set_thermal":
            field, value = kw["field"], float(kw["value"])
            if field not in ("temperature_c", "ambient_c"):
                raise FaultError(f"set_thermal: field is temperature_c or ambient_c, not {field!r}")
            call(lambda: setattr(plant.joints[kw["joint"]].thermal, field, value))
        else:
            raise ControlError(f"unknown plant action {action!r}")
        return None

    def op_can(self, method: str, **kw: Any) -> Any:
        from firmware_sim.bus.medium import CorruptionKind

        faults = self.hand.faults
        call = self.hand.call
        if method in ("drop", "corrupt"):
            match = kw.pop("match", None)
            if match is not None and not isinstance(match, int):
                raise ControlError("match: a CAN id (an int) or null over the control channel")
            if "kind" in kw:
                kw["kind"] = CorruptionKind(kw["kind"])
            fn = getattr(faults.can, method)
            return self._handle(call(lambda: fn(match, **kw)))
        if method in ("disconnect", "reconnect"):
            fn = getattr(faults.can, method)
            call(lambda: fn(kw["name"]))
            return None
        if method == "babble":
            data = bytes.fromhex(kw.pop("data", "00" * 8))
            return self._handle(call(lambda: faults.can.babble(data=data, **kw)))
        if method == "stick_dominant":
            return self._handle(call(lambda: faults.can.stick_dominant(kw.get("duration_s"))))
        raise ControlError(f"unknown CAN fault {method!r}")

    def op_can_handle(self, handle: str, cancel: bool = False) -> dict[str, Any]:
        h = self._get(handle)
        if cancel:
            self.hand.call(h.cancel)
        return self.hand.call(
            lambda: {"active": h.active, "hits": h.hits, "description": h.description}
        )

    def op_corrupt_host_link(self, transport: str = "all", **kw: Any) -> str:
        return self._handle(self.hand.faults.corrupt_host_link(transport, **kw))

    def op_host_corruptor(self, handle: str) -> dict[str, int]:
        c = self._get(handle)
        return {"bits_flipped": c.bits_flipped, "bytes_dropped": c.bytes_dropped}

    def op_clear_host_link(self) -> None:
        self.hand.faults.clear_host_link()

    def op_disconnect_host(self, transport: str = "tcp") -> int:
        return self.hand.faults.disconnect_host(transport)

    def op_sessions(self) -> list[dict[str, Any]]:
        def read() -> list[dict[str, Any]]:
            return [
                {
                    "id": id(s),
                    "client_name": s.client_name,
                    "url": s.conn.url,
                    "closed": s.closed,
                    "counters": dict(s.decoder.counters.as_dict()),
                    "rejects_sent": s.rejects_sent,
                    "frames_in": s.frames_in,
                }
                for s in self.hand.firmware.sessions
            ]

        return self.hand.call(read)


class ControlClient:
    """A connection to a :class:`ControlServer` (thread-safe: one request at a time).

    :param address: ``HOST:PORT`` the server's ready line named.
    :param timeout_s: how long one answer may take, s.
    """

    def __init__(self, address: str, *, timeout_s: float = 10.0) -> None:
        host, port = parse_host_port(address)
        self.address = address
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as exc:
            raise ControlError(
                f"cannot reach the emulator's control channel at {address}: {exc}"
            ) from exc
        self._file = self._sock.makefile("rb")
        self._lock = threading.Lock()
        self._id = 0

    def call(self, op: str, **args: Any) -> Any:
        """Run ``op`` in the emulator and return its result.

        :raises RemoteError: the emulator refused it (its error's name and message).
        :raises ControlError: the channel broke.
        """
        with self._lock:
            self._id += 1
            line = json.dumps({"id": self._id, "op": op, "args": _to_jsonable(args)})
            try:
                self._sock.sendall(line.encode() + b"\n")
                answer = self._file.readline()
            except OSError as exc:
                raise ControlError(f"control channel {self.address}: {exc}") from exc
            if not answer:
                raise ControlError(f"control channel {self.address} closed (the emulator exited?)")
            reply = json.loads(answer)
        if not reply.get("ok"):
            raise RemoteError(str(reply.get("error")), str(reply.get("message")))
        return reply.get("result")

    def close(self) -> None:
        """Close the connection."""
        try:
            self._file.close()
            self._sock.close()
        except OSError:
            pass
