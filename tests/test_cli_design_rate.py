"""``pinadapt design --rate HZ``: the continuous design adapted to a zero-order-hold loop (issue 9)."""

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
