"""The robot server, its protocol, the client and the wall-clock loop under hostile input and load.

Most server tests drive :class:`RobotServer` in this process with a fake clock: the test
sends datagrams to it over 127.0.0.1 and calls ``service(now)`` itself, so each tick, the
watchdog and the limits are checked exactly, with no second process to race. The loop tests
use a robot simulated inside the interface (no wall clock) or a fake clock. Every datagram
goes to 127.0.0.1 only.
"""

from __future__ import annotations

import errno
import io
import json
import math
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinadapt.cli.main import main
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout
from pinadapt.design.paper import paper_constants
from pinadapt.design.placement import default_networks
from pinadapt.errors import ConfigError, OutputPathError
from pinadapt.realtime import protocol as wire
from pinadapt.realtime.interface import RobotFaultError, UdpRobot, loopback_address
from pinadapt.realtime.loop import OverrunPolicy, RealtimeSetup, run_loop
from pinadapt.realtime.reflexes import JointReflexes
from pinadapt.realtime.server import SESSIONS_KEPT, RobotServer, TorqueLimits
from pinadapt.sim.zoh import HoldIntegrator, acceleration_function
from pinadapt.trajectories.base import paper_trajectory

T = 1e-3
ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ helpers: an in-process server
class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def unit_mass(q, v, tau, t):
    """Two decoupled unit inertias, one period of T with τ held (exact)."""
    return q + v * T + 0.5 * tau * T * T, v + tau * T


class Rig:
    """A RobotServer on 127.0.0.1 with a fake clock, a client socket, and helpers to tick it."""

    def __init__(self, *, reflexes=None, effort=100.0, rate=1000.0, watchdog_s=0.005, limits=None, **kw):
        self.clock = FakeClock()
        self.limits = limits or TorqueLimits(np.full(2, effort), np.full(2, rate), T)
        self.log = io.StringIO()
        self.server = RobotServer(
            kw.pop("stepper", unit_mass),
            2,
            np.zeros(2),
            self.limits,
            port=0,
            rate_hz=1.0 / T,
            watchdog_s=watchdog_s,
            log=self.log,
            reflexes=reflexes,
            clock=self.clock,
            **kw,
        )
        self.sock = self.socket()
        self.states: list[wire.State] = []
        self.texts: list[str] = []

    def socket(self) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.connect(("127.0.0.1", self.server.port))
        s.setblocking(False)
        return s

    def send(self, packet: bytes, sock: socket.socket | None = None) -> None:
        (sock or self.sock).send(packet)
        select.select([self.server.sock], [], [], 1.0)  # loopback delivers at once; never wait long

    def service(self) -> None:
        self.server.service(self.clock())

    def tick(self) -> None:
        """Advance the fake clock to the next tick and serve it."""
        if math.isfinite(self.server.next_tick):
            self.clock.t = self.server.next_tick
        self.service()

    def receive(self) -> list[wire.State]:
        """Every STATE (and ERROR text) the client has been sent since the last call."""
        got = []
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                break
            kind, _ = wire.parse_header(data)
            if kind == wire.STATE:
                got.append(wire.parse_state(data, 2))
            elif kind == wire.ERROR:
                self.texts.append(wire.parse_text(data))
        self.states += got
        return got

    def hello(self, q0=(0.0, 0.0)) -> wire.State:
        self.send(wire.hello(1, 2, np.array(q0, dtype=float)))
        self.service()
        return self.receive()[-1]

    def close(self) -> None:
        self.sock.close()
        self.server.sock.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def _paper_setup(robot, t_final=0.3, q0=None):
    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    q0 = np.zeros(2) if q0 is None else q0
    return RealtimeSetup(ctl, DigitalController(ctl, T), traj, robot, q0, t_final, (0.1, t_final))


def _limits(lower=-math.pi, upper=math.pi, velocity=15.0):
    """A model's limits (what the loop's reflexes read), without a model."""
    return SimpleNamespace(
        lower_limit=np.full(2, lower),
        upper_limit=np.full(2, upper),
        velocity_limit=np.full(2, velocity),
        continuous=(False, False),
        joint_names=("joint1", "joint2"),
    )


class SimRobot:
    """A RobotInterface with the two-link plant inside (read k gives state k; send steps it by T).

    ``gain``: the torque the plant gets is gain × τ (gain -1: a drive wired backwards).
    ``silent``: read k returns None when silent(k) (k = reads so far).
    """

    def __init__(self, plant, q0, *, gain=1.0, silent=None, fail_at=None):
        self.hold = HoldIntegrator(acceleration_function(plant), plant.m, T / 4, 4)
        self.q, self.v, self.k = np.array(q0, dtype=float), np.zeros(plant.m), 0
        self.gain, self.silent, self.fail_at = gain, silent, fail_at
        self.reads = 0
        self.sent: list[np.ndarray] = []
        self.closed = False

    def connect(self):
        pass

    def read(self, timeout_s):
        self.reads += 1
        if self.fail_at is not None and self.reads >= self.fail_at:
            raise ValueError("a bug in the interface")
        if self.silent is not None and self.silent(self.reads):
            return None
        return self.k * T, self.q.copy(), self.v.copy()

    def send(self, tau):
        self.sent.append(np.array(tau))
        self.q, self.v = self.hold(self.q, self.v, self.gain * np.asarray(tau), self.k * T)
        self.k += 1

    def close(self):
        self.closed = True
        return {}


# ------------------------------------------------------------------ High: a short HELLO, effort = 0
def _server_proc(*args: str, timeout: float = 60.0) -> tuple[subprocess.Popen[str], int]:
    """test_realtime's server starter, with a longer serving timeout and start-up allowance."""
    from test_realtime import _server

    return _server(*args, timeout=timeout, start_within=90.0)


def _recv(sock: socket.socket, kind: int, timeout: float = 5.0) -> bytes:
    sock.settimeout(timeout)
    while True:
        data = sock.recv(65535)
        if wire.parse_header(data)[0] == kind:
            return data


def test_a_short_hello_is_malformed_and_the_server_goes_on():
    """8-11 byte HELLOs, from a stranger and from the session's own client: counted, never fatal."""
    proc, port = _server_proc("--once", "--json", "--watchdog-ms", "5000")
    try:
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.connect(("127.0.0.1", port))
        for n in (8, 9, 10, 11):
            stranger.send(wire.header(wire.HELLO, 1) + b"\x02\x00\x01"[: n - 8])
        assert "shorter than" in wire.parse_text(_recv(stranger, wire.ERROR))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect(("127.0.0.1", port))
        sock.send(wire.hello(1, 2, np.zeros(2)))
        _recv(sock, wire.WELCOME)
        st = wire.parse_state(_recv(sock, wire.STATE), 2)
        sock.send(wire.torque(2, st.seq, np.zeros(2)))
        sock.send(wire.header(wire.HELLO, 3) + b"\x02\x00")  # mid-session, from the session's client
        st = wire.parse_state(_recv(sock, wire.STATE), 2)
        sock.send(wire.torque(4, st.seq, np.zeros(2)))
        sock.send(wire.header(wire.BYE, 5))
        report = json.loads(wire.parse_text(_recv(sock, wire.REPORT)))
        assert report["malformed"] >= 1 and report["ended"] is None  # the session went on to the BYE
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "internal error" not in err
    assert json.loads(out)["sessions"][0]["ended"] == "BYE from the client"


def test_robot_server_refuses_a_joint_with_effort_zero(tmp_path, capsys):
    text = (ROOT / "robots" / "two_link.urdf").read_text().replace('effort="500"', 'effort="0"', 1)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    assert main(["robot-server", "--robot", str(path), "--port", "0", "--timeout", "0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "joint1" in err[0] and "effort" in err[0], err


def test_torque_limits_never_treat_a_missing_effort_as_unlimited():
    with pytest.raises(ConfigError, match="joint2"):
        TorqueLimits.from_effort(np.array([500.0, 0.0]), T, 10.0, ("joint1", "joint2"))
    with pytest.raises(ConfigError):
        TorqueLimits.from_effort(np.array([math.inf, 500.0]), T, 10.0)


# ------------------------------------------------------------------ reflexes in the server
def test_the_server_position_reflex_stops_the_arm_inside_its_limits():
    lim = _limits(-0.1, 0.1, 100.0)
    r = Rig(reflexes=JointReflexes.from_model(lim))
    try:
        st = r.hello()
        for i in range(400):
            if r.server.session is None:
                break
            r.send(wire.torque(i + 2, st.seq, np.array([50.0, -20.0])))
            r.tick()
            got = r.receive()
            st = got[-1] if got else st
        else:
            pytest.fail("the arm was never stopped")
        q = np.array([s.q for s in r.states])
        assert np.all(q >= -0.1) and np.all(q <= 0.1)  # never past the limits
        last = r.states[-1]
        assert last.flags & wire.FLAG_REFLEX and np.all(last.tau == 0.0) and np.all(last.qdot == 0.0)
        assert any("position reflex: joint joint1" in t for t in r.texts)
        s = r.server.summary()["sessions"][0]
        assert s["ended"].startswith("reflex: position reflex") and s["reflex"]["torque_after_Nm"] == [0.0, 0.0]
    finally:
        r.close()


def test_the_server_velocity_reflex_stops_the_arm():
    r = Rig(reflexes=JointReflexes.from_model(_limits(velocity=0.5)))
    try:
        st = r.hello()
        for i in range(400):
            if r.server.session is None:
                break
            r.send(wire.torque(i + 2, st.seq, np.array([0.0, 30.0])))
            r.tick()
            got = r.receive()
            st = got[-1] if got else st
        assert r.server.session is None
        assert np.all(np.abs([s.qdot for s in r.states]) <= 0.5)
        assert r.states[-1].flags & wire.FLAG_REFLEX
        assert "velocity reflex: joint joint2" in r.server.summary()["sessions"][0]["ended"]
    finally:
        r.close()


def test_a_hello_outside_the_position_limits_is_refused():
    r = Rig(reflexes=JointReflexes.from_model(_limits(-0.1, 0.1)))
    try:
        r.send(wire.hello(1, 2, np.array([0.5, 0.0])))
        r.service()
        r.receive()
        assert r.server.session is None and "q0 refused: position reflex" in r.texts[-1]
    finally:
        r.close()


def test_udp_robot_raises_on_a_reflex_stop():
    """The client turns the server's reflex stop into a RobotFaultError with the reason."""
    r = Rig(reflexes=JointReflexes.from_model(_limits(-0.01, 0.01, 100.0)), watchdog_s=10.0)  # load-proof
    robot = UdpRobot(f"127.0.0.1:{r.server.port}", 2, q0=np.zeros(2), connect_timeout_s=5.0)
    done = threading.Event()

    def serve():
        while not done.is_set():
            r.clock.t += 1e-4
            r.server.service(r.clock())
            time.sleep(1e-4)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        robot.connect()
        with pytest.raises(RobotFaultError, match="position reflex"):
            for _ in range(2000):
                if robot.read(0.5) is not None:
                    robot.send(np.array([100.0, 0.0]))
    finally:
        done.set()
        th.join(5)
        robot.close()
        r.close()


# ------------------------------------------------------------------ reflexes and the miss rate in the loop
def test_the_loop_stops_at_the_models_position_limits(two_link):
    """The paper's trajectory swings 30°; with limits of ±0.2 rad the loop stops before passing them."""
    setup = _paper_setup(_limits(-0.2, 0.2), t_final=1.0)
    robot = SimRobot(two_link, setup.q0)
    res = run_loop(robot, setup, 1000.0)
    assert not res.completed and "position reflex" in res.failure
    assert np.all(np.abs(res.q) <= 0.2)
    np.testing.assert_array_equal(robot.sent[-1], np.zeros(2))
    assert robot.closed


def test_the_loop_stops_at_the_models_velocity_limits(two_link):
    setup = _paper_setup(_limits(velocity=1.0), t_final=1.0)
    robot = SimRobot(two_link, setup.q0)
    res = run_loop(robot, setup, 1000.0)
    assert not res.completed and "velocity reflex" in res.failure
    assert np.all(np.abs(res.qdot) <= 1.0)
    np.testing.assert_array_equal(robot.sent[-1], np.zeros(2))


def test_the_tracking_error_reflex_stops_a_diverging_arm(two_link):
    """A drive wired backwards: the error grows; the loop stops when it passes 90° (the default)."""
    setup = _paper_setup(_limits(-1e3, 1e3, 1e6), t_final=2.0)
    robot = SimRobot(two_link, setup.q0, gain=-1.0)
    res = run_loop(robot, setup, 1000.0)
    assert not res.completed and "tracking-error reflex" in res.failure
    assert np.degrees(np.abs(res.e)).max() <= 90.0
    np.testing.assert_array_equal(robot.sent[-1], np.zeros(2))
    assert res.info["deadline"]["policy"]["reflexes"]["max_error_deg"] == 90.0


def test_persistent_scattered_misses_stop_the_loop(two_link):
    """One read in three times out: never K = 10 in a row, but 33 % > 20 % of the window: stop."""
    setup = _paper_setup(_limits(), t_final=1.0)
    robot = SimRobot(two_link, setup.q0, silent=lambda k: k % 3 == 0)
    res = run_loop(robot, setup, 1000.0)
    d = res.info["deadline"]
    assert not res.completed and "persistent misses" in res.failure
    assert d["max_consecutive_missed"] < 10 and d["max_missed_in_window"] > 20
    np.testing.assert_array_equal(robot.sent[-1], np.zeros(2))


def test_an_exception_in_the_loop_still_sends_zero_torque(two_link):
    setup = _paper_setup(_limits(), t_final=1.0)
    robot = SimRobot(two_link, setup.q0, fail_at=30)
    with pytest.raises(ValueError, match="a bug"):
        run_loop(robot, setup, 1000.0)
    assert len(robot.sent) == 30 and np.all(robot.sent[-1] == 0.0) and robot.closed


class _FakeTime:
    """The loop's clock: advanced by the interface only."""

    def __init__(self) -> None:
        self.t = 0.0

    def perf_counter(self) -> float:
        return self.t


def test_the_loop_budget_is_one_period(two_link, monkeypatch):
    """Each cycle takes 1.5 T (a fake clock): over the budget T, so every cycle is missed; K = 3 stops it."""
    import pinadapt.realtime.loop as loop

    clock = _FakeTime()
    monkeypatch.setattr(loop, "time", clock)
    setup = _paper_setup(_limits(), t_final=1.0)

    class Slow(SimRobot):
        def send(self, tau):
            clock.t += 1.5 * T
            super().send(tau)

    robot = Slow(two_link, setup.q0)
    res = run_loop(robot, setup, 1000.0, policy=OverrunPolicy(max_consecutive_misses=3))
    d = res.info["deadline"]
    assert d["budget_us"] == pytest.approx(1000.0) and d["missed_late"] == 3 and not res.completed


# ------------------------------------------------------------------ the watchdog, deterministically
def test_the_watchdog_zeroes_the_torque_after_silence(rig):
    st = rig.hello()
    for i in range(10):
        rig.send(wire.torque(i + 2, st.seq, np.array([5.0, 5.0])))
        rig.tick()
        st = rig.receive()[-1]
    assert rig.server.session is not None and st.tau.tolist() == [5.0, 5.0]
    ticks = 0
    while rig.server.session is not None and ticks < 50:
        rig.tick()
        ticks += 1
    w = rig.server.summary()["sessions"][0]["watchdog"]
    assert ticks == 6 and w["torque_after_Nm"] == [0.0, 0.0]  # 5 ms watchdog at 1 kHz: the 6th silent tick
    last = rig.receive()[-1]
    assert last.flags & wire.FLAG_WATCHDOG and np.all(last.tau == 0.0)


def test_refused_torque_packets_are_no_sign_of_life(rig):
    """Non-finite torques answering every fresh STATE: refused, and the watchdog still trips."""
    st = rig.hello()
    rig.send(wire.torque(2, st.seq, np.ones(2)))
    for i in range(50):
        if rig.server.session is None:
            break
        rig.tick()
        st = rig.receive()[-1]
        rig.send(wire.torque(i + 3, st.seq, np.array([math.nan, 1.0])))
    s = rig.server.summary()["sessions"][0]
    assert s["ended"] == "watchdog" and s["refused_nonfinite"] >= 5 and s["watchdog"]["silent_ticks"] <= 6


def test_a_replayed_torque_is_silence_for_the_watchdog(rig):
    """One TORQUE packet replayed every tick (fresh on the wire, stale in content): the watchdog trips."""
    st = rig.hello()
    packet = wire.torque(2, st.seq, np.ones(2))
    for _ in range(50):
        if rig.server.session is None:
            break
        rig.send(packet)
        rig.tick()
    s = rig.server.summary()["sessions"][0]
    assert s["ended"] == "watchdog" and s["ticks"] <= 7
    assert s["watchdog"]["cause"].startswith("answers stuck")


def test_a_torque_answering_the_previous_state_is_late(rig):
    st0 = rig.hello()
    rig.send(wire.torque(2, st0.seq, np.ones(2)))
    rig.tick()
    prev = st0
    for i in range(4):
        now = rig.receive()[-1]
        rig.send(wire.torque(i + 3, prev.seq, np.ones(2)))  # answers the STATE before the newest
        rig.tick()
        prev = now
    assert rig.server.session is not None and rig.server.session.late == 4


def test_stale_torque_packets_are_dropped(rig):
    st = rig.hello()
    for i in range(5):
        rig.send(wire.torque(i + 2, st.seq, np.full(2, 1.0)))
        rig.tick()
        st = rig.receive()[-1]
    rig.send(wire.torque(10, st.seq, np.full(2, 2.0)))
    rig.send(wire.torque(11, st.seq - 3, np.full(2, -7.0)))  # an older answer, arriving after
    rig.send(wire.torque(12, st.seq + 5, np.full(2, -7.0)))  # an answer to a STATE never sent
    rig.tick()
    assert rig.receive()[-1].tau.tolist() == [2.0, 2.0]
    assert rig.server.session is not None and rig.server.session.stale_dropped == 2


def test_the_rate_limit_step_is_r_times_t(rig):
    """Rate limit 1000 N·m/s at T = 1 ms: a step command rises by exactly 1 N·m per tick."""
    st = rig.hello()
    taus = []
    for i in range(3):
        rig.send(wire.torque(i + 2, st.seq, np.array([100.0, -100.0])))
        rig.tick()
        st = rig.receive()[-1]
        taus.append(st.tau.tolist())
    assert taus == [[1.0, -1.0], [2.0, -2.0], [3.0, -3.0]]
    assert rig.server.session is not None and rig.server.session.clipped == 3


# ------------------------------------------------------------------ budgets and memory
def test_junk_datagrams_cannot_delay_a_tick(rig):
    """1,000 datagrams from another socket queued when the tick is due: the tick is taken after at
    most the drain budget of them, with the rest still waiting."""
    st = rig.hello()
    other = rig.socket()
    for i in range(1000):
        other.send(wire.torque(i, st.seq, np.zeros(2)))
    select.select([rig.server.sock], [], [], 1.0)
    k = rig.server.k
    rig.clock.t = rig.server.next_tick
    assert rig.server.service(rig.clock()) == 0.0  # call again at once: datagrams are waiting
    assert rig.server.k == k + 1  # the tick due was taken
    assert select.select([rig.server.sock], [], [], 0.0)[0]  # ... before the junk was all read
    assert rig.server.session is not None and rig.server.session.deferred_drains == 1
    other.close()


def test_many_hellos_keep_bounded_memory(rig):
    for _ in range(SESSIONS_KEPT + 40):
        rig.hello()
        rig.tick()
    summary = rig.server.summary()
    assert len(summary["sessions"]) == SESSIONS_KEPT and summary["sessions_total"] == SESSIONS_KEPT + 40
    ended = list(rig.server.sessions)[:-1]
    assert all(s.lateness_us is None for s in ended)  # each ring released when its session ended
    assert ended[-1].to_dict()["server_tick_lateness_us"]["over_last_ticks"] == 1


def test_server_side_packet_types_sent_to_the_server_are_malformed(rig):
    st = rig.hello()
    rig.send(wire.torque(2, st.seq, np.zeros(2)))
    for packet in (
        wire.state(1, 0.0, np.zeros(2), np.zeros(2), np.zeros(2), (0, 0, 0, 0, 0)),
        wire.welcome(1, 1000.0, 0.005, np.ones(2), np.ones(2)),
        wire.text(wire.REPORT, 1, "{}"),
        wire.text(wire.ERROR, 1, "x"),
        wire.header(wire.HELLO, 1) + b"\x02\x00\x02\x00",  # unknown HELLO flag bit
    ):
        rig.send(packet)
    rig.service()
    assert rig.server.session is not None and rig.server.session.malformed == 5


def test_hello_flags_other_than_q0_are_refused():
    with pytest.raises(wire.ProtocolError, match="flags"):
        wire.parse_hello(wire.header(wire.HELLO, 1) + b"\x02\x00\x03\x00" + np.zeros(2).tobytes())
    with pytest.raises(wire.ProtocolError, match="shorter"):
        wire.parse_hello(wire.header(wire.HELLO, 1) + b"\x02")
    with pytest.raises(wire.ProtocolError, match="shorter"):
        wire.parse_welcome(wire.header(wire.WELCOME, 1) + b"\x02\x00")


def test_a_port_in_use_is_named():
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", 0))
    port = blocker.getsockname()[1]
    try:
        with pytest.raises(ConfigError, match=f"port {port} .*already in use"):
            RobotServer(unit_mass, 2, np.zeros(2), TorqueLimits(np.ones(2), np.ones(2), T), port=port)
    finally:
        blocker.close()
    assert errno.EADDRINUSE  # the errno the message is for


# ------------------------------------------------------------------ addresses
def test_addresses_are_ascii_ports_and_any_case_localhost(capsys):
    assert loopback_address("LOCALHOST:7000") == ("127.0.0.1", 7000)
    for bad in ("127.0.0.1:²", "127.0.0.1:٧٠٠٠", "127.0.0.1:7000²"):
        with pytest.raises(ConfigError, match="expected HOST:PORT"):
            loopback_address(bad)
    assert main(["run", "--robot-server", "127.0.0.1:²", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected HOST:PORT" in err[0]


# ------------------------------------------------------------------ the client against a hostile server
class FakeServer:
    """A UDP socket on 127.0.0.1 that answers a HELLO with ``script(addr, sock)``."""

    def __init__(self, script) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.script, self.done = script, threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        answered = False
        while not self.done.is_set():
            try:
                data, addr = self.sock.recvfrom(65535)
            except (TimeoutError, OSError):
                continue
            if not answered and wire.parse_header(data)[0] == wire.HELLO:
                answered = True
                self.script(addr, self.sock)

    def close(self) -> None:
        self.done.set()
        self.thread.join(5)
        self.sock.close()


def _welcome(rate=1000.0, m=2) -> bytes:
    return wire.welcome(1, rate, 0.005, np.full(m, 500.0), np.full(m, 5000.0))


def _state(k, t) -> bytes:
    return wire.state(k, t, np.zeros(2), np.zeros(2), np.zeros(2), (0, 0, 0, 0, wire.FLAG_SESSION))


@pytest.mark.parametrize(
    ("welcome", "match"),
    [(_welcome(rate=math.nan), "tick rate"), (_welcome(m=3), "3 joints"), (_welcome(rate=500.0), "500 Hz")],
    ids=["rate-nan", "wrong-m", "other-rate"],
)
def test_udp_robot_refuses_a_bad_welcome(welcome, match):
    fake = FakeServer(lambda addr, sock: sock.sendto(welcome, addr))
    try:
        robot = UdpRobot(f"127.0.0.1:{fake.port}", 2, rate_hz=1000.0, connect_timeout_s=3.0)
        with pytest.raises(RobotFaultError, match=match):
            robot.connect()
    finally:
        fake.close()


def test_udp_robot_skips_thousands_of_foreign_datagrams_and_refuses_time_going_backwards():
    def script(addr, sock):
        sock.sendto(_welcome(), addr)
        for _ in range(3000):
            sock.sendto(b"not a pinadapt packet", addr)
        sock.sendto(_state(5, 0.005), addr)
        time.sleep(0.3)
        sock.sendto(_state(3, 0.003), addr)  # older: dropped
        sock.sendto(_state(6, 0.001), addr)  # newer seq, earlier time: refused

    fake = FakeServer(script)
    try:
        robot = UdpRobot(f"127.0.0.1:{fake.port}", 2, connect_timeout_s=3.0)
        robot.connect()
        meas = robot.read(3.0)
        assert meas is not None and meas[0] == 0.005 and robot.ignored == 3000
        with pytest.raises(RobotFaultError, match=r"time went from 0\.005"):
            robot.read(3.0)
        assert robot.stale == 1
    finally:
        fake.close()


def test_a_robot_that_sends_welcome_and_no_state_ends_with_a_summary(two_link):
    """The loop stops safely after K read timeouts; the summary of the empty run says why (no crash)."""
    from pinadapt._atomic import json_text
    from pinadapt.sim.arm_report import region_report, torque_report
    from pinadapt.sim.summary import summarize

    fake = FakeServer(lambda addr, sock: sock.sendto(_welcome(), addr))
    try:
        setup = _paper_setup(two_link, t_final=1.0)
        res = run_loop(UdpRobot(f"127.0.0.1:{fake.port}", 2, rate_hz=1000.0), setup, 1000.0)
    finally:
        fake.close()
    assert res.t.size == 0 and res.info["deadline"]["missed_timeout"] == 10
    s = summarize(res, bound_deg=1.0, window=(0.5, 1.0), Phi=1.0)
    assert not s["completed"] and "consecutive missed deadlines" in s["reason"]
    assert torque_report(res, two_link.effort_limit, saturated=False)["samples"] == 0
    assert region_report(res, np.ones(4)) is None
    json.loads(json_text(s))  # strict JSON (no bare NaN)


# ------------------------------------------------------------------ outputs
def test_a_failed_write_keeps_the_previous_run_and_names_the_file(tmp_path, monkeypatch):
    import pinadapt.studies.experiment as experiment
    from pinadapt._atomic import atomic_file

    def save(path):
        with atomic_file(path) as fh:
            fh.write(b"new series")
        return Path(path)

    from pinadapt.studies.experiment import SUMMARY_KEYS

    run = SimpleNamespace(result=SimpleNamespace(save_npz=save), summary={**dict.fromkeys(SUMMARY_KEYS), "run": "new"})
    out = tmp_path / "run"
    out.mkdir()
    old = json.dumps({**dict.fromkeys(sorted(SUMMARY_KEYS)), "run": "old"}) + "\n"  # a pinadapt run's summary
    (out / "summary.json").write_text(old)
    (out / "timeseries.npz").write_bytes(b"old series")

    def full(path, text):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(experiment, "atomic_write_text", full)
    with pytest.raises(OutputPathError, match=r"summary\.json.*No space left"):
        experiment.write_outputs(run, out, figures=False)
    assert (out / "summary.json").read_text() == old
    assert (out / "timeseries.npz").read_bytes() == b"old series"
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "timeseries.npz"]  # nothing staged left
    monkeypatch.undo()
    experiment.write_outputs(run, out, figures=False)
    assert json.loads((out / "summary.json").read_text())["run"] == "new"
    assert (out / "timeseries.npz").read_bytes() == b"new series"


# ------------------------------------------------------------------ fuzz: packets and sequences
_EFFORT, _RATE = 50.0, 5000.0


class CheckedLimits(TorqueLimits):
    """TorqueLimits that assert every torque they let through is within the limits."""

    def apply(self, tau, previous):
        out, clipped = super().apply(tau, previous)
        assert np.all(np.isfinite(out)), out
        assert np.all(np.abs(out) <= self.effort), out
        assert np.all(np.abs(out - previous) <= self.step * (1 + 1e-12)), (out, previous)
        return out, clipped


_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
_torques = st.builds(
    lambda seq, k, a, b: wire.torque(seq, k, np.array([a, b])),
    st.integers(0, 2**32 - 1),
    st.integers(0, 40),
    _floats,
    _floats,
)
_packets = st.one_of(
    st.binary(max_size=80),
    _torques,
    st.builds(
        lambda kind, seq, body: wire.header(kind, seq) + body,
        st.integers(0, 9),
        st.integers(0, 9),
        st.binary(max_size=40),
    ),
    st.builds(lambda q: wire.hello(1, 2, np.array(q)), st.lists(_floats, min_size=2, max_size=2)),
    st.just(wire.hello(1, 2)),
    st.just(wire.header(wire.BYE, 1)),
)
_ops = st.lists(
    st.one_of(st.tuples(st.just("client"), _packets), st.tuples(st.just("other"), _packets), st.just(("tick", b""))),
    max_size=40,
)


@pytest.mark.wall(120)  # bounded in time as in count (1-2 s on a quiet machine)
@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(_ops)
def test_fuzz_the_server_never_crashes_nor_applies_an_out_of_limit_torque(ops):
    """Random bytes and packet sequences from the client and a stranger (127.0.0.1 only)."""
    limits = CheckedLimits(np.full(2, _EFFORT), np.full(2, _RATE), T)
    r = Rig(limits=limits, reflexes=JointReflexes.from_model(_limits(-1.0, 1.0, 20.0)))
    other = r.socket()
    try:
        for who, packet in ops:
            if who == "tick":
                r.tick()
            else:
                r.send(packet, r.sock if who == "client" else other)
                r.service()
            for s in r.receive():
                assert np.all(np.isfinite(s.tau)) and np.all(np.abs(s.tau) <= _EFFORT)
                assert np.all(np.abs(s.q) <= 1.0)
    finally:
        other.close()
        r.close()


# ------------------------------------------------------------------ under a CPU hog
_HOG = "import time\nend = time.monotonic() + 30.0\nwhile time.monotonic() < end:\n    pass\n"


def test_under_a_cpu_hog_the_arm_never_passes_its_joint_limits(tmp_path, two_link):
    """Two busy loops (this machine's cores) while the loop drives the server's arm, whose URDF limits
    (±0.3 rad) the paper's 30°/45° swing would cross: the run meets its time or stops safely, and no
    state the server reports is past the limits."""
    text = (ROOT / "robots" / "two_link.urdf").read_text()
    text = text.replace('lower="-3.14159265" upper="3.14159265"', 'lower="-0.3" upper="0.3"')
    path = tmp_path / "narrow.urdf"
    path.write_text(text)
    # the velocity reflex off: the position limits are the ones to hold here
    proc, port = _server_proc("--robot", str(path), "--once", "--json", "--watchdog-ms", "50", "--no-velocity-reflex")
    hogs = [subprocess.Popen([sys.executable, "-c", _HOG]) for _ in range(2)]
    try:
        setup = _paper_setup(two_link, t_final=1.5, q0=np.zeros(2))  # the loop's own limits are ±π
        robot = UdpRobot(f"127.0.0.1:{port}", 2, q0=np.zeros(2), rate_hz=1000.0)
        res = run_loop(
            robot,
            setup,
            1000.0,
            policy=OverrunPolicy(max_consecutive_misses=50, max_miss_rate=None, velocity_reflex=False),
        )
        out, _ = proc.communicate(timeout=60)
    finally:
        for h in hogs:
            h.kill()
            h.wait(10)
        proc.kill()
    assert np.all(np.abs(res.q) <= 0.3), np.abs(res.q).max(axis=0)
    session = json.loads(out)["sessions"][0]
    assert res.completed or res.failure  # met its time, or stopped with a stated reason
    if session["reflex"] is not None:
        assert np.all(np.abs(session["reflex"]["q_rad"]) <= 0.3)
        assert session["reflex"]["torque_after_Nm"] == [0.0, 0.0]
    assert session["ended"] in ("BYE from the client", "watchdog") or session["ended"].startswith("reflex:")


# ------------------------------------------------------------------ the flags of the reflexes
def test_robot_server_reflex_flags_reach_the_server(capsys):
    args = ["robot-server", "--port", "0", "--timeout", "0.2", "--json"]
    assert main([*args, "--no-position-reflex", "--velocity-factor", "2"]) == 0
    r = json.loads(capsys.readouterr().out)["reflexes"]
    assert r["lower_rad"] == [None, None] and r["velocity_rad_s"] == [30.0, 30.0]
    assert main([*args, "--position-margin-deg", "10", "--no-velocity-reflex"]) == 0
    r = json.loads(capsys.readouterr().out)["reflexes"]
    assert r["upper_rad"] == pytest.approx([math.pi - math.radians(10)] * 2, abs=1e-6)
    assert r["velocity_rad_s"] == [None, None]
    assert main([*args, "--no-position-reflex", "--no-velocity-reflex"]) == 0
    assert json.loads(capsys.readouterr().out)["reflexes"] is None
    assert main([*args, "--position-margin-deg", "200"]) == 2
    assert "leaves no range" in capsys.readouterr().err


def test_run_reflex_flags_make_the_loops_policy():
    from pinadapt.cli.main import get_argument_parser
    from pinadapt.cli.run import _overrun_policy

    parser = get_argument_parser()
    base = ["run", "--robot-server", "127.0.0.1:7000"]
    assert _overrun_policy(parser.parse_args(base)) is None  # the defaults of OverrunPolicy
    p = _overrun_policy(
        parser.parse_args([*base, "--max-miss-rate", "0.5", "--max-error-deg", "off", "--no-joint-reflexes"])
    )
    assert (p.max_miss_rate, p.max_error_deg, p.position_reflex, p.velocity_reflex) == (0.5, None, False, False)
    assert _overrun_policy(parser.parse_args([*base, "--max-error-deg", "30"])).max_error_deg == 30.0
    assert OverrunPolicy().describe()["reflexes"] == {"position": True, "velocity": True, "max_error_deg": 90.0}
    assert (OverrunPolicy().max_miss_rate, OverrunPolicy().miss_window) == (0.2, 100)
