"""Faults: a finite law for finite inputs, (51) bounded as μ̂ → 0, no NaN torque at the plant, leaving Ω ends a run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pinadapt import (
    DigitalController,
    NonFiniteError,
    OutputLayout,
    RobustAdaptiveController,
    default_networks,
    paper_constants,
    paper_trajectory,
)
from pinadapt.control import law
from pinadapt.plant.base import CallablePlant
from pinadapt.plant.perturbation import Payload, Perturbation
from pinadapt.sim.guard import RunGuard
from pinadapt.sim.simulate import simulate
from pinadapt.studies.experiment import run_tracking

TRAJ = paper_trajectory()
CTL = RobustAdaptiveController(paper_constants(1.0), default_networks(TRAJ), OutputLayout.manipulator(2))
N_F = CTL.n_f


def _state(q_max: float, v_max: float):
    q = st.floats(-q_max, q_max, allow_nan=False)
    v = st.floats(-v_max, v_max, allow_nan=False)
    return st.tuples(q, v, q, v).map(np.array)


WEIGHTS = arrays(np.float64, CTL.n_weights, elements=st.floats(-1e6, 1e6, allow_nan=False))
TIMES = st.floats(0.0, 100.0)
DELTA_MU = st.floats(1e-9, 10.0)


@settings(max_examples=150, deadline=None)
@given(x=_state(1e3, 1e4), w=WEIGHTS, t=TIMES, delta_mu=DELTA_MU, phi=st.floats(1e-4, 10.0))
def test_the_law_is_finite_for_any_finite_state_and_weights_in_wide_ranges(x, w, t, delta_mu, phi):
    ctl = RobustAdaptiveController(paper_constants(1.0).replace(delta_mu=delta_mu, Phi=phi), CTL.networks, CTL.layout)
    terms = ctl.terms(x, TRAJ.sample(t), w)
    assert np.all(np.isfinite(terms.u)), (x, terms)
    _u, rate = ctl.weight_rate(x, TRAJ.sample(t), w)
    assert np.all(np.isfinite(rate))


@settings(max_examples=300, deadline=None)
@given(mu=st.floats(-1e6, 1e6), ubar=st.floats(-1e9, 1e9), delta_mu=DELTA_MU)
def test_u0_of_51_never_exceeds_ubar_over_two_root_delta_mu(mu, ubar, delta_mu):
    bound = abs(ubar) / (2.0 * math.sqrt(delta_mu))
    assert abs(law.u0(mu, ubar, delta_mu)) <= bound * (1 + 1e-12) + 1e-300


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=_state(10.0, 100.0), w=WEIGHTS, t=TIMES, delta_mu=DELTA_MU)
def test_as_mu_hat_goes_to_zero_the_input_stays_bounded_and_goes_to_zero(x, w, t, delta_mu):
    """θ_0 scaled by 10^-k drives μ̂ = θ_0ᵀζ_0 → 0; ū does not depend on θ_0, so |ū|/(2√δ_μ) is one fixed bound."""
    ctl = RobustAdaptiveController(paper_constants(1.0).replace(delta_mu=delta_mu), CTL.networks, CTL.layout)
    d = TRAJ.sample(t)
    first = ctl.terms(x, d, w)
    bound = abs(first.u_bar) / (2.0 * math.sqrt(delta_mu))
    for k in range(0, 16, 3):
        wk = w.copy()
        wk[N_F:] *= 10.0**-k
        terms = ctl.terms(x, d, wk)
        assert terms.u_bar == pytest.approx(first.u_bar, rel=1e-12, abs=1e-9)
        assert np.linalg.norm(terms.u) <= bound * (1 + 1e-9) + 1e-12  # ‖u‖ = |u_0| ‖S_1‖, ‖S_1‖ <= 1
        assert abs(terms.u0) <= abs(terms.mu_hat) * abs(terms.u_bar) / delta_mu * (1 + 1e-9) + 1e-300
    zero = w.copy()
    zero[N_F:] = 0.0
    np.testing.assert_array_equal(ctl.terms(x, d, zero).u, 0.0)  # μ̂ = 0: u = 0, not a singularity


ANY_FLOAT = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-10.0, 10.0))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=80, deadline=None)
@given(xs=st.lists(st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT).map(np.array), min_size=1, max_size=6))
def test_the_digital_step_never_returns_a_nonfinite_torque(xs):
    """Any measurement, NaN, inf or 1e308 included: 'hold' returns the last finite torque, 'raise' raises."""
    hold = DigitalController(CTL, 1e-3, on_nonfinite="hold")
    strict = DigitalController(CTL, 1e-3)
    last = np.zeros(2)
    for k, x in enumerate(xs):
        d = TRAJ.sample(k * 1e-3)
        before = hold.weights.copy()
        u = hold.step(k * 1e-3, x, d)
        assert np.all(np.isfinite(u))
        finite_in = bool(np.all(np.isfinite(x)))
        if not finite_in:
            np.testing.assert_array_equal(u, last)  # held
            np.testing.assert_array_equal(hold.weights, before)  # weights untouched
        last = u
        try:
            assert np.all(np.isfinite(strict.step(k * 1e-3, x, d)))
        except NonFiniteError as exc:
            assert "not finite" in str(exc)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_nonfinite_law_output_is_held_or_raised_before_the_weights_move():
    w = np.full(CTL.n_weights, 1e300)  # finite weights whose f̂ overflows
    x = np.array([0.1, 0.0, 0.2, 0.0])
    strict = DigitalController(CTL, 1e-3, weights=w)
    with pytest.raises(NonFiniteError, match="controller output not finite"):
        strict.step(0.0, x, TRAJ.sample(0.0))
    np.testing.assert_array_equal(strict.weights, w)
    hold = DigitalController(CTL, 1e-3, weights=w, on_nonfinite="hold")
    np.testing.assert_array_equal(hold.step(0.0, x, TRAJ.sample(0.0)), [0.0, 0.0])  # nothing finite yet: zero
    np.testing.assert_array_equal(hold.weights, w)


class _SpyPlant(CallablePlant):
    """The closed-form arm, recording every torque the actuators receive."""

    def __init__(self, base: CallablePlant) -> None:
        super().__init__(base._f, base._B, 2)
        self.received: list[np.ndarray] = []

    def forward_dynamics(self, q, qdot, tau):
        self.received.append(np.array(tau))
        return super().forward_dynamics(q, qdot, tau)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_simulate_never_applies_a_nonfinite_torque(mode, closed_form_plant):
    spy = _SpyPlant(closed_form_plant)
    weights = np.zeros(CTL.n_weights)
    weights[:N_F] = 1e300  # f̂ overflows as soon as the arm moves off the centres' span
    with np.errstate(over="ignore", invalid="ignore"):
        res = simulate(
            plant=spy, controller=CTL, trajectory=TRAJ, t_final=0.2, mode=mode, weights0=weights, actuators=False
        )
    assert not res.completed and ("not finite" in res.failure or "overflow" in res.failure)
    assert all(np.all(np.isfinite(tau)) for tau in spy.received)
    if mode == "sampled":
        assert np.all(np.isfinite(res.u))  # the record is what the plant received


def test_a_payload_far_beyond_the_assumptions_leaves_omega_and_ends_the_run_with_a_reason(two_link):
    run = run_tracking(
        robot=two_link,
        t_final=1.0,
        mode="sampled",
        rate_hz=1000.0,
        qdot0=[-1.0, 0.0],  # a tonne at the tool (500× the last link's 2 kg), coasting at 1 rad/s
        perturbation=Perturbation(payload=Payload(1000.0)),
        guard=RunGuard(max_error_rad=math.pi / 2),
    )
    s = run.summary
    assert s["completed"] is False and s["met"] is False
    assert s["reason"].startswith("left Ω at t=") and "max_error_rad" in s["reason"]
    assert s["sim_time_s"] < 1.0
    assert s["params"]["simulation"]["guard"]["max_error_rad"] == pytest.approx(math.pi / 2)


def test_the_wall_time_guard_ends_a_run_that_takes_too_long(two_link):
    run = run_tracking(  # continuous: ~2 s of wall
        robot=two_link, t_final=2.0, mode="continuous", actuators=False, guard=RunGuard(max_wall_s=0.3)
    )
    s = run.summary
    assert not s["met"] and "wall time" in s["reason"] and "max_wall_s = 0.3" in s["reason"]
