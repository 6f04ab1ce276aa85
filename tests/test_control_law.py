"""The pure pieces of the law: S (8), v (10), S_1 (27), S_Φ (28), ρ (56), u_0 (53), the networks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinadapt.control import law
from pinadapt.control.error_metric import ErrorMetric, s1, s_phi
from pinadapt.control.layout import OutputLayout, manipulator_desired, manipulator_state
from pinadapt.control.networks import RBFLayer, StructuredMu


def test_error_metric_for_a_manipulator_is_edot_plus_lambda_e():
    lay = OutputLayout.manipulator(3)
    metric = ErrorMetric(lay, np.array([20.0, 30.0, 5.0]))
    rng = np.random.default_rng(1)
    q, qd = rng.normal(size=3), rng.normal(size=3)
    q_d, qd_d, qdd_d = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    S, v = metric.s_and_v(manipulator_state(q, qd), manipulator_desired(q_d, qd_d, qdd_d))
    e, ed = q - q_d, qd - qd_d
    np.testing.assert_allclose(S, ed + metric.lambdas * e)
    np.testing.assert_allclose(v, -qdd_d + metric.lambdas * ed)


def test_error_metric_for_relative_degree_three_is_the_binomial_expansion():
    # one output, r = 3: S = ë + 2λė + λ²e, v = -y_d''' + 2λë + λ²ė
    lay = OutputLayout((3, 1))
    metric = ErrorMetric(lay, np.array([4.0, 7.0]))
    x = np.array([1.0, 2.0, 3.0, 0.5])  # y1, y1', y1'', y2
    desired = np.array([[0.5, 1.0, 1.5, 9.0], [0.25, 11.0, 99.0, 99.0]])  # y2 row: y2d, y2d' (r=1), rest ignored
    S, v = metric.s_and_v(x, desired)
    e = np.array([0.5, 1.0, 1.5])
    assert S[0] == pytest.approx(e[2] + 8.0 * e[1] + 16.0 * e[0])
    assert v[0] == pytest.approx(-9.0 + 8.0 * e[2] + 16.0 * e[1])
    assert S[1] == pytest.approx(0.25)  # r = 1: S = e
    assert v[1] == pytest.approx(-11.0)  # v = -y_d'
    np.testing.assert_allclose(metric.error_bound(0.3), [0.3 / 16.0, 0.3])


def test_boundary_layer_functions():
    S = np.array([0.3, 0.4])  # ‖S‖ = 0.5
    assert s_phi(0.5, 0.3) == pytest.approx(0.2)
    assert s_phi(0.2, 0.3) == 0.0
    np.testing.assert_allclose(s1(S, 0.5, 0.3), S / 0.5)
    np.testing.assert_allclose(s1(S, 0.5, 1.0), S / 1.0)
    # continuity of S_1 at ‖S‖ = Φ
    np.testing.assert_allclose(s1(S, 0.5, 0.5), S / 0.5)


def test_rho_is_continuous_and_piecewise_linear():
    b, psi, D = 0.152, 0.01, 0.002
    assert law.rho(0.0, b, psi, D) == 1.0
    assert law.rho(b - psi - D, b, psi, D) == 1.0
    assert law.rho(b - psi, b, psi, D) == 0.0
    assert law.rho(b - psi - D / 2, b, psi, D) == pytest.approx(0.5)
    assert law.rho(-(b - psi - D / 2), b, psi, D) == pytest.approx(0.5)  # |μ̂|
    grid = np.linspace(0, 0.2, 20001)
    vals = np.array([law.rho(g, b, psi, D) for g in grid])
    assert np.max(np.abs(np.diff(vals))) <= (grid[1] - grid[0]) / D + 1e-12


def test_u0_stays_bounded_as_mu_hat_goes_to_zero_while_ce_blows_up():
    ubar, delta = -300.0, 0.002
    mus = np.concatenate([-np.logspace(-12, 1, 200), np.logspace(-12, 1, 200), [0.0]])
    u0 = np.array([law.u0(m, ubar, delta) for m in mus])
    assert np.all(np.abs(u0) <= abs(ubar) / (2 * math.sqrt(delta)) + 1e-9)
    assert law.u0(0.0, ubar, delta) == 0.0  # u -> 0 as μ̂ -> 0
    assert abs(law.u0_certainty_equivalence(1e-9, ubar)) > 1e10


def test_u_bar_is_61():
    S1 = np.array([0.6, 0.8])
    f_hat = np.array([1.0, -2.0])
    v = np.array([3.0, 4.0])
    got = law.u_bar(2.0, S1, f_hat, v, 20.0, 0.15, 0.1)
    want = -40.0 - (0.6 - 1.6) - (1.8 + 3.2) - 0.15 * 5.0 - 0.1 * math.sqrt(5.0)
    assert got == pytest.approx(want)


def test_structured_regressor_gives_se_b_se():
    rng = np.random.default_rng(3)
    layer = RBFLayer(rng.normal(size=(6, 3)), 0.7, inputs=np.array([0, 2, 4]))
    net = StructuredMu(layer, 3)
    theta = rng.normal(size=net.n_weights)
    x = rng.normal(size=6)
    S_e = rng.normal(size=3)
    S_e /= np.linalg.norm(S_e)
    mu_hat = theta @ net.regressor(x, x, S_e)
    B = net.b_hat(x, theta)
    assert mu_hat == pytest.approx(S_e @ B @ S_e)
    np.testing.assert_allclose(B, B.T)


def test_rbf_batch_matches_single():
    rng = np.random.default_rng(4)
    layer = RBFLayer(rng.normal(size=(5, 2)), np.array([0.3, 1.2]), inputs=np.array([1, 3]))
    Z = rng.normal(size=(7, 4))
    np.testing.assert_allclose(layer.features_batch(Z), np.stack([layer.features(z) for z in Z]), atol=1e-12)
    assert layer.features(np.array([0.0, *layer.centres[0][:1], 0.0, *layer.centres[0][1:]]))[0] == pytest.approx(1.0)
