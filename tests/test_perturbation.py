"""Plant perturbations: the payload's inertia, viscous friction, the step torque; the nominal arm untouched."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt import DesignConstantError, PinadaptError
from pinadapt.plant.perturbation import Payload, Perturbation, StepDisturbance, last_link_mass, tool_point, with_payload
from pinadapt.studies.experiment import run_tracking


def test_a_point_mass_at_the_tool_adds_its_closed_form_inertia(two_link):
    # a point mass m at distance l2 = 0.8 m along link 2 (l1 = 1 m) adds to H(q) of (86):
    # m [[l1² + l2² + 2 l1 l2 cos q2, l2² + l1 l2 cos q2], [l2² + l1 l2 cos q2, l2²]]
    np.testing.assert_allclose(tool_point(two_link), [0.8, 0.0, 0.0])
    assert last_link_mass(two_link) == pytest.approx(2.0)
    m, l1, l2 = 1.5, 1.0, 0.8
    heavy = with_payload(two_link, Payload(m))
    for q in ([0.0, 0.0], [0.3, 1.1], [-2.0, -0.7]):
        c = np.cos(q[1])
        added = m * np.array([[l1**2 + l2**2 + 2 * l1 * l2 * c, l2**2 + l1 * l2 * c], [l2**2 + l1 * l2 * c, l2**2]])
        np.testing.assert_allclose(heavy.mass_matrix(q) - two_link.mass_matrix(q), added, atol=1e-12)
    assert two_link.model.inertias[2].mass == pytest.approx(2.0)  # the nominal model is a different object


def test_sphere_payload_adds_rotational_inertia(two_link):
    q = np.array([0.2, 0.5])
    point = with_payload(two_link, Payload(1.0, position_m=(0.5, 0.0, 0.0)))
    sphere = with_payload(two_link, Payload(1.0, position_m=(0.5, 0.0, 0.0), radius_m=0.1))
    extra = sphere.mass_matrix(q) - point.mass_matrix(q)  # 2/5 m r² about z, felt by both joints
    np.testing.assert_allclose(extra, np.full((2, 2), 0.4 * 0.01), atol=1e-12)


def test_friction_opposes_velocity_and_the_step_starts_at_t0(two_link):
    pert = Perturbation(friction_Nms_rad=(1.0, 3.0), step=StepDisturbance(0.5, (4.0, -2.0)))
    plant = pert.plant(two_link)
    q, v, tau = np.array([0.1, 0.4]), np.array([2.0, -1.0]), np.array([5.0, 1.0])
    np.testing.assert_allclose(
        plant.forward_dynamics(q, v, tau), two_link.forward_dynamics(q, v, tau - np.array([2.0, -3.0]))
    )
    step = pert.disturbance(2)
    assert step is not None
    np.testing.assert_array_equal(step(0.49, q, v), [0.0, 0.0])
    np.testing.assert_array_equal(step(0.5, q, v), [4.0, -2.0])
    assert pert.describe()["step"] == {"t0_s": 0.5, "torque_Nm": [4.0, -2.0]}


@pytest.mark.parametrize(
    "make,needle",
    [
        (lambda: Payload(-1.0), "payload mass_kg"),
        (lambda: Payload(1.0, radius_m=float("nan")), "radius_m"),
        (lambda: Payload(1.0, position_m=(1.0, 2.0)), "position_m"),
        (lambda: Perturbation(friction_Nms_rad=(1.0, -0.5)), r"friction_Nms_rad\[1\]"),
        (lambda: StepDisturbance(-0.1, (1.0, 1.0)), "t0_s"),
    ],
)
def test_bad_perturbations_name_the_value(make, needle):
    with pytest.raises(PinadaptError, match=needle) as info:
        make()
    assert isinstance(info.value, ValueError)


def test_wrong_joint_counts_are_caught(two_link):
    with pytest.raises(DesignConstantError, match="1 or 2 values"):
        Perturbation(friction_Nms_rad=(1.0, 2.0, 3.0)).plant(two_link)
    with pytest.raises(DesignConstantError, match="one per joint"):
        Perturbation(step=StepDisturbance(0.0, (1.0,))).disturbance(2)


def test_run_tracking_records_the_perturbation_and_the_controller_keeps_the_nominal_design(two_link):
    pert = Perturbation(payload=Payload(0.5), friction_Nms_rad=(0.5,), step=StepDisturbance(0.2, (10.0, 0.0)))
    kw = {"robot": two_link, "t_final": 0.4, "mode": "sampled", "rate_hz": 2000.0}
    base = run_tracking(**kw)
    run = run_tracking(perturbation=pert, **kw)
    p = run.summary["params"]
    assert p["perturbation"]["payload"]["mass_kg"] == 0.5 and p["perturbation"]["friction_Nms_rad"] == [0.5]
    assert p["simulation"]["disturbance"].startswith("step [10.0, 0.0]")
    assert p["controller"] == base.summary["params"]["controller"]
    after = run.result.t > 0.2  # the same controller on a different plant: the errors differ
    assert not np.allclose(run.result.e[after], base.result.e[after])
