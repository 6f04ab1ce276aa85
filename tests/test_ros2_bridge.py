"""The ros2_control bridge without ROS: JointState -> (t, q, q̇) by name, torque -> command, a fake rclpy node."""

from __future__ import annotations

import threading
import types

import numpy as np
import pytest

from pinadapt.errors import ConfigError, NonFiniteError
from pinadapt.realtime.interface import RobotInterface
from pinadapt.realtime.ros2_bridge import COMMAND_TOPIC, STATE_TOPIC, JointOrder, Ros2EffortRobot, controller_yaml

NAMES = ("shoulder", "elbow", "wrist")


def joint_state(names, position, velocity, sec=1700000000, nanosec=250_000_000):
    stamp = types.SimpleNamespace(sec=sec, nanosec=nanosec)
    return types.SimpleNamespace(
        header=types.SimpleNamespace(stamp=stamp), name=list(names), position=list(position), velocity=list(velocity)
    )


def test_a_joint_state_in_another_order_maps_by_name():
    order = JointOrder(NAMES)
    msg = joint_state(["wrist", "gripper", "shoulder", "elbow"], [3.0, 9.0, 1.0, 2.0], [30.0, 90.0, 10.0, 20.0])
    t, q, qdot = order.measurement(msg)
    assert t == pytest.approx(1700000000.25)
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(qdot, [10.0, 20.0, 30.0])
    with pytest.raises(ConfigError, match="no joint"):
        order.measurement(joint_state(["shoulder", "elbow"], [0, 0], [0, 0]))
    with pytest.raises(ConfigError, match="velocities"):
        order.measurement(joint_state(NAMES, [0, 0, 0], []))
    with pytest.raises(NonFiniteError):
        order.measurement(joint_state(NAMES, [0, np.nan, 0], [0, 0, 0]))


def test_a_torque_goes_out_in_the_forward_controllers_joint_order():
    order = JointOrder(NAMES, command_joints=["elbow", "wrist", "shoulder"])
    assert order.command(np.array([1.0, 2.0, 3.0])) == [2.0, 3.0, 1.0]
    with pytest.raises(NonFiniteError):
        order.command(np.array([1.0, np.inf, 3.0]))
    with pytest.raises(ConfigError, match="command_joints"):
        JointOrder(NAMES, command_joints=["elbow", "wrist"])


def test_the_controller_yaml_uses_the_forward_command_controller_on_effort():
    text = controller_yaml(NAMES)
    assert "forward_command_controller/ForwardCommandController" in text and "interface_name: effort" in text
    assert "effort_controllers" not in text and "- elbow" in text


class FakeNode:
    def __init__(self, name):
        self.name = name
        self.published = []
        self.callback = None
        self.destroyed = False

    def create_publisher(self, msg_type, topic, depth):
        node = self

        class Pub:
            def publish(self, msg):
                node.published.append((topic, list(msg.data)))

        return Pub()

    def create_subscription(self, msg_type, topic, callback, depth):
        assert topic == STATE_TOPIC
        self.callback = callback

    def destroy_node(self):
        self.destroyed = True


def fake_ros():
    done = threading.Event()
    nodes = []

    def create_node(name):
        nodes.append(FakeNode(name))
        return nodes[-1]

    rclpy = types.SimpleNamespace(
        init=lambda: None, create_node=create_node, spin=lambda node: done.wait(5.0), shutdown=done.set
    )
    return types.SimpleNamespace(rclpy=rclpy, JointState=object, Float64MultiArray=types.SimpleNamespace), nodes


def test_the_bridge_node_reads_the_newest_state_and_publishes_commands():
    ros, nodes = fake_ros()
    robot = Ros2EffortRobot(NAMES, command_joints=["wrist", "elbow", "shoulder"], ros=ros)
    assert isinstance(robot, RobotInterface)
    robot.connect()
    node = nodes[0]
    assert robot.read(0.01) is None  # nothing yet
    node.callback(joint_state(NAMES, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], nanosec=0))
    node.callback(joint_state(NAMES, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], nanosec=1_000_000))  # supersedes the first
    t, q, _ = robot.read(0.01)
    assert t == 0.001  # the robot's clock from the first state on
    np.testing.assert_array_equal(q, [0.1, 0.2, 0.3])
    assert robot.read(0.01) is None  # each state is read once
    robot.send(np.array([1.0, 2.0, 3.0]))
    assert node.published == [(COMMAND_TOPIC, [3.0, 2.0, 1.0])]
    node.callback(joint_state(["shoulder"], [0.0], [0.0]))  # a bad message surfaces in the next read
    with pytest.raises(ConfigError):
        robot.read(0.01)
    report = robot.close()
    assert node.published[-1] == (COMMAND_TOPIC, [0.0, 0.0, 0.0]) and node.destroyed
    assert report == {"received": 2, "dropped": 1, "published": 2}
