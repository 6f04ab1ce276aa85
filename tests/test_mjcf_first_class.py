"""An arm given as MJCF is loaded with its own physics: the file's armature, damping and friction loss, its
effort limits (never silently infinite), its grippers locked as a URDF's, its missing meshes skipped, its home."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from pinadapt.cli.main import main  # noqa: E402
from pinadapt.errors import RobotModelError  # noqa: E402
from pinadapt.plant.engines import PlantChoice, load_robot  # noqa: E402
from pinadapt.plant.mujoco_plant import MujocoPlant  # noqa: E402

# A three-joint arm as examples/three_link_arm.xml; {default}, {joint}, {link2_geom}, {fingers}, {asset},
# {actuators}, {tendon} and {home} are filled in by each case.
_ARM = """<mujoco model="arm3">
  <compiler angle="radian" autolimits="true" meshdir="assets"/>
  <option gravity="0 0 -9.81"/>
  {asset}
  <default>{default}</default>
  <worldbody>
    <body name="link1" pos="0 0 0.1">
      <joint name="shoulder_yaw" type="hinge" axis="0 0 1" range="-2.5 2.5" {joint}/>
      <inertial pos="0 0 0.15" mass="3.0" diaginertia="0.03 0.03 0.005"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.05"/>
      <body name="link2" pos="0 0 0.3">
        <joint name="shoulder_pitch" type="hinge" axis="0 1 0" range="-2.0 2.0" {joint}/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.04" mass="2.0"/>
        {link2_geom}
        <body name="link3" pos="0.4 0 0">
          <joint name="elbow" type="hinge" axis="0 1 0" range="-2.5 2.5" {joint}/>
          <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.002 0.01 0.01"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
          {fingers}
        </body>
      </body>
    </body>
  </worldbody>
  {tendon}
  <actuator>{actuators}</actuator>
  <keyframe><key name="home" qpos="{home}"/></keyframe>
</mujoco>
"""

_MOTORS = "".join(f'<motor joint="{j}" ctrlrange="-60 60"/>' for j in ("shoulder_yaw", "shoulder_pitch", "elbow"))

_FINGERS = """
          <body name="left" pos="0.3 0 0">
            <joint name="finger_left" type="slide" axis="0 1 0" range="0 0.05" actuatorfrcrange="-20 20"/>
            <geom type="box" size="0.01 0.01 0.02" mass="0.5"/>
          </body>
          <body name="right" pos="0.3 0 0">
            <joint name="right_pad" type="slide" axis="0 -1 0" range="0 0.05" actuatorfrcrange="-20 20"/>
            <geom type="box" size="0.01 0.01 0.02" mass="0.5"/>
          </body>"""

_TENDON = """<tendon><fixed name="split"><joint joint="finger_left" coef="0.5"/><joint joint="right_pad" coef="0.5"/>
  </fixed></tendon>
  <equality><tendon name="grip" tendon1="split"/></equality>"""


def _write(tmp_path, name: str, **parts: str):
    fill = {
        "default": "",
        "joint": 'actuatorfrcrange="-80 80"',
        "link2_geom": "",
        "fingers": "",
        "asset": "",
        "actuators": _MOTORS,
        "tendon": "",
        "home": "0 0.6 -1.0",
    }
    fill.update(parts)
    path = tmp_path / f"{name}.xml"
    path.write_text(_ARM.format(**fill))
    return path


_DAMPED = {"default": '<joint armature="0.1" damping="1"/>'}


def test_the_files_armature_and_damping_reach_the_design_and_the_plant(tmp_path):
    """Armature 0.1 and damping 1 from a <default> class: the offline model (the design's) and the simulated
    plant have them, and nothing is listed as changed; a knob that replaces them is listed."""
    plain = MujocoPlant.from_mjcf(_write(tmp_path, "plain"))
    path = _write(tmp_path, "damped", **_DAMPED)
    choice = PlantChoice(kind="mujoco")
    model = load_robot(path, choice=choice)  # the design's offline model
    q, v = np.array([0.2, 0.5, -0.8]), np.array([0.3, -0.2, 0.1])
    np.testing.assert_allclose(model.mass_matrix(q) - plain.mass_matrix(q), 0.1 * np.eye(3), atol=1e-12)
    for j in range(3):  # a unit torque accelerates the joint less with the rotor inertia
        e = np.eye(3)[j]
        gain = model.forward_dynamics(q, 0 * v, e) - model.forward_dynamics(q, 0 * v, 0 * e)
        plain_gain = plain.forward_dynamics(q, 0 * v, e) - plain.forward_dynamics(q, 0 * v, 0 * e)
        assert gain[j] < plain_gain[j]
    M = model.mass_matrix(q)  # damping: f(q, v) = M⁻¹(-bias - d v)
    np.testing.assert_allclose(model.f(q, v), np.linalg.solve(M, -model.bias(q, v) - 1.0 * v), atol=1e-9)
    e = model.engine()
    assert e["realism"] == {"armature_kgm2": [0.1] * 3, "damping_Nms_rad": [1.0] * 3, "friction_loss_Nm": [0.0] * 3}
    assert model.describe()["realism"] == e["realism"]
    assert not any("armature" in n or "damping" in n for n in e["loading_notes"])
    sim = choice.build(model)  # the simulated plant: the same physics, so no model-mismatch label
    assert sim.realism == model.realism and choice.mismatch_note(sim) is None

    zeroed = MujocoPlant.from_mjcf(path, armature=0.0)
    np.testing.assert_allclose(zeroed.mass_matrix(q), plain.mass_matrix(q), atol=1e-12)
    notes = zeroed.engine()["loading_notes"]
    assert "armature of joint shoulder_yaw: file 0.1 -> 0 kg·m² (knob)" in notes, notes
    assert zeroed.realism.damping == (1.0,) * 3  # the knob not given keeps the file's value
    knob = PlantChoice(kind="mujoco", armature=0.0)
    assert knob.mismatch_note(knob.build(model)).startswith("model-mismatch experiment")


def test_effort_limits_from_servo_force_ranges_and_none_is_an_error(tmp_path):
    """Replaced position servos: forcerange ±50 at gear 1 is a 50 N·m effort limit; a joint whose servo has
    only ctrlrange and kp (no force bound, no actuatorfrcrange) is an error naming it, not an infinite limit."""
    servos = "".join(f'<position joint="{j}" kp="100" forcerange="-50 50"/>' for j in ("shoulder_yaw", "elbow"))
    bounded = servos + '<position joint="shoulder_pitch" kp="100" ctrlrange="-2 2" forcerange="-50 50"/>'
    choice = PlantChoice(kind="mujoco", mjcf_actuators="replace")
    model = load_robot(_write(tmp_path, "servo", joint="", actuators=bounded), choice=choice)
    np.testing.assert_allclose(model.effort_limit, [50.0, 50.0, 50.0])
    loose = servos + '<position joint="shoulder_pitch" kp="100" ctrlrange="-2 2"/>'
    with pytest.raises(
        RobotModelError, match=r"joint\(s\) shoulder_pitch have no finite effort limit.*actuatorfrcrange"
    ):
        load_robot(_write(tmp_path, "loose", joint="", actuators=loose), choice=choice)
    with pytest.raises(RobotModelError, match=r"joint\(s\) shoulder_pitch have no finite effort limit"):
        load_robot(_write(tmp_path, "none", joint="", actuators=servos), choice=choice)  # no actuator at all


def _gripper(tmp_path, **parts: str):
    return _write(
        tmp_path,
        "gripper",
        fingers=_FINGERS,
        tendon=_TENDON,
        actuators=_MOTORS + '<general name="grip" tendon="split" ctrlrange="0 255" gainprm="0.01"/>',
        home="0.1 0.6 -1.0 0.04 0.04",
        **parts,
    )


def test_gripper_and_tendon_coupled_joints_are_locked_by_default(tmp_path):
    """The finger joint and the joint its fixed tendon couples it with are locked by default (as a URDF's
    gripper), with the tendon, its equality and its actuator; lock=() keeps them; one finger can be locked."""
    path = _gripper(tmp_path)
    arm = load_robot(path, choice=PlantChoice(kind="mujoco"))  # the tendon actuator went with the fingers
    assert arm.locked == ("finger_left", "right_pad")
    assert arm.joint_names == ("shoulder_yaw", "shoulder_pitch", "elbow")
    notes = arm.engine()["loading_notes"]
    assert any(n.startswith("tendon split (joints finger_left, right_pad) removed") for n in notes), notes
    assert any(n.startswith("equality grip (tendon split) removed") for n in notes), notes
    assert arm.engine()["removed_joints"] == ["finger_left", "right_pad"]

    full = load_robot(path, lock=(), choice=PlantChoice(kind="mujoco", mjcf_actuators="replace"))
    assert full.locked == () and full.m == 5

    one = MujocoPlant.from_mjcf(path, lock=["finger_left"], actuators="replace")
    assert one.joint_names == ("shoulder_yaw", "shoulder_pitch", "elbow", "right_pad")
    assert any(
        n.startswith("tendon split (joints finger_left, right_pad) removed: finger_left locked")
        for n in one.engine()["loading_notes"]
    )


def test_the_home_keyframe_is_the_reference_pose_and_the_locked_value(tmp_path):
    """The arm's reference pose is the keyframe 'home'; locked fingers sit at their home value: the arm's
    M(q) is the arm block of the unlocked arm's M at the fingers' home values."""
    path = _gripper(tmp_path)
    arm = MujocoPlant.from_mjcf(path)
    np.testing.assert_allclose(arm.reference_q, [0.1, 0.6, -1.0])
    full = MujocoPlant.from_mjcf(path, lock=(), actuators="replace")
    np.testing.assert_allclose(full.reference_q, [0.1, 0.6, -1.0, 0.04, 0.04])
    q = np.array([0.3, -0.4, 0.9])
    np.testing.assert_allclose(arm.mass_matrix(q), full.mass_matrix(np.r_[q, 0.04, 0.04])[:3, :3], atol=1e-12)


def test_a_missing_collision_mesh_is_skipped_with_a_note(tmp_path):
    """A collision geom on a mesh whose .stl is missing: the arm loads without it, and the changes say so
    (its body has no <inertial>: its mass and inertia are then from its remaining geom)."""
    path = _write(
        tmp_path,
        "mesh",
        asset='<asset><mesh name="link0" file="link0.stl"/></asset>',
        link2_geom='<geom name="link2_shell" mesh="link0"/>',  # type mesh: MuJoCo infers it
    )
    arm = MujocoPlant.from_mjcf(path)
    notes = arm.engine()["loading_notes"]
    assert any(
        n.startswith("mesh link0 missing") and "geom(s) link2_shell skipped" in n and "link2" in n and "<inertial>" in n
        for n in notes
    ), notes
    plain = MujocoPlant.from_mjcf(_write(tmp_path, "plain"))
    q = np.array([0.2, 0.5, -0.8])
    np.testing.assert_allclose(arm.mass_matrix(q), plain.mass_matrix(q), atol=1e-12)


def test_cli_run_on_an_mjcf_arm_with_its_own_armature_lists_the_changes(tmp_path, capsys):
    """`pinadapt run` on the damped MJCF arm with an armature knob: the JSON lists the replaced values and
    labels the run a model mismatch against the file's own armature (the bounds given: no ψ fit)."""
    path = _write(tmp_path, "damped", **_DAMPED)
    out = tmp_path / "o"
    argv = ["run", "--robot", str(path), "--plant", "mujoco", "--mjcf-actuators", "replace", "--armature", "0.05"]
    given = ["--design", "paper", "--b-lower", "0.8", "--psi-f", "0.2", "--psi-mu", "1e-4", "--no-cache"]
    code = main([*argv, *given, "--t-final", "0.3", "--no-figures", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code in (0, 1), captured.err
    assert "Traceback" not in captured.err
    s = json.loads(captured.out)
    e = s["plant_engine"]
    assert e["realism"]["armature_kgm2"] == [0.05] * 3 and e["file_realism"]["armature_kgm2"] == [0.1] * 3
    assert e["realism"]["damping_Nms_rad"] == [1.0] * 3
    assert "armature of joint elbow: file 0.1 -> 0.05 kg·m² (knob)" in e["loading_notes"]
    assert "file's armature [0.1, 0.1, 0.1]" in s["model_mismatch"]
    assert json.loads((out / "summary.json").read_text())["plant_engine"]["loading_notes"] == e["loading_notes"]
