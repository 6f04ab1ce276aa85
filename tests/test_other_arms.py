"""Arms other than the paper's: a 3-link URDF the package does not ship, UR5 and Panda, with gravity.

The 3-link arm goes through the user's path on the command line: `pinadapt bounds` → `pinadapt design`
→ `pinadapt run` with exactly those constants. UR5 and Panda run the library's default chain for a
short time (the full 4 s runs are in the README, section "Other arms").
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinadapt.cli import main

DESIGN_OPTIONS = {
    "delta_mu": "--delta-mu",
    "Delta": "--Delta",
    "Phi": "--phi",
    "lambdas": "--lambda",
    "k_s": "--k-s",
    "sigma_v": "--sigma-v",
    "sigma_f": "--sigma-f",
    "sigma_mu": "--sigma-mu",
}


def planar_urdf(masses=(0.5, 0.4, 0.2), lengths=(0.5, 0.4, 0.3), effort=(40.0, 20.0, 8.0)) -> str:
    """A 3-link arm in a vertical plane (joint axes along y, gravity along -z): each link a uniform rod."""
    links = [
        '<link name="base"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
    ]
    joints, parent, offset = [], "base", 0.0
    for i, (m, length, e) in enumerate(zip(masses, lengths, effort, strict=True)):
        inertia = m * length**2 / 12 + 1e-4
        links.append(
            f'<link name="link{i + 1}"><inertial><origin xyz="{length / 2} 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="1e-4" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial></link>'
        )
        joints.append(
            f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/><child link="link{i + 1}"/>'
            f'<origin xyz="{offset} 0 0"/><axis xyz="0 1 0"/>'
            f'<limit lower="-2.5" upper="2.5" effort="{e}" velocity="3"/></joint>'
        )
        parent, offset = f"link{i + 1}", length
    return '<?xml version="1.0"?>\n<robot name="planar3">\n' + "\n".join(links + joints) + "\n</robot>\n"


def test_a_three_link_urdf_goes_through_bounds_design_and_run(tmp_path, capsys):
    urdf = tmp_path / "planar3.urdf"
    urdf.write_text(planar_urdf())
    assert main(["bounds", "--robot", str(urdf), "--samples", "20000", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert (b["dof"], b["joint_names"], b["definite"]) == (3, ["joint1", "joint2", "joint3"], "positive")
    assert b["b_lower_refined"] > 3 * b["psi_mu"]  # step (1) holds over the default tube
    estimates = ["--b-lower", str(b["b_lower_refined"]), "--psi-f", str(b["psi_f"]), "--psi-mu", str(b["psi_mu"])]
    assert main(["design", *estimates, "--dof", "3", "--bound", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["all_hold"]
    chosen = [str(v) for name, flag in DESIGN_OPTIONS.items() for v in (flag, d["constants"][name])]
    out = tmp_path / "run"
    ideal = ["--mode", "continuous", "--no-actuator-limits"]  # the design chain of the paper, in its own setting
    code = main(
        ["run", "--robot", str(urdf), *ideal, *estimates, *chosen, "--saturate", "--no-figures", "--out", str(out)]
    )
    s = json.loads((out / "summary.json").read_text())
    assert code == 0 and s["met"] and s["robot"] == "planar3"
    assert s["window_s"] == [2.0, 4.0] and max(s["max_abs_error_deg"]) <= 1.0
    src = s["params"]["constants_source"]
    for name, flag in DESIGN_OPTIONS.items():
        assert src[name] == {"value": d["constants"][name], "source": f"option {flag}"}
    for name, key in (("b_lower", "b_lower_refined"), ("psi_f", "psi_f"), ("psi_mu", "psi_mu")):
        assert src[name]["value"] == b[key] and src[name]["source"].startswith(f"option --{name.replace('_', '-')} (")
    # which joint is which, in what units
    assert [j["name"] for j in s["joints"]] == ["joint1", "joint2", "joint3"]
    assert [(j["index"], j["x_index_q"], j["x_index_qdot"]) for j in s["joints"]] == [(1, 0, 1), (2, 2, 3), (3, 4, 5)]
    assert s["state_layout"].startswith("x = [q_1, qdot_1, q_2, qdot_2") and s["units"]["torque"] == "N*m"
    torque = s["torque"]
    assert torque["saturate"] and torque["effort_limit_Nm"] == [40.0, 20.0, 8.0]
    assert all(0.0 <= f <= 1.0 for f in torque["saturated_fraction"])
    assert all(p <= lim + 1e-9 for p, lim in zip(torque["peak_Nm"], torque["effort_limit_Nm"], strict=True))
    assert s["params"]["trajectory"]["kind"] == "sinusoid" and "torque the motion needs" in str(
        s["params"]["trajectory_check"]
    )
    report = capsys.readouterr().out
    assert "per joint (x = [q_1, q̇_1, ..., q_m, q̇_m] in rad, rad/s; τ in N·m; errors in deg)" in report
    assert "1 joint1" in report and "spec MET" in report


def test_saturation_is_counted_per_joint(tmp_path):
    from pinadapt.plant.robot import RobotModel
    from pinadapt.studies.experiment import run_tracking

    urdf = tmp_path / "planar3.urdf"
    urdf.write_text(planar_urdf())
    robot = RobotModel.load(urdf)
    run = run_tracking(  # 0.3 rad off q_d(0); continuous mode, clipped at the effort limits
        robot=robot, q0=np.zeros(3), t_final=0.4, saturate=True, blend_s=0.0, mode="continuous", actuators=False
    )
    sat = run.summary["torque"]["saturated_fraction"]
    assert sat[0] > 0.0  # the transient from rest pushes joint 1 onto its 40 N·m limit
    u = run.result.u
    peak = np.abs(u).max(axis=0)
    assert peak[0] == pytest.approx(robot.effort_limit[0], abs=1e-9) and np.all(peak <= robot.effort_limit + 1e-9)
    at_limit = np.mean(np.abs(u) >= robot.effort_limit * (1 - 1e-12), axis=0)
    assert sat == pytest.approx(at_limit.tolist())
    assert run.summary["operating_region"]["inside_throughout"] is False  # the start is outside the tube


@pytest.mark.parametrize("name,dof", [("ur5", 6), ("panda", 7)])
def test_ur5_and_panda_track_from_zero_weights_with_gravity(name, dof):
    from pinadapt.studies.experiment import run_tracking

    run = run_tracking(robot=name, t_final=0.5, window=(0.25, 0.5), blend_s=0.0, mode="continuous", actuators=False)
    s = run.summary
    assert s["dof"] == dof and len(s["joints"]) == dof and s["params"]["controller"]["initial_weights"] == "zero"
    assert s["robot_model"]["gravity_m_s2"] == [0.0, 0.0, -9.81]
    design = s["params"]["design"]["procedure"]
    assert design["all_hold"] and s["params"]["constants_source"]["psi_mu"]["source"].startswith("least-squares")
    assert s["met"], s["max_abs_error_deg"]  # measured: UR5 0.85°, Panda 0.91° in [0.25, 0.5] s
    assert max(p or 0.0 for p in s["torque"]["peak_over_limit"]) < 1.0  # inside the effort limits


def test_the_three_link_urdf_gets_the_per_joint_guarantee_within_the_drive_rate(tmp_path):
    """The light third link: "auto" takes the tightest rule whose torque rate the drive can give (R3)."""
    from pinadapt.design.conditioned import conditioned_design
    from pinadapt.plant.robot import RobotModel
    from pinadapt.trajectories.robot_defaults import default_setup

    urdf = tmp_path / "planar3.urdf"
    urdf.write_text(planar_urdf())
    robot = RobotModel.load(urdf)
    d = conditioned_design(robot=robot, trajectory=default_setup(robot).trajectory, bound_deg=1.0, rate_hz=1000)
    assert d.rule_used == "guaranteed" and len(d.candidates) == 1
    assert d.drive_ratio is not None and d.drive_ratio.max() <= d.drive_kappa  # (R3) holds on every joint
    np.testing.assert_allclose(d.rate_limit, [400.0, 200.0, 80.0])  # 10 × the URDF's effort per second
    assert d.error_gains.max() > 10.0  # the light third link: c_3 = √((D⁻¹)_33) is large
    assert np.all(d.guaranteed_bound_deg <= 1.0 + 1e-9)  # c_i Φ/λ <= b on every joint (it was 4.8° on joint 3)
    assert d.sampled is not None and d.sampled.feasible and d.report.all_hold
