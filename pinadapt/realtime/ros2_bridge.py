"""A ros2_control path: a RobotInterface over ``/joint_states`` and an effort ``forward_command_controller``.

ros2_control's ``joint_state_broadcaster`` publishes ``sensor_msgs/msg/JointState``
on ``/joint_states``; a ``forward_command_controller/ForwardCommandController``
with ``interface_name: effort`` (the current name of what the deprecated
``effort_controllers/JointGroupEffortController`` did) takes
``std_msgs/msg/Float64MultiArray`` on ``/<controller name>/commands`` and writes
it to the joints' effort command interfaces, in the order of its ``joints``
parameter. :class:`Ros2EffortRobot` is the four calls of
:class:`~pinadapt.realtime.interface.RobotInterface` over those two topics.

The logic that matters is ROS-free and tested without ROS:

* :class:`JointOrder`: a JointState message -> (t, q, q̇) in the controller's
  joint order, matched by name (the broadcaster's order is not guaranteed to be
  the URDF's), t from the message's header stamp;
* :meth:`JointOrder.command`: a torque in the controller's order -> the
  ``data`` list of the command message, in the forward controller's ``joints``
  order.

**One cycle of delay.** The controller manager runs read -> update -> write
each period T. The state of period k reaches this node after the broadcaster's
update; the torque answering it arrives after the forward controller has
already copied its command for period k, so it is written at period k + 1. The
torque computed from the state at t_k acts from t_{k+1} on: one sample of delay
(``simulate(..., delay_samples=1)``, ``pinadapt rates --delay 1`` show what it
costs), on top of the transport. A Python-free path (a C++ ros2_control
controller running the step inside ``update``) has none.

rclpy and the message packages are imported in :meth:`Ros2EffortRobot.connect`,
never when this module is imported; tests give fakes as ``ros=``.
"""

from __future__ import annotations

import contextlib
import importlib
import queue
import threading
import types
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.errors import ConfigError, NonFiniteError, ShapeError
from pinadapt.realtime.interface import Measurement

FloatArray = NDArray[np.float64]

__all__ = ["COMMAND_TOPIC", "STATE_TOPIC", "JointOrder", "Ros2EffortRobot", "controller_yaml"]

#: The topic joint_state_broadcaster publishes on.
STATE_TOPIC = "/joint_states"
#: The command topic of a forward_command_controller named ``effort_controller``.
COMMAND_TOPIC = "/effort_controller/commands"


class JointOrder:
    """Maps ROS messages to the controller's joint order and back, by joint name.

    Args:
        joint_names: the controller's joints, in the order of its q (``setup.robot.joint_names``).
        command_joints: the forward controller's ``joints`` parameter, in its order
            (default: the controller's order).

    Raises:
        ConfigError: repeated names, or command joints that are not the controller's joints.
    """

    def __init__(self, joint_names: Sequence[str], command_joints: Sequence[str] | None = None) -> None:
        self.names = tuple(str(n) for n in joint_names)
        self.command_joints = self.names if command_joints is None else tuple(str(n) for n in command_joints)
        for what, names in (("joint_names", self.names), ("command_joints", self.command_joints)):
            if len(set(names)) != len(names) or not names:
                raise ConfigError(f"{what}: expected distinct joint names, got {list(names)}")
        if set(self.command_joints) != set(self.names):
            raise ConfigError(
                f"command_joints {list(self.command_joints)} must name the controller's joints {list(self.names)}"
            )
        self.m = len(self.names)
        #: command_joints[j] is names[self._to_command[j]]
        self._to_command = np.array([self.names.index(n) for n in self.command_joints])
        self._cached: tuple[tuple[str, ...], NDArray[np.intp]] | None = None

    @staticmethod
    def stamp_ns(msg: Any) -> int:
        """The message's header stamp in integer nanoseconds (exact, unlike seconds since 1970 as a float)."""
        stamp = msg.header.stamp
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)

    def measurement(self, msg: Any, t0_ns: int = 0) -> Measurement:
        """(t [s], q [rad], q̇ [rad/s]) of a ``sensor_msgs/msg/JointState``, q and q̇ in the controller's order.

        t is the header stamp less ``t0_ns`` [ns], computed in integers, then in seconds.

        Raises:
            ConfigError: a controller joint missing from the message, or no velocity for it.
            NonFiniteError: a NaN or inf position or velocity of a controller joint.
        """
        names = tuple(msg.name)
        if self._cached is None or self._cached[0] != names:  # the broadcaster keeps one order: index once
            missing = [n for n in self.names if n not in names]
            if missing:
                raise ConfigError(f"joint_states: no joint(s) {missing}; the message has {list(names)}")
            self._cached = (names, np.array([names.index(n) for n in self.names]))
        idx = self._cached[1]
        position = np.asarray(msg.position, dtype=np.float64)
        velocity = np.asarray(msg.velocity, dtype=np.float64)
        if position.shape != (len(names),) or velocity.shape != (len(names),):
            raise ConfigError(
                f"joint_states: {len(names)} names with {position.size} positions and {velocity.size} velocities; "
                "the controller needs both for every joint (the broadcaster's velocity state interface)"
            )
        q, qdot = position[idx], velocity[idx]
        if not (np.isfinite(q).all() and np.isfinite(qdot).all()):
            raise NonFiniteError(f"joint_states: non-finite q {q.tolist()} or q̇ {qdot.tolist()}")
        return (self.stamp_ns(msg) - t0_ns) * 1e-9, q, qdot

    def command(self, tau: ArrayLike) -> list[float]:
        """The ``data`` of the Float64MultiArray for τ [N·m], shape (m,) in the controller's order."""
        t = np.asarray(tau, dtype=np.float64)
        if t.shape != (self.m,):
            raise ShapeError("tau", t.shape, (self.m,))
        if not np.isfinite(t).all():
            raise NonFiniteError(f"tau: non-finite torque {t.tolist()} is never published")
        return [float(v) for v in t[self._to_command]]


def controller_yaml(joint_names: Sequence[str], *, controller: str = "effort_controller", rate_hz: int = 1000) -> str:
    """The controller manager's parameters for this bridge: the broadcaster and an effort forward controller."""
    joints = "\n".join(f"      - {n}" for n in joint_names)
    return f"""controller_manager:
  ros__parameters:
    update_rate: {int(rate_hz)}  # Hz
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    {controller}:
      type: forward_command_controller/ForwardCommandController

{controller}:
  ros__parameters:
    joints:
{joints}
    interface_name: effort
"""


class Ros2EffortRobot:
    """A RobotInterface over ``/joint_states`` and an effort forward command controller (module docstring).

    Args:
        joint_names: the controller's joints, in its order.
        command_joints: the forward controller's ``joints`` order (default the same).
        state_topic, command_topic: the topics (defaults :data:`STATE_TOPIC`, :data:`COMMAND_TOPIC`).
        node_name: the node's name.
        ros: a namespace with ``rclpy``, ``JointState`` and ``Float64MultiArray`` (default:
            imported on :meth:`connect` from rclpy, sensor_msgs.msg and std_msgs.msg).

    The node spins in a daemon thread; its JointState callback keeps only the
    newest measurement (a one-slot queue), which :meth:`read` waits for. t is
    the header stamp less the first message's (the run starts at t = 0 on the
    robot's clock, as the trajectory expects).
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        *,
        command_joints: Sequence[str] | None = None,
        state_topic: str = STATE_TOPIC,
        command_topic: str = COMMAND_TOPIC,
        node_name: str = "pinadapt_controller",
        ros: Any = None,
    ) -> None:
        self.order = JointOrder(joint_names, command_joints)
        self.m = self.order.m
        self.state_topic, self.command_topic, self.node_name = state_topic, command_topic, node_name
        self._ros = ros
        self._node: Any = None
        self._pub: Any = None
        self._thread: threading.Thread | None = None
        self._states: queue.Queue[Measurement] = queue.Queue(maxsize=1)
        self._error: Exception | None = None
        self._t0_ns: int | None = None
        self.received = self.dropped = self.published = 0

    def describe(self) -> dict[str, Any]:
        return {
            "interface": "Ros2EffortRobot (joint_state_broadcaster + forward_command_controller, effort)",
            "state_topic": self.state_topic,
            "command_topic": self.command_topic,
            "joint_names": list(self.order.names),
            "command_joints": list(self.order.command_joints),
            "delay_samples": 1,
        }

    def connect(self) -> None:
        ros = self._modules()
        ros.rclpy.init()
        node = ros.rclpy.create_node(self.node_name)
        self._pub = node.create_publisher(ros.Float64MultiArray, self.command_topic, 1)
        node.create_subscription(ros.JointState, self.state_topic, self.on_joint_state, 1)
        self._node = node
        self._thread = threading.Thread(target=ros.rclpy.spin, args=(node,), daemon=True, name="pinadapt-ros2-spin")
        self._thread.start()

    def on_joint_state(self, msg: Any) -> None:
        """The subscription's callback: keep the newest measurement (drop one nobody read)."""
        try:
            if self._t0_ns is None:
                self._t0_ns = self.order.stamp_ns(msg)
            item = self.order.measurement(msg, self._t0_ns)
        except (ConfigError, NonFiniteError) as exc:
            self._error = exc
            return
        self.received += 1
        with contextlib.suppress(queue.Empty):
            self._states.get_nowait()
            self.dropped += 1
        with contextlib.suppress(queue.Full):
            self._states.put_nowait(item)

    def read(self, timeout_s: float) -> Measurement | None:
        """The newest measurement after the last one read, or None after ``timeout_s`` [s].

        Raises:
            ConfigError, NonFiniteError: the last JointState could not be mapped (names, sizes, NaN).
        """
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        try:
            return self._states.get(timeout=max(0.0, float(timeout_s)))
        except queue.Empty:
            return None

    def send(self, tau: FloatArray) -> None:
        """Publish τ [N·m] as the forward controller's command (its joints' order)."""
        msg = self._ros.Float64MultiArray()
        msg.data = self.order.command(tau)
        self._pub.publish(msg)
        self.published += 1

    def close(self) -> dict[str, Any]:
        """Publish zero torque (the forward controller holds its last command), stop the node."""
        if self._node is not None:
            with contextlib.suppress(Exception):
                self.send(np.zeros(self.m))
            with contextlib.suppress(Exception):
                self._node.destroy_node()
            with contextlib.suppress(Exception):
                self._ros.rclpy.shutdown()
            if self._thread is not None:
                self._thread.join(timeout=1.0)
            self._node = None
        return {"received": self.received, "dropped": self.dropped, "published": self.published}

    def _modules(self) -> Any:
        if self._ros is None:
            try:
                rclpy = importlib.import_module("rclpy")
                joint_state = importlib.import_module("sensor_msgs.msg").JointState
                multi_array = importlib.import_module("std_msgs.msg").Float64MultiArray
            except ImportError as exc:
                raise ConfigError(
                    f"Ros2EffortRobot needs ROS 2's rclpy, sensor_msgs and std_msgs (source your ROS 2 setup): {exc}"
                ) from None
            self._ros = types.SimpleNamespace(rclpy=rclpy, JointState=joint_state, Float64MultiArray=multi_array)
        return self._ros
