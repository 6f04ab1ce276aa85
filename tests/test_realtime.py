"""The real-time loop, the robot interface and the loopback robot server.

The in-process tests drive :func:`run_loop` with a robot simulated inside the interface
(no wall-clock pacing: exact and fast). The server tests start ``pinadapt robot-server`` as
a separate process on 127.0.0.1 (``--timeout`` bounds each one). Timing assertions are
bounds that hold on a loaded machine; the tight figures are the bench's.
"""

from __future__ import annotations

import json
import math
import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pinadapt.cli.main import main
from pinadapt.control import warmup
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks, RBFLayer, StructuredMu
from pinadapt.control.sensing import Sensing
from pinadapt.design.paper import paper_constants
from pinadapt.design.placement import default_networks
from pinadapt.errors import ConfigError
from pinadapt.realtime import protocol as wire
from pinadapt.realtime.interface import RobotInterface, UdpRobot, loopback_address
from pinadapt.realtime.loop import OverrunPolicy, RealtimeSetup, run_loop
from pinadapt.sim.simulate import simulate
from pinadapt.sim.zoh import HoldIntegrator, acceleration_function
from pinadapt.trajectories.base import paper_trajectory

T = 1e-3


class SimulatedRobot:
    """A RobotInterface with the plant inside: read k returns state k; send τ steps the plant by T with τ held."""

    def __init__(self, plant, q0, *, skip_at=None, silent_after=None):
        self.hold = HoldIntegrator(acceleration_function(plant), plant.m, T / 4, 4)
        self.q, self.v, self.k = np.array(q0, dtype=float), np.zeros(plant.m), 0
        self.sent: list[np.ndarray] = []
        self.closed = False
        self.skip_at, self.silent_after = skip_at, silent_after

    def connect(self):
        self.connected = True

    def read(self, timeout_s):
        if self.silent_after is not None and len(self.sent) >= self.silent_after:
            return None
        return self.k * T, self.q.copy(), self.v.copy()

    def send(self, tau):
        self.sent.append(np.array(tau))
        if self.silent_after is not None and len(self.sent) > self.silent_after:
            return
        for _ in range(3 if self.skip_at is not None and self.k == self.skip_at else 1):
            self.q, self.v = self.hold(self.q, self.v, tau, self.k * T)
            self.k += 1

    def close(self):
        self.closed = True
        return {"ticks": self.k}


def _paper_setup(two_link, t_final=2.0):
    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    return RealtimeSetup(ctl, DigitalController(ctl, T), traj, two_link, np.zeros(2), t_final, (1.0, 2.0))


def test_run_loop_is_the_sampled_simulation(two_link):
    """Against a robot that is the simulator's plant, run_loop gives simulate(mode="sampled")'s torques exactly."""
    setup = _paper_setup(two_link, t_final=1.0)
    robot = SimulatedRobot(two_link, setup.q0)
    assert isinstance(robot, RobotInterface)
    res = run_loop(robot, setup, 1000.0)
    ref = simulate(
        plant=two_link,
        controller=setup.controller,
        trajectory=setup.trajectory,
        t_final=1.0,
        mode="sampled",
        rate_hz=1000.0,
        actuators=False,  # SimulatedRobot applies the torque as commanded
        sensing=Sensing.exact(),  # and reads the exact state, with no latency
    )
    assert res.completed and robot.closed
    assert res.t.shape == ref.t.shape == (1001,)
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.q, ref.q, rtol=0, atol=1e-12)
    d = res.info["deadline"]
    assert d["cycles"] == 1001 and d["missed_skipped"] == 0 and d["missed_timeout"] == 0
    assert d["compiled_in_loop"] == 0  # warm-up loaded every kernel before the first cycle
    assert set(d["cycle_us"]) == {"median", "p99", "p99_9", "max"}
    assert 0 < d["cycle_us"]["median"] <= d["cycle_us"]["p99"] <= d["cycle_us"]["p99_9"] <= d["cycle_us"]["max"]


def test_overrun_policy_stops_after_k_misses_with_zero_torque(two_link):
    """A robot that stops answering: the loop re-sends the held torque K-1 times, then sends zero and closes."""
    setup = _paper_setup(two_link)
    robot = SimulatedRobot(two_link, setup.q0, silent_after=50)
    res = run_loop(robot, setup, 1000.0, policy=OverrunPolicy(max_consecutive_misses=5))
    d = res.info["deadline"]
    assert not res.completed and "5 consecutive missed deadlines" in res.failure
    assert d["missed_timeout"] == 5 and d["cycles"] == 50
    held = robot.sent[50:54]  # each timeout but the last re-sends the last torque
    for tau in held:
        np.testing.assert_array_equal(tau, robot.sent[49])
    np.testing.assert_array_equal(robot.sent[-1], np.zeros(2))
    assert robot.closed


def test_unanswered_robot_ticks_count_as_missed(two_link):
    """The robot's time stamp jumping by 3 T means 2 ticks went by without an answer."""
    setup = _paper_setup(two_link, t_final=0.2)
    res = run_loop(SimulatedRobot(two_link, setup.q0, skip_at=100), setup, 1000.0)
    d = res.info["deadline"]
    assert res.completed and d["missed_skipped"] == 2 and d["max_consecutive_missed"] >= 2


def test_over_budget_cycles_are_missed_and_stop_the_loop(two_link):
    """A budget no cycle can meet: every cycle is late; the loop stops after K of them."""
    setup = _paper_setup(two_link)
    robot = SimulatedRobot(two_link, setup.q0)
    res = run_loop(robot, setup, 1000.0, policy=OverrunPolicy(max_consecutive_misses=3, budget_fraction=1e-9))
    assert not res.completed and res.info["deadline"]["missed_late"] == 3
    np.testing.assert_array_equal(robot.sent[-1], np.zeros(2))


def test_warm_up_covers_every_arm_size():
    """No arm size compiles a new kernel: after warm_up(digital), the first step adds no specialisation."""
    c = paper_constants(1.0)
    for m, constant in ((3, False), (6, True)):
        f = RBFLayer(np.zeros((4, 2 * m)), np.ones(2 * m))
        mu = StructuredMu(RBFLayer(np.zeros((3, m)), np.ones(m), inputs=np.arange(0, 2 * m, 2), constant=constant), m)
        digital = DigitalController(RobustAdaptiveController(c, Networks(f, mu), OutputLayout.manipulator(m)), T)
        if not warmup.warm_up(digital):
            pytest.skip("numba not available")
        before = warmup.compiled_signatures()
        digital.step(0.0, np.full(2 * m, 0.1), np.zeros((m, 3)))
        assert warmup.compiled_signatures() == before, f"m={m}: the first step compiled"


def test_protocol_round_trip_and_refusals():
    q, v, tau = np.array([0.1, -0.2]), np.array([1.0, 2.0]), np.array([3.0, -4.0])
    st = wire.parse_state(wire.state(7, 0.007, q, v, tau, (6, 1, 2, 3, wire.FLAG_SESSION)), 2)
    assert (st.seq, st.t, st.torque_seq, st.late, st.refused, st.clipped) == (7, 0.007, 6, 1, 2, 3)
    np.testing.assert_array_equal(st.q, q)
    assert st.q.flags.writeable  # the kernel is compiled for writable arrays
    assert wire.parse_torque(wire.torque(9, 7, tau), 2)[0] == 7
    with pytest.raises(wire.ProtocolError, match="magic"):
        wire.parse_header(b"XX" + wire.torque(1, 1, tau)[2:])
    with pytest.raises(wire.ProtocolError, match="40 bytes, expected 32"):
        wire.parse_torque(wire.torque(1, 1, np.zeros(3)), 2)
    assert loopback_address("localhost:7000") == ("127.0.0.1", 7000)
    for bad in ("10.0.0.1:7000", "example.com:7000", "127.0.0.1", "127.0.0.1:0", "[::1]:99999"):
        with pytest.raises(ConfigError):
            loopback_address(bad)


def test_run_refuses_a_non_loopback_server(capsys):
    assert main(["run", "--robot-server", "192.168.1.20:7000", "--no-figures"]) == 2
    assert "only loopback addresses" in capsys.readouterr().err


# ---------------------------------------------------------------- the server process
def _server(*args: str, timeout: float = 30.0, start_within: float = 60.0) -> tuple[subprocess.Popen[str], int]:
    """Start `pinadapt robot-server --port 0 ...`; (process, port) once it serves (within ``start_within`` s)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "pinadapt", "robot-server", "--port", "0", "--timeout", str(timeout), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stderr is not None
    deadline = time.monotonic() + start_within
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if "serving on 127.0.0.1:" in line:
            return proc, int(line.split("serving on 127.0.0.1:")[1].split()[0])
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"robot-server did not start: {proc.stderr.read()}")


def _finish(proc: subprocess.Popen[str]) -> tuple[dict, str]:
    out, err = proc.communicate(timeout=30)
    return json.loads(out), err


def test_run_against_the_robot_server_meets_the_bound(tmp_path: Path):
    """`pinadapt run --robot-server` on the paper's case for 2 s at 1 kHz: the bound is met, deadline stats written.

    The server's watchdog and the loop's K are loose here (200 ms, 100 misses, no miss-rate rule)
    so that a loaded machine's stalls do not end the run; the 5 ms watchdog is tested below. The
    unlimited arm's transient reaches 18 rad/s, over the URDF's 15 rad/s: the velocity reflexes
    are off here (they are tested in tests/test_realtime_hardening.py). A run whose loop was
    stalled for more than 10 ticks in a row, or missed more than 2 % of them, must report it
    instead of meeting the bound (tens of held torques in the transient can cost the bound).
    """
    proc, port = _server("--once", "--json", "--no-limits", "--no-velocity-reflex", "--watchdog-ms", "200")
    try:
        code = main(
            [
                "run",
                "--robot-server",
                f"127.0.0.1:{port}",
                "--max-misses",
                "100",
                "--max-miss-rate",
                "1",
                "--no-joint-reflexes",  # the unlimited arm's transient exceeds the URDF's 15 rad/s
                "--no-figures",
                "--out",
                str(tmp_path),
            ]
        )
    finally:
        server, _ = _finish(proc)
    s = json.loads((tmp_path / "summary.json").read_text())
    d = s["deadline"]
    assert s["completed"] and d["stopped"] is None
    if d["max_consecutive_missed"] <= 10 and d["missed"] <= 0.02 * d["cycles"]:
        assert code == 0 and s["met"] and max(s["max_abs_error_deg"]) <= 1.0, (s["max_abs_error_deg"], d)
    else:  # the machine stalled the loop beyond what a robot tolerates (K = 10): the summary must say so
        assert d["missed"] > 0 and d["robot_report"]["late_ticks"] > 0
    assert set(d["cycle_us"]) == {"median", "p99", "p99_9", "max"} and d["jitter_us"] is not None
    assert d["cycles"] + d["missed_skipped"] + d["missed_timeout"] >= 2000
    assert d["compiled_in_loop"] == 0
    session = server["sessions"][0]
    assert session["ended"] == "BYE from the client" and session["ticks"] >= 2000
    assert not session["watchdog_tripped"] and session["refused_nonfinite"] == 0
    assert d["robot_report"]["ticks"] == session["ticks"]


#: A controller process that starts in well under a second: HELLO, then zero torque answering every STATE.
_LIGHT_CONTROLLER = """
import socket, sys
import numpy as np
from pinadapt.realtime import protocol as wire
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.connect(("127.0.0.1", int(sys.argv[1])))
s.send(wire.hello(1, 2, np.zeros(2)))
seq = 1
while True:
    data = s.recv(65535)
    if wire.parse_header(data)[0] == wire.STATE:
        seq += 1
        s.send(wire.torque(seq, wire.parse_state(data, 2).seq, np.array([1.0, 0.5])))
"""


def test_watchdog_zeroes_the_torque_when_the_controller_is_killed(tmp_path: Path):
    """Kill -9 the controller mid-session: the server zeroes the torque within 10 ticks (10 ms) and reports it.

    The controller is a light process (imports the protocol only, no design), so it reaches a
    session within seconds on a loaded machine; the test waits for the server's own line
    "session from" and for STATEs answered (torque_packets) before the kill.
    """
    proc, port = _server("--once", "--json", timeout=120.0)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    ctl = subprocess.Popen([sys.executable, "-c", _LIGHT_CONTROLLER, str(port)], env=env)
    try:
        assert proc.stderr is not None
        deadline = time.monotonic() + 90.0
        started = False
        while time.monotonic() < deadline and not started:
            ready, _, _ = select.select([proc.stderr], [], [], 1.0)
            started = bool(ready) and "session from" in proc.stderr.readline()
        assert started, "the controller did not reach a session"
        time.sleep(0.3)
        ctl.kill()
        ctl.wait(timeout=10)
        server, err = _finish(proc)
    finally:
        ctl.kill()
        proc.kill()
    session = server["sessions"][0]
    assert session["watchdog_tripped"] and session["ended"] == "watchdog", session
    assert session["torque_packets"] > 0
    w = session["watchdog"]
    assert not w["before_first_command"]
    assert w["silent_ticks"] <= 10  # zero torque from the 6th tick on: 5 ms watchdog + 1 tick
    assert w["torque_after_Nm"] == [0.0, 0.0]
    assert w["zeroed_after_ms"] < 50.0  # wall time; 5-6 ms on a quiet machine (the bound allows for load)
    assert "watchdog: no valid torque command" in err or "late or replayed answers are silence" in err


def _udp(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", port))
    sock.settimeout(5.0)
    return sock


def _next(sock: socket.socket, kind: int) -> bytes:
    while True:
        data = sock.recv(65535)
        if wire.parse_header(data)[0] == kind:
            return data


def test_non_finite_torque_packets_are_refused_and_counted():
    proc, port = _server("--once", "--json", "--watchdog-ms", "500")
    try:
        sock = _udp(port)
        sock.send(wire.hello(1, 2, np.zeros(2)))
        w = wire.parse_welcome(_next(sock, wire.WELCOME))
        assert w.rate_hz == 1000.0 and w.watchdog_s == 0.5 and w.effort.tolist() == [500.0, 500.0]
        st = wire.parse_state(_next(sock, wire.STATE), 2)
        sock.send(wire.torque(2, st.seq, np.array([1.0, 2.0])))
        for seq, bad in ((3, [math.nan, 0.0]), (4, [0.0, math.inf]), (5, [-math.inf, math.nan])):
            sock.send(wire.torque(seq, st.seq, np.array(bad)))
        sock.send(b"PA\x01\x04garbage")  # malformed: counted apart
        time.sleep(0.05)
        states = [wire.parse_state(_next(sock, wire.STATE), 2) for _ in range(5)]
        assert states[-1].refused == 3
        for s in states:
            assert np.all(np.isfinite(s.tau))  # the held torque, never a refused one
        sock.send(wire.header(wire.BYE, 6))
        report = json.loads(wire.parse_text(_next(sock, wire.REPORT)))
        assert report["refused_nonfinite"] == 3 and report["malformed"] == 1 and report["torque_packets"] == 1
        sock.close()
        server, _ = _finish(proc)
    finally:
        proc.kill()
    assert server["sessions"][0]["refused_nonfinite"] == 3


def test_udp_robot_refuses_a_server_at_another_rate():
    proc, port = _server("--once", "--rate", "500")
    try:
        robot = UdpRobot(f"127.0.0.1:{port}", 2, rate_hz=1000.0)
        with pytest.raises(Exception, match="ticks at 500 Hz"):
            robot.connect()
    finally:
        proc.kill()
        proc.communicate(timeout=10)


def test_robot_server_steps_the_mujoco_plant():
    """--plant mujoco: the same protocol over MuJoCo's arm; a constant torque moves it, BYE reports the ticks."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        if os.environ.get("PINADAPT_REQUIRE_MUJOCO") == "1":
            pytest.fail("PINADAPT_REQUIRE_MUJOCO=1 but mujoco is not importable (pip install 'pinadapt[mujoco]')")
        pytest.skip("mujoco not installed")
    proc, port = _server("--once", "--json", "--plant", "mujoco", "--watchdog-ms", "500")
    try:
        sock = _udp(port)
        sock.send(wire.hello(1, 2, np.zeros(2)))
        assert wire.parse_welcome(_next(sock, wire.WELCOME)).m == 2
        st = wire.parse_state(_next(sock, wire.STATE), 2)
        for seq in range(2, 40):
            sock.send(wire.torque(seq, st.seq, np.array([5.0, 0.0])))
            st = wire.parse_state(_next(sock, wire.STATE), 2)
        assert st.t > 0.03 and st.q[0] > 0.0 and st.qdot[0] > 0.0  # τ_1 > 0 turns joint 1 forward
        sock.send(wire.header(wire.BYE, 99))
        assert json.loads(wire.parse_text(_next(sock, wire.REPORT)))["ticks"] >= 38
        sock.close()
        server, _ = _finish(proc)
    finally:
        proc.kill()
    assert "MuJoCo" in server["server"]["plant"]
