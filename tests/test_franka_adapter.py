"""The pylibfranka adapter against a fake pylibfranka: time from the robot, the rate and effort clamps, stops."""

from __future__ import annotations

import os
import subprocess
import sys
import types
from typing import ClassVar

import numpy as np
import pytest

from pinadapt.realtime.franka import PANDA_EFFORT_LIMIT_NM, FrankaRobot
from pinadapt.realtime.interface import RobotFaultError, RobotInterface


class FakeDuration:
    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def to_sec(self) -> float:
        return self.seconds


class FakeTorques:
    def __init__(self, tau_J) -> None:
        self.tau_J = list(tau_J)
        self.motion_finished = False


class FakeControl:
    """readOnce/writeOnce of an active torque control on a robot whose clock starts at 1234.5 s."""

    def __init__(self, robot: FakeRobot) -> None:
        self.robot = robot
        self.k = 0
        self.written: list[FakeTorques] = []
        self.fail_read_at: int | None = None

    def readOnce(self):
        if self.fail_read_at is not None and self.k >= self.fail_read_at:
            raise RuntimeError("libfranka: Motion aborted by reflex! [communication_constraints_violation]")
        state = types.SimpleNamespace(
            q=[0.1 * self.k] * 7,
            dq=[0.01 * self.k] * 7,
            tau_J_d=[0.0] * 7,
            time=FakeDuration(1234.5 + 0.001 * self.k),
        )
        self.k += 1
        return state, FakeDuration(0.001)

    def writeOnce(self, torques: FakeTorques) -> None:
        self.written.append(torques)


class FakeRobot:
    instances: ClassVar[list[FakeRobot]] = []

    def __init__(self, address: str) -> None:
        self.address = address
        self.stopped = False
        self.control = FakeControl(self)
        FakeRobot.instances.append(self)

    def start_torque_control(self) -> FakeControl:
        return self.control

    def stop(self) -> None:
        self.stopped = True


@pytest.fixture
def lib():
    FakeRobot.instances.clear()
    return types.SimpleNamespace(Robot=FakeRobot, Torques=FakeTorques)


def test_the_adapter_is_a_robot_interface_and_imports_pylibfranka_lazily(lib, tmp_path):
    # a pylibfranka that fails on import: importing the adapter module must not touch it
    (tmp_path / "pylibfranka.py").write_text("raise RuntimeError('pylibfranka imported at module import')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    code = "import pinadapt.realtime.franka, pinadapt.realtime.ros2_bridge, sys; assert 'rclpy' not in sys.modules"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    robot = FrankaRobot("172.16.0.2", pylibfranka=lib)
    assert isinstance(robot, RobotInterface)
    assert robot.describe()["gravity_compensated"] is True and robot.gravity_compensated


def test_time_comes_from_the_robot_state(lib):
    robot = FrankaRobot("172.16.0.2", pylibfranka=lib)
    robot.connect()
    times = []
    for _ in range(4):
        t, q, qdot = robot.read(0.002)
        robot.send(np.zeros(7))
        times.append(t)
    np.testing.assert_allclose(times, [0.0, 0.001, 0.002, 0.003], atol=1e-12)  # the robot's clock, from the start
    np.testing.assert_array_equal(q, [0.1 * 3] * 7)
    np.testing.assert_array_equal(qdot, [0.01 * 3] * 7)
    q[0] = 9.0  # writable, a copy


def test_a_step_command_rises_at_90_percent_of_1000_nm_per_s(lib):
    robot = FrankaRobot("172.16.0.2", pylibfranka=lib)
    robot.connect()
    step = np.array([10.0, -10.0, 0.5, 0.0, 5.0, 0.0, 0.0])
    for _ in range(20):
        robot.read(0.002)
        robot.send(step)
    sent = np.array([w.tau_J for w in FakeRobot.instances[0].control.written])
    rates = np.abs(np.diff(np.vstack([np.zeros(7), sent]), axis=0)) * 1000.0  # N·m/s at 1 kHz
    assert rates.max() <= 900.0 + 1e-9
    np.testing.assert_allclose(sent[0], [0.9, -0.9, 0.5, 0.0, 0.9, 0.0, 0.0])
    np.testing.assert_allclose(sent[-1], [10.0, -10.0, 0.5, 0.0, 5.0, 0.0, 0.0])
    np.testing.assert_allclose(sent[10], [9.9, -9.9, 0.5, 0.0, 5.0, 0.0, 0.0])
    assert robot.report()["rate_clipped"] == 11  # 10 N·m at 0.9 N·m per tick: 11 clamped ticks, the 12th arrives


def test_the_effort_clamp_holds_the_pandas_limits(lib):
    robot = FrankaRobot("172.16.0.2", pylibfranka=lib, margin=1.0, rate_limit_Nm_s=1e6)  # the rate out of the way
    robot.connect()
    for _ in range(3):
        robot.read(0.002)
        robot.send(np.full(7, 500.0))
    last = np.array(FakeRobot.instances[0].control.written[-1].tau_J)
    np.testing.assert_array_equal(last, PANDA_EFFORT_LIMIT_NM)
    assert robot.report()["effort_clipped"] == 3
    robot.read(0.002)
    robot.send(np.full(7, np.nan))  # never sent: the previous command is held
    np.testing.assert_array_equal(FakeRobot.instances[0].control.written[-1].tau_J, PANDA_EFFORT_LIMIT_NM)
    assert robot.report()["refused_nonfinite"] == 1


def test_a_robot_error_stops_the_robot_and_ends_the_session(lib):
    robot = FrankaRobot("172.16.0.2", pylibfranka=lib)
    robot.connect()
    fake = FakeRobot.instances[0]
    fake.control.fail_read_at = 2
    for _ in range(2):
        robot.read(0.002)
        robot.send(np.ones(7))
    with pytest.raises(RobotFaultError, match="communication_constraints_violation"):
        robot.read(0.002)
    assert fake.stopped
    with pytest.raises(RobotFaultError, match="stopped"):
        robot.send(np.zeros(7))
    n = len(fake.control.written)
    report = robot.close()
    assert "readOnce" in report["fault"] and len(fake.control.written) == n  # nothing written after the fault


def test_close_finishes_the_motion_with_the_held_command(lib):
    robot = FrankaRobot("172.16.0.2", pylibfranka=lib)
    robot.connect()
    robot.read(0.002)
    robot.send(np.full(7, 0.5))
    report = robot.close()
    last = FakeRobot.instances[0].control.written[-1]
    assert last.motion_finished is True and last.tau_J == [0.5] * 7
    assert report["cycles"] == 1 and report["fault"] is None


def test_without_pylibfranka_connect_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pylibfranka", None)  # import fails
    from pinadapt.errors import ConfigError

    with pytest.raises(ConfigError, match="pip install pylibfranka"):
        FrankaRobot("172.16.0.2").connect()
