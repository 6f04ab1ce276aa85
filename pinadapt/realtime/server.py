"""The loopback robot server: a plant stepped in real time at 1 kHz behind a small UDP protocol.

``pinadapt robot-server`` runs :class:`RobotServer`, the way a torque-controlled arm's
real-time interface behaves (Franka's FCI, UR's RTDE), on 127.0.0.1 only:

* **Ticks.** Every T = 1/rate seconds of wall time (``time.perf_counter``) the server applies
  the current torque command over [t_k, t_k + T) (zero-order hold), integrates the plant over
  the period (Pinocchio: classical RK4 with 4 substeps, :class:`~pinadapt.sim.zoh.HoldIntegrator`,
  as ``simulate(mode="sampled")``; MuJoCo: its own steps, if pinadapt has the MuJoCo plant), and
  sends STATE k+1. A torque packet that answers STATE k and arrives before the tick t_{k+1} is
  applied over [t_k, t_k + T): the server models no transport delay beyond the loop's own. If
  none arrived in time, the last torque is held and the tick counts as ``late``. If the server
  itself falls more than a period behind (a loaded machine), it does not catch up in a burst:
  it re-anchors its clock and counts an ``overrun``.
* **Limits.** Each torque is clipped at the effort limits and its change per tick at the rate
  limit (:class:`TorqueLimits`: URDF effort limits and 10 × effort per second; a tick where
  either acted counts as ``clipped``).
* **Refusal.** A torque packet with a NaN or inf entry is refused (never applied; the
  previous torque stays) and counted (``refused``). A torque packet answering an older STATE
  than the answer held (a stale or replayed packet), or a STATE not sent yet, is dropped and
  counted (``stale_dropped``). A datagram of a server-side type (WELCOME, STATE, REPORT,
  ERROR), a short or wrong-length packet and a HELLO with unknown flag bits are ``malformed``.
* **Watchdog.** When no valid torque packet has arrived for ``watchdog_s`` (default 5 ms),
  *or* the newest STATE answered is more than ``watchdog_s`` of ticks old (a client that
  replays one torque, or answers late tick after tick, is as silent as one that stopped),
  the server zeroes the torque, reports it (one line on stderr, the REPORT/summary fields
  ``watchdog_*``, the STATE flag) and ends the session: zero torque is applied at the first
  tick after the timeout, i.e. within watchdog_s + T of the last command (of the last
  packet's *handling*: the server drains its socket before every tick, so its own stalls do
  not trip the watchdog). Before the first command of a session the limit is a start-up grace
  of 1 s (``start_grace_s``).
* **Reflexes.** After each period, a state outside the joint position limits or over the
  joint velocity limits (:class:`~pinadapt.realtime.reflexes.JointReflexes`, from the URDF)
  stops the arm: that period is not taken (the arm stays at the last state inside its
  limits, at rest, as if braked), the torque is zeroed, the reason is sent (ERROR, then a
  STATE with the reflex flag) and the session ends. A HELLO whose q0 is outside the limits is refused.
* **Budgets.** Each pass of the serving loop handles at most ``drain_budget`` datagrams
  (default 64) before it looks at the clock, so a flood of junk delays a tick by at most that
  many datagrams' handling (the rest are read in the next pass, or the kernel drops them).
  A session keeps at most :data:`LATENESS_WINDOW` lateness samples, allocated at its first
  tick and released when it ends; the server keeps the counters of its last
  :data:`SESSIONS_KEPT` sessions (``sessions_total`` counts all).
* **Scheduling.** The server asks for SCHED_FIFO (:mod:`pinadapt.realtime.sched`) and reports
  whether it got it; between ticks it blocks in ``select``.
* **Sessions.** A HELLO (optionally with q0) starts one: plant at rest at q0 (else the
  robot's default start), t = 0; only that client's packets are served until a BYE or the
  watchdog ends it. ``--once`` exits after the first session; ``--timeout`` bounds the
  server's life; it also exits on SIGTERM / SIGINT.

The protocol: :mod:`pinadapt.realtime.protocol` and docs/realtime.md.
"""

from __future__ import annotations

import contextlib
import errno
import math
import select
import signal
import socket
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from pinadapt._atomic import json_text
from pinadapt._validate import positive
from pinadapt.errors import ConfigError
from pinadapt.realtime import protocol as wire
from pinadapt.realtime.interface import loopback_address
from pinadapt.realtime.reflexes import JointReflexes

FloatArray = NDArray[np.float64]
Stepper = Callable[[FloatArray, FloatArray, FloatArray, float], tuple[FloatArray, FloatArray]]

#: Ticks whose lateness a session keeps for its percentiles (the maximum is over all).
LATENESS_WINDOW = 1 << 17
#: Sessions whose counters the server keeps for its summary (the newest; ``sessions_total`` counts all).
SESSIONS_KEPT = 64
#: Datagrams handled per pass of the serving loop at most, before the clock is looked at.
DRAIN_BUDGET = 64

#: Defaults of ``pinadapt robot-server`` (printed at start).
SERVER_DEFAULTS: dict[str, Any] = {
    "rate_hz": 1000.0,
    "watchdog_s": 0.005,
    "rate_limit_factor_per_s": 10.0,
    "substeps": 4,
}


class TorqueLimits:
    """The actuator limits the server applies: |τ_i| <= effort_i and |τ_i - τ_i,prev| <= rate_i T.

    This is the one place the server limits torque; an actuator model with the same
    ``apply``/``describe`` methods replaces it.

    Args:
        effort: per-joint effort limits [N·m], shape (m,); inf for none.
        rate: per-joint rate limits [N·m/s], shape (m,); inf for none.
        sample_time: T [s].
    """

    def __init__(self, effort: FloatArray, rate: FloatArray, sample_time: float) -> None:
        self.effort = np.asarray(effort, dtype=np.float64).copy()
        self.rate = np.asarray(rate, dtype=np.float64).copy()
        self.step = self.rate * float(sample_time)

    @classmethod
    def from_effort(cls, effort: FloatArray, sample_time: float, factor: float, names: Any = None) -> TorqueLimits:
        """Effort limits from the URDF and a rate limit of ``factor`` × effort per second.

        Raises:
            ConfigError: a joint without a finite, positive effort limit (a URDF ``effort="0"`` or
                none is never "unlimited" here; the joints are named).
        """
        e = np.asarray(effort, dtype=np.float64).ravel()
        bad = ~(np.isfinite(e) & (e > 0.0))
        if np.any(bad):
            labels = list(names) if names is not None else [f"joint {i + 1}" for i in range(e.size)]
            missing = [f"{labels[i]} (effort {e[i]:g})" for i in range(e.size) if bad[i]]
            raise ConfigError(
                f"robot-server: joint(s) {', '.join(missing)} have no positive, finite effort limit in the URDF; "
                "the server limits every joint's torque: give the joints an effort limit (or --no-limits for the "
                "unlimited arm)"
            )
        return cls(e, factor * e, sample_time)

    def apply(self, tau: FloatArray, previous: FloatArray) -> tuple[FloatArray, bool]:
        """(the limited torque [N·m], whether a limit acted)."""
        limited = np.clip(tau, previous - self.step, previous + self.step)
        limited = np.clip(limited, -self.effort, self.effort)
        return limited, bool(np.any(limited != tau))

    def describe(self) -> dict[str, Any]:
        return {
            "model": "clip at the effort limit, then at the rate limit per tick",
            "effort_Nm": self.effort.tolist(),
            "rate_Nm_s": self.rate.tolist(),
        }


@dataclass
class Session:
    """The counters of one session (reported by REPORT and in the server's summary)."""

    client: str
    started_wall: float
    ticks: int = 0
    torque_packets: int = 0
    late: int = 0
    refused_nonfinite: int = 0
    stale_dropped: int = 0
    malformed: int = 0
    #: passes of the serving loop that stopped at the drain budget with datagrams still waiting
    deferred_drains: int = 0
    clipped: int = 0
    overruns: int = 0
    watchdog_tripped: bool = False
    watchdog: dict[str, Any] | None = None
    reflex: dict[str, Any] | None = None
    ended: str | None = None
    sim_time_s: float | None = None
    lateness_max_us: float = 0.0
    #: the last :data:`LATENESS_WINDOW` ticks' lateness [µs] (a ring allocated at the first tick,
    #: released by :meth:`close`: a long session, or many short ones, use bounded memory)
    lateness_us: FloatArray | None = None
    _lateness_summary: dict[str, Any] | None = None

    def record_lateness(self, us: float) -> None:
        if self.lateness_us is None:
            self.lateness_us = np.zeros(LATENESS_WINDOW)
        self.lateness_us[self.ticks % LATENESS_WINDOW] = us
        self.lateness_max_us = max(self.lateness_max_us, us)

    def _lateness(self) -> dict[str, Any] | None:
        if self.lateness_us is None or self.ticks == 0:
            return self._lateness_summary
        lat = self.lateness_us[: min(self.ticks, LATENESS_WINDOW)]
        return {
            "median": float(np.median(lat)),
            "p99": float(np.percentile(lat, 99)),
            "max": self.lateness_max_us,
            "over_last_ticks": int(lat.size),
        }

    def close(self) -> None:
        """Keep the lateness percentiles, release the ring."""
        self._lateness_summary = self._lateness()
        self.lateness_us = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "client": self.client,
            "ticks": self.ticks,
            "sim_time_s": self.sim_time_s,
            "torque_packets": self.torque_packets,
            "late_ticks": self.late,
            "refused_nonfinite": self.refused_nonfinite,
            "stale_dropped": self.stale_dropped,
            "malformed": self.malformed,
            "deferred_drains": self.deferred_drains,
            "clipped_ticks": self.clipped,
            "server_overruns": self.overruns,
            "server_tick_lateness_us": self._lateness(),
            "watchdog_tripped": self.watchdog_tripped,
            "watchdog": self.watchdog,
            "reflex": self.reflex,
            "ended": self.ended,
        }


def plant_stepper(robot: Any, plant: str, sample_time: float, substeps: int) -> tuple[Stepper, str]:
    """The function that advances (q, q̇) by one period with τ held, and a description of it.

    ``plant``: ``"pinocchio"`` (RK4 on the robot's ABA) or ``"mujoco"``
    (:class:`~pinadapt.plant.mujoco_plant.MujocoPlant` from the same URDF, its own steps).

    Raises:
        ConfigError: an unknown plant. RobotModelError: mujoco is not installed.
    """
    if plant == "pinocchio":
        from pinadapt.sim.zoh import HoldIntegrator, acceleration_function

        hold = HoldIntegrator(acceleration_function(robot), robot.m, sample_time / substeps, substeps)
        return hold, f"pinocchio ABA, RK4 with {substeps} substeps of {sample_time / substeps * 1e3:g} ms"
    if plant == "mujoco":
        from pinadapt.plant.mujoco_plant import MujocoPlant  # one-line error if mujoco is not installed

        mj = robot if isinstance(robot, MujocoPlant) else MujocoPlant.from_robot(robot)
        mj.set_hold(sample_time, substeps)
        return mj.hold, f"MuJoCo {mj.engine().get('version')}, {substeps} steps of {sample_time / substeps * 1e3:g} ms"
    raise ConfigError(f"--plant {plant!r}: expected 'pinocchio' or 'mujoco'")


class RobotServer:
    """The loopback robot server (module docstring).

    Args:
        stepper: advances (q, q̇) over one period with τ held: ``stepper(q, q̇, τ, t) -> (q, q̇)``.
        m: joints. q_default: start when a HELLO carries no q0, shape (m,) [rad].
        limits: :class:`TorqueLimits`. port: UDP port on 127.0.0.1 (0: any free port).
        rate_hz: tick rate [Hz]. watchdog_s: silence after which the torque is zeroed [s].
        log: where the server's lines go (default stderr).
        description: plain data for the summary (robot, plant).
        priority: SCHED_FIFO priority to ask for (:mod:`pinadapt.realtime.sched`; None its default, 0 off).
        start_grace_s: how long the first torque command may take after the HELLO [s] (the
            watchdog's limit before it; after it, ``watchdog_s``).
        reflexes: the joint position and velocity limits that stop the arm
            (:class:`~pinadapt.realtime.reflexes.JointReflexes`); None: no reflex.
        clock: the wall clock [s] (default ``time.perf_counter``; a test passes a fake one and
            calls :meth:`service` itself).
        drain_budget: datagrams handled per pass before the clock is looked at (>= 1).

    Raises:
        ConfigError: a host that is not loopback, a port in use (named), a bad rate or watchdog.
    """

    def __init__(
        self,
        stepper: Stepper,
        m: int,
        q_default: FloatArray,
        limits: TorqueLimits,
        *,
        port: int,
        host: str = "127.0.0.1",
        rate_hz: float = SERVER_DEFAULTS["rate_hz"],
        watchdog_s: float = SERVER_DEFAULTS["watchdog_s"],
        log: TextIO | None = None,
        description: dict[str, Any] | None = None,
        priority: int | None = None,
        start_grace_s: float = 1.0,
        reflexes: JointReflexes | None = None,
        clock: Callable[[], float] = time.perf_counter,
        drain_budget: int = DRAIN_BUDGET,
    ) -> None:
        self.host, _ = loopback_address(f"{host}:{port if port else 1}")
        self.port = int(port)
        self.stepper, self.m = stepper, int(m)
        self.q_default = np.asarray(q_default, dtype=np.float64).copy()
        self.limits = limits
        self.rate_hz = positive(rate_hz, "rate_hz")
        self.T = 1.0 / self.rate_hz
        self.watchdog_s = positive(watchdog_s, "watchdog_s")
        self.log = log or sys.stderr
        self.description = description or {}
        self.reflexes = reflexes
        self.clock = clock
        if int(drain_budget) != drain_budget or drain_budget < 1:
            raise ConfigError(f"drain_budget {drain_budget!r}: expected an integer >= 1")
        self.drain_budget = int(drain_budget)
        self.sessions: deque[Session] = deque(maxlen=SESSIONS_KEPT)
        self.sessions_total = 0
        self._stop = False
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self.sock.bind((self.host, self.port))
        except OSError as exc:
            self.sock.close()
            in_use = exc.errno == errno.EADDRINUSE
            why = "already in use (another robot-server? pick another --port, or 0 for any free one)"
            raise ConfigError(
                f"robot-server: cannot bind UDP port {self.port} on {self.host}: "
                + (why if in_use else (exc.strerror or str(exc)))
            ) from None
        self.port = self.sock.getsockname()[1]
        self.sock.setblocking(False)
        self.priority = priority
        self.start_grace_s = float(start_grace_s)
        self.scheduler = "not serving yet"
        self._buf = bytearray(wire.MAX_PACKET)
        self._once = False
        self.session: Session | None = None
        self.addr: Any = None
        self.q = self.v = self.tau_cmd = self.tau = np.zeros(self.m)
        self.k, self.t, self.answered, self.commanded = 0, 0.0, -1, False
        self.last_cmd_wall, self.last_cmd_tick = 0.0, 0
        self.next_tick = math.inf

    def say(self, line: str) -> None:
        print(f"pinadapt robot-server: {line}", file=self.log, flush=True)

    def stop(self, *_: Any) -> None:
        self._stop = True

    # ------------------------------------------------------------------ serving
    def serve(self, *, once: bool = False, timeout_s: float | None = None) -> dict[str, Any]:
        """Serve until stopped (SIGTERM/SIGINT), ``timeout_s`` of wall time, or (``once``) one session ends."""
        for sig in (signal.SIGTERM, signal.SIGINT):
            with contextlib.suppress(ValueError):  # not the main thread
                signal.signal(sig, self.stop)
        from pinadapt.realtime.sched import realtime_priority

        self.scheduler, restore = realtime_priority(self.priority)
        began = self.clock()
        end_at = math.inf if timeout_s is None else began + float(timeout_s)
        self._once = once
        reflex = "no reflexes" if self.reflexes is None else f"reflexes {self.reflexes.describe()}"
        self.say(
            f"serving on {self.host}:{self.port} at {self.rate_hz:g} Hz, watchdog {self.watchdog_s * 1e3:g} ms; "
            f"plant {self.description.get('plant', '?')}; limits: effort {self.limits.effort.tolist()} N*m, "
            f"rate {self.limits.rate.tolist()} N*m/s; {reflex}; {self.scheduler}"
        )
        try:
            while not self._stop:
                now = self.clock()
                if now >= end_at:
                    self.say(f"timeout: {timeout_s:g} s of serving reached; exiting")
                    break
                wait = self.service(now)
                if self._stop or wait <= 0.0:
                    continue
                select.select([self.sock], [], [], min(wait, end_at - now))
        finally:
            restore()
        if self.session is not None:
            self._end("server stopped")
        self.sock.close()
        return self.summary(self.clock() - began)

    def summary(self, served_s: float | None = None) -> dict[str, Any]:
        """The server's summary: its settings and the counters of its last :data:`SESSIONS_KEPT` sessions."""
        return {
            "server": {**self.description, "address": f"{self.host}:{self.port}", "rate_hz": self.rate_hz},
            "scheduler": self.scheduler,
            "watchdog_s": self.watchdog_s,
            "limits": self.limits.describe(),
            "reflexes": None if self.reflexes is None else self.reflexes.describe(),
            "sessions": [s.to_dict() for s in self.sessions],
            "sessions_total": self.sessions_total,
            "served_s": served_s,
        }

    def service(self, now: float) -> float:
        """One pass of the serving loop at wall time ``now`` [s]: handle the datagrams waiting (at
        most ``drain_budget``: a flood cannot hold the tick back by more than that), then the tick
        if it is due.

        Returns:
            how long until the next thing is due [s]; 0: call again at once (the tick was taken,
            or datagrams are still waiting).
        """
        flooded = not self._drain(self.drain_budget)  # what arrived, before the tick looks at the watchdog
        if self._stop:
            return 0.0
        if self.session is None:
            return 0.0 if flooded else 0.5
        if flooded:
            self.session.deferred_drains += 1
        now = max(now, self.clock())
        if now >= self.next_tick:
            self._tick(now)
            return 0.0
        return 0.0 if flooded else self.next_tick - now

    def _drain(self, budget: int) -> bool:
        """Handle at most ``budget`` datagrams waiting in the socket (non-blocking); True if it is empty."""
        buf = self._buf
        while budget > 0:
            try:
                n, src = self.sock.recvfrom_into(buf)
            except (BlockingIOError, InterruptedError):
                return True
            except ConnectionResetError:
                continue
            budget -= 1
            ours = self.session is not None and src == self.addr
            if self.session is not None and not ours and (n < wire.HEADER.size or buf[3] != wire.HELLO):
                continue  # another socket's datagram during a session: only a HELLO gets an answer (busy)
            data = bytes(buf[:n])
            try:
                kind, seq = wire.parse_header(data)
                if kind not in wire.CLIENT_TYPES:
                    raise wire.ProtocolError(f"a {wire.NAMES[kind]} packet sent to the server")
            except wire.ProtocolError:
                if ours and self.session is not None:
                    self.session.malformed += 1
                continue
            if kind == wire.HELLO:
                self._hello(data, seq, src)
            elif not ours:
                continue
            elif kind == wire.TORQUE:
                self._torque(data)
            elif kind == wire.BYE:
                report = self._session_report()
                self._end("BYE from the client")
                self._send(wire.report(seq, report), src)
                if self._stop:
                    return True
        return False

    def _hello(self, data: bytes, seq: int, src: Any) -> None:
        if self.session is not None and src != self.addr:
            self._send(wire.text(wire.ERROR, 0, f"busy: serving {self.session.client}"), src)
            return
        try:
            m, q0 = wire.parse_hello(data)
        except wire.ProtocolError as exc:
            if self.session is not None:  # the session's own client: counted, the session goes on
                self.session.malformed += 1
            self._send(wire.text(wire.ERROR, 0, str(exc)), src)
            return
        if m != self.m:
            self._send(wire.text(wire.ERROR, 0, f"this robot has {self.m} joints, the client {m}"), src)
            return
        if q0 is not None and not np.all(np.isfinite(q0)):
            self._send(wire.text(wire.ERROR, 0, f"q0 not finite: {q0.tolist()}"), src)
            return
        start = (self.q_default if q0 is None else q0).copy()
        why = None if self.reflexes is None else self.reflexes.check(start, np.zeros(self.m))
        if why is not None:
            self._send(wire.text(wire.ERROR, 0, f"q0 refused: {why}"), src)
            return
        if self.session is not None:
            self._end("restarted by a new HELLO", last=False)
        self.addr = src
        self.session = Session(client=f"{src[0]}:{src[1]}", started_wall=time.time())
        self.sessions.append(self.session)
        self.sessions_total += 1
        self.q = start
        self.v, self.tau_cmd, self.tau = np.zeros(self.m), np.zeros(self.m), np.zeros(self.m)
        self.k, self.t, self.answered, self.commanded = 0, 0.0, -1, False
        self._send(wire.welcome(seq, self.rate_hz, self.watchdog_s, self.limits.effort, self.limits.rate), src)
        self.say(f"session from {self.session.client}: start at rest at q0 = {self.q.tolist()} rad")
        self.last_cmd_wall, self.last_cmd_tick = self.clock(), 0
        self._send_state(0)
        self.next_tick = self.clock() + self.T

    def _torque(self, data: bytes) -> None:
        s = self.session
        assert s is not None
        try:
            state_seq, cmd = wire.parse_torque(data, self.m)
        except wire.ProtocolError:
            s.malformed += 1
            return
        if not np.all(np.isfinite(cmd)):  # refused: never applied, and no sign of life for the watchdog
            s.refused_nonfinite += 1
            return
        if state_seq < self.answered or state_seq > self.k:  # stale, replayed, or a STATE never sent
            s.stale_dropped += 1
            return
        s.torque_packets += 1
        self.tau_cmd, self.answered, self.commanded = cmd, state_seq, True
        self.last_cmd_wall, self.last_cmd_tick = self.clock(), self.k

    def _tick(self, now: float) -> None:
        """The tick t_{k+1}: watchdog, limits, one period of the plant, reflexes, STATE k+1."""
        s = self.session
        assert s is not None
        lateness = now - self.next_tick
        s.record_lateness(lateness * 1e6)
        if lateness > self.T:  # the server itself fell behind: re-anchor, never a burst of catch-up ticks
            s.overruns += 1
            self.next_tick = now
        silent = now - self.last_cmd_wall
        limit = self.watchdog_s if self.commanded else max(self.start_grace_s, self.watchdog_s)
        behind = self.k - self.answered  # ticks since the newest STATE answered was sent
        stale = self.commanded and behind * self.T > self.watchdog_s * (1.0 + 1e-9)
        if silent > limit or stale:
            self._trip_watchdog(s, silent, limit, behind)
            return
        if self.answered != self.k:
            s.late += 1
        self.tau, clipped = self.limits.apply(self.tau_cmd, self.tau)
        s.clipped += clipped
        q, v = self.stepper(self.q, self.v, self.tau, self.t)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            self.k += 1
            self.t, s.ticks = self.k * self.T, self.k
            self.say(f"plant state not finite at t={self.t:.4f} s; torque zeroed; session over")
            self._send(wire.text(wire.ERROR, self.k, f"plant state not finite at t={self.t:.4f} s"), self.addr)
            self._end("plant state not finite")
            return
        why = None if self.reflexes is None else self.reflexes.check(q, v)
        if why is not None:  # the arm stops at the last state inside its limits, at rest (braked)
            self._reflex(s, why, q, v)
            return
        self.q, self.v = q, v
        self.k += 1
        self.t = self.k * self.T
        s.ticks = self.k
        self._send_state(self.k)
        self.next_tick += self.T

    def _trip_watchdog(self, s: Session, silent: float, limit: float, behind: int) -> None:
        self.tau_cmd = np.zeros(self.m)
        self.tau = np.zeros(self.m)
        s.watchdog_tripped = True
        replayed = silent <= limit
        s.watchdog = {
            "last_command_t_s": self.last_cmd_tick * self.T if self.commanded else None,
            "tripped_t_s": self.t,
            "silent_ticks": self.k - self.last_cmd_tick if not replayed else behind,
            "zeroed_after_ms": silent * 1e3 if not replayed else behind * self.T * 1e3,
            "limit_ms": limit * 1e3,
            "before_first_command": not self.commanded,
            "cause": "answers stuck on an old STATE (late or replayed)" if replayed else "no valid torque packet",
            "torque_after_Nm": self.tau.tolist(),
        }
        if replayed:
            self.say(
                f"watchdog: the newest torque answers STATE {self.answered}, {behind} ticks old "
                f"({behind * self.T * 1e3:.2f} ms > {limit * 1e3:g} ms: late or replayed answers are silence); "
                f"torque zeroed at t={self.t:.4f} s; session over"
            )
        else:
            what = f"last at t={self.last_cmd_tick * self.T:.4f} s" if self.commanded else "none since the HELLO"
            self.say(
                f"watchdog: no valid torque command for {silent * 1e3:.2f} ms ({what}); torque zeroed at "
                f"t={self.t:.4f} s; session over"
            )
        self._send_state(self.k, wire.FLAG_WATCHDOG)
        self._end("watchdog")

    def _reflex(self, s: Session, why: str, q_next: FloatArray, v_next: FloatArray) -> None:
        self.tau_cmd, self.tau, self.v = np.zeros(self.m), np.zeros(self.m), np.zeros(self.m)
        s.reflex = {
            "reason": why,
            "t_s": self.t,
            "q_rad": self.q.tolist(),
            "next_q_rad": q_next.tolist(),
            "next_qdot_rad_s": v_next.tolist(),
            "torque_after_Nm": self.tau.tolist(),
        }
        self.say(f"{why} at t={self.t:.4f} s: arm stopped at its last state inside the limits, torque zeroed")
        self._send(wire.text(wire.ERROR, self.k, f"{why} at t={self.t:.4f} s: arm stopped, torque zeroed"), self.addr)
        self._send_state(self.k, wire.FLAG_REFLEX)
        self._end("reflex: " + why)

    def _session_report(self) -> dict[str, Any]:
        assert self.session is not None
        d = self.session.to_dict()
        d["sim_time_s"] = self.t
        return d

    def _end(self, why: str, *, last: bool = True) -> None:
        """End the session (``last``: with ``--once`` this was the session to serve)."""
        session = self.session
        if session is None:
            return
        session.ended = why
        session.sim_time_s = self.t
        session.close()
        self.session, self.addr, self.next_tick = None, None, math.inf
        self.say(
            f"session {session.client} ended ({why}): {session.ticks} ticks, {session.late} late, "
            f"{session.refused_nonfinite} non-finite torque packets refused, {session.stale_dropped} stale dropped, "
            f"{session.clipped} clipped, {session.overruns} server overruns"
        )
        if self._once and last:
            self._stop = True

    def _send(self, packet: bytes, addr: Any) -> None:
        with contextlib.suppress(OSError):  # the client is gone (ICMP unreachable): the watchdog takes over
            self.sock.sendto(packet, addr)

    def _send_state(self, k: int, flags: int = 0) -> None:
        s = self.session
        assert s is not None
        counters = (max(self.answered, 0), s.late, s.refused_nonfinite, s.clipped, flags | wire.FLAG_SESSION)
        self._send(wire.state(k, self.t, self.q, self.v, self.tau, counters), self.addr)


def write_summary(summary: dict[str, Any], out: TextIO) -> None:
    """The server's summary as one JSON document."""
    out.write(json_text(summary) + "\n")  # strict JSON: NaN and inf as null
    out.flush()
