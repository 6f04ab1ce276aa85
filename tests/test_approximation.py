"""ψ_f, ψ_μ (Assumption 5) by a held-out least-squares fit, and the fitted weights as a warm start."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt import (
    OperatingRegion,
    OutputLayout,
    RobustAdaptiveController,
    default_networks,
    estimate_psi,
    load_weights,
    paper_constants,
    paper_trajectory,
    save_weights,
)
from pinadapt.control.layout import manipulator_state
from pinadapt.design.approximation import plant_f_and_B
from pinadapt.errors import DesignConstantError, ShapeError
from pinadapt.plant.base import CallablePlant


@pytest.fixture(scope="module")
def setup():
    trajectory = paper_trajectory()
    networks = default_networks(trajectory)
    return trajectory, networks, OperatingRegion.around(trajectory, networks)


def _representable_plant(networks, rng):
    """A plant whose f and ½(B+Bᵀ) the networks represent exactly (weights unknown to the fit)."""
    theta_f = rng.normal(size=(2, networks.f_layer.size))
    theta_0 = rng.normal(size=networks.mu.n_weights)

    def f(q, qd):
        return theta_f @ networks.f_layer.features(manipulator_state(q, qd))

    def B(q, qd):
        skew = np.array([[0.0, 0.7], [-0.7, 0.0]])  # the skew part does not enter μ
        return networks.mu.b_hat(manipulator_state(q, qd), theta_0) + skew

    return CallablePlant(f, B, 2)


def test_exactly_representable_plant_has_zero_psi_and_the_controller_layout(setup):
    _, networks, region = setup
    plant = _representable_plant(networks, np.random.default_rng(0))
    fit = estimate_psi(plant=plant, networks=networks, region=region, fit_samples=2000, held_out_samples=400, ridge=0.0)
    assert fit.psi_f < 1e-6 and fit.psi_mu < 1e-6
    assert (fit.fit_samples, fit.held_out_samples) == (2000, 400)
    # the weights, in the controller's layout, reproduce f and μ = S_eᵀ B S_e
    controller = RobustAdaptiveController(paper_constants(1.0), networks, OutputLayout.manipulator(2))
    rng = np.random.default_rng(1)
    x, y_d = region.sample(5, rng)
    f, B = plant_f_and_B(plant, x)
    for k in range(5):
        desired = np.column_stack([y_d[k, 0::2], y_d[k, 1::2], np.zeros(2)])
        terms = controller.terms(x[k], desired, fit.weights)
        S_e = terms.S / terms.norm_S
        np.testing.assert_allclose(terms.f_hat, f[k], atol=1e-6)
        assert terms.mu_hat == pytest.approx(S_e @ B[k] @ S_e, abs=1e-6)


def test_two_link_psi_is_the_largest_held_out_residual(two_link, setup):
    trajectory, networks, region = setup
    fit = estimate_psi(plant=two_link, networks=networks, region=region, fit_samples=600, held_out_samples=300)
    assert fit.psi_f == pytest.approx(fit.psi_f_per_output.max())
    assert fit.psi_f >= fit.rms_f > 0 and fit.psi_mu >= fit.rms_mu > 0
    narrow = OperatingRegion.around(trajectory, networks, scale=0.01)
    on_path = estimate_psi(plant=two_link, networks=networks, region=narrow, fit_samples=600, held_out_samples=300)
    assert on_path.psi_mu < fit.psi_mu and on_path.psi_f < fit.psi_f  # the nodes sit on the path, not across it


def test_weights_file_round_trip_and_layout_check(tmp_path, setup):
    _, networks, region = setup
    plant = _representable_plant(networks, np.random.default_rng(3))
    fit = estimate_psi(plant=plant, networks=networks, region=region, fit_samples=300, held_out_samples=50)
    path = save_weights(tmp_path / "w.npz", fit, networks)
    n = 2 * networks.f_layer.size + networks.mu.n_weights
    np.testing.assert_array_equal(load_weights(path, n_weights=n), fit.weights)
    assert not list(tmp_path.glob("*.part"))
    with pytest.raises(ShapeError, match=rf"expected shape \({n + 1},\), got \({n},\)"):
        load_weights(path, n_weights=n + 1)


def test_direct_mu_needs_lambda(two_link):
    trajectory = paper_trajectory()
    networks = default_networks(trajectory, mu_kind="direct")
    region = OperatingRegion.around(trajectory, networks)
    with pytest.raises(DesignConstantError, match="lambdas"):
        estimate_psi(plant=two_link, networks=networks, region=region, fit_samples=50, held_out_samples=50)
    fit = estimate_psi(
        plant=two_link, networks=networks, region=region, fit_samples=300, held_out_samples=100, lambdas=20.0
    )
    assert fit.mu_kind == "direct" and fit.theta_0.shape == (networks.mu.n_weights,)
