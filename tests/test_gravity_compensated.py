"""A gravity-compensated plant (the arm adds g(q) to the command, as Franka's does): at rest it stays at rest."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinadapt.plant.engines import load_robot
from pinadapt.plant.gravity import GravityCompensatedRobot, gravity_compensated
from pinadapt.plant.robot import RobotModel

#: two links swinging in a vertical plane (axis y, gravity along -z): gravity acts on both joints
VERTICAL_ARM = """<?xml version="1.0"?>
<robot name="vertical2">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0.25 0 0"/><mass value="2.0"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/></inertial></link>
  <link name="link2"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="5" effort="80"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="5" effort="40"/></joint>
</robot>
"""


def _settle(robot, q0, steps=200, dt=1e-3):
    """q after ``steps`` RK4 steps of dt [s] from rest at q0 with zero command."""
    q, v = np.array(q0, dtype=float), np.zeros(robot.m)
    zero = np.zeros(robot.m)
    for _ in range(steps):
        k1q, k1v = v, robot.forward_dynamics(q, v, zero)
        k2q, k2v = v + 0.5 * dt * k1v, robot.forward_dynamics(q + 0.5 * dt * k1q, v + 0.5 * dt * k1v, zero)
        k3q, k3v = v + 0.5 * dt * k2v, robot.forward_dynamics(q + 0.5 * dt * k2q, v + 0.5 * dt * k2v, zero)
        k4q, k4v = v + dt * k3v, robot.forward_dynamics(q + dt * k3q, v + dt * k3v, zero)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q


def test_the_compensated_arm_at_rest_with_zero_command_does_not_fall():
    arm = RobotModel.load(VERTICAL_ARM)
    held = gravity_compensated(arm)
    q0 = np.array([0.4, -0.6])
    assert np.abs(_settle(arm, q0) - q0).max() > 0.05  # the bare arm falls (about 0.2 rad in 0.2 s)
    np.testing.assert_allclose(_settle(held, q0), q0, atol=1e-12)  # the compensated one stays
    # q̈ = ABA(q, q̇, τ + g(q)) of the arm, for any state and command; f has no gravity term
    q, v, tau = np.array([0.3, 1.1]), np.array([0.5, -0.7]), np.array([2.0, -1.0])
    g = pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q)
    np.testing.assert_allclose(held.forward_dynamics(q, v, tau), arm.forward_dynamics(q, v, tau + g), atol=1e-12)
    np.testing.assert_allclose(held.f(q, np.zeros(2)), 0.0, atol=1e-12)
    np.testing.assert_allclose(held.bias(q, v), arm.bias(q, v) - g, atol=1e-12)
    np.testing.assert_array_equal(held.B(q), arm.B(q))


def test_it_is_a_robot_model_a_design_cannot_confuse_with_the_bare_arm():
    arm = RobotModel.load(VERTICAL_ARM)
    held = load_robot(VERTICAL_ARM, gravity_compensated=True)
    assert isinstance(held, RobotModel) and isinstance(held, GravityCompensatedRobot)
    assert held.joint_names == arm.joint_names and held.name == arm.name
    assert held.source != arm.source and "gravity compensated" in held.source
    d = held.describe()
    assert d["gravity_compensated"] is True and d["compensated_gravity_m_s2"] == [0.0, 0.0, -9.81]
    assert d["gravity_m_s2"] == [0.0, 0.0, 0.0]  # the plant the design sees
    np.testing.assert_allclose(arm.gravity, [0.0, 0.0, -9.81])  # the arm itself is untouched
    assert gravity_compensated(held) is held


def test_a_compensation_from_another_model_leaves_the_residual():
    arm = RobotModel.load(VERTICAL_ARM)
    none = RobotModel.load(VERTICAL_ARM, gravity=False)  # a robot that compensates nothing
    plant = gravity_compensated(arm, compensation=none)
    q, v, tau = np.array([0.3, 1.1]), np.array([0.5, -0.7]), np.array([2.0, -1.0])
    np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), arm.forward_dynamics(q, v, tau), atol=1e-12)
    np.testing.assert_allclose(plant.f(q, v), arm.f(q, v), atol=1e-12)
    with pytest.raises(Exception, match="joints"):
        gravity_compensated(arm, compensation=RobotModel.load("two_link"))
