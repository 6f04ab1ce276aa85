"""A URDF given as its XML string (ROS's robot_description) loads wherever a URDF path does."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt.design.setup import load_robot as setup_load_robot
from pinadapt.errors import RobotModelError
from pinadapt.plant.engines import load_robot
from pinadapt.plant.robot import RobotModel, shipped_urdf

TWO_LINK = shipped_urdf("two_link")


def _masses(robot: RobotModel) -> list[float]:
    return [float(robot.model.inertias[i].mass) for i in range(1, robot.model.njoints)]


@pytest.mark.parametrize("loader", [RobotModel.load, load_robot, setup_load_robot], ids=["load", "engines", "setup"])
def test_urdf_string_gives_the_same_arm_as_the_file(loader):
    from_file = RobotModel.load(TWO_LINK)
    robot = loader(TWO_LINK.read_text())
    assert isinstance(robot, RobotModel)
    assert robot.joint_names == from_file.joint_names == ("joint1", "joint2")
    assert _masses(robot) == _masses(from_file) == [1.0, 2.0]
    np.testing.assert_array_equal(robot.effort_limit, from_file.effort_limit)
    q, qd = np.array([0.3, -0.7]), np.array([0.1, 0.2])
    np.testing.assert_array_equal(robot.mass_matrix(q), from_file.mass_matrix(q))
    np.testing.assert_array_equal(robot.f(q, qd), from_file.f(q, qd))
    assert robot.name == "two_link" and robot.source.startswith("urdf-string:sha256:") and robot.urdf_path is None


def test_urdf_string_with_a_missing_mesh_loads_without_visuals():
    text = TWO_LINK.read_text()
    # a mesh that cannot be resolved (no package dirs): the dynamics load, the geometry is skipped with why
    visual = '<visual><geometry><mesh filename="package://nowhere/meshes/link1.stl"/></geometry></visual>'
    head, sep, tail = text.partition("<inertial>")
    assert sep, "the shipped URDF has an inertial block"
    robot = RobotModel.load(head + visual + sep + tail)
    assert robot.joint_names == ("joint1", "joint2")
    assert robot.visual_model is None and robot.visual_error


def test_malformed_urdf_string_is_one_error_naming_it():
    with pytest.raises(RobotModelError, match="malformed URDF string"):
        RobotModel.load('<robot name="x"><link name="a"></robot>')
