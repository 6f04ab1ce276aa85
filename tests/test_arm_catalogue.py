"""Every example-robot-data arm is listed and loads: so-arms (shared frame names, a free-flyer root), UR3."""

from __future__ import annotations

import pytest

pytest.importorskip("example_robot_data")

from pinadapt.plant.catalogue import arm_catalogue
from pinadapt.plant.robot import RobotModel


def test_catalogue_lists_the_arms_and_not_the_other_robots() -> None:
    entries = {e.name: e for e in arm_catalogue(load=False)}
    for name in ("ur3", "ur5", "ur10", "panda", "xarm7", "kinova", "z1", "bravo7_no_ee", "so100", "so101"):
        assert name in entries, name
    assert entries["talos_arm"].dof == 6 and entries["panda"].dof == 7
    assert entries["kinova"].continuous == 3 and entries["so100"].free_flyer_root
    assert "panda_finger_joint2" in entries["panda"].mimic
    for other in ("baxter", "anymal", "tiago", "talos", "double_pendulum", "allegro_right_hand"):
        assert other not in entries, other


def test_so100_locks_its_gripper_although_a_body_shares_the_joint_name() -> None:
    robot = RobotModel.load("so100")  # was: ValueError "Several frames match the filter" from Pinocchio
    assert robot.locked == ("gripper",)
    assert robot.joint_names == ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
    assert [f.name for f in robot.model.frames].count("gripper") == 2  # both frames keep their names
    assert any("free-flyer root" in n for n in robot.load_notes)


def test_ur3_is_the_ur3_not_the_ur5() -> None:
    ur3, ur5 = RobotModel.load("ur3"), RobotModel.load("ur5")
    assert ur3.urdf_path is not None and ur3.urdf_path.name == "ur3_robot.urdf"
    mass = [sum(i.mass for i in r.model.inertias) for r in (ur3, ur5)]
    assert mass[0] < 0.7 * mass[1]


def test_a_legged_robot_with_a_free_flyer_root_is_refused_not_bolted_down() -> None:
    from pinadapt.errors import RobotModelError

    with pytest.raises(RobotModelError, match="free-flyer root and its joints are not one serial chain"):
        RobotModel.load("solo8")
