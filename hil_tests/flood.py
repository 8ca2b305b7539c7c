"""Load generators for the host link: a ``dorahand-sim`` in its own process, and a flooder.

* :class:`SimProcess` — starts ``dorahand-sim`` (``python -m firmware_sim.sim_cli``) on a free
  loopback port without a pty, waits for its ready line, reads its resident memory from
  ``/proc``, and stops it (SIGINT, then SIGKILL). What a lab sharing one virtual hand runs, and
  what the flood tests, ``tools.fuzz`` and the bench measure against.
* :class:`Flooder` — one TCP connection sending mutated frames
  (:class:`~hil_tests.fuzz.FrameMutator`) as fast as the peer takes them, on its own thread,
  reading and dropping what comes back so that it stays connected: the "one connection flooding
  at full speed" of the reliability checks.
"""

from __future__ import annotations

import logging
import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import TracebackType

from hil_tests.fuzz import FrameMutator

__all__ = ["Flooder", "SimProcess", "rss_kib"]

log = logging.getLogger(__name__)

READY_TIMEOUT_S = 60.0
"""How long ``dorahand-sim`` may take to print its ready line (wall clock, a loaded machine)."""

_TCP_URL = re.compile(r"tcp://(\S+):(\d+)")


def rss_kib(pid: int) -> int:
    """Resident memory of process ``pid`` in KiB (``VmRSS`` in ``/proc/PID/status``; Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"/proc/{pid}/status has no VmRSS line")


class SimProcess:
    """``dorahand-sim`` in a child process on 127.0.0.1 (a free port unless ``port`` is given).

    :param args: more ``dorahand-sim`` options (e.g. ``["--seed", "3"]``).
    :param log_path: where its stderr goes (default: discarded).
    """

    def __init__(
        self, args: list[str] | None = None, *, port: int = 0, log_path: str | None = None
    ) -> None:
        self.args = list(args or [])
        self.port = port
        self.log_path = log_path
        self.proc: subprocess.Popen[str] | None = None
        self.url = ""
        self.host = "127.0.0.1"

    def start(self) -> SimProcess:
        """Start it and wait for the ready line.

        :raises RuntimeError: it exited or printed no ready line within :data:`READY_TIMEOUT_S`.
        """
        cmd = [sys.executable, "-m", "firmware_sim.sim_cli", "--tcp", f"127.0.0.1:{self.port}"]
        cmd += ["--no-pty", *self.args]
        err = open(self.log_path, "w") if self.log_path else subprocess.DEVNULL  # noqa: SIM115
        try:
            self.proc = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=err, text=True, env=dict(os.environ)
            )
        finally:
            if self.log_path and not isinstance(err, int):
                err.close()
        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + READY_TIMEOUT_S
        line = ""
        while time.monotonic() < deadline:
            if sel.select(0.2):
                line = self.proc.stdout.readline()
                if not line:
                    break
                found = _TCP_URL.search(line)
                if "ready" in line and found:
                    self.host, port = found.group(1), int(found.group(2))
                    self.port = port
                    self.url = f"tcp://{self.host}:{port}"
                    sel.close()
                    return self
            if self.proc.poll() is not None:
                break
        sel.close()
        self.stop()
        raise RuntimeError(f"dorahand-sim did not become ready (last line: {line.strip()!r})")

    @property
    def pid(self) -> int:
        """The child's process id."""
        if self.proc is None:
            raise RuntimeError("dorahand-sim was not started")
        return self.proc.pid

    def rss_kib(self) -> int:
        """The child's resident memory, KiB."""
        return rss_kib(self.pid)

    def alive(self) -> bool:
        """True while the child runs."""
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> int | None:
        """Stop it (SIGINT, then SIGKILL after 10 s); return its exit status."""
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        if proc.stdout is not None:
            proc.stdout.close()
        return proc.returncode

    def __enter__(self) -> SimProcess:
        return self.start()

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()


class Flooder:
    """One connection that sends mutated frames at full speed (a thread), dropping the replies.

    :param host, port: the target.
    :param seed: the mutator's seed.
    :param frames: how many distinct mutated frames make the blob sent over and over.
    :param reconnect: open a new connection when the target closes this one (counted).
    """

    def __init__(
        self, host: str, port: int, *, seed: int = 0, frames: int = 2000, reconnect: bool = True
    ) -> None:
        self.host = host
        self.port = port
        self.reconnect = reconnect
        mut = FrameMutator(seed)
        self.blob = b"".join(mut.next()[1] for _ in range(frames))
        self.bytes_sent = 0
        self.bytes_received = 0
        self.connections = 0
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="flooder", daemon=True)

    def start(self) -> Flooder:
        """Start flooding (returns once the first connection is open)."""
        self._connect()
        self._thread.start()
        return self

    def _connect(self) -> socket.socket:
        sock = socket.create_connection((self.host, self.port), timeout=5)
        sock.setblocking(False)
        self.connections += 1
        self._sock = sock
        return sock

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sock = self._sock
        sel.register(sock, selectors.EVENT_READ | selectors.EVENT_WRITE)
        view = memoryview(self.blob)
        pos = 0
        try:
            while not self._stop.is_set():
                for _key, mask in sel.select(0.05):
                    if mask & selectors.EVENT_READ:
                        try:
                            data = sock.recv(65536)
                        except BlockingIOError:
                            data = b"-"
                        except OSError:
                            data = b""
                        if not data:
                            sel.unregister(sock)
                            sock.close()
                            if not self.reconnect or self._stop.is_set():
                                return
                            sock = self._connect()
                            sel.register(sock, selectors.EVENT_READ | selectors.EVENT_WRITE)
                            break
                        self.bytes_received += len(data)
                    if mask & selectors.EVENT_WRITE:
                        try:
                            n = sock.send(view[pos:])
                        except BlockingIOError:
                            n = 0
                        except OSError:
                            n = 0
                        self.bytes_sent += n
                        pos = (pos + n) % len(self.blob)
        except Exception as exc:  # noqa: BLE001 - reported by stop()
            self.error = exc
        finally:
            sel.close()
            sock.close()

    def stop(self) -> None:
        """Stop flooding and close the connection.

        :raises RuntimeError: the flooder's thread failed.
        """
        self._stop.set()
        self._thread.join(10)
        if self.error is not None:
            raise RuntimeError(f"the flooder failed: {self.error!r}") from self.error

    def __enter__(self) -> Flooder:
        return self.start()

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()
