"""Default home poses a user can trust: the robot's named state, never a singular stretched pose."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("example_robot_data")

from pinadapt.plant.robot import RobotModel
from pinadapt.trajectories.robot_defaults import default_setup, home_pose

#: the smallest singular value of the tool Jacobian (linear rows / reach) a home pose must exceed
SIGMA_MIN = 0.02
UR5_READY = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])


def _sigma_min(robot: RobotModel, q: np.ndarray, frame: str, reach_m: float) -> float:
    """Independent of pinadapt's kinematics: Pinocchio's frame Jacobian, linear rows over the arm's reach."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    pin.computeJointJacobians(model, data, robot.pin_configuration(q))
    pin.updateFramePlacements(model, data)
    J = np.array(pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
    J[:3] /= reach_m
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def test_ur10_default_home_is_the_ur_ready_pose_and_not_singular() -> None:
    robot = RobotModel.load("ur10")
    home, _ = home_pose(robot)
    np.testing.assert_allclose(home, UR5_READY)
    assert _sigma_min(robot, home, "tool0", 1.75) > SIGMA_MIN  # q = 0 (the old default) gives 0
    assert _sigma_min(robot, np.zeros(6), "tool0", 1.75) < 1e-9
    setup = default_setup(robot)
    assert "ready pose" in setup.notes["home"] and "sigma_min" in setup.notes["home"]


def test_xarm7_skips_its_singular_home_state_for_its_named_hold_up_state() -> None:
    robot = RobotModel.load("xarm7")
    home, why = home_pose(robot)
    assert _sigma_min(robot, home, "link_eef", 0.82) > SIGMA_MIN  # its SRDF 'home' is q = 0, straight up
    np.testing.assert_allclose(home, robot.reference_states["hold-up"])
    assert "'hold-up'" in why and "'home'" in why and "singular" in why


def test_kinova_named_state_is_moved_by_whole_turns_into_its_limits() -> None:
    robot = RobotModel.load("kinova")
    home, why = home_pose(robot)
    # 'arm_up' gives joint 3 (range [0.33, 5.95] rad) the angle -pi/2: the same pose as 3 pi/2
    assert home[2] == pytest.approx(1.5 * math.pi, abs=1e-3)
    assert "'arm_up'" in why and "whole turns" in why
    assert np.all(home[~np.array(robot.continuous)] > robot.lower_limit[~np.array(robot.continuous)])


def test_two_link_paper_setup_is_untouched() -> None:
    setup = default_setup(RobotModel.load("two_link"))
    assert setup.design == "paper" and np.array_equal(setup.q0, np.zeros(2)) and setup.window == (9.0, 10.0)


def test_a_urdf_arm_whose_limits_midpoint_is_stretched_gets_a_manipulable_home() -> None:
    from pathlib import Path

    robot = RobotModel.load(str(Path(__file__).resolve().parent.parent / "examples" / "planar3.urdf"))
    assert _sigma_min(robot, np.zeros(3), "link3", 0.9) < 1e-9  # the midpoint of its limits: stretched
    home, why = home_pose(robot)
    assert _sigma_min(robot, home, "link3", 0.9) > SIGMA_MIN
    assert np.all((home > robot.lower_limit) & (home < robot.upper_limit))
    assert "manipulability" in why and "midpoint of the joint limits is singular" in why


def test_a_home_whose_motion_needs_nearly_all_the_effort_is_skipped_and_said():
    """bravo7's 'standing' state: the default motion about it needs 1.08 of joint 2's 9 N·m limit (gravity)."""
    from pinadapt.trajectories.limits import JointLimits
    from pinadapt.trajectories.robot_defaults import HOME_TORQUE_FRACTION, motion_torque_fraction

    robot = RobotModel.load("bravo7_no_ee")
    limits = JointLimits.from_robot(robot)
    standing = np.asarray(robot.reference_q, dtype=float)
    assert motion_torque_fraction(robot, limits, standing) > 1.0
    _, why = home_pose(robot)
    assert "'standing'): the default motion about it needs 1.08 of an effort limit" in why
    # an arm whose motion fits keeps its named home (UR5's ready pose needs 0.23)
    ur5 = RobotModel.load("ur5")
    assert motion_torque_fraction(ur5, JointLimits.from_robot(ur5), UR5_READY) < HOME_TORQUE_FRACTION
    assert np.allclose(home_pose(ur5)[0], UR5_READY)
