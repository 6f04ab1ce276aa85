"""MuJoCo as the plant: parity with Pinocchio, no silent clip, realism knobs, MJCF arms, --plant everywhere.

These tests skip only when the optional ``mujoco`` package is not importable, and fail
instead when PINADAPT_REQUIRE_MUJOCO=1 (CI installs ``pinadapt[mujoco]`` and sets it).
"""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import mujoco
except ImportError:
    if os.environ.get("PINADAPT_REQUIRE_MUJOCO") == "1":
        pytest.fail("PINADAPT_REQUIRE_MUJOCO=1 but mujoco is not importable (pip install 'pinadapt[mujoco]')")
    pytest.skip("mujoco not installed (pip install 'pinadapt[mujoco]')", allow_module_level=True)

from pinadapt.cli.main import main
from pinadapt.errors import DesignConstantError, RobotModelError
from pinadapt.plant.engines import PlantChoice
from pinadapt.plant.mujoco_plant import MujocoPlant, Realism, _Changes
from pinadapt.plant.perturbation import Payload, with_payload
from pinadapt.plant.robot import RobotModel

ROOT = Path(__file__).resolve().parent.parent
MJCF = ROOT / "examples" / "three_link_arm.xml"


@pytest.fixture(scope="module")
def arms():
    return {name: RobotModel.load(name) for name in ("two_link", "ur5", "panda")}


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda"])
def test_parity_mass_matrix_and_bias_with_pinocchio(arms, name):
    """No knob: MuJoCo's M(q), C(q, q̇)q̇ + g(q), q̈ and τ equal Pinocchio's to 1e-9 (Panda: fingers locked in both)."""
    robot = arms[name]
    plant = MujocoPlant.from_robot(robot)
    assert plant.joint_names == robot.joint_names
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, v, tau = rng.uniform(-2, 2, robot.m), rng.uniform(-3, 3, robot.m), rng.uniform(-20, 20, robot.m)
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(plant.bias(q, v), robot.bias(q, v), rtol=0, atol=1e-9)
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), robot.forward_dynamics(q, v, tau), atol=1e-9)
        np.testing.assert_allclose(plant.inverse_dynamics(q, v, tau), robot.inverse_dynamics(q, v, tau), atol=1e-9)
    if name == "panda":
        assert plant.engine()["removed_joints"] == ["panda_finger_joint1", "panda_finger_joint2"]


def test_urdf_effort_clip_is_removed_and_recorded(arms):
    """MuJoCo's URDF importer clips actuator force at effort (two-link: 500 N·m); pinadapt's plant does not."""
    robot = arms["two_link"]
    plant = MujocoPlant.from_robot(robot)
    assert plant.engine()["removed_force_clips_Nm"] == {"joint1": [-500.0, 500.0], "joint2": [-500.0, 500.0]}
    q, v, tau = np.array([0.3, -0.2]), np.zeros(2), np.array([2000.0, -1500.0])
    np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), robot.forward_dynamics(q, v, tau), atol=1e-9)
    plant.set_hold(1e-3, 4)
    _, v1 = plant.hold(q, v, tau, 0.0)
    assert abs(v1[0]) > 1.0  # 2000 N·m reached the joint: a ±500 clip would give a quarter of it
    ratio = v1[0] / plant.forward_dynamics(q, v, tau)[0] / 1e-3
    assert ratio == pytest.approx(1.0, rel=0.05)


def test_panda_urdf_damping_is_not_imported(arms):
    """The URDF's <dynamics damping> (MuJoCo imports it, Pinocchio's ABA ignores it) is replaced by the knob."""
    e = MujocoPlant.from_robot(arms["panda"]).engine()
    assert e["urdf_dynamics_overridden"]["panda_joint1"] == {"damping": 0.003}
    assert e["realism"]["damping_Nms_rad"] == [0.0] * 7


def test_armature_and_damping_enter_the_dynamics(arms):
    robot = arms["ur5"]
    arm = np.linspace(0.05, 0.3, 6)
    plant = MujocoPlant.from_robot(robot, armature=arm, damping=2.0)
    q, v, tau = np.full(6, 0.4), np.linspace(-1, 1, 6), np.full(6, 3.0)
    np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q) + np.diag(arm), atol=1e-9)
    M = robot.mass_matrix(q) + np.diag(arm)
    expected = np.linalg.solve(M, tau - robot.bias(q, v) - 2.0 * v)
    np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), expected, atol=1e-8)
    assert plant.engine()["realism"]["armature_kgm2"] == pytest.approx(arm.tolist())
    with pytest.raises(DesignConstantError, match="one value or 6 values"):
        MujocoPlant.from_robot(robot, armature=[0.1, 0.2])
    with pytest.raises(DesignConstantError, match=">= 0"):
        MujocoPlant.from_robot(robot, damping=-1.0)


def test_friction_loss_holds_a_small_torque():
    """Friction loss: a torque below it barely moves the arm (no gravity), which moves freely without it."""
    robot = RobotModel.load("two_link", gravity=False)
    tau = np.array([0.5, 0.5])
    for loss, moves in ((0.0, True), (2.0, False)):
        plant = MujocoPlant.from_robot(robot, friction_loss=loss)
        plant.set_hold(1e-3, 4)
        q, v = np.zeros(2), np.zeros(2)
        for k in range(200):
            q, v = plant.hold(q, v, tau, k * 1e-3)
        assert (np.abs(q).max() > 1e-2) == moves, (loss, q)


def test_payload_on_mujoco_equals_pinocchio_payload(arms):
    robot = arms["two_link"]
    load = Payload(1.5, radius_m=0.05)
    heavy, plant = with_payload(robot, load), MujocoPlant.from_robot(robot, payload=load)
    q, v = np.array([0.7, -1.1]), np.array([0.5, 2.0])
    np.testing.assert_allclose(plant.mass_matrix(q), heavy.mass_matrix(q), atol=1e-9)
    np.testing.assert_allclose(plant.bias(q, v), heavy.bias(q, v), atol=1e-9)


def test_joints_are_matched_by_name(arms):
    spec = mujoco.MjSpec.from_file(str(arms["two_link"].urdf_path))
    with pytest.raises(RobotModelError, match=r"missing in MuJoCo \['elbow'\], only in MuJoCo \['joint2'\]"):
        MujocoPlant(
            spec,
            joint_names=("joint1", "elbow"),
            name="two_link",
            source="test",
            realism=Realism.of(2),
            integrator="rk4",
            substeps=4,
            gravity=True,
            changes=_Changes(),
            nominal=arms["two_link"],
        )


def test_mjcf_servos_refused_or_replaced():
    with pytest.raises(
        RobotModelError, match=r"servo_yaw on shoulder_yaw \(position servo\).*--mjcf-actuators replace"
    ):
        MujocoPlant.from_mjcf(MJCF)
    plant = MujocoPlant.from_mjcf(MJCF, actuators="replace")
    e = plant.engine()
    assert plant.joint_names == ("shoulder_yaw", "shoulder_pitch", "elbow")
    assert e["replaced_servos"] == ["servo_yaw on shoulder_yaw", "servo_pitch on shoulder_pitch"]
    assert e["removed_force_clips_Nm"]["elbow"] == [-40.0, 40.0]  # gear 2 × ctrlrange ±20, and actuatorfrcrange
    np.testing.assert_allclose(plant.reference_q, [0.0, 0.6, -1.0])  # the 'home' keyframe
    q, v, tau = np.array([0.2, 0.5, -0.8]), np.array([0.3, -0.2, 0.1]), np.array([100.0, -60.0, 70.0])
    np.testing.assert_allclose(plant.inverse_dynamics(q, v, plant.forward_dynamics(q, v, tau)), tau, atol=1e-8)
    B = plant.B(q)
    np.testing.assert_allclose(B @ plant.mass_matrix(q), np.eye(3), atol=1e-9)
    locked = MujocoPlant.from_mjcf(MJCF, actuators="replace", lock=["elbow"])
    assert locked.joint_names == ("shoulder_yaw", "shoulder_pitch")


def test_missing_mujoco_is_one_clear_line(monkeypatch, arms):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(RobotModelError, match=r"needs the mujoco package: pip install \"pinadapt\[mujoco\]\""):
        MujocoPlant.from_robot(arms["two_link"])


def test_paper_case_1_on_both_engines(tmp_path):
    """`pinadapt run --plant mujoco` (paper's case 1, 1 kHz sampled) meets ±1°; both engines agree to rounding
    until the sliding-mode switching amplifies it (the loop is chaotic after ~0.1 s, not before)."""
    summaries, series = {}, {}
    for p in ("pinocchio", "mujoco"):
        out = tmp_path / p
        main(["run", "--plant", p, "--mode", "sampled", "--rate", "1000", "--no-figures", "--out", str(out)])
        summaries[p] = json.loads((out / "summary.json").read_text())
        series[p] = np.load(out / "timeseries.npz")
    s = summaries["mujoco"]
    assert s["met"] and max(s["max_abs_error_deg"]) < 1.0
    assert s["plant"] == "mujoco" and summaries["pinocchio"]["plant"] == "pinocchio"
    e = s["plant_engine"]
    assert e["version"] == mujoco.__version__ and e["timestep_s"] == pytest.approx(2.5e-4)
    assert e["integrator"] == "rk4" and e["substeps"] == 4
    assert e["realism"]["friction_loss_Nm"] == [0.0, 0.0] and s["model_mismatch"] is None
    a, b = series["pinocchio"], series["mujoco"]
    early = a["t"] <= 0.05
    np.testing.assert_allclose(b["q"][early], a["q"][early], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["max_abs_error_deg"], summaries["pinocchio"]["max_abs_error_deg"], atol=0.05)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_run_with_armature_and_damping_is_labelled_a_mismatch(arms, name):
    """Panda and UR5 with armature 0.1 and damping 1 run and report every setting (the paper's constants: the
    robot's own design is `pinadapt run`'s and costs a ψ fit, which this test does not need)."""
    from pinadapt.design.paper import paper_constants
    from pinadapt.studies.experiment import run_tracking

    robot = arms[name]
    choice = PlantChoice(kind="mujoco", armature=0.1, damping=1.0)
    run = run_tracking(
        robot=robot, constants=paper_constants(1.0), mode="sampled", rate_hz=1000.0, t_final=0.3, plant=choice
    )
    s = run.summary
    assert s["plant"] == "mujoco"
    assert s["plant_engine"]["realism"] == {
        "armature_kgm2": [0.1] * robot.m,
        "damping_Nms_rad": [1.0] * robot.m,
        "friction_loss_Nm": [0.0] * robot.m,
    }
    assert s["model_mismatch"].startswith("model-mismatch experiment: the design uses the Pinocchio model")
    assert s["completed"] and all(np.isfinite(s["max_abs_error_deg"]))


def test_cli_knobs_need_the_mujoco_plant(tmp_path, capsys):
    assert main(["run", "--damping", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plant mujoco" in err[0]
    assert main(["run", "--robot", str(MJCF), "--out", str(tmp_path / "o")]) == 2
    assert "--plant mujoco" in capsys.readouterr().err


def test_mjcf_only_arm_bounds_and_auto_design(capsys):
    """An arm given only as MJCF: `pinadapt bounds` and the auto design run on MuJoCo's own M(q) and bias,
    and the designed loop meets its bound on the MuJoCo plant (samples cut down to keep the test short)."""
    from pinadapt.design.auto import auto_design
    from pinadapt.plant.engines import load_robot
    from pinadapt.studies.experiment import run_tracking
    from pinadapt.trajectories.robot_defaults import default_setup

    small = ["--samples", "500", "--fit-samples", "400", "--held-out-samples", "400"]
    assert main(["bounds", "--robot", str(MJCF), *small, "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert b["definite"] == "positive" and b["b_lower_refined"] > 0 and b["psi_f"] is not None
    choice = PlantChoice(kind="mujoco", mjcf_actuators="replace")
    model = load_robot(str(MJCF), choice=choice)
    setup = default_setup(model)
    design = auto_design(
        robot=model, trajectory=setup.trajectory, bound_deg=1.0, samples=2000, fit_samples=600, held_out_samples=600
    )
    assert design.report.all_hold
    from pinadapt.control.sensing import Sensing

    run = run_tracking(  # the joint-space design in its own setting: the ideal sampled loop, two periods
        robot=model,
        constants=design.constants,
        setup=setup,
        plant=choice,
        mode="sampled",
        rate_hz=1000.0,
        sensing=Sensing.exact(),
        t_final=2.0 * float(setup.trajectory.period),
    )
    s = run.summary
    assert s["plant"] == "mujoco" and s["met"], s["max_abs_error_deg"]
    assert s["model_mismatch"] is None  # no knob: the plant is the design's model


def test_sweep_over_realism_on_mujoco(tmp_path):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        'plant = "mujoco"\nt_final_s = 0.4\nrates_hz = [1000.0]\n'
        "armature_kgm2 = [0.0, 0.2]\ndamping_Nms_rad = [0.0, 2.0]\nfriction_loss_Nm = [0.0, 1.0]\n"
    )
    out = tmp_path / "rows.csv"
    main(["sweep", "--n", "2", "--workers", "0", "--config", str(cfg), "--out", str(out)])
    rows = list(csv.DictReader(line for line in out.read_text().splitlines() if not line.startswith("#")))
    assert len(rows) == 2 and all(r["error"] == "" for r in rows)
    values = [float(r["friction_loss_Nm_joint2"]) for r in rows]
    assert all(0.0 <= v <= 1.0 for v in values) and values[0] != values[1]
    assert "armature_kgm2_joint1" in rows[0] and "damping_Nms_rad_joint2" in rows[0]


def test_sweep_realism_needs_mujoco():
    from pinadapt.errors import ConfigError
    from pinadapt.studies.sweep_config import SweepConfig

    with pytest.raises(ConfigError, match=r'damping_Nms_rad = \[0.0, 1.0\] needs plant = "mujoco"'):
        SweepConfig(damping_Nms_rad=(0.0, 1.0))


def test_rates_on_mujoco():
    from pinadapt.studies.rate_sweep import rate_sweep

    sweep = rate_sweep(rates=(1000.0,), t_final=0.3, plant=PlantChoice(kind="mujoco", damping=0.5))
    (row,) = sweep.rows
    assert row["plant"] == "mujoco" and "damping [0.5, 0.5]" in row["model_mismatch"]
    assert sweep.settings["plant"]["damping"] == 0.5


def test_compare_on_mujoco():
    from pinadapt.studies.compare import compare_controllers

    cmp = compare_controllers(
        plant=PlantChoice(kind="mujoco", damping=0.5), controllers=("pd",), t_final=0.2, demo=False
    )
    assert cmp.settings["plant"]["plant"] == "mujoco"
    assert cmp.settings["plant"]["realism"]["damping_Nms_rad"] == [0.5, 0.5]
    assert cmp.settings["model_mismatch"].startswith("model-mismatch experiment")
    assert {row["condition"] for row in cmp.rows} == {"nominal", "perturbed"}


def test_hold_adds_the_disturbance_at_each_step(arms):
    """simulate's disturbance τ_ext(t, q, q̇) reaches MuJoCo's steps: a constant one equals a larger held τ."""
    plant = MujocoPlant.from_robot(arms["two_link"])
    plant.set_hold(1e-3, 4)
    q, v, tau, extra = np.array([0.1, 0.2]), np.array([0.5, -0.3]), np.array([3.0, -2.0]), np.array([10.0, 5.0])
    with_d = plant.hold(q, v, tau, 0.0, lambda t, qq, vv: extra)
    np.testing.assert_allclose(with_d[1], plant.hold(q, v, tau + extra, 0.0)[1], atol=1e-12)
    assert not np.allclose(with_d[1], plant.hold(q, v, tau, 0.0)[1])


def test_record_a_mujoco_run_and_refuse_an_mjcf_only_one(tmp_path, capsys):
    """The recording draws the URDF's geometry (Pinocchio) at the MuJoCo run's joint angles; an MJCF-only arm
    has no URDF to draw: one line, exit 2, before the run."""
    page = tmp_path / "run.html"
    argv = ["run", "--plant", "mujoco", "--mode", "sampled", "--t-final", "0.2", "--window", "0.1", "0.2"]
    main([*argv, "--no-figures", "--out", str(tmp_path / "o"), "--record", str(page)])
    assert page.stat().st_size > 10_000 and "recorded" in capsys.readouterr().out
    bad = ["run", "--plant", "mujoco", "--robot", str(MJCF), "--record", str(tmp_path / "x.html")]
    assert main([*bad, "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "MJCF-only" in err[0] and not (tmp_path / "p").exists()
