"""The sampled-data rule (R1)-(R2), the tube bounds and the incremental gain estimator, as pure functions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pinadapt import DesignConstantError, OutputLayout, paper_constants, paper_trajectory
from pinadapt.control.gain_estimator import IncrementalGainEstimator
from pinadapt.control.networks import RBFLayer
from pinadapt.design.sampled import (
    TubeBounds,
    check_sampled,
    kantorovich_ratio,
    lambda_max,
    min_rate_hz,
    phi_min,
    sampled_design,
    tube_bounds,
)

# the paper's two-link arm on its trajectory (test_tube_bounds_of_the_two_link_arm checks these)
TWO_LINK = TubeBounds(b_lower=0.15199, b_upper=7.6601, f_max=94.470, qdd_max=37.265)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.05, 1.0), st.floats(1.0, 80.0), st.floats(0.0, math.pi))
def test_kantorovich_ratio_is_the_largest_gain_amplification(lo, ratio, angle):
    # ‖B s‖/(sᵀBs) over unit s, for a symmetric B with eigenvalues lo, lo*ratio, never exceeds ρ_B, and reaches it
    R = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    B = R @ np.diag([lo, lo * ratio]) @ R.T
    a = np.linspace(0.0, math.pi, 20001)
    s = np.stack([np.cos(a), np.sin(a)])
    amp = np.linalg.norm(B @ s, axis=0) / np.einsum("ij,ij->j", s, B @ s)
    rho = kantorovich_ratio(lo, lo * ratio)
    assert amp.max() <= rho * (1 + 1e-9)
    assert amp.max() >= rho * (1 - 1e-4)


def test_tube_bounds_of_the_two_link_arm(two_link):
    b = tube_bounds(two_link, paper_trajectory())
    assert b.b_lower == pytest.approx(0.152, abs=5e-4)  # the paper's b̲ (Section 4)
    assert b.b_upper == pytest.approx(TWO_LINK.b_upper, rel=1e-3)
    assert b.f_max == pytest.approx(TWO_LINK.f_max, rel=1e-3)
    assert b.qdd_max == pytest.approx(4 * math.pi**2 * math.hypot(math.radians(30), math.radians(45)), rel=1e-6)


def test_phi_min_is_linear_in_the_sample_time_and_lambda_max_inverse():
    kw = {"ks_phi": 6.0, "sigma_v": 0.15, "sigma_f": 0.15}
    assert phi_min(500.0, TWO_LINK, **kw) == pytest.approx(2 * phi_min(1000.0, TWO_LINK, **kw))
    assert lambda_max(500.0, TWO_LINK, sigma_v=0.15) == pytest.approx(lambda_max(1000.0, TWO_LINK, sigma_v=0.15) / 2)
    # a well-conditioned plant (b̄ = b̲) needs a much thinner layer than the two-link arm (b̄/b̲ ≈ 50)
    flat = TubeBounds(b_lower=1.0, b_upper=1.0, f_max=94.47, qdd_max=37.26)
    assert phi_min(1000.0, flat, **kw) < 0.5 * phi_min(1000.0, TWO_LINK, **kw)


def test_design_keeps_the_paper_at_5khz_and_widens_the_layer_at_1khz():
    c1 = paper_constants(1.0)
    at5 = sampled_design(c1, m=2, rate_hz=5000.0, bounds=TWO_LINK)
    assert at5.feasible and at5.constants == c1
    at1 = sampled_design(c1, m=2, rate_hz=1000.0, bounds=TWO_LINK)
    c = at1.constants
    assert at1.feasible and not at1.warnings
    assert c.Phi == pytest.approx(at1.phi_min) and c.Phi > c1.Phi
    assert c.Phi / c.lambdas == pytest.approx(c1.Phi / c1.lambdas)  # the guaranteed bound is kept
    assert c.k_s * c.Phi == pytest.approx(c1.k_s * c1.Phi)  # and (78a)'s margin
    assert at1.loop_gain_T == pytest.approx(1.0) and at1.lambda_gain_T <= 1.0


def test_infeasible_rate_warns_with_the_lowest_feasible_rate():
    c1 = paper_constants(1.0)
    lowest = min_rate_hz(c1.Phi / c1.lambdas, TWO_LINK, ks_phi=c1.k_s * c1.Phi, sigma_v=0.15, sigma_f=0.15)
    assert 400.0 < lowest < 600.0
    assert sampled_design(c1, m=2, rate_hz=lowest * 1.01, bounds=TWO_LINK).feasible
    bad = sampled_design(c1, m=2, rate_hz=lowest * 0.99, bounds=TWO_LINK)
    assert not bad.feasible
    assert any("(R2)" in w for w in bad.warnings)
    assert f"~{lowest:.0f} Hz" in bad.warnings[-1]
    # a tighter bound needs a faster loop
    c2 = paper_constants(0.5)
    assert min_rate_hz(c2.Phi / c2.lambdas, TWO_LINK, ks_phi=c2.k_s * c2.Phi, sigma_v=0.15, sigma_f=0.15) > lowest


def test_check_flags_the_paper_constants_at_1khz_only():
    c1 = paper_constants(1.0)
    warn = check_sampled(c1, m=2, rate_hz=1000.0, bounds=TWO_LINK)
    assert len(warn) == 1 and warn[0].startswith("(R1)") and "Phi_min" in warn[0]
    assert check_sampled(c1, m=2, rate_hz=5000.0, bounds=TWO_LINK) == []


def test_bad_bounds_name_the_value():
    with pytest.raises(DesignConstantError, match="b_upper"):
        TubeBounds(b_lower=1.0, b_upper=0.5, f_max=1.0, qdd_max=1.0)
    with pytest.raises(DesignConstantError, match="rate_hz"):
        phi_min(0.0, TWO_LINK, ks_phi=6.0, sigma_v=0.15, sigma_f=0.15)


def _estimator(T=1e-3, **kw):
    layer = RBFLayer(centres=np.array([[0.0], [1.0]]), sigma=np.array([0.3]), inputs=np.array([0]))
    return IncrementalGainEstimator(layer, OutputLayout.manipulator(2), T, **kw)


def test_estimator_learns_B_from_increments_whatever_f_is():
    """Synthetic sampled plant a = f + B u with a large drift f: B̂ converges to B, f is never needed."""
    T = 1e-3
    est = _estimator(T)
    B = np.array([[0.8, -1.7], [-1.7, 4.5]])  # M⁻¹ of the two-link arm at q2 ≈ 0.8 rad
    rng = np.random.default_rng(1)
    q, qd = np.array([0.5, 0.2]), np.zeros(2)
    for k in range(3000):
        x = np.array([q[0], qd[0], q[1], qd[1]])
        est.update(x)
        u = 50.0 * rng.standard_normal(2)  # alternating torques, as when the ZOH loop chatters
        est.applied(u)
        f = np.array([40.0 * math.sin(3 * k * T), -85.0 + 10 * k * T])  # smooth, large, unknown
        qd = qd + T * (f + B @ u)
    np.testing.assert_allclose(est.b_hat(np.array([0.5, 0.0, 0.2, 0.0])), B, atol=0.05)
    s = np.array([0.6, 0.8])
    assert est.mu(np.array([0.5, 0.0, 0.2, 0.0]), s) == pytest.approx(s @ B @ s, abs=0.05)


def test_estimator_stays_finite_for_huge_increments_and_rejects_bad_settings():
    est = _estimator()
    for k in range(50):
        est.update(np.array([0.5, 1e6 * (-1) ** k, 0.0, -1e6 * (-1) ** k]))
        est.applied(np.array([1e9, -1e9]) * (-1) ** k)
    assert np.all(np.isfinite(est.theta))
    with pytest.raises(DesignConstantError, match="step"):
        _estimator(step=2.0)
    with pytest.raises(DesignConstantError, match="du_ref"):
        _estimator(du_ref=0.0)
