"""pinadapt.setup: one call for any arm, the same constants on every path, honest labels, ensembles, locks."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from pinadapt.cli import main
from pinadapt.studies.ensemble import fork_map

ROOT = Path(__file__).resolve().parent.parent


def docs_example() -> str:
    """The first Python block of docs/setup.md: the example a user copies (robot string "two_link")."""
    text = (ROOT / "docs" / "setup.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S)
    assert block is not None
    code = block.group(1)
    assert 's = pinadapt.setup("two_link", bound_deg=1.0, rate_hz=1000)' in code
    return code


def _example_worst_of_starts(task: tuple[str, int]) -> tuple[str, list[list[float]]]:
    """Run the docs' example unchanged but for the robot string (in a worker); ``starts`` noise seeds."""
    import pinadapt
    from pinadapt.design.setup import setup

    robot, starts = task
    real = setup(robot, bound_deg=1.0, rate_hz=1000)  # the real call (a worker may have patched pinadapt.setup)
    assert real.robot.urdf_path is None or robot in ("ur5", "panda", "two_link") or str(real.robot.urdf_path) == robot
    code = docs_example().replace('"two_link"', repr(robot))
    simulate = pinadapt.simulate
    out = []
    for k in range(starts):
        asked: dict = {}

        def fake_setup(r, *, bound_deg, rate_hz, _s=real, _asked=asked):
            _asked.update(robot=r, bound_deg=bound_deg, rate_hz=rate_hz)
            return _s

        pinadapt.setup = fake_setup  # a forked worker: the parent's pinadapt is untouched
        pinadapt.simulate = lambda s, _k=k: simulate(s, seed=_k)  # member k: the sensor-noise seed k
        ns: dict = {}
        exec(compile(code, "docs/setup.md", "exec"), ns)
        assert asked == {"robot": robot, "bound_deg": 1.0, "rate_hz": 1000}
        out.append(np.degrees(ns["worst"]).tolist())
    pinadapt.setup, pinadapt.simulate = setup, simulate
    return robot, out


def planar_urdf_path(tmp_path: Path) -> str:
    from test_other_arms import planar_urdf

    path = tmp_path / "planar3.urdf"
    path.write_text(planar_urdf())
    return str(path)


def test_the_docs_example_meets_one_degree_at_1khz_on_every_arm(tmp_path):
    """two_link, UR5 and a user's URDF in the default real loop, ten periods: the last one within ±1°.

    (Panda and Z1 refuse ±1° at 1 kHz with one sample of latency: tests/test_error_loop.py.)
    """
    urdf = planar_urdf_path(tmp_path)
    robots = ["two_link", "ur5", urdf]
    results = dict(fork_map(_example_worst_of_starts, [(r, 1) for r in robots]))
    worst = {r: max(max(run) for run in results[r]) for r in robots}
    missed = {r: round(w, 3) for r, w in worst.items() if not w <= 1.0}
    assert not missed, f"worst max |e|: {worst}"
    print({r: round(w, 3) for r, w in worst.items()})


def test_design_and_run_use_the_same_constants_at_1khz(tmp_path, capsys):
    assert main(["design", "--rate", "1000", "--robot", "two_link", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    out = tmp_path / "o"
    argv = ["run", "--mode", "sampled", "--rate", "1000", "--t-final", "0.3", "--no-figures", "--out", str(out)]
    main([*argv, "--json"])
    s = json.loads(capsys.readouterr().out)
    used = s["params"]["controller"]["constants"]
    assert {k: v["value"] for k, v in d["constants"].items()} == used
    assert used["Phi"] > 0.3  # the rate rule widened the paper's layer
    # at a rate, the constants in use are the conditioned design's (the law in z), labelled as such
    assert d["bound_status"] == s["bound_status"] == "rate-rule-only"
    assert d["joint_space_constants"]["k_s"]["value"] != used["k_s"]
    # and `rates` gives the same row constants for the same question
    assert main(["rates", "--rates", "1000", "--t-final", "0.3", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["constants"] == used and rows[0]["bound_status"] == "rate-rule-only"


def test_design_verify_simulates_perturbed_starts_and_says_what_feasible_means(capsys):
    assert main(["design", "--rate", "1000", "--robot", "two_link", "--verify", "2"]) == 0
    out = capsys.readouterr().out
    assert "verified by simulation (2 starts): worst max |e|" in out
    assert "not a guarantee" in out and "ensemble: 2 starts" in out and "peak |τ| N·m per joint: worst" in out
    assert "NOT guaranteed" in out and " feasible" not in out


def test_the_papers_constants_fail_and_auto_is_guaranteed_only_where_the_start_is_in_m(tmp_path, capsys):
    ideal = ["--mode", "continuous", "--no-actuator-limits"]  # the only loop where Theorem 2 applies as stated
    out = tmp_path / "p"
    main(["run", *ideal, "--t-final", "0.2", "--no-figures", "--out", str(out)])
    text = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["bound_status"] == "conditions-fail"
    assert {"(78b)", "(78c)"} <= set(s["params"]["bound_conditions"]["failing_conditions"])
    assert "NOT guaranteed" in text and "(78b)" in text and "(78c)" in text and "guaranteed (every" not in text
    fitted = s["params"]["bound_conditions"]["fitted_bounds"]
    assert fitted["psi_f"] > 10 * s["params"]["controller"]["constants"]["psi_f"]  # fit, not the assumed 1
    out = tmp_path / "a"
    main(["run", *ideal, "--design", "auto", "--t-final", "0.2", "--no-figures", "--out", str(out)])
    text = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    # every condition holds, but from zero weights V(0) of (57) is far above the V_0 that keeps M inside the tube
    assert s["bound_status"] == "region-unchecked" and s["params"]["bound_conditions"]["failing_conditions"] == []
    assert "every condition holds" in text and "(80b) V(0) = " in text and "guaranteed (every" not in text
    out = tmp_path / "d"  # the default run: sampled at 1 kHz behind the limits, where only the rate rule speaks
    main(["run", "--t-final", "0.2", "--no-figures", "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert s["bound_status"] == "rate-rule-only" and "guaranteed (every" not in capsys.readouterr().out


def test_a_sampled_design_is_labelled_rate_rule_only(two_link):
    from pinadapt.design.setup import setup

    s = setup(two_link, bound_deg=1.0, rate_hz=1000, design="auto")
    assert s.bound_status == "rate-rule-only" and "NOT guaranteed at 1000 Hz" in s.report.bound_text
    assert s.digital is not None and s.digital.sample_time == 1e-3
    c = s.at_rate(None)
    assert c.bound_status == "region-unchecked" and c.digital is None and c.constants == s.base.constants
    # the same constants with the weights starting at the fit's (θ̃(0) = 0): the start lies in M, guaranteed
    from dataclasses import replace

    from pinadapt.design.setup import bound_status

    at_fit = replace(c.report.fitted, theta_f_sq=0.0, theta_0_sq=0.0)
    status, text, failing, _ = bound_status(c.constants, dof=2, bound_deg=1.0, fitted=at_fit)
    assert status == "guaranteed" and failing == () and "(80b) V(0) = 0 <= V_0" in text
    # a start off the reference by more than the tube allows: not shown in M either
    status, text, _, _ = bound_status(c.constants, dof=2, bound_deg=1.0, fitted=at_fit, s0=10.0)
    assert status == "region-unchecked" and "(80b)" in text
    assert s.at_rate(1000).constants == s.constants  # rates' rows = setup at that rate


def test_run_starts_gives_per_joint_worst_and_median_under_ensemble(tmp_path, capsys):
    out = tmp_path / "e"
    argv = ["run", "--mode", "sampled", "--rate", "1000", "--starts", "20", "--t-final", "1.2", "--window", "1", "1.2"]
    main([*argv, "--no-figures", "--out", str(out), "--json"])
    s = json.loads(capsys.readouterr().out)
    e = s["ensemble"]
    assert e["starts"] == 20 and len(e["runs"]) == 20 and e["perturb_start_rad"] == 0.01 and e["seed"] == 0
    err = e["max_abs_error_deg"]
    assert len(err["worst"]) == len(err["median"]) == len(err["spread"]) == 2
    runs = np.array([r["max_abs_error_deg"] for r in e["runs"]])
    assert err["worst"] == pytest.approx(runs.max(axis=0).tolist())
    assert err["median"] == pytest.approx(np.median(runs, axis=0).tolist())
    assert runs[0].tolist() == pytest.approx(s["max_abs_error_deg"])  # the first start is the run written
    starts = np.array([r["q0_rad"] for r in e["runs"]])
    assert np.all(np.abs(starts - 0.0) < 0.06) and len({tuple(q) for q in starts.tolist()}) == 20
    # what the blended start does not erase varies too: the sensor-noise seed and the initial velocity
    assert [r["noise_seed"] for r in e["runs"]] == list(range(20))
    v0 = np.array([r["qdot0_rad_s"] for r in e["runs"]])
    assert np.all(v0[0] == 0.0) and len({tuple(v) for v in v0.tolist()}) == 20
    assert err["spread"][0] > 0.0 or err["spread"][1] > 0.0  # the members differ
    assert json.loads((out / "summary.json").read_text())["ensemble"]["met"] == e["met"]


def test_grippers_are_locked_by_default_and_lock_none_keeps_them(capsys):
    from pinadapt.plant.robot import RobotModel

    z1 = RobotModel.load("z1")
    assert z1.locked == ("jointGripper",) and z1.m == 6
    assert RobotModel.load("z1", lock=()).m == 7
    assert RobotModel.load("panda").locked == ("panda_finger_joint1", "panda_finger_joint2")
    assert RobotModel.load("ur5").locked == () and RobotModel.load("two_link").locked == ()
    from pinadapt.cli.main import get_argument_parser

    parser = get_argument_parser()
    for command in ("run", "rates", "bounds", "sweep", "compare", "design"):
        assert parser.parse_args([command, "--lock", "none"]).lock == []
        assert parser.parse_args([command, "--lock", "a", "b"]).lock == ["a", "b"]
        assert parser.parse_args([command]).lock is None
    assert main(["run", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split()).replace("-- ", "--")  # argparse wraps at the hyphen
    assert "Z1's jointGripper" in help_text and "'--lock none' keeps them all" in help_text


def test_the_bound_rule_is_the_users_choice_and_is_recorded(tmp_path, capsys):
    from pinadapt.design.setup import setup
    from pinadapt.errors import DesignConstantError

    s = setup("two_link", bound_deg=1.0, rate_hz=1000, bound_rule="guaranteed")
    assert s.conditioned.rule_used == "guaranteed" and max(s.conditioned.guaranteed_bound_deg) <= 1.0 + 1e-9
    with pytest.raises(DesignConstantError, match="bound_rule"):
        setup("two_link", bound_deg=1.0, rate_hz=1000, conditioning="none", bound_rule="sqrt")
    out = tmp_path / "r"
    code = main(["run", "--bound-rule", "sqrt", "--t-final", "0.2", "--no-figures", "--out", str(out)])
    assert "bound rule sqrt -> sqrt" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert code == (0 if s["met"] else 1) and "bound rule sqrt -> sqrt" in s["bound_text"]
