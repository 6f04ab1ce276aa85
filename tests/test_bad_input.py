"""Bad input to the commands: one line ``pinadapt: error: ...``, exit code 2, no traceback, no output file."""

from __future__ import annotations

import json

import pytest

from pinadapt.cli import main
from pinadapt.plant.robot import shipped_urdf
from pinadapt.studies.sweep_store import read_sweep


def _one_line_exit_2(argv, capsys) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("pinadapt: error: ") and "Traceback" not in err
    return err


@pytest.fixture
def bad_files(tmp_path):
    malformed = tmp_path / "malformed.urdf"
    malformed.write_text("<robot name='x'><link name='a'></robot>")
    tight = tmp_path / "tight.urdf"  # the two-link arm limited to ±0.5 rad: q_d starts at 30°, 45°
    tight.write_text(
        shipped_urdf("two_link")
        .read_text()
        .replace('lower="-3.14159265" upper="3.14159265"', 'lower="-0.5" upper="0.5"')
    )
    configs = {
        "syntax": "rates_hz = [1000",
        "unknown": "payload = 1",
        "negative": "noise_q_rad = [-1e-4, 1e-4]",
        "order": "initial_error_rad = [0.5, -0.5]",
        "wide_start": "initial_error_rad = [-3, 3]",
    }
    for name, text in configs.items():
        (tmp_path / f"{name}.toml").write_text(text + "\n")
    return tmp_path


SWEEP_CASES = [
    (["--robot", "no_such_arm"], "unknown robot 'no_such_arm'"),
    (["--robot", "{d}/malformed.urdf"], "malformed URDF"),
    (["--robot", "{d}/missing.urdf"], "URDF file not found"),
    (["--robot", "ur5", "--lock", "no_such_joint"], "cannot lock unknown joint(s) no_such_joint"),
    (["--robot", "{d}/tight.urdf"], "the desired trajectory leaves the joint limits of joint1: q_d = 0.5236 rad"),
    (["--config", "{d}/syntax.toml"], "not valid TOML"),
    (["--config", "{d}/unknown.toml"], "unknown key(s) payload"),
    (["--config", "{d}/negative.toml"], "noise_q_rad = [-0.0001, 0.0001] must be >= 0"),
    (["--config", "{d}/order.toml"], "low <= high"),
    (["--config", "{d}/wide_start.toml"], "outside its limits"),
    (["--config", "{d}/none.toml"], "cannot read it"),
    (["--n", "0"], "expected a whole number >= 1"),
    (["--seed", "-1"], "expected a whole number >= 0"),
    (["--workers", "-2"], "expected a whole number >= 0"),
    (["--t-final", "-1"], "expected a number > 0"),
    (["--rates", "0"], "expected a number > 0"),
    (["--scheduler", "nonsense"], "cannot connect to the Dask scheduler"),
]


@pytest.mark.parametrize("extra,needle", SWEEP_CASES)
def test_sweep_bad_input(extra, needle, bad_files, capsys):
    out = bad_files / "sweep.csv"
    argv = ["sweep", "--n", "2", "--out", str(out), *[a.format(d=bad_files) for a in extra]]
    assert needle in _one_line_exit_2(argv, capsys)
    assert not out.exists() and not list(bad_files.glob("*.part"))


def test_sweep_needs_n_and_out(capsys):
    assert "needs --n N and --out FILE" in _one_line_exit_2(["sweep", "--n", "3"], capsys)


def test_sweep_never_overwrites_and_resumes_only_the_same_sweep(tmp_path, capsys):
    out = tmp_path / "s.csv"
    code = main(["sweep", "--n", "1", "--workers", "0", "--t-final", "0.3", "--out", str(out)])
    assert code == (0 if read_sweep(out).rows[0]["met"] else 1)  # 0 only when every row met the spec
    capsys.readouterr()
    before = out.read_bytes()
    assert "pass --resume" in _one_line_exit_2(["sweep", "--n", "1", "--out", str(out)], capsys)
    err = _one_line_exit_2(
        ["sweep", "--n", "1", "--seed", "9", "--t-final", "0.3", "--out", str(out), "--resume"], capsys
    )
    assert "written with seed = 0, not 9" in err
    err = _one_line_exit_2(["sweep", "--n", "1", "--out", str(out), "--resume"], capsys)  # t_final differs
    assert "written with config" in err
    assert out.read_bytes() == before
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    assert "not a pinadapt sweep file" in _one_line_exit_2(
        ["sweep", "--n", "1", "--out", str(other), "--resume"], capsys
    )
    assert "is a directory" in _one_line_exit_2(["sweep", "--n", "1", "--out", str(tmp_path)], capsys)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["run", "--delta-mu", "-1"], "design constant delta_mu = -1.0 must be > 0"),
        (["run", "--phi", "0"], "design constant Phi = 0.0 must be > 0"),
        (["run", "--robot", "{d}/malformed.urdf"], "malformed URDF"),
        (["run", "--robot", "no_such_arm"], "unknown robot"),
        (["rates", "--robot", "{d}/malformed.urdf"], "malformed URDF"),
        (["bounds", "--robot", "no_such_arm"], "unknown robot"),
        (["design", "--b-lower", "0.152", "--psi-f", "1", "--dof", "2", "--bound", "1"], "design needs --psi-mu"),
        (["design", "--b-lower", "0.152", "--psi-f", "1", "--psi-mu", "-0.01", "--dof", "2", "--bound", "1"], "> 0"),
        (["design", "--check", "{d}/missing_constants.json"], "--check needs every constant: missing"),
    ],
)
def test_other_commands_bad_input(argv, needle, bad_files, capsys):
    (bad_files / "missing_constants.json").write_text(json.dumps({"b_lower": 0.152, "psi_f": 1.0}))
    out = bad_files / "o"
    full = [a.format(d=bad_files) for a in argv] + (["--out", str(out)] if argv[0] == "run" else [])
    assert needle in _one_line_exit_2(full, capsys)
    assert not out.exists()
