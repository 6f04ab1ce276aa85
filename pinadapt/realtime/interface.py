"""What a robot offers a real-time loop, and the UDP client of ``pinadapt robot-server``.

:class:`RobotInterface` is the whole contract :func:`pinadapt.realtime.loop.run_loop` relies on:

* ``connect()``: open the connection (the robot starts streaming its state);
* ``read(timeout_s)``: the newest measurement ``(t, q, q̇)`` taken after the previous one
  (t [s] the robot's time stamp, q [rad] and q̇ [rad/s] each shape (m,), writable float64), or
  None if none arrived within ``timeout_s`` seconds;
* ``send(tau)``: the torque [N·m], shape (m,), to apply until the next ``send``;
* ``close()``: stop (the robot zeroes or brakes its torque) and return what the robot
  reported about the session as plain data (may be empty).

A robot that stops on its own (its watchdog, a limit) raises :class:`RobotFaultError` from ``read``.
Any class with these four methods is an interface; docs/realtime.md shows a ROS 2 node and
a libfranka / ur_rtde style callback wrapped this way. :class:`UdpRobot` speaks the protocol of
:mod:`pinadapt.realtime.protocol` to the loopback robot server.
"""

from __future__ import annotations

import ipaddress
import math
import select
import socket
import time
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import ConfigError, PinadaptError
from pinadapt.realtime import protocol as wire

FloatArray = NDArray[np.float64]
Measurement = tuple[float, FloatArray, FloatArray]


class RobotFaultError(PinadaptError, RuntimeError):
    """The robot stopped the session (its watchdog tripped, it refused the connection, it went silent)."""


@runtime_checkable
class RobotInterface(Protocol):
    """The four calls of a torque-controlled robot (module docstring)."""

    def connect(self) -> None: ...

    def read(self, timeout_s: float) -> Measurement | None: ...

    def send(self, tau: FloatArray) -> None: ...

    def close(self) -> dict[str, Any]: ...


def loopback_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port), refusing anything but a loopback address (127.0.0.0/8, ::1, localhost).

    Raises:
        ConfigError: not HOST:PORT, a port outside 1-65535, or a host that is not loopback.
    """
    host, sep, port_text = str(text).rpartition(":")
    host = host.strip("[]")
    digits = port_text.isascii() and port_text.isdigit()  # str.isdigit alone accepts "²"
    if not sep or not host or not digits or not 1 <= int(port_text) <= 65535:
        raise ConfigError(f"robot server address {text!r}: expected HOST:PORT with a port 1-65535, e.g. 127.0.0.1:7000")
    if host.lower() == "localhost":
        host = "127.0.0.1"
    try:
        loop = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loop = False
    if not loop:
        raise ConfigError(
            f"robot server address {text!r}: only loopback addresses (127.0.0.1, ::1, localhost) are allowed, "
            f"got host {host!r}"
        )
    return host, int(port_text)


class UdpRobot:
    """The robot server's client (:mod:`pinadapt.realtime.protocol`): a :class:`RobotInterface`.

    Args:
        address: ``"HOST:PORT"`` of the server, loopback only.
        m: number of joints the controller drives (checked against the server's).
        q0: ask the (simulated) robot to start at rest here, shape (m,) [rad]; None: where it is.
        rate_hz: the controller's rate [Hz]; :meth:`connect` refuses a server ticking at another.
        connect_timeout_s: how long :meth:`connect` waits for the server's WELCOME [s].

    Attributes (after :meth:`connect`): ``welcome`` (the server's rate, watchdog and limits),
    ``last`` (the newest :class:`~pinadapt.realtime.protocol.State`), ``skipped`` (states that
    arrived but were superseded before a ``read``), ``received`` (states read), ``stale`` (states
    older than the newest one read, dropped), ``ignored`` (datagrams not of this protocol).

    A WELCOME with another joint count, a rate that is not the controller's (or not a positive
    finite number), a non-positive watchdog or a non-positive limit is refused; so is a STATE
    whose robot time goes backwards or is not finite (:class:`RobotFaultError`).
    """

    def __init__(
        self,
        address: str,
        m: int,
        *,
        q0: ArrayLike | None = None,
        rate_hz: float | None = None,
        connect_timeout_s: float = 5.0,
    ) -> None:
        self.host, self.port = loopback_address(address)
        self.rate_hz = rate_hz
        self.m = int(m)
        self.q0 = None if q0 is None else as_array(q0, (self.m,), "q0")
        self.connect_timeout_s = float(connect_timeout_s)
        self.welcome: wire.Welcome | None = None
        self.last: wire.State | None = None
        self.skipped = 0
        self.received = 0
        self.stale = 0
        self.ignored = 0
        self._sock: socket.socket | None = None
        self._seq = 0
        self._buf = bytearray(wire.MAX_PACKET)
        self._state_size = wire.state_size(self.m)
        self._report: dict[str, Any] = {}

    def describe(self) -> dict[str, Any]:
        w = self.welcome
        return {
            "interface": f"UdpRobot (pinadapt robot-server protocol v{wire.VERSION})",
            "address": f"{self.host}:{self.port}",
            "server_rate_hz": None if w is None else w.rate_hz,
            "server_watchdog_s": None if w is None else w.watchdog_s,
            "server_effort_limit_Nm": None if w is None else w.effort.tolist(),
            "server_rate_limit_Nm_s": None if w is None else w.rate_limit.tolist(),
        }

    def connect(self) -> None:
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.connect((self.host, self.port))
        sock.setblocking(False)  # reads wait in select(), so a drain never waits
        self._sock = sock
        deadline = time.monotonic() + self.connect_timeout_s
        while True:  # resend HELLO every 0.2 s until WELCOME (the server may still be starting)
            self._send(wire.hello(self._next(), self.m, self.q0))
            kind, data = self._receive(min(0.2, max(0.0, deadline - time.monotonic())))
            if kind == wire.WELCOME:
                why = self._check_welcome(data)
                if why is not None:
                    self.welcome = None
                    self.close()
                    raise RobotFaultError(f"robot server {self.host}:{self.port}: {why}")
                return
            if kind == wire.ERROR:
                self.close()
                raise RobotFaultError(
                    f"robot server {self.host}:{self.port} refused the session: {wire.parse_text(data)}"
                )
            if time.monotonic() >= deadline:
                self.close()
                raise RobotFaultError(
                    f"no answer from a robot server at {self.host}:{self.port} within {self.connect_timeout_s:g} s "
                    "(is `pinadapt robot-server` running on that port?)"
                )

    def _check_welcome(self, data: bytes) -> str | None:
        """Why a WELCOME is refused (None: accepted; then ``self.welcome`` holds it)."""
        try:
            w = wire.parse_welcome(data)
        except wire.ProtocolError as exc:
            return f"malformed WELCOME ({exc})"
        self.welcome = w
        if w.m != self.m:
            return f"the robot has {w.m} joints, the controller drives {self.m}"
        if not (math.isfinite(w.rate_hz) and w.rate_hz > 0.0):
            return f"WELCOME with a tick rate of {w.rate_hz!r} Hz (expected a positive, finite rate)"
        if self.rate_hz is not None and abs(w.rate_hz - self.rate_hz) > 1e-9 * self.rate_hz:
            return f"ticks at {w.rate_hz:g} Hz, the controller runs at {self.rate_hz:g} Hz (--rate)"
        if not (math.isfinite(w.watchdog_s) and w.watchdog_s > 0.0):
            return f"WELCOME with a watchdog of {w.watchdog_s!r} s (expected a positive, finite time)"
        if not (np.all(w.effort > 0.0) and np.all(w.rate_limit > 0.0)):  # NaN fails too; inf: unlimited
            return f"WELCOME with effort limits {w.effort.tolist()} and rate limits {w.rate_limit.tolist()}"
        return None

    def read(self, timeout_s: float) -> Measurement | None:
        """The newest STATE after the last one read, or None after ``timeout_s`` [s] without one.

        Raises:
            RobotFaultError: the server's watchdog or a reflex stopped the arm, the server sent an
                ERROR, or the robot's time went backwards or is not finite.
        """
        newest: wire.State | None = None
        wait = max(0.0, float(timeout_s))
        while True:
            kind, data = self._receive(wait if newest is None else 0.0)
            if kind is None:
                break
            if kind == wire.STATE and len(data) == self._state_size:
                st = wire.parse_state(data, self.m)
                ref = newest or self.last
                if ref is not None and st.seq <= ref.seq:  # older than a state already held: dropped
                    self.stale += 1
                    continue
                if not math.isfinite(st.t) or (ref is not None and st.t < ref.t):
                    raise RobotFaultError(
                        f"robot server's time went from {None if ref is None else ref.t!r} s to {st.t!r} s "
                        f"(STATE {st.seq}): refused"
                    )
                if newest is not None:
                    self.skipped += 1
                newest = st
                if st.flags & (wire.FLAG_WATCHDOG | wire.FLAG_REFLEX):
                    break
            elif kind == wire.ERROR:
                raise RobotFaultError(f"robot server: {wire.parse_text(data)}")
        if newest is None:
            return None
        self.last, self.received = newest, self.received + 1
        if newest.flags & wire.FLAG_WATCHDOG:
            raise RobotFaultError(f"robot server's watchdog tripped at t={newest.t:.4f} s: torque zeroed, session over")
        if newest.flags & wire.FLAG_REFLEX:
            raise RobotFaultError(f"robot server's reflex stopped the arm at t={newest.t:.4f} s: torque zeroed")
        return newest.t, newest.q, newest.qdot

    def send(self, tau: FloatArray) -> None:
        """Send τ [N·m] answering the newest state read."""
        seq = self.last.seq if self.last is not None else 0
        self._send(wire.torque(self._next(), seq, tau))

    def close(self) -> dict[str, Any]:
        """BYE; the server's REPORT (its counters for the session) if it answers within 0.5 s."""
        sock = self._sock
        if sock is None:
            return self._report
        try:
            self._send(wire.header(wire.BYE, self._next()))
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline:
                kind, data = self._receive(max(0.0, deadline - time.monotonic()))
                if kind == wire.REPORT:
                    import json

                    self._report = json.loads(wire.parse_text(data))
                    break
                if kind is None:
                    break
        except (OSError, RobotFaultError):
            pass
        finally:
            sock.close()
            self._sock = None
        return self._report

    # ------------------------------------------------------------------ plumbing
    def _next(self) -> int:
        self._seq += 1
        return self._seq

    def _send(self, packet: bytes) -> None:
        if self._sock is None:
            raise RobotFaultError("not connected: call connect() first")
        try:
            self._sock.send(packet)
        except ConnectionRefusedError:  # ICMP port unreachable from an earlier datagram: the server is gone
            raise RobotFaultError(f"robot server {self.host}:{self.port} is not there (connection refused)") from None

    def _receive(self, timeout_s: float) -> tuple[int | None, bytes]:
        """One datagram of this protocol within ``timeout_s`` (0: only if one is waiting); (None, b"") if none.

        Datagrams that are not of this protocol are counted (``ignored``) and skipped in a loop
        (never a recursion per datagram); the wait is bounded by ``timeout_s`` overall.
        """
        sock = self._sock
        if sock is None:
            return None, b""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            try:
                n = sock.recv_into(self._buf)  # the socket is non-blocking
            except (BlockingIOError, InterruptedError):
                left = deadline - time.monotonic()
                if left <= 0.0 or not select.select([sock], [], [], left)[0]:
                    return None, b""
                continue
            except ConnectionRefusedError:
                raise RobotFaultError(
                    f"robot server {self.host}:{self.port} is not there (connection refused)"
                ) from None
            data = bytes(self._buf[:n])
            try:
                kind, _ = wire.parse_header(data)
            except wire.ProtocolError:
                self.ignored += 1  # not ours: ignore it
                continue
            return kind, data
