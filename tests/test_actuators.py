"""Torques a real actuator can give: the drive model, the loop that knows what reached the arm,
the blended start, the conditioned design, and the run's torque figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinadapt.cli import main
from pinadapt.control.actuated import ActuatedLoop
from pinadapt.errors import DesignConstantError
from pinadapt.plant.actuators import ActuatorModel, actuator_model
from pinadapt.sim.torque import torque_metrics
from pinadapt.trajectories.base import paper_trajectory
from pinadapt.trajectories.blend import BlendedStart, MappedTrajectory


def test_the_drive_clips_effort_and_rate_and_passes_through_when_not_enforced():
    drive = actuator_model([10.0, 2.0])
    assert drive.rate.tolist() == [100.0, 20.0]  # default 10 x effort per second
    tau = drive.apply(np.array([50.0, -50.0]), np.zeros(2), 1e-3)
    assert tau.tolist() == pytest.approx([0.1, -0.02])  # R T per sample
    tau = drive.apply(np.array([50.0, -50.0]), np.array([9.99, -1.99]), 1e-3)
    assert tau.tolist() == [10.0, -2.0]  # then the effort clip
    free = ActuatorModel(drive.effort, drive.rate, enforced=False)
    assert free.apply(np.array([50.0, -50.0]), np.zeros(2), 1e-3).tolist() == [50.0, -50.0]
    assert free.describe()["enforced"] is False
    with pytest.raises(DesignConstantError):
        actuator_model([10.0, np.inf])


class _Law:
    """A digital law that asks for a fixed torque and moves its weights every step."""

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)
        self.weights = np.zeros(1)
        self.last = None
        self.seen = []

    def _step(self, x, desired):
        self.seen.append((x.copy(), desired.copy()))
        self.weights += 1.0
        return self.u.copy()

    def describe(self):
        return {}


def test_the_loop_sends_only_torques_the_drive_can_give_and_freezes_adaptation_while_limited():
    law = _Law([100.0, 0.001])
    loop = ActuatedLoop(law, sample_time=1e-3, effort=[10.0, 10.0], rate=[1000.0, 1000.0])
    x, d = np.zeros(4), np.zeros((2, 3))
    out = [loop.step(0.0, x, d) for _ in range(30)]
    steps = np.diff(np.vstack([np.zeros(2), *out]), axis=0)
    assert np.abs(steps).max() <= 1.0 + 1e-12 and np.abs(out).max() <= 10.0  # R T = 1 N·m, E = 10 N·m
    assert out[-1].tolist() == pytest.approx([10.0, 0.001])
    assert law.weights[0] == 0.0  # joint 1 was limited every step: no update kept
    free = _Law([100.0, 0.0])
    loop = ActuatedLoop(free, sample_time=1e-3, effort=[10.0, 10.0], rate=[1000.0, 1000.0], adaptation="free")
    loop.step(0.0, x, d)
    assert free.weights[0] == 1.0


def test_the_rate_limit_shortens_the_step_along_the_command_instead_of_turning_it():
    """Per-joint clipping of (100, 1) N·m at R T = 1 N·m would send (1, 1): another direction. The drive model
    sends (1, 0.01), the commanded increment scaled by one factor, every joint within its own rate step."""
    law = _Law([100.0, 1.0])
    loop = ActuatedLoop(law, sample_time=1e-3, effort=[500.0, 500.0], rate=[1000.0, 1000.0])
    tau = loop.step(0.0, np.zeros(4), np.zeros((2, 3)))
    assert tau.tolist() == pytest.approx([1.0, 0.01])
    # the compiled controller step (ArmController's) applies the same rule: pinadapt.control._numba_loop.arm_step,
    # checked equal to this path over closed loops in tests/test_controller_object.py


def test_the_loop_maps_state_and_reference_into_z_and_the_torque_back():
    P = np.array([[2.0, 0.5], [0.5, 1.0]])
    law = _Law([1.0, -1.0])
    loop = ActuatedLoop(law, sample_time=1e-3, effort=[1e3, 1e3], rate=[1e9, 1e9], scale=P)
    x = np.array([0.1, 0.2, 0.3, 0.4])
    d = np.arange(6.0).reshape(2, 3)
    tau = loop.step(0.0, x, d)
    xz, dz = law.seen[0]
    np.testing.assert_allclose(xz[0::2], P @ x[0::2])
    np.testing.assert_allclose(xz[1::2], P @ x[1::2])
    np.testing.assert_allclose(dz, P @ d)
    np.testing.assert_allclose(tau, P @ np.array([1.0, -1.0]))


def test_the_gain_estimator_learns_from_the_applied_torque(two_link):
    from pinadapt.control.controller import RobustAdaptiveController
    from pinadapt.control.digital import DigitalController
    from pinadapt.control.layout import OutputLayout
    from pinadapt.design.paper import paper_constants
    from pinadapt.design.placement import default_networks

    ctl = RobustAdaptiveController(
        paper_constants(1.0), default_networks(paper_trajectory()), OutputLayout.manipulator(2)
    )
    digital = DigitalController(ctl, 1e-3)
    loop = ActuatedLoop(digital, sample_time=1e-3, effort=[500.0, 500.0], rate=[5000.0, 5000.0])
    d = paper_trajectory().sample(0.0)
    x = np.array([0.1, 0.0, -0.1, 0.0])  # off the trajectory: the law asks for a large torque
    tau = loop.step(0.0, x, d)
    assert np.abs(tau).max() <= 5.0 + 1e-12  # 5 N·m per sample at 1 kHz
    np.testing.assert_array_equal(digital.estimator._hist[2], tau)  # what B̂ was told was applied


def test_blended_start_starts_at_the_measured_state_and_joins_the_trajectory():
    base = paper_trajectory()
    q0, v0 = np.array([0.01, -0.02]), np.array([0.1, 0.0])
    r = BlendedStart(base, q0, v0, 0.8)
    s0 = r.sample(0.0)
    np.testing.assert_allclose(s0[:, 0], q0)
    np.testing.assert_allclose(s0[:, 1], v0)
    np.testing.assert_allclose(s0[:, 2], 0.0, atol=1e-12)
    for t in (0.8 - 1e-7, 0.8, 1.3):  # r, ṙ, r̈ continuous at the end of the blend, y_d after it
        np.testing.assert_allclose(r.sample(t), base.sample(t), atol=1e-5)
    # the derivatives are consistent: finite differences of r agree with ṙ
    h = 1e-6
    fd = (r.sample(0.3 + h)[:, 0] - r.sample(0.3 - h)[:, 0]) / (2 * h)
    np.testing.assert_allclose(fd, r.sample(0.3)[:, 1], rtol=1e-6, atol=1e-8)
    P = np.array([[2.0, 0.0], [0.0, 3.0]])
    np.testing.assert_allclose(MappedTrajectory(base, P).sample(0.2), P @ base.sample(0.2))


def test_torque_metrics_measure_rate_and_chatter():
    t = np.arange(6) * 1e-3
    tau = np.array([[0.0], [1.0], [0.0], [1.0], [0.0], [1.0]])  # a zig-zag of swing 1
    tm = torque_metrics(t, tau, window=(0.0, 1.0), effort=[10.0], rate=[2000.0], enforced=True)
    assert tm["peak_torque_over_effort"] == [0.1]
    assert tm["peak_torque_rate_over_limit"] == [pytest.approx(0.5)]  # 1 N·m per ms = 1000 N·m/s
    assert tm["chatter_over_effort"] == [pytest.approx(0.2)]  # |τ+ - 2τ + τ-| = 2 = twice the swing


def test_the_conditioned_design_is_feasible_on_z1_and_conditions_the_gain():
    from pinadapt.design.conditioned import conditioned_design
    from pinadapt.plant.robot import RobotModel
    from pinadapt.trajectories.robot_defaults import default_setup

    robot = RobotModel.load("z1", lock=["jointGripper"])
    d = conditioned_design(robot=robot, trajectory=default_setup(robot).trajectory, bound_deg=1.0)
    assert d.report.all_hold and d.sampled is not None and d.sampled.feasible
    assert d.b_lower > 3 * d.approximation.psi_mu  # step (1), which fails without the scaling
    assert d.b_upper / d.b_lower < 0.05 * (d.b_upper_unscaled / d.b_lower_unscaled)
    np.testing.assert_allclose(d.scale @ d.scale, d.mean_mass, rtol=1e-10)
    assert d.guaranteed_bound_deg.shape == (6,)
    # the bound rule "auto": the per-joint guarantee would ask the light wrist's drive for a torque rate
    # beyond (R3), so the design falls back to "sqrt", whose torque rate the drive can give
    assert d.bound_rule == "auto" and d.rule_used == "sqrt"
    first = d.candidates[0]
    assert first["rule"] == "guaranteed" and not first["drive_rate_holds"] and first["drive_rate_ratio_max"] > 0.5
    assert d.drive_ratio is not None and d.drive_ratio.max() <= d.drive_kappa == 0.5
    assert d.to_dict()["bound_rule_used"] == "sqrt" and d.to_dict()["drive_rate_holds"] is True
    # at 5 kHz the rate rule shrinks Φ and grows k_s: (R3) passes the per-joint guarantee, the drive's
    # bandwidth (R4) does not (measured: that design misses ±1° behind the drive), and "sqrt" is kept
    d5 = conditioned_design(robot=robot, trajectory=default_setup(robot).trajectory, bound_deg=1.0, rate_hz=5000.0)
    g5 = d5.candidates[0]
    assert d5.rule_used == "sqrt" and g5["rule"] == "guaranteed" and not g5["drive_rate_holds"]
    assert g5["drive_bandwidth_ratio_max"] > 0.5 == d5.drive_kappa


def test_the_drive_rate_condition_is_the_k_s_torque_rate_of_the_lambda_edot_part():
    from pinadapt.design.conditioned import drive_rate_ratio
    from pinadapt.design.paper import paper_constants

    c = paper_constants(1.0).replace(Phi=0.1, lambdas=(20.0, 40.0), k_s=50.0)
    P = np.array([[2.0, 0.0], [0.0, 0.5]])
    # ‖P_i‖ (k_s / b̲) max λ Φ / R_i with b̲ = 0.25, R = [400, 100] N·m/s
    got = drive_rate_ratio(c, P, 0.25, [400.0, 100.0])
    np.testing.assert_allclose(got, [2.0 * 200.0 * 40.0 * 0.1 / 400.0, 0.5 * 200.0 * 40.0 * 0.1 / 100.0])
    assert drive_rate_ratio(c, P, 0.25, np.inf).tolist() == [0.0, 0.0]  # no rate limit, no demand on it
    with pytest.raises(ValueError, match="rate_limit"):
        drive_rate_ratio(c, P, 0.25, [400.0, 0.0])


def test_the_drive_bandwidth_condition_compares_the_drive_slew_with_the_feedback():
    from pinadapt.design.conditioned import drive_bandwidth_ratio
    from pinadapt.design.paper import paper_constants

    c = paper_constants(1.0).replace(k_s=50.0)
    P = np.array([[2.0, 0.0], [0.0, 0.5]])
    # k_s ‖P_i‖ ψ_f / (b̲ R_i) with ψ_f = 3 rad/s², b̲ = 0.25, R = [400, 100] N·m/s
    got = drive_bandwidth_ratio(c, P, 0.25, 3.0, [400.0, 100.0])
    np.testing.assert_allclose(got, [50.0 * 2.0 * 3.0 / 0.25 / 400.0, 50.0 * 0.5 * 3.0 / 0.25 / 100.0])
    with pytest.raises(ValueError, match="rate_limit"):
        drive_bandwidth_ratio(c, P, 0.25, 3.0, [400.0, -1.0])


def test_run_json_reports_torque_figures_and_limits(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["run", "--mode", "sampled", "--rate", "1000", "--perturb-start", "1e-6", "--seed", "4"]
    assert main([*argv, "--no-figures", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["actuator_limits"] == {"effort_Nm": [500.0, 500.0], "rate_Nm_per_s": [5000.0, 5000.0], "enforced": True}
    assert s["met"] and max(s["max_abs_error_deg"]) <= 1.0
    assert max(s["peak_torque_over_effort"]) <= 1.0 and max(s["peak_torque_rate_over_limit"]) <= 1.0 + 1e-9
    assert max(s["chatter_over_effort"]) <= 5e-3  # ≤ 0.5 % of effort in the window, in the real loop
    act = s["params"]["actuated"]
    assert act["conditioning"] == "congruence"
    start = s["start_perturbation"]
    assert start["perturb_start_rad"] == 1e-6 and start["seed"] == 4
    assert act["q0_rad"] == start["q0_rad"] and start["q0_rad"] != [0.0, 0.0]  # the run started from the drawn q0
    assert json.loads((out / "summary.json").read_text())["chatter_over_effort"] == s["chatter_over_effort"]


def test_no_actuator_limits_is_said_in_every_output(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["run", "--mode", "sampled", "--rate", "1000", "--no-actuator-limits", "--t-final", "0.3"]
    main([*argv, "--window", "0.2", "0.3", "--out", str(out)])
    report = capsys.readouterr().out
    assert "actuator limits NOT enforced" in report
    s = json.loads((out / "summary.json").read_text())
    assert s["actuator_limits"]["enforced"] is False and "unlimited" in s["actuator_limits"]["note"]
    assert (out / "torque.png").exists()


def test_the_table_function_measures_rows_and_renders_markdown():
    from pinadapt.studies.actuator_table import ARMS, actuator_table

    table = actuator_table(
        [a for a in ARMS if a.key == "two_link_case1"], starts=2, variants=("ideal",), processes=1, continuous=False
    )
    rows = {r["law"]: r for r in table.rows}
    assert set(rows) == {"adaptive", "fixed_gain"}
    a = rows["adaptive"]
    assert a["starts"] == 2 and a["met"] == 2 and a["max_abs_error_deg"]["worst"] <= 1.0
    assert a["peak_torque_rate_over_limit"]["worst"] <= 1.0 + 1e-9 and a["chatter_over_effort"]["worst"] <= 1e-3
    md = table.markdown()
    assert "two-link, paper's case 1" in md and "| arm | law | loop |" in md


def test_compare_runs_every_law_behind_the_same_drive_with_the_conditioned_pair():
    from pinadapt.studies.compare import compare_controllers

    cmp = compare_controllers(mode="sampled", controllers=("pd",), demo=False)
    keys = {r["controller"] for r in cmp.rows}
    assert keys == {"pd", "robust_adaptive_z", "fixed_gain_z"}
    assert cmp.settings["loop"]["actuator_limits"]["enforced"] is True
    for r in cmp.rows:  # no law gets a torque the drive cannot give
        assert max(r["peak_torque_over_effort"]) <= 1.0 + 1e-9
        assert max(r["peak_torque_rate_over_limit"]) <= 1.0 + 1e-9
    nominal = {r["controller"]: r for r in cmp.rows if r["condition"] == "nominal"}
    assert nominal["robust_adaptive_z"]["met"]  # the controller of `pinadapt run`, ten periods
    # its fixed-gain part (the learning off) ends worse: the learning pays
    assert max(nominal["fixed_gain_z"]["max_abs_error_deg"]) > max(nominal["robust_adaptive_z"]["max_abs_error_deg"])


def test_every_loop_is_limited_unless_the_limits_are_removed_by_name(two_link, closed_form_plant):
    """simulate() and run_tracking() apply the arm's effort and rate limits by default; unlimited only when asked."""
    from pinadapt.control.controller import RobustAdaptiveController
    from pinadapt.control.layout import OutputLayout
    from pinadapt.design.paper import paper_constants
    from pinadapt.design.placement import default_networks
    from pinadapt.errors import ConfigError
    from pinadapt.sim.simulate import simulate
    from pinadapt.studies.experiment import run_tracking

    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    kw = {"controller": ctl, "trajectory": traj, "t_final": 0.05, "mode": "sampled", "rate_hz": 1000.0}
    limited = simulate(plant=two_link, blend_s=0.0, **kw)  # from q = 0, 30° and 45° off q_d(0): the law asks kN·m
    assert limited.info["actuator_limits"]["enforced"] is True
    assert limited.info["actuator_limits"]["effort_Nm"] == two_link.effort_limit.tolist()
    du = np.abs(np.diff(np.vstack([np.zeros(2), limited.u]), axis=0))
    assert du.max() <= 5000.0 * 1e-3 * (1 + 1e-9)  # 10 × 500 N·m per second, one 1 ms sample
    free = simulate(plant=two_link, blend_s=0.0, actuators=False, **kw)
    assert free.info["actuator_limits"]["enforced"] is False and np.abs(np.diff(free.u, axis=0)).max() > 100.0
    with pytest.raises(ConfigError, match="has no effort_limit"):
        simulate(plant=closed_form_plant, **kw)  # a plant without limits: say which drive, or False
    with pytest.raises(DesignConstantError, match="False in continuous mode"):
        run_tracking(robot=two_link, mode="continuous", t_final=0.05)
    assert run_tracking(robot=two_link, t_final=0.05).summary["actuator_limits"]["enforced"] is True
