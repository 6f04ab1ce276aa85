"""``pinadapt rates``: the rate table, its JSON rows, failing rates as rows, one-line errors."""

from __future__ import annotations

import json

import pytest

from pinadapt.cli import main
from pinadapt.design.paper import DEFAULT_K_MU


def test_rates_json_is_a_list_of_rows(capsys):
    argv = ["rates", "--rates", "1000", "5000", "--design", "rule", "--no-actuator-limits", "--ideal-sensing"]
    assert main([*argv, "--t-final", "2", "--window", "1", "2", "--json"]) == 0  # the rule's own setting
    rows = json.loads(capsys.readouterr().out)
    assert [r["rate_hz"] for r in rows] == [1000.0, 5000.0]
    for r in rows:
        assert len(r["max_abs_error_deg"]) == 2 and len(r["peak_torque_Nm"]) == 2
        assert r["met"] is True and max(r["max_abs_error_deg"]) <= 1.0
        assert r["design"] == "rule" and r["design_warnings"] == []
        assert set(r["constants"]) >= {"Phi", "lambdas", "k_s", "sigma_v", "k_mu"}
    assert rows[0]["constants"]["Phi"] > rows[1]["constants"]["Phi"]  # 1 kHz needs the wider layer
    assert rows[1]["constants"]["Phi"] == 0.3  # 5 kHz keeps the paper's


def test_conditioned_rates_have_torque_columns_and_a_checked_verdict(capsys):
    assert main(["rates", "--rates", "1000", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["design"] == "conditioned" and row["actuator_limits"]["enforced"] is True
    assert row["rule_feasible"] is True and row["met"] is True and row["rule_checked"] == "consistent"
    assert max(row["peak_torque_over_effort"]) <= 1.0 and max(row["peak_torque_rate_over_limit"]) <= 1.0 + 1e-9
    assert max(row["chatter_over_effort"]) <= 5e-3  # ≤ 0.5 % of effort


def test_rates_table_prints_every_setting_and_a_failing_rate_is_a_row(capsys):
    argv = ["rates", "--rates", "250", "--design", "paper", "--no-gain-limit", "--t-final", "0.6"]
    assert main([*argv, "--window", "0.3", "0.6", "--noise", "1e-4", "1e-3", "--seed", "3", "--delay", "1"]) == 0
    out = capsys.readouterr().out
    assert "robot two_link" in out and "seed 3" in out and "delay 1 samples" in out and "no ZOH gain limit" in out
    assert "b̲=0.152" in out and f"k_mu={DEFAULT_K_MU}" in out
    row = [line for line in out.splitlines() if line.strip().startswith("250")]
    assert len(row) == 1 and " no " in row[0] and "violates (R1)" in row[0]


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["rates", "--rates", "-5"], "expected a number > 0"),
        (["rates", "--design", "fast"], "invalid choice"),
        (["rates", "--delay", "-1"], "expected a whole number >= 0"),
        (["rates", "--noise", "1e-4"], "expected 2 arguments"),
        (["rates", "--robot", "ur5", "--lock", "no_such_joint"], "cannot lock unknown joint(s) no_such_joint"),
        (["rates", "--window", "3", "1"], "window"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err
