"""The command line: the main job, its files, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pinadapt.cli import main

SUMMARY_KEYS = {
    "robot",
    "dof",
    "bound_deg",
    "window_s",
    "max_abs_error_deg",
    "met",
    "params",
    "sim_time_s",
    "wall_time_s",
}


def test_run_writes_summary_timeseries_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    # the default run: the sampled 1 kHz loop behind the URDF's effort and torque-rate limits
    assert "spec MET" in text and "sampled at 1000 Hz" in text and "actuator limits ENFORCED" in text
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_KEYS
    assert summary["robot"] == "two_link" and summary["dof"] == 2 and summary["met"] is True
    assert summary["actuator_limits"]["enforced"] is True and summary["actuator_limits"]["effort_Nm"] == [500.0, 500.0]
    assert max(summary["peak_torque_over_effort"]) <= 1.0
    assert max(summary["peak_torque_rate_over_limit"]) <= 1.0 + 1e-9  # the rate limit acts at the start, exactly
    assert summary["params"]["simulation"]["mode"] == "sampled" and summary["params"]["simulation"]["rate_hz"] == 1000
    for name in ("timeseries.npz", "tracking_error.png", "rho.png", "torque.png", "norm_S.png", "mu.png"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob("*.part*"))


def test_run_json_prints_the_summary(tmp_path, capsys):
    code = main(
        [
            "run",
            "--mode",
            "continuous",
            "--no-actuator-limits",
            "--bound",
            "0.5",
            "--t-final",
            "1",
            "--window",
            "0.8",
            "1",
            "--json",
            "--no-figures",
            "--out",
            str(tmp_path),
        ]
    )
    s = json.loads(capsys.readouterr().out)
    assert s["bound_deg"] == [0.5, 0.5] and s["window_s"] == [0.8, 1.0]
    assert s["params"]["controller"]["constants"]["lambdas"] == 30.0
    assert code == (0 if s["met"] else 1)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["run", "--robot", "no_such_arm"], "unknown robot 'no_such_arm'"),
        (["run", "--robot", "missing/arm.urdf"], "URDF file not found"),
        (["run", "--bound", "-1"], "expected a number > 0"),
        (["run", "--k-s", "-3"], "k_s"),
        (["run", "--mode", "fast"], "invalid choice"),
        (["run", "--mode", "continuous"], "--mode continuous is the paper's idealised arm, without actuators"),
        (["run", "--mode", "continuous", "--rate-limit", "100"], "add --no-actuator-limits"),
        (["run", "--mode", "continuous", "--no-actuator-limits", "--rate", "500"], "--mode continuous has no rate"),
        (["run", "--no-actuator-limits", "--rate-limit", "100"], "--rate-limit sets a limit"),
        (["run", "--robot", "ur5", "--amplitude", "200"], "limits of joint 'elbow_joint' (joint 3): desired position"),
        (["run", "--robot", "ur5", "--home", "0", "1"], "home: expected shape (6,), got (2,)"),
        (["fly"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(argv, needle, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "o")] if argv[0] == "run" else argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_malformed_urdf_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    assert main(["run", "--robot", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "malformed URDF" in err and len(err.splitlines()) == 1


@pytest.mark.skipif(shutil.which("pinadapt") is None, reason="console script not installed")
def test_installed_command_works_from_any_directory(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        ["pinadapt", "run", "--t-final", "0.3", "--window", "0.2", "0.3", "--no-figures", "--json"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
    )
    summary = json.loads(proc.stdout)
    assert proc.returncode == (0 if summary["met"] else 1), proc.stderr  # 0: spec met, 1: not met
    assert summary["robot"] == "two_link"
    assert (Path(tmp_path) / "pinadapt-out" / "summary.json").exists()


def test_python_m_pinadapt_help():
    proc = subprocess.run([sys.executable, "-m", "pinadapt", "run", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "--bound" in proc.stdout
