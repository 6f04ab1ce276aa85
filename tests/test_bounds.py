"""b̲ over the workspace (Assumption 1): the paper's 0.152, batched eigenvalues, refinement, definiteness."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import closed_form_H
from scipy.optimize import minimize_scalar

from pinadapt.errors import AssumptionError, RobotModelError
from pinadapt.plant.bounds import estimate_b_bounds, robot_b_bounds, symmetric_part_eigenvalues
from pinadapt.plant.robot import RobotModel, shipped_urdf
from pinadapt.plant.workspace import box_workspace, per_sample, robot_input_matrices, robot_workspace


def _closed_form_b_lower() -> tuple[float, float]:
    """min over q2 of λ_min(H(q)⁻¹) for the closed form (86), and its argmin q2."""

    def lam(q2: float) -> float:
        return float(np.linalg.eigvalsh(np.linalg.inv(closed_form_H(np.array([0.0, q2]))))[0])

    grid = np.linspace(-np.pi, np.pi, 2001)
    q2 = grid[int(np.argmin([lam(a) for a in grid]))]
    res = minimize_scalar(lam, bracket=(q2 - 0.01, q2, q2 + 0.01), tol=1e-12)
    return float(res.fun), float(res.x)


def test_two_link_b_lower_is_the_papers_0_152(two_link):
    truth, q2_star = _closed_form_b_lower()
    b = robot_b_bounds(robot=two_link, samples=5000, seed=3)
    assert b.definite == "positive" and b.mu_sign == 1
    assert round(b.b_lower_refined, 5) == 0.15199 and round(b.b_lower_refined, 3) == 0.152
    assert abs(b.b_lower_refined - truth) < 1e-9
    assert abs(b.argmin_q[1] - q2_star) < 1e-4  # q2 = δ_e = 30°: the second link's centre of mass angle
    assert b.b_upper >= b.b_upper_sampled and b.b_upper == pytest.approx(b.eig_max, rel=1e-6)


def test_refinement_is_never_worse_and_finds_what_sampling_misses(two_link):
    truth, _ = _closed_form_b_lower()
    coarse = robot_b_bounds(robot=two_link, samples=30, seed=1)
    assert coarse.b_lower_sampled > truth + 1e-5  # 30 samples overestimate the minimum
    assert coarse.b_lower_refined <= coarse.b_lower_sampled
    assert abs(coarse.b_lower_refined - truth) < 1e-9
    unrefined = robot_b_bounds(robot=two_link, samples=30, seed=1, refine_starts=0)
    assert unrefined.b_lower_refined == unrefined.b_lower_sampled == coarse.b_lower_sampled


def test_batched_eigenvalues_equal_per_sample_eigvalsh():
    rng = np.random.default_rng(5)
    B = rng.normal(size=(64, 4, 4))  # not symmetric: only ½(B + Bᵀ) counts
    expected = np.stack([np.linalg.eigvalsh(0.5 * (b + b.T)) for b in B])
    np.testing.assert_allclose(symmetric_part_eigenvalues(B), expected, rtol=0, atol=1e-12)


def test_batched_input_matrices_equal_robot_B():
    panda = RobotModel.load("panda")
    Q = robot_workspace(panda).sample(20, np.random.default_rng(2))
    np.testing.assert_allclose(robot_input_matrices(panda)(Q), np.stack([panda.B(q) for q in Q]), atol=1e-12)


def test_indefinite_plant_is_reported_not_raised():
    ws = box_workspace([-np.pi, -np.pi], [np.pi, np.pi])
    b = estimate_b_bounds(input_matrices=per_sample(lambda q: np.diag([1.0, np.sin(q[1])])), workspace=ws, samples=500)
    assert b.definite == "indefinite" and b.mu_sign is None and b.b_lower_refined is None
    assert b.eig_min < 0 < b.eig_max
    with pytest.raises(AssumptionError, match=r"Assumption 1 fails.*smallest eigenvalue -"):
        b.require_definite()


def test_sign_change_missed_by_sampling_is_found_by_refinement():
    # ½(B+Bᵀ) loses definiteness only for |q1| < 0.01: 20 samples miss it, the local search does not
    ws = box_workspace([-1.0, -1.0], [1.0, 1.0])
    B = per_sample(lambda q: np.array([[q[0] ** 2 - 1e-4, 0.3], [-0.3, 1.0]]))
    sampled_only = estimate_b_bounds(input_matrices=B, workspace=ws, samples=20, seed=0, refine_starts=0)
    assert sampled_only.definite == "positive"
    b = estimate_b_bounds(input_matrices=B, workspace=ws, samples=20, seed=0)
    assert b.definite == "indefinite" and b.eig_min < 0
    assert abs(b.argmin_eig_q[0]) < 0.01


def test_negative_definite_gives_mu_sign_minus_one():
    ws = box_workspace([-np.pi, -np.pi], [np.pi, np.pi])
    B = per_sample(lambda q: -np.diag([2.0 + np.cos(q[0]), 1.0 + 0.5 * np.sin(q[1])]))
    b = estimate_b_bounds(input_matrices=B, workspace=ws, samples=200)
    assert b.definite == "negative" and b.mu_sign == -1
    assert b.b_lower_refined == pytest.approx(0.5, abs=1e-8) and b.b_upper == pytest.approx(3.0, abs=1e-8)


def test_continuous_joints_and_user_ranges(tmp_path):
    revolute, continuous = 'name="joint2" type="revolute"', 'name="joint2" type="continuous"'
    text = shipped_urdf("two_link").read_text().replace(revolute, continuous)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    robot = RobotModel.load(urdf)
    ws = robot_workspace(robot, ranges={"joint1": (-0.5, 0.5)})
    assert ws.sources == ("user range", "continuous joint: [-pi, pi]")
    assert ws.lower.tolist() == [-0.5, -np.pi] and ws.upper.tolist() == [0.5, np.pi]
    b = robot_b_bounds(robot=robot, samples=500, ranges={"joint1": (-0.5, 0.5)})
    assert round(b.b_lower_refined, 5) == 0.15199  # the (cos, sin) configuration path
    assert -0.5 <= b.argmin_q[0] <= 0.5
    with pytest.raises(RobotModelError, match=r"unknown joint.*elbow"):
        robot_workspace(robot, ranges={"elbow": (0.0, 1.0)})
