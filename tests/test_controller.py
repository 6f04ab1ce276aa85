"""The controller: validated constants, zero start, generic over m, never touching the plant model."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pinadapt import (
    DesignConstantError,
    DesignConstants,
    DigitalController,
    NonFiniteError,
    OutputLayout,
    RobustAdaptiveController,
    ShapeError,
    Sinusoid,
    default_networks,
    paper_constants,
    paper_trajectory,
)
from pinadapt.control.digital import implicit_mu_step, mu_rate_factor
from pinadapt.control.layout import manipulator_state
from pinadapt.sim.simulate import simulate


def _controller(m: int = 2, **over):
    traj = paper_trajectory() if m == 2 else Sinusoid(amplitude=np.full(m, 0.3), frequency=0.5)
    c = paper_constants(1.0).replace(**over) if over else paper_constants(1.0)
    return RobustAdaptiveController(c, default_networks(traj), OutputLayout.manipulator(m)), traj


def test_controller_module_does_not_import_pinocchio():
    code = (
        "import sys, numpy as np\n"
        "import pinadapt.control.controller, pinadapt.control.digital\n"
        "import pinadapt.sim.simulate, pinadapt.design.placement\n"
        "assert 'pinocchio' not in sys.modules, sorted(m for m in sys.modules if 'pin' in m)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize(
    "name,value",
    [
        ("delta_mu", 0.0),
        ("Delta", -1.0),
        ("Phi", 0.0),
        ("k_s", -2.0),
        ("k_mu", 0.0),
        ("b_lower", 0.0),
        ("lambdas", 0.0),
        ("k_f", -1.0),
        ("sigma_v", -0.1),
        ("sigma_f", -1e-9),
        ("sigma_mu", -0.5),
        ("psi_f", -1.0),
        ("Phi", float("nan")),
    ],
)
def test_bad_constants_name_the_constant(name, value):
    with pytest.raises(DesignConstantError, match=name) as info:
        paper_constants(1.0).replace(**{name: value})
    assert isinstance(info.value, ValueError)


def test_sigmas_may_be_zero_and_vectors_are_checked():
    paper_constants(1.0).replace(sigma_v=0.0, sigma_f=0.0, sigma_mu=0.0)
    with pytest.raises(DesignConstantError, match=r"lambdas\[1\]"):
        paper_constants(1.0).replace(lambdas=(20.0, -1.0))
    ctl, _traj = _controller()
    with pytest.raises(ShapeError, match="lambdas"):
        RobustAdaptiveController(paper_constants(1.0).replace(lambdas=(1.0, 2.0, 3.0)), ctl.networks, ctl.layout)


def test_wrong_shapes_name_the_expected_shape():
    ctl, traj = _controller()
    w = ctl.initial_weights()
    with pytest.raises(ShapeError, match=r"x: expected shape \(4,\), got \(3,\)"):
        ctl.terms(np.zeros(3), traj.sample(0.0), w)
    with pytest.raises(ShapeError, match=r"desired: expected shape \(2, 3\)"):
        ctl.terms(np.zeros(4), np.zeros((3, 2)), w)
    with pytest.raises(ShapeError, match="weights"):
        ctl.terms(np.zeros(4), traj.sample(0.0), np.zeros(3))


def test_weights_start_at_zero_so_the_first_torque_is_zero():
    ctl, traj = _controller()
    w = ctl.initial_weights()
    assert not w.any()
    terms = ctl.terms(np.zeros(4), traj.sample(0.0), w)
    assert terms.mu_hat == 0.0 and terms.rho == 1.0
    np.testing.assert_array_equal(terms.u, 0.0)


@pytest.mark.parametrize("m", [1, 3, 7])
def test_generic_over_m(m):
    ctl, traj = _controller(m)
    rng = np.random.default_rng(m)
    w = rng.normal(size=ctl.n_weights) * 0.1
    terms = ctl.terms(rng.normal(size=2 * m), traj.sample(0.1), w)
    assert terms.u.shape == (m,) and np.all(np.isfinite(terms.u))
    _u, dw = ctl.weight_rate(rng.normal(size=2 * m) * 3, traj.sample(0.2), w)
    assert dw.shape == (ctl.n_weights,)


def test_dead_zone_stops_adaptation_inside_the_boundary_layer():
    ctl, traj = _controller()
    d = traj.sample(0.0)
    x_on = manipulator_state(d[:, 0], d[:, 1])  # on the trajectory: S = 0
    _, dw = ctl.weight_rate(x_on, d, ctl.initial_weights())
    assert not dw.any()


def test_closed_loop_against_a_plain_numpy_plant_meets_the_paper_spec(closed_form_plant):
    ctl, traj = _controller()
    res = simulate(plant=closed_form_plant, controller=ctl, trajectory=traj, t_final=2.0)
    assert res.completed
    w = res.window(1.0, 2.0)
    err = np.degrees(np.abs(res.e[w]).max(axis=0))
    assert np.all(err <= 1.0), err
    assert np.all(np.isfinite(res.u)) and np.abs(res.u).max() < 5e3  # bounded input


def test_digital_step_in_a_user_loop(closed_form_plant):
    """A hand-written 5 kHz loop with explicit Euler plant steps, as a user would write it."""
    ctl, traj = _controller()
    T = 2e-4
    dig = DigitalController(ctl, T)
    q, qd = np.zeros(2), np.zeros(2)
    errs = []
    for k in range(int(2.0 / T)):
        t = k * T
        d = traj.sample(t)
        u = dig.step(t, manipulator_state(q, qd), d)
        for _ in range(4):
            qdd = closed_form_plant.forward_dynamics(q, qd, u)
            q, qd = q + (T / 4) * qd, qd + (T / 4) * qdd
        if t >= 1.0:
            errs.append(np.abs(q - traj.sample(t + T)[:, 0]))
    assert np.degrees(np.max(errs)) <= 1.0
    assert np.any(dig.weights != 0.0)  # it learned something
    dig.reset()
    assert not dig.weights.any()


def test_nan_measurement_raises_or_holds():
    ctl, traj = _controller()
    dig = DigitalController(ctl, 1e-3)
    u0 = dig.step(0.0, np.array([0.1, 0.0, 0.2, 0.0]), traj.sample(0.0))
    with pytest.raises(NonFiniteError):
        dig.step(0.001, np.array([np.nan, 0.0, 0.2, 0.0]), traj.sample(0.001))
    hold = DigitalController(ctl, 1e-3, on_nonfinite="hold")
    u1 = hold.step(0.0, np.array([0.1, 0.0, 0.2, 0.0]), traj.sample(0.0))
    u2 = hold.step(0.001, np.array([0.1, np.inf, 0.2, 0.0]), traj.sample(0.001))
    np.testing.assert_array_equal(u1, u2)
    assert np.all(np.isfinite(u0))
    with pytest.raises(DesignConstantError, match="on_nonfinite"):
        DigitalController(ctl, 1e-3, on_nonfinite="zero")


ARGS = dict(sigma_mu=0.15, sign=1, delta_mu=0.002, b_lower=0.152, psi_mu=0.01, Delta=0.002)


@pytest.mark.parametrize(
    "mu0,ubar,h",
    [
        (0.0, -350.0, 1e-3 * 18 * 1.0),
        (0.1404, -20.0, 1e-5),
        (0.5, -1.0, 1e-2),
        (0.05, 40.0, 1e-3),
        (-0.2, -5.0, 3e-3),
        (0.14, -300.0, 0.1),
    ],
)
def test_implicit_mu_step_solves_backward_euler(mu0, ubar, h):
    mu1 = implicit_mu_step(mu0, ubar, h, **ARGS)

    def resid(mu):
        return mu - mu0 - h * mu_rate_factor(mu, ubar, 0.15, 1, 0.002, 0.152, 0.01, 0.002)

    # μ1 is within 1e-9 of a root of the backward-Euler equation
    assert resid(mu1 - 1e-9) * resid(mu1 + 1e-9) <= 0.0


def test_implicit_mu_step_lands_on_the_soft_projection_equilibrium_without_overshoot():
    # from μ̂ = 0 with the stiff start (θ̂₀ rates ~1e6/s right after t = 0), one 1 ms step must not overshoot b̲ - ψ_μ
    mu1 = implicit_mu_step(0.0, -350.0, 1e-3 * 1.0 * 18.0 * 1.0, **ARGS)
    assert 0.152 - 0.01 - 0.002 < mu1 < 0.152 - 0.01
    # for a tiny step it is forward Euler
    h = 1e-9
    mu_e = 0.1 + h * mu_rate_factor(0.1, -10.0, 0.15, 1, 0.002, 0.152, 0.01, 0.002)
    assert implicit_mu_step(0.1, -10.0, h, **ARGS) == pytest.approx(mu_e, rel=1e-9)


def test_design_constants_round_trip():
    c = DesignConstants(**paper_constants(0.5).to_dict())
    assert c == paper_constants(0.5)
    assert c.Phi == 0.26 and c.lambdas == 30.0
