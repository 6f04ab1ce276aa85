"""The shipped two-link URDF reproduces the paper's closed form (86)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import closed_form_Cqdot, closed_form_H

from pinadapt.errors import RobotModelError, ShapeError
from pinadapt.plant.robot import RobotModel


def test_mass_matrix_and_coriolis_match_closed_form(two_link):
    rng = np.random.default_rng(20261213)
    model, data = two_link.model, two_link.data
    for _ in range(500):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-10.0, 10.0, 2)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, closed_form_H(q), atol=1e-10, rtol=0)
        b = pin.rnea(model, data, q, qd, np.zeros(2))
        np.testing.assert_allclose(b, closed_form_Cqdot(q, qd), atol=1e-10, rtol=0)


def test_f_and_B_are_the_paper_form_89(two_link):
    rng = np.random.default_rng(7)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-5.0, 5.0, 2)
        H = closed_form_H(q)
        np.testing.assert_allclose(two_link.B(q), np.linalg.inv(H), atol=1e-10)
        np.testing.assert_allclose(two_link.f(q, qd), -np.linalg.solve(H, closed_form_Cqdot(q, qd)), atol=1e-9)
        tau = rng.normal(size=2) * 10
        np.testing.assert_allclose(
            two_link.forward_dynamics(q, qd, tau), two_link.f(q, qd) + two_link.B(q) @ tau, atol=1e-9
        )


def test_gravity_does_no_work_on_the_planar_arm(two_link):
    q = np.array([0.3, -1.1])
    np.testing.assert_allclose(two_link.bias(q, np.zeros(2)), 0.0, atol=1e-12)


def test_b_lower_of_the_paper_is_the_minimum_eigenvalue():
    q2 = np.linspace(-np.pi, np.pi, 20001)
    lam = [np.linalg.eigvalsh(np.linalg.inv(closed_form_H(np.array([0.0, a]))))[0] for a in q2]
    assert round(min(lam), 5) == 0.15199


def test_describe_names_joints_and_units(two_link):
    d = two_link.describe()
    assert d["joint_names"] == ["joint1", "joint2"]
    assert d["dof"] == 2
    assert "effort_limit_Nm" in d


def test_bad_shapes_are_named(two_link):
    with pytest.raises(ShapeError, match=r"q: expected shape \(2,\), got \(3,\)"):
        two_link.B(np.zeros(3))


def test_unknown_robot_name():
    with pytest.raises(RobotModelError, match="unknown robot 'no_such_arm'"):
        RobotModel.load("no_such_arm")


def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(RobotModelError, match="not found"):
        RobotModel.load(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotModelError, match="malformed URDF"):
        RobotModel.load(bad)
    wrong = tmp_path / "wrong.urdf"
    wrong.write_text("<sdf version='1.6'/>")
    with pytest.raises(RobotModelError, match="expected <robot>"):
        RobotModel.load(wrong)


def test_lock_joints_reduces_the_model():
    panda = RobotModel.load("panda")
    assert panda.m == 7
    assert panda.locked == ("panda_finger_joint1", "panda_finger_joint2")
    with pytest.raises(RobotModelError, match="cannot lock unknown joint"):
        RobotModel.load("ur5", lock=["elbow"])
