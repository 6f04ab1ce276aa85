"""Kinova (three continuous joints, three revolute ones of ranges near 2π): a ψ_μ of the order of xArm7's.

Its default set-up used to oscillate about the midpoint of those wide ranges, π for every revolute joint:
the arm straight up, joint 1's axis collinear with the wrist's, where M(q) has a direction of almost no
inertia and B = M⁻¹ grows to 11,000 and changes fast across the tube, so the b̂ fit missed by ψ_μ = 2,525.
"""

from __future__ import annotations

import pytest

pytest.importorskip("example_robot_data")

from pinadapt.design.approximation import OperatingRegion, estimate_psi
from pinadapt.design.placement import default_networks
from pinadapt.plant.robot import RobotModel
from pinadapt.trajectories.robot_defaults import default_setup


def _psi_mu(name: str) -> float:
    robot = RobotModel.load(name)
    trajectory = default_setup(robot).trajectory
    networks = default_networks(trajectory)
    region = OperatingRegion.around(trajectory, networks)
    fit = estimate_psi(plant=robot, networks=networks, region=region, fit_samples=1000, held_out_samples=2000, seed=0)
    return float(fit.psi_mu)


@pytest.mark.wall(60)
def test_kinova_psi_mu_is_of_the_order_of_a_revolute_arm() -> None:
    kinova, xarm7 = _psi_mu("kinova"), _psi_mu("xarm7")
    assert kinova < 100.0  # was 2,525 (default samples), 3,462 with these
    assert kinova < 10.0 * xarm7
