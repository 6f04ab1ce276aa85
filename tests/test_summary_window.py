"""The steady-state window's end is compared in samples, not in rounded seconds."""

from __future__ import annotations

import math

import numpy as np

from pinadapt.sim.result import SimulationResult
from pinadapt.sim.summary import summarize


def _result(t_final: float, rate_hz: float, m: int = 2, err: float = 1e-3) -> SimulationResult:
    n = math.floor(t_final * rate_hz + 1e-9) + 1  # the sampled loop's grid t_k = k / rate_hz
    t = np.arange(n) / rate_hz
    z = np.zeros((n, m))
    e = np.full((n, m), err)
    return SimulationResult(
        t=t, q=z, qdot=z, q_d=z, qdot_d=z, e=e, S=z, norm_S=np.zeros(n), u=z,
        rho=np.ones(n), mu_hat=np.zeros(n), f_hat=z, weights_final=np.zeros(1),
    )  # fmt: skip


def test_window_ending_between_two_samples_is_reached() -> None:
    # talos_arm's case: a window end 4.2839899821679 s on a 1 kHz grid, whose last sample is 4.283 s
    t1 = 4.2839899821679
    res = _result(t1, 1000.0)
    assert res.t[-1] == 4.283
    s = summarize(res, bound_deg=1.0, window=(t1 / 2, t1))
    assert s["met"], s["reason"]
    assert s["reason"] is None


def test_run_one_sample_short_of_the_window_end_is_not_reached() -> None:
    res = _result(4.283, 1000.0)  # last sample 4.283 s
    s = summarize(res, bound_deg=1.0, window=(2.0, 4.284))  # the grid holds a sample at 4.284 s: missing
    assert not s["met"]
    assert "before the last sample of the window" in s["reason"]


def test_window_end_on_a_sample_is_reached() -> None:
    res = _result(3.0, 250.0)
    s = summarize(res, bound_deg=1.0, window=(1.5, 3.0))
    assert s["met"], s["reason"]


def test_the_summary_says_whether_the_weights_adapted() -> None:
    res = _result(1.0, 1000.0)  # weights still at zero at the end: the law ran as its fixed-gain part
    s = summarize(res, bound_deg=1.0, window=(0.5, 1.0))
    assert s["weights_adapted"] is False and s["weights_norm_final"] == 0.0
    moved = SimulationResult(**{**res.__dict__, "weights_final": np.array([0.0, 3.0, 4.0])})
    s = summarize(moved, bound_deg=1.0, window=(0.5, 1.0))
    assert s["weights_adapted"] is True and s["weights_norm_final"] == 5.0
