"""The rate rule (R1)-(R2) from the command line: `design --rate HZ` and `run --mode sampled`."""

from __future__ import annotations

import json
from pathlib import Path

from pinadapt.cli import main

BASE = ["design", "--b-lower", "0.152", "--psi-f", "1", "--psi-mu", "0.01", "--dof", "2", "--bound", "1"]
TUBE = ["--b-upper", "7.66", "--f-max", "94.5", "--qdd-max", "37.3"]


def test_rate_widens_the_layer_and_keeps_every_inequality(capsys):
    assert main([*BASE, "--rate", "1000", *TUBE, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    c, s = out["constants"], out["sampled"]
    assert s["rate_hz"] == 1000.0 and s["feasible"] and s["warnings"] == []
    assert c["Phi"] >= s["phi_min"] > 0.34  # (R1) raised Φ above the continuous choice
    assert abs(c["Phi"] / c["lambdas"] - 0.34 / 20.0) < 1e-12  # the guaranteed bound Φ/λ is kept
    assert all(i["holds"] for i in out["inequalities"])


def test_a_rate_too_low_for_the_bound_warns_and_exits_1(capsys):
    assert main([*BASE, "--rate", "250", *TUBE]) == 1
    err = capsys.readouterr().err
    assert "pinadapt: warning: (R2) at 250 Hz" in err and "the lowest rate that admits it is" in err


def test_check_at_a_rate_flags_the_paper_set(capsys):
    params = Path(__file__).resolve().parent.parent / "examples" / "paper_case1_constants.json"
    argv = ["design", "--check", str(params), "--rate", "1000", *TUBE]
    assert main(argv) == 1
    assert "(R1) at 1000 Hz the boundary layer Phi = 0.3" in capsys.readouterr().err


def test_rate_without_tube_bounds_is_one_line_exit_2(capsys):
    assert main([*BASE, "--rate", "1000"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--rate needs --robot, or all of --b-upper, --f-max, --qdd-max" in err and len(err.splitlines()) == 1


def test_run_at_1khz_applies_the_rate_rule_and_meets_the_paper_bound(tmp_path):
    out = tmp_path / "o"
    argv = ["run", "--mode", "sampled", "--rate", "1000", "--conditioning", "none", "--no-actuator-limits"]
    argv += ["--ideal-sensing", "--t-final", "2", "--window", "1", "2"]  # the rule's own setting: the ideal loop
    assert main([*argv, "--no-figures", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["met"] and max(s["max_abs_error_deg"]) <= 1.0
    src = s["params"]["constants_source"]
    assert src["Phi"]["source"].startswith("sampled_design (R1) at 1000 Hz") and src["Phi"]["value"] > 0.3
    assert s["params"]["design"]["sampled"]["feasible"] is True


def test_no_rate_rule_runs_the_paper_constants_as_given(tmp_path):
    out = tmp_path / "o"
    argv = ["run", "--mode", "sampled", "--rate", "1000", "--no-rate-rule", "--t-final", "0.5"]
    argv += ["--window", "0.4", "0.5"]
    main([*argv, "--no-figures", "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert s["params"]["controller"]["constants"]["Phi"] == 0.3
    assert "sampled" not in (s["params"].get("design") or {})
