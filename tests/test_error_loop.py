"""The error-loop rule of the margin design: its phase margin, the refusal it makes, and the bound it names."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pinadapt
from pinadapt.cli.main import main
from pinadapt.design.margins import error_loop_margin_deg
from pinadapt.studies.ensemble import run_setup


def test_the_error_loop_margin_is_the_pd_loops_without_lags():
    """Without latency or filters, μG(s + λ)/s² crosses over at ω² = (K² + √(K⁴ + 4K²λ²))/2, PM = atan(ω/λ)."""
    for mu, G, lam in [(1.0, 40.0, 41.0), (0.48, 39.0, 82.0), (2.0, 10.0, 5.0)]:
        K = mu * G
        w = math.sqrt((K * K + math.sqrt(K**4 + 4 * K * K * lam * lam)) / 2)
        pm = error_loop_margin_deg(mu, G, lam, sample_time=1e-3, delay=0, velocity_hz=0.0, command_s=0.0)
        # the hold's half sample remains: ω T/2
        assert pm == pytest.approx(math.degrees(math.atan(w / lam) - w * 0.5e-3), abs=1e-6)
    # latency only takes phase away, and a larger λ leaves less
    kw = {"sample_time": 1e-3, "velocity_hz": 100.0, "command_s": 0.005}
    assert error_loop_margin_deg(1.0, 40.0, 41.0, delay=3, **kw) < error_loop_margin_deg(1.0, 40.0, 41.0, delay=1, **kw)
    assert error_loop_margin_deg(1.0, 40.0, 90.0, delay=1, **kw) < error_loop_margin_deg(1.0, 40.0, 41.0, delay=1, **kw)


@pytest.mark.parametrize("robot", ["z1", "panda"])
def test_a_bound_the_error_loop_cannot_hold_is_refused_with_the_smallest_it_can(robot, capsys, tmp_path):
    with pytest.raises(pinadapt.BoundNotHeldError) as info:
        pinadapt.setup(robot, bound_deg=1.0, rate_hz=1000)
    b = info.value.smallest_bound_deg
    assert 1.0 < b < 3.0
    assert f"±{b:.3g}°" in str(info.value) and "error-loop phase margin" in str(info.value)
    # the bound it names is designed: the rule holds there
    s = pinadapt.setup(robot, bound_deg=b, rate_hz=1000)
    assert s.margins.holds and min(s.margins.error_phase_margin_deg) >= s.margins.error_target_deg
    assert s.margins.lambda_ <= s.margins.lambda_max
    # the CLI: one line, exit 2, nothing written
    out = tmp_path / "o"
    assert main(["run", "--robot", robot, "--no-figures", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--bound {b:.3g}" in err[0]
    assert not (out / "summary.json").exists()


def test_z1_at_the_bound_it_names_meets_it_behind_its_drive():
    """Z1 at ±1° diverged behind its 300 N·m/s drive; at the bound the design names it meets, in the real loop."""
    with pytest.raises(pinadapt.BoundNotHeldError) as info:
        pinadapt.setup("z1", bound_deg=1.0, rate_hz=1000)
    s = pinadapt.setup("z1", bound_deg=info.value.smallest_bound_deg, rate_hz=1000)
    summary = run_setup(s).summary  # the set-up's ten periods, the last one the window
    assert summary["met"], summary["max_abs_error_deg"]
    assert max(summary["peak_torque_rate_over_limit"]) <= 1.0 + 1e-9
    assert np.all(np.asarray(summary["peak_torque_over_effort"]) <= 1.0 + 1e-9)
