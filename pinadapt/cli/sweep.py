"""``pinadapt sweep``: a Monte-Carlo robustness campaign, locally or on a Dask cluster, resumable."""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from pinadapt._atomic import check_writable_dir, exclusive_lock, json_text
from pinadapt.cli._common import MAX_SWEEP_RUNS, add_lock_option, rate_type, t_final_type, whole_number
from pinadapt.cli.rates import _vec as rates_vec
from pinadapt.errors import ConfigError


def add_parser(sub: Any) -> None:
    """Register ``sweep`` on the subparsers ``sub``."""
    p = sub.add_parser(
        "sweep",
        help="Monte-Carlo robustness campaign over initial state, payload, friction, disturbance, noise and rate",
    )
    p.add_argument("--robot", default="two_link", help="two_link (default), an example-robot-data name, or PATH.urdf")
    p.add_argument(
        "--n",
        type=functools.partial(whole_number, most=MAX_SWEEP_RUNS),
        metavar="N",
        help=f"number of runs (rows; at most {MAX_SWEEP_RUNS})",
    )
    p.add_argument("--seed", type=lambda s: whole_number(s, least=0), default=0, metavar="S", help="default 0")
    p.add_argument("--out", metavar="FILE", help="the CSV file the rows are appended to as runs finish")
    p.add_argument("--resume", action="store_true", help="continue FILE: run only the rows it does not have")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler (tcp://HOST:8786); default: local pool")
    p.add_argument(
        "--workers",
        type=lambda s: whole_number(s, least=0),
        metavar="K",
        help="local pool size (default: the number of CPUs, at most N; 0 = run in this process)",
    )
    p.add_argument("--config", metavar="FILE.toml", help="ranges and settings; keys override the defaults")
    p.add_argument("--t-final", type=t_final_type, metavar="S", help="run length [s] (overrides the config)")
    p.add_argument("--rates", type=rate_type, nargs="+", metavar="HZ", help="control rates (overrides)")
    p.add_argument(
        "--design",
        choices=["conditioned", "rule", "paper"],
        help="the controller (overrides the config; default conditioned: the one `run` runs)",
    )
    add_lock_option(p)
    p.add_argument(
        "--plant",
        choices=["pinocchio", "mujoco"],
        help="engine (overrides the config's plant; MuJoCo's armature/damping/friction-loss ranges are config keys)",
    )
    p.add_argument("--show-config", action="store_true", help="print the configuration as TOML and exit")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=sweep_command)


def sweep_command(args: argparse.Namespace) -> int:
    from pinadapt.studies.sweep import prepare_sweep

    config = _config(args)
    if args.show_config:
        print(config.to_toml(), end="")
        return 0
    if args.n is None or args.out is None:
        raise ConfigError("pinadapt sweep needs --n N and --out FILE (or --show-config)")
    out = _out_path(args.out)
    setup = prepare_sweep(robot=args.robot, lock=args.lock, config=config)
    with exclusive_lock(out, "--out"):  # one writer per sweep file: a second sweep on it exits 2 at once
        return _sweep_locked(args, config, setup, out)


def _sweep_locked(args: argparse.Namespace, config: Any, setup: Any, out: Path) -> int:
    from pinadapt.studies.sweep import SweepTask, summarize_sweep
    from pinadapt.studies.sweep_exec import connect, iter_rows
    from pinadapt.studies.sweep_store import RowAppender, read_sweep, write_sweep

    n, seed = int(args.n), int(args.seed)
    meta = {
        "format": "pinadapt sweep v1",
        "robot": args.robot,
        "lock": args.lock,
        "seed": seed,
        "n": n,
        "joint_names": list(setup.joint_names),
        "config": config.to_dict(),
        "kinds": setup.kinds,
        "seeding": "run i: numpy.random.SeedSequence(seed, spawn_key=(i,))",
    }
    rows, skipped = _existing_rows(out, args.resume, meta, setup.columns)
    client = connect(args.scheduler) if args.scheduler else None
    missing = [i for i in range(n) if i not in rows]
    workers = min(os.cpu_count() or 1, len(missing)) if args.workers is None else args.workers
    where = f"Dask scheduler {args.scheduler}" if client is not None else _local(workers)
    report = sys.stderr if args.json else sys.stdout  # --json keeps stdout for the JSON
    _print_header(report, setup.robot, len(setup.joint_names), n, seed, out, config)
    print(
        f"  rows in {out}: {len(rows)} kept"
        + (f", {skipped} damaged line(s) dropped" if skipped else "")
        + f"; running {len(missing)} on {where}",
        file=report,
        flush=True,
    )
    write_sweep(out, meta, setup.columns, [rows[i] for i in sorted(rows)])  # atomic; a cut-off last line goes
    lock = None if args.lock is None else tuple(args.lock)
    tasks = [SweepTask(args.robot, lock, config, seed, i) for i in missing]
    started = time.perf_counter()
    try:
        with RowAppender(out, setup.columns, setup.kinds) as appender, _Progress(n, len(rows)) as progress:
            for row in iter_rows(tasks, workers=workers, client=client):
                appender.append(row)
                rows[int(row["index"])] = row
                progress.done(row, setup.joint_names)
    finally:
        if client is not None:
            client.close()
    on_disk = read_sweep(out)  # the report counts the rows in the file, not those in memory
    summary = summarize_sweep(on_disk.rows, n=n, joint_names=setup.joint_names, bound_deg=config.bound_deg)
    elapsed = time.perf_counter() - started
    summary.update({"file": str(out), "seed": seed, "elapsed_s": elapsed, "ran": len(missing), "where": where})
    if args.json:
        print(json_text(summary))
    else:
        _print_summary(summary, setup.joint_names, config.bound_deg)
    return 0 if summary["met"] == n and summary["rows"] == n else 1


def _config(args: argparse.Namespace) -> Any:
    """The defaults, then --config, then the options."""
    from pinadapt.studies.sweep_config import SweepConfig, load_config

    config = load_config(args.config) if args.config else SweepConfig()
    changes = {"t_final_s": args.t_final, "rates_hz": args.rates, "design": args.design, "plant": args.plant}
    return config.replace(**{k: v for k, v in changes.items() if v is not None})


def _existing_rows(
    out: Path, resume: bool, meta: dict[str, Any], columns: list[str]
) -> tuple[dict[int, dict[str, Any]], int]:
    """The rows FILE already has (with --resume) and the number of damaged lines; checks it is the same sweep."""
    from pinadapt.studies.sweep_store import read_sweep

    if not out.exists():
        return {}, 0
    if not resume:
        raise ConfigError(f"{out} exists: pass --resume to continue it, or remove it to start again")
    old = read_sweep(out)
    _check_same_sweep(out, old.meta, meta, old.columns, columns)
    n = meta["n"]
    if old.rows and max(old.rows) >= n:
        top = max(old.rows)
        raise ConfigError(f"{out} has rows up to index {top}: --n {n} is too small (it had n = {old.meta['n']})")
    return old.rows, old.skipped


def _print_header(report: Any, robot: str, m: int, n: int, seed: int, out: Path, config: Any) -> None:
    from pinadapt.studies.sweep_config import describe_ranges

    print(f"pinadapt sweep: robot {robot} ({m} joints), N = {n}, seed {seed}, {out}", file=report)
    for line in describe_ranges(config):
        print(f"  {line}", file=report)


def _out_path(text: str) -> Path:
    path = Path(text).expanduser()
    if path.is_dir():
        raise ConfigError(f"--out {text!r} is a directory; expected a file name such as sweep.csv")
    if not path.parent.absolute().is_dir():
        raise ConfigError(f"--out {text!r}: the directory {str(path.parent)!r} does not exist")
    check_writable_dir(path, "--out file")  # before any run
    return path


def _check_same_sweep(
    out: Path, old: dict[str, Any], new: dict[str, Any], old_cols: list[str], cols: list[str]
) -> None:
    if isinstance(old.get("config"), dict):  # a file from before a config key existed has that key's default
        from pinadapt.studies.sweep_config import SweepConfig

        old = {**old, "config": {**SweepConfig().to_dict(), **old["config"]}}
    for key in ("robot", "lock", "seed", "config"):
        if old.get(key) != new[key]:
            raise ConfigError(
                f"--resume: {out} was written with {key} = {json.dumps(old.get(key))}, not {json.dumps(new[key])}; "
                "resume with the same settings (or start a new file)"
            )
    if old_cols != cols:
        raise ConfigError(f"--resume: the columns of {out} differ from this version's")


def _local(workers: int) -> str:
    return "this process (--workers 0)" if workers == 0 else f"a local pool of {workers} process(es)"


class _Progress:
    """A tqdm bar on a terminal (stderr), else one plain line per finished run."""

    def __init__(self, n: int, done: int) -> None:
        self.n = n
        self.count = done
        self.bar: Any = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=n, initial=done, unit="run", file=sys.stderr, dynamic_ncols=True, desc="sweep")

    def done(self, row: dict[str, Any], joints: tuple[str, ...]) -> None:
        self.count += 1
        status = "met" if row.get("met") else ("error" if row.get("error") else "not met")
        errs = [row.get(f"max_abs_error_deg_{j}") for j in joints]
        text = f"run {row['index']}: {status}, max |e| {_vec(errs)} deg, {row.get('wall_time_s') or 0.0:.2f} s"
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.update(1)
        else:
            print(f"sweep: {self.count}/{self.n} rows ({text})", file=sys.stderr, flush=True)

    def __enter__(self) -> _Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


def _print_summary(s: dict[str, Any], joints: tuple[str, ...], bound: float) -> None:
    n, k = s["n"], s["rows"]
    print(f"pinadapt sweep: {k} of {n} rows in {s['file']}; ran {s['ran']} in {s['elapsed_s']:.1f} s on {s['where']}")
    if s["missing"]:
        print(f"  INCOMPLETE: {len(s['missing'])} rows missing; rerun with --resume")
    print(
        f"  spec met (|e_i| <= {bound:g}° in the window): {s['met']} of {k} ({100 * s['fraction_met']:.1f}%); "
        f"not met: {s['not_met']}"
    )
    print(
        f"  of those: {s['ended_early']} ended early (left Ω by the guard, or a non-finite state), "
        f"{s['errors']} failed with an error"
    )
    print(
        f"  max |e| per joint over the runs: median {_vec(s['median_max_abs_error_deg'])} deg, "
        f"largest {_vec(s['max_max_abs_error_deg'])} deg; largest peak |τ| {_vec(s['max_peak_torque_Nm'], 0)} N·m"
    )
    print(
        f"  wall time of the runs: {s['run_wall_time_s']:.1f} s in total "
        f"({s['run_wall_time_s'] / max(k, 1):.2f} s per run)"
    )
    w = s["worst"]
    if w is None:
        return
    errs = [w.get(f"max_abs_error_deg_{j}") for j in joints]
    why = w.get("error") or w.get("reason") or "met"
    peak = _vec([w.get(f"peak_torque_Nm_{j}") for j in joints], 0)
    print(f"  worst case: run {w['index']}: max |e| {_vec(errs)} deg, peak |τ| {peak} N·m; {why}")
    first, *rest = worst_conditions(w, joints)
    print(f"    conditions: {first}")
    for part in rest:
        print(f"                {part}")


def worst_conditions(w: dict[str, Any], joints: tuple[str, ...]) -> list[str]:
    """The sampled conditions of a row, as printable lines."""

    def per(stem: str, digits: int = 3) -> str:
        return _vec([w.get(f"{stem}_{j}") for j in joints], digits)

    if w.get("rate_hz") is None or (isinstance(w.get("rate_hz"), float) and math.isnan(w["rate_hz"])):
        return ["n/a"]

    def num(key: str, spec: str = ".4g", scale: float = 1.0) -> str:
        """A cell that a failed run may lack (no design constants when it raised before simulating)."""
        value = w.get(key)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            return "n/a"
        return format(scale * value, spec)

    realism = (
        [
            f"MuJoCo armature {per('armature_kgm2')} kg·m², damping {per('damping_Nms_rad')} N·m·s/rad, "
            f"friction loss {per('friction_loss_Nm')} N·m"
        ]
        if f"armature_kgm2_{joints[0]}" in w
        else []
    )
    return [
        f"rate {num('rate_hz', 'g')} Hz (Φ = {num('Phi')}, λ = {num('lambda')}, k_s = {num('k_s')}); "
        f"e(0) {per('e0_rad')} rad, ė(0) {per('edot0_rad_s')} rad/s",
        f"payload {num('payload_kg', '.3g')} kg ({num('payload_fraction', '.0f', 100.0)}% of the last link); "
        f"friction D {per('friction_Nms_rad')} N·m·s/rad; "
        f"step {per('step_torque_Nm', 1)} N·m at t = {num('step_time_s', '.3g')} s",
        f"noise σ_q = {num('noise_q_rad', '.3g')} rad, σ_q̇ = {num('noise_qdot_rad_s', '.3g')} rad/s "
        f"(seed {w.get('noise_seed')})",
        *realism,
    ]


def _vec(values: Any, digits: int = 3) -> str:
    return rates_vec(values, digits)  # "[0.812, n/a]": None and non-finite as n/a
