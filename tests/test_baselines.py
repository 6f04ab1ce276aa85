"""The baselines: each satisfies its defining identity or tracks on a short run, behind simulate()'s protocol."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt import NonFiniteError, OutputLayout, RobustAdaptiveController, default_networks, paper_constants
from pinadapt.baselines.ce import CertaintyEquivalenceController
from pinadapt.baselines.computed_torque import ComputedTorqueController
from pinadapt.baselines.known import KnownApproximationController
from pinadapt.baselines.pd import PDController, pd_gain_from_design
from pinadapt.baselines.slotine_li import SlotineLiController, inertial_parameters
from pinadapt.control.interface import ForwardEulerLoop
from pinadapt.control.layout import manipulator_desired, manipulator_state
from pinadapt.control.sensing import Sensing
from pinadapt.sim.simulate import simulate
from pinadapt.studies.compare_setup import prior_weights
from pinadapt.trajectories.base import paper_trajectory

RNG = np.random.default_rng(7)
TRAJ = paper_trajectory()
C = paper_constants(1.0)
NETS = default_networks(TRAJ)
LAYOUT = OutputLayout.manipulator(2)


def _random_point():
    q, qd, qdd = RNG.uniform(-1.5, 1.5, (3, 2))
    x = manipulator_state(q + RNG.normal(0, 0.1, 2), qd + RNG.normal(0, 0.3, 2))
    return x, manipulator_desired(q, qd, qdd)


def test_slotine_li_regressor_is_rnea_and_its_coriolis_is_christoffel(two_link):
    sl = SlotineLiController(two_link, 20.0, 100.0, 1.0)
    pi = inertial_parameters(two_link)
    for _ in range(3):
        q, v, a = RNG.normal(size=(3, 2))
        np.testing.assert_allclose(sl.regressor(q, v, v, a) @ pi, two_link.inverse_dynamics(q, v, a), atol=1e-10)
        # C(q, q̇) from the regressor; Ṁ - 2C must be skew-symmetric (the property Slotine-Li rests on)
        zero = np.zeros(2)
        C = np.column_stack([(sl.regressor(q, v, e, zero) - sl.regressor(q, v, zero, zero)) @ pi for e in np.eye(2)])
        h = 1e-6
        M_dot = (two_link.mass_matrix(q + h * v) - two_link.mass_matrix(q - h * v)) / (2 * h)
        N = M_dot - 2 * C
        assert np.abs(N + N.T).max() < 1e-6 * max(1.0, np.abs(N).max())


def test_slotine_li_with_the_true_parameters_tracks_exactly_and_from_zero_it_learns(two_link):
    exact = SlotineLiController(two_link, 20.0, 131.6, 1e-9, theta0=inertial_parameters(two_link))
    on_path = simulate(plant=two_link, controller=exact, trajectory=TRAJ, t_final=0.3, q0=TRAJ.sample(0.0)[:, 0])
    assert np.abs(on_path.e).max() < 1e-7  # Y θ̂ = RNEA(q, q̇, q̈_d) on the path: nothing to correct
    learner = SlotineLiController(two_link, 20.0, 131.6, 1.0)
    run = simulate(plant=two_link, controller=learner, trajectory=TRAJ, t_final=1.0)
    err = np.degrees(np.abs(run.e[run.window(0.5, 1.0)]).max())
    assert run.completed and err < 2.0 and np.any(run.weights_final != 0.0)


def test_computed_torque_with_the_exact_model_gives_the_closed_form_error(two_link):
    lam = 20.0  # ë + 2λė + λ²e = 0 from e(0) = -q_d(0), ė(0) = 0:  e(t) = e(0)(1 + λt)e^(-λt)
    ct = ComputedTorqueController(two_link, lam)
    run = simulate(plant=two_link, controller=ct, trajectory=TRAJ, t_final=0.5)
    e0 = -TRAJ.sample(0.0)[:, 0]
    expected = np.outer((1.0 + lam * run.t) * np.exp(-lam * run.t), e0)
    np.testing.assert_allclose(run.e, expected, atol=2e-6)
    assert ct.describe()["K_P_1_s2"] == [400.0, 400.0] and ct.describe()["K_D_1_s"] == [40.0, 40.0]


def test_pd_is_minus_kd_times_s_with_the_gain_of_51s_ks_term():
    k_d = pd_gain_from_design(C.k_s, C.b_lower)
    assert k_d == pytest.approx(20.0 / 0.152)
    pd = PDController(LAYOUT, 20.0, k_d)
    x, d = _random_point()
    e, edot = x[0::2] - d[:, 0], x[1::2] - d[:, 1]
    u, rate = pd.weight_rate(x, d, pd.initial_weights())
    np.testing.assert_allclose(u, -k_d * (edot + 20.0 * e))
    assert rate.size == 0 and np.isnan(pd.evaluate(x, d, rate).mu_hat)


def test_ce_effort_is_ubar_over_mu_hat_and_infinite_from_zero_weights():
    rac = RobustAdaptiveController(C, NETS, LAYOUT)
    w = prior_weights(NETS, TRAJ, 2, C.b_lower)
    ce = CertaintyEquivalenceController(C, NETS, LAYOUT, weights0=w)
    x, d = _random_point()
    t_ce, t_51 = ce.evaluate(x, d, w), rac.evaluate(x, d, w)
    assert t_ce.mu_hat == pytest.approx(t_51.mu_hat) and t_ce.u_bar == pytest.approx(t_51.u_bar)
    np.testing.assert_allclose(t_ce.u, t_51.u * (t_51.mu_hat**2 + C.delta_mu) / t_51.mu_hat**2)  # (50) vs (51)
    (_, rate_ce), (_, rate_51) = ce.weight_rate(x, d, w), rac.weight_rate(x, d, w)
    np.testing.assert_allclose(rate_ce[: rac.n_f], rate_51[: rac.n_f])  # (54a) does not see u_0
    assert not np.allclose(rate_ce[rac.n_f :], rate_51[rac.n_f :])  # (54b) does: u_0 = ū/μ̂
    zero = CertaintyEquivalenceController(C, NETS, LAYOUT)
    assert not np.all(np.isfinite(zero.evaluate(x, d, zero.initial_weights()).u))


def test_the_b_lower_prior_gives_mu_hat_near_b_lower_in_every_direction():
    w = prior_weights(NETS, TRAJ, 2, C.b_lower)
    theta_0 = w[RobustAdaptiveController(C, NETS, LAYOUT).n_f :]
    for t in np.linspace(0.0, 1.0, 7):
        x = manipulator_state(TRAJ.sample(t)[:, 0], TRAJ.sample(t)[:, 1])
        B_hat = NETS.mu.b_hat(x, theta_0)  # type: ignore[union-attr]
        np.testing.assert_allclose(B_hat, C.b_lower * np.eye(2), atol=0.01 * C.b_lower)


def test_known_approximation_is_the_ce_effort_at_the_fixed_fit():
    w = prior_weights(NETS, TRAJ, 2, 0.5)  # any fixed weights stand in for the fit here
    known = KnownApproximationController(C, NETS, LAYOUT, w, fit_note="test")
    ce = CertaintyEquivalenceController(C, NETS, LAYOUT, weights0=w)
    x, d = _random_point()
    u, rate = known.weight_rate(x, d, known.initial_weights())
    np.testing.assert_allclose(u, ce.evaluate(x, d, w).u)
    assert known.n_weights == 0 and rate.size == 0


def test_sampled_mode_runs_a_baseline_by_forward_euler_and_stops_a_nonfinite_output(two_link):
    pd = PDController(LAYOUT, 20.0, pd_gain_from_design(C.k_s, C.b_lower))
    cont = simulate(plant=two_link, controller=pd, trajectory=TRAJ, t_final=0.5)
    free = {"mode": "sampled", "actuators": False, "sensing": Sensing.exact()}  # the forward-Euler loop, ideal
    samp = simulate(plant=two_link, controller=pd, trajectory=TRAJ, t_final=0.5, rate_hz=2000.0, **free)
    assert samp.info["digital"]["weight_update"].startswith("forward Euler")
    e_c, e_s = (np.degrees(np.abs(r.e[r.window(0.3, 0.5)]).max()) for r in (cont, samp))
    assert abs(e_s - e_c) < 0.05 * e_c
    ce = CertaintyEquivalenceController(C, NETS, LAYOUT)
    with pytest.raises(NonFiniteError, match="not finite"):
        ForwardEulerLoop(ce, 1e-3).step(0.0, manipulator_state([0.0, 0.0], [0.0, 0.0]), TRAJ.sample(0.0))
    blown = simulate(plant=two_link, controller=ce, trajectory=TRAJ, t_final=0.1, rate_hz=1000.0, **free)
    assert not blown.completed and blown.info["input_nonfinite_s"] == 0.0 and np.all(blown.u == 0.0)
