"""The controller a user deploys: one object (Setup.make_controller), saved to a file, loaded without the model."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pinadapt
from pinadapt.cli import main
from pinadapt.control.sensing import Sensing
from pinadapt.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def two_link_setup():
    return pinadapt.setup("two_link", bound_deg=1.0, rate_hz=1000)


def readme_loop() -> str:
    """The README's Python example: the user's own loop around ctrl.step."""
    import re

    text = (ROOT / "README.md").read_text()
    return next(b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "make_controller" in b)


def _closed_loop(ctrl, robot, q0, steps, *, seed=0, exact=False):
    """The loop a user writes: sensors, ctrl.step, one sample of latency, the drive, RK4 over the sample."""
    from pinadapt.sim.zoh import rk4_hold

    T = ctrl.sample_time
    sensors = pinadapt.SensorModel(Sensing.exact() if exact else ctrl.sensing, T, seed=seed)
    q, v = np.array(q0, dtype=float), np.zeros(robot.m)
    sensors.reset(q, v)
    pending = [np.zeros(robot.m)] * ctrl.sensing.delay_samples
    taus, qs = [], []
    for k in range(steps):
        qm, vm = sensors.measure(q, v)
        pending.append(ctrl.step(k * T, qm, vm))
        tau = pending.pop(0)
        taus.append(tau)
        qs.append(q.copy())
        q, v = rk4_hold(robot.forward_dynamics, q, v, tau, k * T, T / 4, 4)
    return np.array(qs), np.array(taus)


def test_the_controller_object_is_what_simulate_runs(two_link_setup):
    """pinadapt.simulate(setup) and a hand-written loop around ctrl.step give the same torques."""
    s = two_link_setup
    r = pinadapt.simulate(s, t_final=0.5)
    ctrl = s.make_controller()
    qs, taus = _closed_loop(ctrl, s.robot, s.q0, r.t.size)
    assert r.completed
    np.testing.assert_allclose(taus, r.u, atol=1e-6 * 500)
    np.testing.assert_allclose(qs, r.q, atol=1e-9)
    assert r.info["sensing"]["delay_samples"] == 1 and r.info["sensing"]["seed"] == 0


def test_a_saved_controller_loads_and_steps_identically(two_link_setup, tmp_path):
    s = two_link_setup
    ctrl = s.make_controller()
    paths = ctrl.save(tmp_path / "arm.toml")
    assert [p.name for p in paths] == ["arm.toml", "arm.npz"]
    text = (tmp_path / "arm.toml").read_text()
    for key in ("kappa", "gain_bound", "scale_P", "effort_Nm", "velocity_filter_hz", "bound_text", "model_sha256"):
        assert key in text
    loaded = pinadapt.load_controller(tmp_path / "arm.toml")
    a, b = _closed_loop(ctrl, s.robot, s.q0, 400), _closed_loop(loaded, s.robot, s.q0, 400)
    np.testing.assert_array_equal(a[1], b[1])
    assert loaded.describe()["sensing"] == ctrl.describe()["sensing"]
    assert loaded.joint_names == ("joint1", "joint2")


def test_a_saved_controller_steps_with_the_model_libraries_blocked(two_link_setup, tmp_path):
    """The robot's computer: pinocchio, example_robot_data and mujoco cannot be imported, and are not needed."""
    two_link_setup.make_controller().save(tmp_path / "arm.toml")
    code = textwrap.dedent(
        f"""
        import sys
        for name in ("pinocchio", "example_robot_data", "mujoco", "meshcat", "matplotlib"):
            sys.modules[name] = None  # import raises ImportError
        import numpy as np
        import pinadapt
        ctrl = pinadapt.load_controller({str(tmp_path / "arm.toml")!r})
        q = np.zeros(2)
        for k in range(50):
            tau = ctrl.step(k * 1e-3, q, np.zeros(2))
        assert tau.shape == (2,) and np.all(np.isfinite(tau)) and np.any(tau != 0)
        bad = [m for m in sys.modules if m.split(".")[0] in ("pinocchio", "example_robot_data", "mujoco")
               and sys.modules[m] is not None]
        assert not bad, bad
        print("ok", tau.tolist())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("ok")


def test_a_broken_controller_file_is_one_clear_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('format = "pinadapt-controller/1"\narrays = "missing.npz"\n')
    with pytest.raises(ConfigError, match="arrays file"):
        pinadapt.load_controller(bad)
    bad.write_text("not = [toml")
    with pytest.raises(ConfigError, match="not TOML"):
        pinadapt.load_controller(bad)
    with pytest.raises(ConfigError, match="does not exist"):
        pinadapt.load_controller(tmp_path / "nope.toml")


def test_design_save_then_run_config_reproduces_run(tmp_path, capsys):
    cfg = tmp_path / "arm.toml"
    assert main(["design", "--robot", "two_link", "--rate", "1000", "--save", str(cfg)]) == 0
    capsys.readouterr()
    runs = []
    for extra in (["--config", str(cfg)], []):
        out = tmp_path / f"o{len(runs)}"
        main(["run", *extra, "--t-final", "3", "--no-figures", "--out", str(out), "--json"])
        runs.append(json.loads(capsys.readouterr().out))
    a, b = runs
    assert a["max_abs_error_deg"] == b["max_abs_error_deg"]
    assert a["period_max_error_deg"] == b["period_max_error_deg"]
    assert a["sensing"] == b["sensing"] and a["controller_file"] == str(cfg)
    assert main(["run", "--config", str(cfg), "--k-s", "3", "--out", str(tmp_path / "x")]) == 2
    assert "carries its design" in capsys.readouterr().err


def test_ideal_sensing_is_the_exact_state(two_link_setup):
    s = two_link_setup
    ctrl = s.make_controller()
    assert ctrl.sensing.delay_samples == 1 and ctrl.sensing.velocity_filter_hz == 100.0
    r = pinadapt.simulate(s, t_final=0.2)
    ideal = pinadapt.simulate(
        pinadapt.ArmController(ctrl.law, **_kwargs(ctrl, Sensing.exact())), plant=s.robot, t_final=0.2, q0=s.q0
    )
    assert r.info["sensing"]["ideal"] is False and ideal.info["sensing"]["ideal"] is True
    assert not np.allclose(r.u, ideal.u)  # the sensing changes what the controller does


def _kwargs(ctrl, sensing):
    loop = ctrl.loop
    return dict(
        sample_time=ctrl.sample_time,
        trajectory=ctrl.trajectory,
        effort=loop.effort,
        rate=loop.rate,
        scale=loop.scale,
        command_filter_s=loop.filter_time,
        blend_s=ctrl.blend_s,
        feedforward=loop.feedforward,
        sensing=sensing,
        kappa=ctrl.kappa,
        gain_bound=ctrl.gain_bound,
    )


def test_the_readme_loop_prints_what_run_prints(capsys, tmp_path):
    """The README's own loop around Pinocchio's forward dynamics gives `pinadapt run`'s max |e| to the printed digit."""
    code = readme_loop()
    assert "ctrl.step(t, " in code and "pinadapt.studies" not in code
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    printed = capsys.readouterr().out
    worst = np.degrees(ns["worst"])
    assert main(["run", "--no-figures", "--out", str(tmp_path), "--json"]) in (0, 1)
    s = json.loads(capsys.readouterr().out)
    assert [f"{v:.3f}" for v in worst] == [f"{v:.3f}" for v in s["max_abs_error_deg"]], (worst, s["max_abs_error_deg"])
    assert s["bound_text"] in printed  # the label the README prints is the label of the controller it runs
    assert s["met"] and max(worst) <= 1.0


def test_robot_server_takes_the_same_controller_file(two_link_setup, tmp_path):
    """`pinadapt robot-server --config FILE` serves the file's arm at its rate; another --robot is refused."""
    two_link_setup.make_controller().save(tmp_path / "arm.toml")
    base = [sys.executable, "-m", "pinadapt", "robot-server", "--config", str(tmp_path / "arm.toml"), "--port", "0"]
    ok = subprocess.run([*base, "--timeout", "1"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert "serving on 127.0.0.1:" in ok.stderr and "at 1000 Hz" in ok.stderr
    bad = subprocess.run([*base, "--robot", "ur5", "--timeout", "1"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "was designed for two_link" in bad.stderr and bad.stderr.count("\n") == 1


@pytest.mark.parametrize(
    "robot,ideal,bound",
    [("two_link", True, 1.0), ("ur5", False, 1.0), ("panda", False, 1.6), ("examples/planar3.urdf", False, 1.0)],
)
def test_the_readme_loop_gives_runs_numbers_on_every_default_arm(robot, ideal, bound, capsys, tmp_path):
    """The README's loop, the robot string changed (Panda: the ±1.6° its design names for 1 kHz; the exact state
    for --ideal-sensing): `pinadapt run`'s max |e|, within the bound."""
    code = readme_loop()
    path = str(ROOT / robot) if robot.endswith(".urdf") else robot
    call = f"pinadapt.setup({path!r}, bound_deg={bound}, rate_hz=1000"
    code = code.replace('pinadapt.setup("two_link", bound_deg=1.0, rate_hz=1000', call)
    if ideal:
        code = code.replace(call, call + ", sensing=pinadapt.Sensing.exact()")
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    worst = np.degrees(ns["worst"])
    capsys.readouterr()
    argv = ["run", "--robot", path, "--bound", str(bound), "--no-figures", "--out", str(tmp_path), "--json"]
    assert main([*argv, *(["--ideal-sensing"] if ideal else [])]) in (0, 1)
    s = json.loads(capsys.readouterr().out)
    assert [f"{v:.3f}" for v in worst] == [f"{v:.3f}" for v in s["max_abs_error_deg"]], (worst, s["max_abs_error_deg"])
    assert s["sensing"]["ideal"] is ideal
    assert s["met"] and max(worst) <= bound, worst
