"""The paper's Section 4 results, reproduced on the shipped URDF (Pinocchio plant)."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt.sim.guard import RunGuard
from pinadapt.sim.result import SimulationResult
from pinadapt.studies.experiment import run_tracking

#: A closed-loop test ends its run after this much wall time (a broken law then fails fast, with a reason).
GUARD = RunGuard(max_wall_s=90.0)


@pytest.fixture(params=["auto", "numpy"])
def kernel(request, monkeypatch):
    """Both implementations of the law: the compiled kernel ("auto") and the numpy reference."""
    monkeypatch.setenv("PINADAPT_KERNEL", request.param)
    return request.param


@pytest.mark.parametrize("bound", [1.0, 0.5])
def test_paper_case_meets_its_bound_in_continuous_time(bound, kernel):
    if kernel == "numpy" and bound == 0.5:
        pytest.skip("the numpy reference runs case 1 only (time)")
    run = run_tracking(bound_deg=bound, mode="continuous", actuators=False, guard=GUARD)
    assert run.controller.compiled == (kernel == "auto")
    s = run.summary
    assert s["completed"], s["reason"]
    assert s["window_s"] == [1.0, 2.0]
    assert s["met"], s["max_abs_error_deg"]
    assert max(s["max_abs_error_deg"]) <= bound
    # the guarantee λ^(1-r)Φ itself is below the requested bound
    assert max(s["params"]["guaranteed_bound_deg"]) <= bound
    # the soft projection and adaptation have stopped acting well before the window ends
    assert s["adaptation_last_active_s"] < 1.5
    assert np.all(np.isfinite(run.result.u))


def test_sampled_data_at_5khz_meets_the_bound(kernel):
    s = run_tracking(mode="sampled", rate_hz=5000.0, guard=GUARD).summary
    assert s["completed"], s["reason"]
    assert s["met"], s["max_abs_error_deg"]
    assert s["params"]["simulation"]["rate_hz"] == 5000.0


def test_result_round_trips_through_npz(tmp_path):
    run = run_tracking(t_final=0.2, window=(0.1, 0.2), mode="continuous", actuators=False)
    path = run.result.save_npz(tmp_path / "r.npz")
    back = SimulationResult.load_npz(path)
    for name in ("t", "q", "e", "S", "u", "rho", "mu_hat"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run.result, name))
    assert back.info["mode"] == "continuous"
    assert not (tmp_path / "r.npz.part").exists()


def test_a_broken_adaptive_law_fails_fast_under_the_guard(two_link):
    """A sign flipped in (54b) makes the loop diverge or crawl: the guard ends it within its budget."""
    from pinadapt import OutputLayout, RobustAdaptiveController, default_networks, paper_constants, paper_trajectory
    from pinadapt.sim.simulate import simulate

    class FlippedLaw(RobustAdaptiveController):
        def _rate(self, terms, zeta_f, zeta_0):
            rate = super()._rate(terms, zeta_f, zeta_0)
            rate[self.n_f :] *= -1.0  # θ̇_0 of (54b) with the wrong sign
            return rate

    traj = paper_trajectory()
    nets = default_networks(traj, n_f=32, n_b=6)
    ctl = FlippedLaw(paper_constants(1.0), nets, OutputLayout.manipulator(2), kernel="numpy")
    guard = RunGuard(max_wall_s=20.0)
    res = simulate(plant=two_link, controller=ctl, trajectory=traj, t_final=2.0, guard=guard)
    assert not res.completed and res.info["wall_time_s"] < 40.0, res.failure
