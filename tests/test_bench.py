"""``pinadapt bench``: it prints the tables, writes the JSON, skips a missing peer with a note, rejects bad input.

Speed is not asserted here (a shared machine is noisy): the benchmark prints figures.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinadapt import paper_constants, paper_trajectory
from pinadapt.cli import main
from pinadapt.studies import bench_peers, benchmark

TINY = ["--steps", "20", "--step-samples", "20", "--repeats", "1", "--bounds-samples", "2000", "--t-final", "0.05"]
TINY += ["--robots", "two_link", "--object-calls", "30"]


class _TwoLinkSetup:
    """What the controller-object timing needs of ``pinadapt.setup("two_link")``, without the design's seconds."""

    def __init__(self):
        from pinadapt.control.controller import RobustAdaptiveController
        from pinadapt.control.layout import OutputLayout
        from pinadapt.design.placement import default_networks
        from pinadapt.plant.robot import RobotModel

        self.robot = RobotModel.load("two_link")
        self.q0 = np.zeros(2)
        traj = paper_trajectory()
        self._law = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
        self._traj = traj

    def make_controller(self):
        from pinadapt.deploy.controller import ArmController

        return ArmController(
            self._law,
            sample_time=1e-3,
            trajectory=self._traj,
            effort=self.robot.effort_limit,
            rate=10 * self.robot.effort_limit,
            scale=np.array([[1.2, 0.1], [0.1, 0.8]]),
            command_filter_s=0.005,
            feedforward=1.0,
            gain_bound=100.0,
        )


def test_bench_prints_the_tables_and_writes_the_json(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(bench_peers, "peer_available", lambda name: False)  # as on a machine without the extras
    monkeypatch.setitem(benchmark._SETUPS, "two_link", _TwoLinkSetup())
    out = tmp_path / "sub" / "bench.json"
    assert main(["bench", *TINY, "--peers", "drake", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for heading in ("controller step", "closed-loop simulation", "bounds sampling stage", "peers", "load average"):
        assert heading in text
    assert "skipped: not installed: pip install drake" in text
    report = json.loads(out.read_text())
    assert not list(tmp_path.glob("sub/*.part"))
    assert {"machine", "load_before", "load_after", "controller_step", "simulation", "bounds", "peers"} <= set(report)
    assert report["machine"]["cores"] >= 1 and report["machine"]["blas"]
    sections = {"controller_step", "controller_object", "simulation", "contract", "bounds", "peers"}
    assert set(report["load_at_start_of"]) == sections
    assert text.count("; load ") == 1 + 6  # the header, and every table carries its load
    obj = report["controller_object"]  # what a user's loop calls, beside the bare law's step, and the ratio
    assert obj["calls"] == 30 and obj["bare_law"]["compiled"]
    for key in ("controller", "bare_law"):
        assert 0 < obj[key]["median_us"] <= obj[key]["p99_us"]
    assert obj["ratio_median"] == pytest.approx(obj["controller"]["median_us"] / obj["bare_law"]["median_us"])
    assert obj["closed_loop"]["wall_s_per_simulated_s"] > 0
    for phrase in ("controller object", "ArmController.step(t, q, qdot)", "ratio object / law", "per simulated second"):
        assert phrase in text
    kinds = {(r["robot"], r["kernel"]) for r in report["controller_step"]}
    assert kinds == {("two_link", "compiled"), ("two_link", "numpy")}
    for row in report["controller_step"]:
        assert row["steps"] == 20 and 0 < row["median_us"] <= row["p99_us"] <= row["p999_us"] <= row["max_us"]
    assert all(r["compiled_while_timed"] == 0 for r in report["controller_step"] if r["kernel"] == "compiled")
    c = report["contract"]
    assert c["allocations"]["net_bytes"] < 4096  # nothing kept per step (a leak would grow with 10k steps)
    assert c["allocations"]["kernel"]["in_kernel_body"] == 0  # the kernel's arithmetic allocates nothing
    assert c["simulate_over_bare"] > 0 and c["run"]["wall_time_s"] > 0 and c["import"]["wall_s"] > 0
    gaps = c["clock_gaps"]  # the machine's stall floor, printed beside the step's max
    assert gaps["reads"] > 1000 and gaps["max_gap_us"] > 0 and gaps["gaps_over_threshold"] >= 0
    for phrase in ("step-time contract", "bare loop", "wall_time_s", "import pinadapt", "stall floor"):
        assert phrase in text
    modes = [(r["mode"], r["kernel"]) for r in report["simulation"]]
    assert ("sampled", "compiled") in modes and ("continuous", "numpy") in modes
    for row in report["simulation"]:
        assert row["sim_time_s"] == pytest.approx(0.05) and row["real_time_factor"] > 0
    assert [b["robot"] for b in report["bounds"]] == ["two_link", "panda"]
    ours, *others = report["peers"]
    assert ours["simulator"] == "pinadapt" and ours["ratio"] == 1.0 and ours["steps"] == 4 * 50
    assert 0 < ours["integration_error_deg"] < 1e-6  # RK4 with 4 substeps against 64
    assert others[-1] == {"simulator": "drake", "skipped": "not installed: pip install drake"}


def test_bench_rejects_bad_input_in_one_line(tmp_path, capsys):
    assert main(["bench", "--out", str(tmp_path / "bench.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pinadapt: error: ") and err.count("\n") == 1 and ".json" in err
    assert main(["bench", "--steps", "0"]) == 2
    assert main(["bench", "--peers", "gazebo"]) == 2
    assert not list(tmp_path.iterdir())


def _peer_inputs():
    from pinadapt import OutputLayout, RobustAdaptiveController, default_networks
    from pinadapt.plant.robot import RobotModel

    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    return {"plant": RobotModel.load("two_link"), "controller": ctl, "trajectory": traj, "rate_hz": 1000.0}


def test_drake_simulates_the_same_arm_and_loop():
    pytest.importorskip("pydrake")
    row = bench_peers.drake_sampled(t_final=0.05, fixed_step=2.5e-4, window=(0.0, 0.05), **_peer_inputs())
    assert row["arm_check_max_abs"] < 1e-8  # its q̈ is Pinocchio's
    assert row["samples"] == 51 and row["q"].shape == (51, 2)  # t = 0, 1 ms, ..., 50 ms
    assert 200 <= row["steps"] <= 202
    assert np.all(np.isfinite(row["max_abs_error_deg"]))


def test_rtb_simulates_the_same_arm_and_loop():
    pytest.importorskip("roboticstoolbox")
    row = bench_peers.rtb_sampled(t_final=0.005, window=(0.0, 0.005), **_peer_inputs())
    assert row["arm_check_max_abs"] < 1e-8
    assert row["samples"] == 6 and row["fdyn_calls"] == 5
    assert row["max_abs_error_deg"] == pytest.approx([30.0, 45.0], abs=0.5)  # from rest at 0, q_d(0) = (30°, 45°)


def test_same_work_pairs_each_setting_with_a_peer_setting_at_least_as_accurate():
    from pinadapt.studies.benchmark import same_work

    def row(sim, name, wall, err):
        return {"simulator": sim, "integrator": name, "wall_s": wall, "cpu_s": wall, "integration_error_deg": err}

    rows = [
        row("pinadapt", "RK4 x4", 1.0, 1e-8),
        row("pinadapt", "RK4 x1", 0.5, 1e-5),
        row("drake", "RK3 (Drake's default)", 0.8, 1e-4),
        row("drake", "RK3 1e-6", 1.2, 5e-6),
        row("drake", "RK3 1e-8", 4.0, 1e-7),
        {"simulator": "rtb", "skipped": "not installed"},
    ]
    pairs = {(p["pinadapt"], p["peer"]): p for p in same_work(rows)}
    assert set(pairs) == {
        ("RK4 x4", "RK3 1e-8"),  # none is as accurate: the most accurate
        ("RK4 x4", "RK3 (Drake's default)"),
        ("RK4 x1", "RK3 1e-6"),  # the fastest at least as accurate
        ("RK4 x1", "RK3 (Drake's default)"),
    }
    assert pairs[("RK4 x1", "RK3 1e-6")]["ratio"] == pytest.approx(2.4) and pairs[("RK4 x1", "RK3 1e-6")]["met"]
    assert not pairs[("RK4 x4", "RK3 (Drake's default)")]["met"]  # 0.8x: slower than Drake's default
    assert pairs[("RK4 x4", "RK3 1e-8")]["error_ratio"] == pytest.approx(10.0)
