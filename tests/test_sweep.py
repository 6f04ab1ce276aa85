"""``pinadapt sweep``: reproducible rows, a kill-safe file, resume, Dask, failed runs as rows, the summary."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pinadapt.cli import main
from pinadapt.errors import ConfigError
from pinadapt.studies.sweep import SweepTask, run_task
from pinadapt.studies.sweep_config import SweepConfig, load_config, run_seed, sample_conditions
from pinadapt.studies.sweep_store import format_row, read_sweep, write_sweep

SHORT = ["--t-final", "0.3"]


def _exit_code_of(path) -> int:
    """The exit code a finished sweep must have: 0 if its file holds every row and each met the spec, else 1."""
    f = read_sweep(path)
    return 0 if f.complete and all(r["met"] for r in f.rows.values()) else 1


def _conditions_of(row: dict) -> dict:
    skip = ("wall_time_s",)
    return {k: v for k, v in row.items() if k not in skip}


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as fh:
        return [int(c) for c in fh.read().split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
    except FileNotFoundError:
        return False


def test_run_i_is_drawn_from_seed_and_i_alone():
    cfg = SweepConfig()
    a = sample_conditions(cfg, seed=7, index=3, m=2, last_link_kg=2.0)
    assert a == sample_conditions(cfg, seed=7, index=3, m=2, last_link_kg=2.0)
    assert a != sample_conditions(cfg, seed=8, index=3, m=2, last_link_kg=2.0)
    assert a != sample_conditions(cfg, seed=7, index=4, m=2, last_link_kg=2.0)
    # the documented equivalence: child i of SeedSequence(seed).spawn(n), whatever n
    child = np.random.SeedSequence(7).spawn(10)[3]
    assert child.generate_state(4).tolist() == run_seed(7, 3).generate_state(4).tolist()
    lo, hi = cfg.payload_fraction
    assert lo <= a.payload_fraction <= hi and a.payload_kg == pytest.approx(2.0 * a.payload_fraction)
    assert a.rate_hz in cfg.rates_hz and cfg.t_final_s * 0.5 <= a.step_time_s <= cfg.t_final_s * 0.75


def test_a_toml_file_overrides_the_defaults_and_round_trips(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('rates_hz = [2000]\nfriction_Nms_rad = [0, 5]\ndesign = "paper"\n[guard]\nmax_wall_s = 30\n')
    cfg = load_config(path)
    assert cfg.rates_hz == (2000.0,) and cfg.friction_Nms_rad == (0.0, 5.0) and cfg.design == "paper"
    assert cfg.guard.max_wall_s == 30.0 and cfg.payload_fraction == SweepConfig().payload_fraction
    again = tmp_path / "again.toml"
    again.write_text(cfg.to_toml())
    assert load_config(again) == cfg


@pytest.mark.parametrize(
    "text,needle",
    [
        ("rates_hz = [1000", "not valid TOML"),
        ("payload = [0, 1]", "unknown key(s) payload"),
        ("friction_Nms_rad = [-1, 2]", "must be >= 0"),
        ("step_torque_Nm = [5, -5]", "low <= high"),
        ("noise_q_rad = [0]", "must be [low, high]"),
        ("rates_hz = []", "at least one rate"),
        ("rates_hz = [-1000]", "must be > 0"),
        ('t_final_s = "long"', "must be a number"),
        ("[guard]\nmax_wall = 3", "unknown key(s) in [guard]"),
        ("[guard]\nmax_error_rad = 0", "guard.max_error_rad = 0.0 must be > 0"),
        ('design = "fast"', "design = 'fast'"),
        ("step_time_fraction = [0.5, 1.5]", "must lie in [0, 1]"),
    ],
)
def test_a_bad_config_file_is_one_config_error(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_rows_carry_a_crc_and_a_cut_off_or_damaged_line_is_not_a_row(tmp_path):
    cols, kinds = ["index", "met", "x", "why"], {"index": "int", "met": "bool", "x": "float", "why": "str"}
    meta = {"n": 3, "kinds": kinds}
    path = tmp_path / "s.csv"
    write_sweep(path, meta, cols, [{"index": 0, "met": True, "x": 0.5, "why": 'a, "quoted"\nmulti-line text'}])
    line = format_row(cols, kinds, {"index": 1, "met": False, "x": float("nan"), "why": None})
    damaged = format_row(cols, kinds, {"index": 2, "met": True, "x": 1.0, "why": ""}).replace("1.0", "7.0")
    with open(path, "a") as fh:
        fh.write(line + damaged + line[:9])  # a good row, a corrupted one, a cut-off one
    f = read_sweep(path)
    assert sorted(f.rows) == [0, 1] and f.skipped == 2
    assert f.rows[0]["why"] == 'a, "quoted" | multi-line text' and f.rows[0]["met"] is True
    assert np.isnan(f.rows[1]["x"]) and f.rows[1]["why"] is None


def test_sweep_prints_its_ranges_the_fraction_met_and_the_worst_case(tmp_path, capsys):
    out = tmp_path / "s.csv"
    code = main(["sweep", "--n", "3", "--seed", "2", "--workers", "0", "--out", str(out), *SHORT])
    text = capsys.readouterr()
    f = read_sweep(out)
    assert sorted(f.rows) == [0, 1, 2] and f.skipped == 0 and f.meta["n"] == 3 and f.meta["seed"] == 2
    met = sum(r["met"] for r in f.rows.values())
    assert code == (0 if met == 3 else 1)
    for needle in ("payload: point mass at the tool", "joint friction", "measurement noise", "control rate: one of"):
        assert needle in text.out
    assert f"spec met (|e_i| <= 1° in the window): {met} of 3" in text.out
    assert "worst case: run " in text.out and "conditions: rate " in text.out and "payload " in text.out
    assert text.err.count("sweep: ") == 3 and "3/3 rows" in text.err  # plain progress lines (not a terminal)
    row = f.rows[1]
    cond = sample_conditions(SweepConfig(t_final_s=0.3), seed=2, index=1, m=2, last_link_kg=2.0)
    assert row["rate_hz"] == cond.rate_hz and row["e0_rad_joint2"] == cond.initial_error_rad[1]
    assert row["noise_seed"] == cond.noise_seed and row["error"] is None
    assert row["max_abs_error_deg_joint1"] > 0 and row["peak_torque_Nm_joint2"] > 0 and row["wall_time_s"] > 0


def test_a_killed_sweep_resumes_with_only_the_missing_rows(tmp_path, capsys):
    out = tmp_path / "kill.csv"
    n = 8
    argv = ["sweep", "--n", str(n), "--seed", "5", "--out", str(out), *SHORT]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "pinadapt", *argv, "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own process group, cleaned up at the end
        env=env,
    )
    deadline = time.monotonic() + 120
    done = 0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                done = len(read_sweep(out).rows)
            except (OSError, ConfigError):
                done = 0
            if done >= 2:
                break
            time.sleep(0.05)
        workers = _children(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)  # the main process only: its pool workers must not outlive it
        proc.wait()
        gone_by = time.monotonic() + 10
        while time.monotonic() < gone_by and any(_alive(w) for w in workers):
            time.sleep(0.1)
        assert workers and not any(_alive(w) for w in workers), "pool workers outlived the sweep"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of its process group
        proc.wait()
    before = read_sweep(out)
    assert 2 <= len(before.rows) < n, "the sweep was not killed half-way"
    assert not before.complete and len(before.missing) == n - len(before.rows)  # it does not look complete
    with open(out, "a") as fh:
        fh.write("7,true,tr")  # as if killed in the middle of writing a row
    code = main([*argv, "--resume", "--workers", "0"])
    text = capsys.readouterr().out
    assert code == _exit_code_of(out)
    assert f"{len(before.rows)} kept, 1 damaged line(s) dropped; running {n - len(before.rows)}" in text
    after = read_sweep(out)
    assert sorted(after.rows) == list(range(n)) and after.skipped == 0 and after.complete
    assert len(out.read_text().splitlines()) == 2 + n  # header, columns, exactly N rows
    for i, row in before.rows.items():
        assert after.rows[i] == row  # kept, not run again
    cfg = SweepConfig(t_final_s=0.3)
    for i, row in after.rows.items():
        cond = sample_conditions(cfg, seed=5, index=i, m=2, last_link_kg=2.0)
        assert row["rate_hz"] == cond.rate_hz and row["friction_Nms_rad_joint1"] == cond.friction_Nms_rad[0]
    i = min(before.rows)  # a row from the killed process equals the same run made again
    assert _conditions_of(run_task(SweepTask("two_link", None, cfg, 5, i))) == _conditions_of(before.rows[i])


def test_a_sweep_on_a_dask_local_cluster_gives_the_same_rows(tmp_path, capsys):
    from dask.distributed import LocalCluster

    local, remote = tmp_path / "local.csv", tmp_path / "dask.csv"
    argv = ["sweep", "--n", "3", "--seed", "11", *SHORT]
    assert main([*argv, "--out", str(local), "--workers", "0"]) == _exit_code_of(local)
    with LocalCluster(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as cluster:
        code = main([*argv, "--out", str(remote), "--scheduler", cluster.scheduler_address])
    assert code == _exit_code_of(remote)
    assert f"on Dask scheduler {cluster.scheduler_address}" in capsys.readouterr().out
    a, b = read_sweep(local).rows, read_sweep(remote).rows
    assert sorted(b) == [0, 1, 2]
    assert all(_conditions_of(a[i]) == _conditions_of(b[i]) for i in range(3))


def test_a_failed_run_is_a_row_with_its_error_and_the_sweep_goes_on(tmp_path, capsys, monkeypatch):
    import pinadapt.studies.sweep as sweep

    real = sweep._simulate

    def flaky(config, plant, trajectory, bounds, cond):
        if cond.index == 1:
            raise RuntimeError("solver exploded")
        return real(config, plant, trajectory, bounds, cond)

    monkeypatch.setattr(sweep, "_simulate", flaky)
    out = tmp_path / "s.csv"
    assert main(["sweep", "--n", "2", "--workers", "0", "--out", str(out), *SHORT]) == 1
    rows = read_sweep(out).rows
    assert rows[1]["error"] == "RuntimeError: solver exploded" and rows[1]["met"] is False
    assert rows[1]["rate_hz"] > 0  # its conditions are still recorded
    assert rows[0]["error"] is None
    text = capsys.readouterr().out
    assert "1 failed with an error" in text and "worst case: run 1" in text and "solver exploded" in text


def test_a_payload_far_beyond_the_assumptions_ends_runs_early_not_the_sweep(tmp_path, capsys):
    cfg = tmp_path / "heavy.toml"
    cfg.write_text("payload_fraction = [100, 100]\nrates_hz = [1000]\nt_final_s = 0.6\n")
    out = tmp_path / "s.csv"
    assert main(["sweep", "--n", "1", "--workers", "0", "--config", str(cfg), "--out", str(out), "--json"]) == 1
    summary = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert summary["rows"] == 1 and summary["met"] == 0 and summary["ended_early"] == 1
    assert summary["worst"]["index"] == 0 and summary["worst_severity"] is None  # an ended run ranks worst: inf -> null
    row = read_sweep(out).rows[0]
    assert row["completed"] is False and row["reason"].startswith("left Ω at t=") and row["error"] is None
    assert row["payload_kg"] == pytest.approx(200.0)
