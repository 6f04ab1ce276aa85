"""The sampled-data loop at the rates real arms run: ±1° at 1 kHz, the ZOH gain limit, noise and delay."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinadapt import (
    DesignConstantError,
    DigitalController,
    OutputLayout,
    RobustAdaptiveController,
    default_networks,
    paper_constants,
    paper_trajectory,
)
from pinadapt.control.digital import implicit_mu_step, zoh_mu_floor
from pinadapt.control.layout import manipulator_state
from pinadapt.control.sensing import Sensing
from pinadapt.design.sampled import sampled_design, tube_bounds
from pinadapt.studies.experiment import run_tracking


@pytest.fixture(scope="module")
def rule_1khz(two_link):
    """The paper's case 1 adapted to 1 kHz by the rule (Φ = Φ_min(1 ms), λ = Φ/e_g, k_s = (k_sΦ)/Φ)."""
    design = sampled_design(paper_constants(1.0), m=2, rate_hz=1000.0, bounds=tube_bounds(two_link, paper_trajectory()))
    assert design.feasible
    return design.constants


def test_rule_constants_meet_one_degree_at_1khz(two_link, rule_1khz):
    run = run_tracking(
        robot=two_link, constants=rule_1khz, mode="sampled", rate_hz=1000.0, actuators=False, sensing=Sensing.exact()
    )
    s = run.summary
    assert s["met"], s["max_abs_error_deg"]
    assert max(s["max_abs_error_deg"]) <= 1.0
    assert s["params"]["simulation"]["digital"]["gain_limit"] is True
    assert max(s["peak_torque_Nm"]) < 3000.0  # reported in the README: about 2100 N·m, in the first samples


def test_without_the_gain_limit_1khz_diverges_and_with_it_stays_bounded(two_link):
    # the paper's constants: unlimited, T K reaches ~50 T|ū|/Φ and the loop blows up
    paper = {"robot": two_link, "mode": "sampled", "rate_hz": 1000.0, "actuators": False, "conditioning": "none"}
    paper |= {"sensing": Sensing.exact(), "t_final": 2.0, "window": (1.0, 2.0)}  # the gain limit's own setting
    off = run_tracking(gain_limit=False, **paper).summary
    on = run_tracking(**paper).summary
    assert max(off["max_abs_error_deg"]) > 10.0 and max(off["peak_torque_Nm"]) > 1e5
    assert max(on["max_abs_error_deg"]) < 2.0 and max(on["peak_torque_Nm"]) < 2e3


def test_noise_and_one_sample_of_delay_keep_the_loop_bounded(two_link, rule_1khz):
    kw = {"robot": two_link, "constants": rule_1khz, "mode": "sampled", "rate_hz": 1000.0, "actuators": False}
    kw["sensing"] = Sensing.exact()  # the exact state, then white noise and one sample of delay on top
    a = run_tracking(noise=(1e-4, 1e-3), delay_samples=1, seed=7, **kw)
    s = a.summary
    sim = s["params"]["simulation"]
    assert sim["seed"] == 7 and s["params"]["seed"] == 7 and sim["delay_samples"] == 1
    assert sim["measurement_noise"]["qdot_std_rad_s"] == 1e-3
    assert s["completed"]
    assert max(s["max_abs_error_deg"]) < 2.0  # the spec widens (README: ~1.2°) but the loop stays bounded
    w = a.result.window(1.0, 2.0)
    assert np.abs(a.result.u[w]).max() < 1e3 and np.abs(a.result.S[w]).max() < 5.0
    # the same seed gives the same run; the delay reaches the plant: the applied torque lags by one sample
    b = run_tracking(noise=(1e-4, 1e-3), delay_samples=1, seed=7, **kw)
    np.testing.assert_array_equal(a.result.e, b.result.e)
    assert not a.result.u[0].any()


def test_a_seed_is_drawn_and_recorded_when_noise_has_none(two_link):
    short = {"robot": two_link, "t_final": 0.05, "window": (0.0, 0.05)}
    s = run_tracking(mode="sampled", rate_hz=1000.0, noise=(1e-4, 0.0), **short)
    assert isinstance(s.summary["params"]["simulation"]["seed"], int)
    with pytest.raises(DesignConstantError, match="sampled"):
        run_tracking(noise=(1e-4, 1e-3), mode="continuous", actuators=False, **short)
    with pytest.raises(DesignConstantError, match="delay_samples"):
        run_tracking(mode="sampled", delay_samples=-1, **short)


def _digital(T, **kw):
    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    return DigitalController(ctl, T, **kw), traj


def test_gain_limit_keeps_T_K_at_most_kappa_with_the_measured_gain():
    T = 1e-3
    dig, traj = _digital(T)
    est = dig.estimator
    est.theta[:] = 0.0
    est.theta[2] = 7.0 / est.layer.features(np.array([0.0, 0.0, 0.3, 0.0])).sum()  # a large b̂_22 near q2 = 0.3
    x = manipulator_state(np.array([0.52, 0.3]), np.array([0.0, 0.3]))
    dig.weights[dig.controller.n_f :] = 0.01  # a small positive μ̂: the paper's law would have a huge gain
    u = dig.step(0.0, x, traj.sample(0.0))
    tm = dig.last
    c = dig.controller.constants
    S_e = tm.S / tm.norm_S
    mu_b = max(abs(est.mu(x, S_e)), c.b_lower)
    assert abs(tm.mu_law) > abs(tm.mu_hat)  # the limit acted
    edge = max(c.Phi, tm.norm_S)  # the loop gain of u = S_1 u_0 at max(‖S‖, Φ)
    assert T * mu_b * abs(tm.u_bar) / (edge * abs(tm.mu_law)) == pytest.approx(dig.kappa)
    assert np.all(np.isfinite(u))


def test_gain_limit_vanishes_as_T_goes_to_zero():
    assert zoh_mu_floor(1e-9, 7.66, -300.0, 0.3, 0.5) < 1e-4
    x = manipulator_state(np.array([0.4, 0.6]), np.array([0.1, -0.2]))
    outs = []
    for limit in (True, False):
        dig, traj = _digital(1e-8, gain_limit=limit)
        dig.weights[dig.controller.n_f :] = 0.05  # μ̂ > 0 of the right sign
        outs.append(dig.step(0.0, x, traj.sample(0.0)))
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-9)


def test_digital_rejects_bad_sampled_settings():
    with pytest.raises(DesignConstantError, match="kappa"):
        _digital(1e-3, kappa=2.0)
    with pytest.raises(DesignConstantError, match="input_delay"):
        _digital(1e-3, input_delay=-1)
    assert _digital(1e-3, gain_limit=False)[0].estimator is None


def test_implicit_mu_step_survives_underflowing_steps():
    # found at 500 Hz: h ≈ 5e-215 made the regula falsi divide 0 by 0
    args = (-1.3746290705627495e-109, -203395.89700474482, 5.2286831411428e-215)
    mu = implicit_mu_step(*args, 0.15, 1, 0.002, 0.152, 0.01, 0.002)
    assert math.isfinite(mu)
