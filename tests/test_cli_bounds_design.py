"""`pinadapt bounds`, `pinadapt design` and `pinadapt run --design auto` from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pinadapt import (
    OutputLayout,
    RobustAdaptiveController,
    default_networks,
    load_weights,
    paper_constants,
    paper_trajectory,
)
from pinadapt.cli import main

PAPER_SET = Path(__file__).resolve().parent.parent / "examples" / "paper_case1_constants.json"
FAST_FIT = ["--fit-samples", "400", "--held-out-samples", "400"]


def test_bounds_json_for_the_two_link_arm(tmp_path, capsys):
    weights = tmp_path / "w.npz"
    code = main(["bounds", "--samples", "3000", *FAST_FIT, "--save-weights", str(weights), "--json"])
    r = json.loads(capsys.readouterr().out)
    assert code == 0
    assert {"robot", "dof", "samples", "b_lower_sampled", "b_lower_refined", "argmin_q", "b_upper"} <= set(r)
    assert {"definite", "psi_f", "psi_mu", "rate_per_s", "fit_samples", "held_out_samples"} <= set(r)
    assert (r["robot"], r["dof"], r["samples"], r["definite"], r["mu_sign"]) == ("two_link", 2, 3000, "positive", 1)
    assert round(r["b_lower_refined"], 5) == 0.15199 and r["b_lower_refined"] <= r["b_lower_sampled"]
    assert r["psi_f"] > 0 and r["psi_mu"] > 0 and (r["fit_samples"], r["held_out_samples"]) == (400, 400)
    assert r["rate_per_s"] > 0 and len(r["argmin_q"]) == 2
    n = RobustAdaptiveController(
        paper_constants(1.0), default_networks(paper_trajectory()), OutputLayout.manipulator(2)
    ).n_weights
    assert load_weights(weights, n_weights=n).shape == (n,)


def test_bounds_report_for_panda_fits_psi_over_its_default_tube(capsys):
    argv = ["bounds", "--robot", "panda", "--samples", "2000", "--refine-starts", "1"]
    assert main([*argv, "--fit-samples", "1500", "--held-out-samples", "500"]) == 0
    out = capsys.readouterr().out
    assert "7 joints" in out and "uniformly positive definite" in out and "b̲ = 0.2" in out
    assert "ψ_f = " in out and "structured μ̂ with 7196 weights" in out and "half-widths [0.06, 0.1885," in out


def test_bounds_indefinite_plant_exits_1_with_a_clear_report(monkeypatch, capsys):
    # a real arm's M⁻¹ is always positive definite: replace the plant's B by an indefinite one
    import pinadapt.plant.bounds

    def indefinite(robot):
        return lambda Q: np.stack([np.diag([1.0, np.sin(q[1])]) for q in Q])

    monkeypatch.setattr(pinadapt.plant.bounds, "robot_input_matrices", indefinite)
    assert main(["bounds", "--samples", "500"]) == 1
    out = capsys.readouterr().out
    assert "NOT uniformly definite: Assumption 1 fails" in out and "Traceback" not in out
    assert main(["bounds", "--samples", "500", "--json"]) == 1
    r = json.loads(capsys.readouterr().out)
    assert r["definite"] == "indefinite" and r["b_lower_refined"] is None and r["psi_f"] is None


def test_design_check_lists_each_inequality_with_both_sides(capsys):
    assert main(["design", "--check", str(PAPER_SET)]) == 1  # (78b-c) fail with δ_1 by (65a)
    out = capsys.readouterr().out
    for label in ("step (1)", "(77)", "(74a)", "step (2)", "(78a)", "(78b)", "(78c)", "(78d)"):
        assert any(line.strip().startswith(label) for line in out.splitlines()), label
    line = next(x for x in out.splitlines() if x.strip().startswith("(78b)"))
    assert line.split()[-3:] == ["0.15", "0.196203", "NO"]
    assert "δ_1 = 0.164021, δ_2 = 0.028169, δ_3 = 0.0704225 by (65a-c)" in out
    assert "6 of 8 conditions hold; FAIL: (78b), (78c)" in out


def test_design_check_with_every_constant_as_options(capsys):
    argv = ["design", "--check", "--dof", "2", "--bound", "1", "--b-lower", "0.152", "--psi-f", "1", "--psi-mu"]
    argv += ["0.01", "--delta-mu", "0.002", "--Delta", "0.002", "--phi", "0.34", "--lambda", "20", "--k-s", "5"]
    argv += ["--sigma-v", "0.2", "--sigma-f", "0.2", "--sigma-mu", "0.071", "--json"]
    assert main(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["mode"] == "check" and r["all_hold"] and len(r["inequalities"]) == 8


def test_design_json_keys(capsys):
    argv = ["design", "--b-lower", "0.152", "--psi-f", "1", "--psi-mu", "0.01", "--dof", "2", "--bound", "1", "--json"]
    assert main(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert {"constants", "deltas", "inequalities", "all_hold", "guaranteed_bound_deg", "steps", "chosen"} <= set(r)
    assert set(r["deltas"]) == {"delta_1", "delta_2", "delta_3"}
    assert all(set(i) == {"label", "condition", "lhs", "rhs", "holds"} for i in r["inequalities"])
    assert r["all_hold"] and r["constants"]["Phi"] == 0.34 and r["constants"]["k_s"] == 5.0


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["design", "--b-lower", "0.15", "--psi-f", "1", "--psi-mu", "0.06", "--dof", "2", "--bound", "1"], "step (1)"),
        (["design", "--b-lower", "0.152", "--psi-f", "1", "--dof", "2", "--bound", "1"], "design needs --psi-mu"),
        (["design", "--b-lower", "-1"], "expected a number > 0"),
        (["design", "--check", "no/such.json"], "No such file"),
        (["design", "--check", "--dof", "2"], "--check needs every constant: missing b_lower"),
        (["bounds", "--samples", "0"], "expected a whole number >= 1"),
        (["bounds", "--range", "elbow", "0", "1"], "range for unknown joint(s) elbow"),
        (["bounds", "--range", "joint1", "1", "x"], "--range joint1 HI"),
        (["run", "--robot", "ur5", "--q0", "0"], "q0: expected shape (6,), got (1,)"),
        (["run", "--robot", "ur5", "--accel-limit", "1", "2"], "acceleration: expected shape (6,), got (2,)"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_design_check_of_invalid_json(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["design", "--check", str(bad)]) == 2
    assert "invalid JSON" in capsys.readouterr().err


def test_run_design_auto_records_where_each_constant_came_from(tmp_path, capsys):
    out = tmp_path / "o"
    argv = [
        "run",
        "--mode",
        "continuous",
        "--no-actuator-limits",
        "--design",
        "auto",
        "--psi-f",
        "1",
        "--psi-mu",
        "0.01",
        "--t-final",
        "0.4",
        "--window",
        "0.3",
    ]
    argv += ["0.4", "--no-figures", "--json", "--out", str(out)]
    code = main(argv)
    s = json.loads((out / "summary.json").read_text())
    assert code == (0 if s["met"] else 1)
    src = s["params"]["constants_source"]
    assert src["b_lower"]["source"].startswith("bounds (refined)") and round(src["b_lower"]["value"], 5) == 0.15199
    assert src["psi_mu"] == {"value": 0.01, "source": src["psi_mu"]["source"]}
    assert src["psi_mu"]["source"].startswith("option --psi-mu (estimate ")
    assert src["k_s"]["source"].startswith("design (78a)") and src["mu_sign"]["source"].startswith("bounds:")
    assert s["params"]["design"]["procedure"]["all_hold"] is True
    assert s["params"]["controller"]["constants"]["k_s"] == src["k_s"]["value"]


def test_run_design_auto_with_the_estimated_psi_meets_the_spec(tmp_path):
    # bounds -> design -> run with every constant from the tools: b̲ and ψ's estimated, the rest designed
    out = tmp_path / "o"
    assert (
        main(
            [
                "run",
                "--mode",
                "continuous",
                "--no-actuator-limits",
                "--design",
                "auto",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert s["met"] and max(s["params"]["guaranteed_bound_deg"]) <= 1.0
    src = s["params"]["constants_source"]
    assert src["b_lower"]["source"].startswith("bounds (refined)")
    assert src["psi_mu"]["source"].startswith("least-squares fit") and src["psi_mu"]["value"] < 0.152 / 3
    assert src["k_s"]["source"].startswith("design")


def test_run_design_auto_with_too_large_psi_mu_names_step_1(tmp_path, capsys):
    assert main(["run", "--design", "auto", "--psi-mu", "0.06", "--no-figures", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "step (1) b̲ > 3ψ_μ fails: 0.151988 vs 0.18" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "o").exists()


def test_run_records_paper_and_option_sources(tmp_path):
    out = tmp_path / "o"
    argv = [
        "run",
        "--mode",
        "continuous",
        "--no-actuator-limits",
        "--k-s",
        "25",
        "--t-final",
        "0.2",
        "--window",
        "0.1",
        "0.2",
        "--no-figures",
        "--out",
        str(out),
    ]
    code = main(argv)
    s = json.loads((out / "summary.json").read_text())
    assert code == (0 if s["met"] else 1)
    src = s["params"]["constants_source"]
    assert src["k_s"] == {"value": 25.0, "source": "option --k-s"}
    assert src["Phi"] == {"value": 0.3, "source": "paper Section 4, case 1"}
    assert src["k_f"]["source"] == "pinadapt default (not in the paper)"
