"""The paper's Section 4 results, reproduced on the shipped URDF (Pinocchio plant)."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt.sim.result import SimulationResult
from pinadapt.studies.experiment import run_tracking


@pytest.mark.parametrize("bound", [1.0, 0.5])
def test_paper_case_meets_its_bound_in_continuous_time(bound):
    run = run_tracking(bound_deg=bound)
    s = run.summary
    assert s["window_s"] == [1.0, 2.0]
    assert s["met"], s["max_abs_error_deg"]
    assert max(s["max_abs_error_deg"]) <= bound
    # the guarantee λ^(1-r)Φ itself is below the requested bound
    assert max(s["params"]["guaranteed_bound_deg"]) <= bound
    # the soft projection and adaptation have stopped acting well before the window ends
    assert s["adaptation_last_active_s"] < 1.5
    assert np.all(np.isfinite(run.result.u))


def test_sampled_data_at_5khz_meets_the_bound():
    s = run_tracking(mode="sampled", rate_hz=5000.0).summary
    assert s["met"], s["max_abs_error_deg"]
    assert s["params"]["simulation"]["rate_hz"] == 5000.0


def test_result_round_trips_through_npz(tmp_path):
    run = run_tracking(t_final=0.2, window=(0.1, 0.2))
    path = run.result.save_npz(tmp_path / "r.npz")
    back = SimulationResult.load_npz(path)
    for name in ("t", "q", "e", "S", "u", "rho", "mu_hat"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run.result, name))
    assert back.info["mode"] == "continuous"
    assert not (tmp_path / "r.npz.part").exists()
