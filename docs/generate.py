"""Regenerate every measured table and figure of the documentation.

    python docs/generate.py                  # every section (about 10 minutes on 2 cores)
    python docs/generate.py --only rates     # one section (repeat --only for more)
    python docs/generate.py --quick          # short runs, to check that the script works
    python docs/generate.py --list           # the sections and what they run
    python docs/generate.py --installed      # measure the installed pinadapt, not this checkout's

Each section runs pinadapt's command-line tools (``pinadapt run``, ``bounds``,
``design``, ``rates``, ``sweep``, ``compare``, ``bench``) in a scratch directory,
reads the numbers from their JSON output (never from this file), and writes
into ``docs/generated/`` (or ``--out DIR``):

* ``NAME.md``: Markdown tables (and ``NAME.txt``: printed reports), included by
  the pages with ``--8<-- "NAME.md"``; every Markdown file ends with the
  command that made it;
* ``SECTION.json``: the JSON the tables were made from, with the commands;
* ``*.png``: the figures the commands wrote.

The documentation's numbers are therefore never older than the code that made
them: change the library, run this script, commit its outputs. Nothing here
hard-codes a result; a changed default (actuator limits, conditioning, ...)
shows up in the tables the next time the script runs.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
DEFAULT_OUT = REPO / "docs" / "generated"
UR5_HOME_RAD = [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0]


# ---------------------------------------------------------------- formatting


def g(x: Any, digits: int = 3) -> str:
    """A number with ``digits`` significant digits; None as n/a, inf as ∞."""
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    if abs(x) >= 10**digits:
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def f3(x: Any) -> str:
    """Degrees and similar: three decimals."""
    return "n/a" if x is None else f"{float(x):.3f}"


def joints(values: Iterable[Any] | None, fmt: Callable[[Any], str] = f3) -> str:
    """Per-joint values, comma separated."""
    if values is None:
        return "n/a"
    return ", ".join(fmt(v) for v in values)


def ints(values: Iterable[Any] | None) -> str:
    return joints(values, lambda v: "n/a" if v is None else f"{float(v):.0f}")


def table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A Markdown table; ``|`` inside cells is escaped."""

    def cell(c: Any) -> str:
        return re.sub(r"(?<!\\)\|", r"\\|", str(c)).replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def constants_text(c: dict, digits: int) -> str:
    """The designed constants of a run, in one cell."""
    return (
        f"δ_μ {g(c['delta_mu'], digits)}, Δ {g(c['Delta'], digits)}, Φ {g(c['Phi'])}, λ {g(c['lambdas'])}, "
        f"k_s {g(c['k_s'])}, σ_v = σ_f {g(c['sigma_v'], digits)}, σ_μ {g(c['sigma_mu'], digits)}"
    )


def worst(values: Sequence[Any] | None) -> float | None:
    vals = [float(v) for v in values or [] if v is not None]
    return max(vals) if vals else None


# ---------------------------------------------------------------- running


class Context:
    """Where a run writes, how it calls pinadapt, and what it records."""

    def __init__(self, out: Path, quick: bool, verbose: bool, installed: bool = False) -> None:
        self.installed = installed
        self.out = out
        self.quick = quick
        self.verbose = verbose
        self.scratch = Path(tempfile.mkdtemp(prefix="pinadapt-docs-"))
        self.section = ""
        self.records: dict[str, Any] = {}
        self.commands: list[str] = []
        self.last_wall = 0.0
        self.walls: dict[str, float] = {}

    def q(self, full: Any, quick: Any) -> Any:
        """``full`` normally, ``quick`` with --quick."""
        return quick if self.quick else full

    def start(self, section: str) -> None:
        self.section = section
        self.records = {}
        self.commands = []

    def cli(
        self,
        args: Sequence[str],
        *,
        ok: Sequence[int] = (0, 1),
        key: str | None = None,
        env_extra: dict[str, str] | None = None,
    ) -> subprocess.CompletedProcess:
        """Run ``pinadapt ARGS`` in the scratch directory (this checkout's code) and return the process."""
        env = dict(os.environ, **(env_extra or {}))
        if not self.installed:  # this checkout's code, whatever is installed
            env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
        env.setdefault("MPLBACKEND", "Agg")
        shown = "".join(f"{k}={v} " for k, v in (env_extra or {}).items()) + "pinadapt " + shlex.join(args)
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "pinadapt", *args],
            cwd=self.scratch,
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - t0
        self.last_wall = wall
        if key is not None:
            self.walls[key] = wall
        if self.verbose:
            print(f"  [{wall:6.1f} s] {shown} -> exit {proc.returncode}", file=sys.stderr)
        if proc.returncode not in ok:
            raise RuntimeError(f"{shown} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
        self.commands.append(scrub(shown, self.scratch))  # a path in this checkout shows as relative
        if key is not None:
            self.records.setdefault("runs", {})[key] = {"command": shown, "exit_code": proc.returncode}
        return proc

    def cli_json(self, args: Sequence[str], key: str, *, ok: Sequence[int] = (0, 1)) -> Any:
        """Run ``pinadapt ARGS --json`` and return (and record) the parsed output."""
        proc = self.cli([*args, "--json"], ok=ok, key=key)
        data = json.loads(proc.stdout)
        self.records.setdefault("results", {})[key] = slim(data, self.scratch)
        return data

    def read_json(self, rel: str, key: str) -> Any:
        """A JSON file a command wrote into the scratch directory (recorded)."""
        data = json.loads((self.scratch / rel).read_text())
        self.records.setdefault("results", {})[key] = slim(data, self.scratch)
        return data

    def footer(self, commands: Sequence[str] | None = None) -> str:
        cmds = commands if commands is not None else self.commands
        ran = "; ".join(f"`{c}`" for c in dict.fromkeys(cmds))
        mode = " --quick" if self.quick else ""
        return f"\n<small>Made by `python docs/generate.py --only {self.section}{mode}`, which ran {ran}.</small>\n"

    def write_md(self, name: str, body: str, commands: Sequence[str] | None = None) -> None:
        (self.out / f"{name}.md").write_text(body.rstrip("\n") + "\n" + self.footer(commands))

    def write_txt(self, name: str, command: str, text: str) -> None:
        """A printed report, for a code block: the command, then its output."""
        text = scrub(text, self.scratch).rstrip("\n")
        (self.out / f"{name}.txt").write_text(f"$ {command}\n{text}\n")

    def copy_png(self, rel: str, name: str) -> None:
        shutil.copyfile(self.scratch / rel, self.out / name)

    def finish(self) -> None:
        record = {
            "generated_by": f"python docs/generate.py --only {self.section}" + (" --quick" if self.quick else ""),
            "commands": self.commands,
            **self.records,
        }
        (self.out / f"{self.section}.json").write_text(
            json.dumps(record, indent=1, ensure_ascii=False, allow_nan=False, default=str) + "\n"
        )


def scrub(text: str, scratch: Path) -> str:
    """Machine paths out of a report: the scratch directory and this checkout become relative."""
    text = text.replace(str(scratch) + os.sep, "").replace(str(scratch), ".")
    text = text.replace(str(REPO) + os.sep, "")
    return re.sub(r"/[^\s'\"]*/(robots/[\w.-]+\.urdf)", r"\1", text)


def slim(data: Any, scratch: Path, limit: int = 64) -> Any:
    """JSON without long arrays (network centres, time series) and without machine paths."""
    if isinstance(data, dict):
        return {k: slim(v, scratch, limit) for k, v in data.items()}
    if isinstance(data, list):
        if len(data) > limit:
            return {"omitted": f"a list of {len(data)} entries"}
        return [slim(v, scratch, limit) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None if math.isnan(data) else ("inf" if data > 0 else "-inf")
    if isinstance(data, str) and "/" in data:
        return scrub(data, scratch)
    return data


# ---------------------------------------------------------------- sections


def run_report(
    ctx: Context, args: list[str], out: str, key: str, *, figures: bool = False, env_extra: dict[str, str] | None = None
) -> tuple[str, dict]:
    """``pinadapt run ARGS --out OUT``: the printed report and summary.json."""
    full = ["run", *args, "--out", out] + ([] if figures else ["--no-figures"])
    proc = ctx.cli(full, key=key, env_extra=env_extra)
    summary = ctx.read_json(f"{out}/summary.json", key)
    return proc.stdout, summary


def quick_run(ctx: Context, two_link: bool = True) -> list[str]:
    return ctx.q(
        [],
        ["--t-final", "0.4", "--window", "0.2", "0.4"] if two_link else ["--t-final", "0.5", "--window", "0.25", "0.5"],
    )


IDEAL = ["--mode", "continuous", "--no-actuator-limits"]  # the paper's idealised loop, limits removed by name


def _run_row(label: str, loop: str, s: dict) -> list[str]:
    """One row of the run tables: constants, design bound and its status, error, spec, torque against the limits."""
    c = s["params"]["controller"]["constants"]
    lim = s.get("actuator_limits") or {}
    return [
        label,
        loop,
        f"{g(c['lambdas'])}, {g(c['Phi'])}, {g(c['k_s'])}",
        joints(s["params"]["guaranteed_bound_deg"]) + f"° ({s.get('bound_status') or 'not checked'})",
        joints(s["max_abs_error_deg"]) + "°",
        "met" if s["met"] else "NOT met",
        joints(s["peak_torque_over_effort"], g),
        joints(s["peak_torque_rate_over_limit"], g) if lim.get("enforced") else "no limit",
        joints([100 * v for v in s["chatter_over_effort"]], lambda v: f"{v:.3f}%"),
        f"{s['wall_time_s']:.2f} s",
    ]


RUN_HEADER = [
    "case",
    "loop",
    "λ, Φ, k_s",
    "design bound λ^(1−r)Φ per joint (status)",
    "max \\|e\\| in the window",
    "spec",
    "peak \\|τ\\| / effort",
    "peak \\|Δτ\\|/T / rate limit",
    "chatter / effort",
    "sim wall",
]


def section_run(ctx: Context) -> None:
    """The paper's Section 4 with `pinadapt run`: the default loop behind the actuator limits, and the paper's own."""
    qr = quick_run(ctx)
    report, case1 = run_report(ctx, qr, "case1", "case1", figures=True)
    ctx.write_txt("run-case1", "pinadapt " + shlex.join(["run", *qr, "--out", "case1"]), report)
    for png in ("tracking_error", "rho", "norm_S", "mu", "torque"):
        ctx.copy_png(f"case1/{png}.png", f"case1-{png.replace('_', '-')}.png")
    _, paper1 = run_report(ctx, [*IDEAL, *qr], "paper-case1", "paper-case1", figures=True)
    for png in ("tracking_error", "rho", "norm_S", "mu", "torque"):
        ctx.copy_png(f"paper-case1/{png}.png", f"paper-case1-{png.replace('_', '-')}.png")
    sampled: list[tuple[str, str, dict]] = [("1", "sampled 1 kHz, limits on, conditioned (the default)", case1)]
    for label, loop, args in [
        ("2", "sampled 1 kHz, limits on, conditioned (the default)", ["--bound", "0.5"]),
        ("1", "sampled 5 kHz, limits on, conditioned", ["--rate", "5000"]),
        (
            "1",
            "sampled 1 kHz, limits on, law (51) with the paper's constants",
            ["--conditioning", "none", "--no-rate-rule"],
        ),
    ]:
        key = "run-" + "-".join(a.strip("-") for a in args)
        _, s = run_report(ctx, [*args, *qr], key, key)
        sampled.append((label, loop, s))
    ctx.write_md("run-cases", table(RUN_HEADER, [_run_row(*r) for r in sampled]))
    ideal: list[tuple[str, str, dict]] = [("1", "continuous (RK45), unlimited, blended start", paper1)]
    for label, loop, args in [
        ("2", "continuous (RK45), unlimited, blended start", ["--bound", "0.5"]),
        ("1", "continuous (RK45), unlimited, unblended start (`--blend 0`): the paper exactly", ["--blend", "0"]),
        (
            "2",
            "continuous (RK45), unlimited, unblended start (`--blend 0`): the paper exactly",
            ["--bound", "0.5", "--blend", "0"],
        ),
    ]:
        key = "run-continuous-" + "-".join(a.strip("-") for a in args)
        _, s = run_report(ctx, [*IDEAL, *args, *qr], key, key)
        ideal.append((label, loop, s))
    ctx.write_md("run-cases-continuous", table(RUN_HEADER, [_run_row(*r) for r in ideal]))
    # what the paper does not show: adaptation, ρ, torque, operating region, in the paper's own loop
    detail = []
    for label, loop, s in ideal:
        t = s["torque"]
        r = s["operating_region"]
        detail.append(
            [
                label,
                loop,
                g(s["adaptation_last_active_s"]) + " s",
                str(s["rho_switches_in_window"]),
                g(s["rho_mean_in_window"]),
                ints(t["peak_Nm"]) + " (limit " + ints(t["effort_limit_Nm"]) + ")",
                f"{100 * r['fraction_outside']:.1f}%, last at {g(r['last_outside_s'])} s",
                g(max(r["max_deviation_over_radius"])),
            ]
        )
    header = [
        "case",
        "loop",
        "adaptation (S_Φ > 0) last active",
        "ρ switches in the window",
        "mean ρ in the window",
        "peak \\|τ\\| [N·m]",
        "x(t) outside the tube",
        "largest \\|x − x_d\\| / half-width",
    ]
    ctx.write_md("run-case-details", table(header, detail))
    # a recording of case 1, for its size
    rec = ["run", "--record", "case1.html", *qr, "--out", "case1-rec", "--no-figures"]
    ctx.cli(rec, key="record")
    size = (ctx.scratch / "case1.html").stat().st_size
    ctx.records.setdefault("results", {})["record"] = {"bytes": size}
    ctx.write_md(
        "run-record",
        table(
            ["recording", "page size"],
            [["`pinadapt run --record case1.html` (the paper's case 1)", f"{size / 1e6:.2f} MB"]],
        ),
        ["pinadapt " + shlex.join(rec)],
    )


def design_rows(d: dict) -> list[list[str]]:
    return [
        [i["label"], i["condition"], g(i["lhs"], 6), g(i["rhs"], 6), "yes" if i["holds"] else "**NO**"]
        for i in d["inequalities"]
    ]


def section_design(ctx: Context) -> None:
    """`pinadapt design`: the procedure with the paper's b̲, ψ's; --check of the paper's sets; --rate."""
    base = ["design", "--b-lower", "0.152", "--psi-f", "1", "--psi-mu", "0.01", "--dof", "2", "--bound", "1"]
    proc = ctx.cli(base)
    ctx.write_txt("design-paper-psi", "pinadapt " + shlex.join(base), proc.stdout)
    d = ctx.cli_json(base, "design")
    c = d["constants"]
    rows = [
        [k, g(v, 6), d["chosen"].get(k, "given" if k in ("b_lower", "psi_f", "psi_mu") else "default")]
        for k, v in c.items()
    ]
    ctx.write_md(
        "design-paper-psi",
        table(["constant", "value", "how it was chosen"], rows)
        + "\n"
        + table(
            ["δ_1", "δ_2", "δ_3", "guaranteed bound"],
            [
                [
                    g(d["deltas"]["delta_1"], 6),
                    g(d["deltas"]["delta_2"], 6),
                    g(d["deltas"]["delta_3"], 6),
                    f3(d["guaranteed_bound_deg"][0]) + "°",
                ]
            ],
        ),
    )
    for case in ctx.q((1, 2), (1,)):
        rel = f"examples/paper_case{case}_constants.json"
        (ctx.scratch / "examples").mkdir(exist_ok=True)
        shutil.copyfile(REPO / rel, ctx.scratch / rel)
        shown = ["design", "--check", rel]
        proc = ctx.cli(shown)
        ctx.write_txt(f"design-check-case{case}", "pinadapt " + shlex.join(shown), proc.stdout)
        d = ctx.cli_json(shown, f"check-case{case}")
        body = table(["eq.", "condition", "left side", "right side", "holds"], design_rows(d))
        body += "\n" + table(
            ["δ_1 (65a)", "δ_2 (65b)", "δ_3 (65c)", "guaranteed bound", "all hold"],
            [
                [
                    g(d["deltas"]["delta_1"], 6),
                    g(d["deltas"]["delta_2"], 6),
                    g(d["deltas"]["delta_3"], 6),
                    f3(d["guaranteed_bound_deg"][0]) + "°",
                    "yes" if d["all_hold"] else "no",
                ]
            ],
        )
        ctx.write_md(f"design-check-case{case}", body, ["pinadapt " + shlex.join(shown) + " --json"])
    rows = []
    cmds = []
    for rate in ctx.q(("1000", "250"), ("250",)):
        args = [*base, "--rate", rate, "--robot", "two_link"]
        d = ctx.cli_json(args, f"rate-{rate}")
        cmds.append(ctx.commands[-1])
        smp = d.get("sampled") or {}
        c = smp.get("constants") or d["constants"]
        warn = "; ".join(smp.get("warnings") or []) or "-"
        rows.append(
            [
                f"{rate} Hz",
                g(c["Phi"]),
                g(c["lambdas"]),
                g(c["k_s"]),
                g(smp.get("phi_min")),
                g(smp.get("lambda_max")),
                f"~{smp['min_rate_hz']:.0f} Hz" if smp.get("min_rate_hz") else "-",
                "yes" if smp.get("feasible") else "**no**",
                warn,
            ]
        )
    ctx.write_md(
        "design-rate",
        table(
            ["rate", "Φ", "λ", "k_s", "Φ_min(T) (R1)", "λ_max(T) (R2)", "lowest feasible rate", "feasible", "warning"],
            rows,
        ),
        cmds,
    )


def section_bounds(ctx: Context) -> None:
    """`pinadapt bounds`: b̲, b̄, sgn(μ), ψ_f, ψ_μ for the two-link arm (tube scales), UR5 and Panda."""
    quick = ctx.q([], ["--samples", "2000", "--fit-samples", "400", "--held-out-samples", "400"])
    proc = ctx.cli(["bounds", *quick])
    ctx.write_txt("bounds-two-link", "pinadapt " + shlex.join(["bounds", *quick]), proc.stdout)
    rows = []
    for robot in ("two_link", "ur5", "panda"):
        d = ctx.cli_json(["bounds", "--robot", robot, *quick], f"bounds-{robot}")
        step1 = d["b_lower_refined"] > 3 * d["psi_mu"] if d.get("psi_mu") is not None else None
        rows.append(
            [
                robot,
                g(d["b_lower_sampled"], 6),
                g(d["b_lower_refined"], 6),
                g(d["b_upper"], 4),
                d["definite"],
                g(d["psi_f"]),
                g(d["psi_mu"]),
                "holds" if step1 else "fails",
                f"{d['rate_per_s']:,.0f} /s",
                f"{ctx.walls[f'bounds-{robot}']:.1f} s",
            ]
        )
    header = [
        "robot",
        "b̲ sampled",
        "b̲ refined",
        "b̄",
        "½(B+Bᵀ)",
        "ψ_f [rad/s²]",
        "ψ_μ",
        "step (1) b̲ > 3ψ_μ",
        "sampling rate",
        "whole command (with the ψ fit)",
    ]
    ctx.write_md("bounds-arms", table(header, rows))
    few = ctx.cli_json(
        ["bounds", "--samples", "30", "--fit-samples", "400", "--held-out-samples", "400"], "bounds-30-samples"
    )
    ctx.write_md(
        "bounds-few-samples",
        table(
            ["samples", "b̲ sampled", "b̲ refined (L-BFGS-B)", "at q [rad]"],
            [
                [
                    "30",
                    g(few["b_lower_sampled"], 6),
                    g(few["b_lower_refined"], 6),
                    joints(few["argmin_q"], lambda v: f"{v:.4f}"),
                ]
            ],
        ),
        [ctx.commands[-1]],
    )
    rows = []
    cmds = []
    for scale in ("1", "0.25", "0.05"):
        d = ctx.cli_json(["bounds", "--tube-scale", scale, *quick], f"bounds-tube-{scale}")
        cmds.append(ctx.commands[-1])
        fit = d["psi_fit"]
        rows.append(
            [
                scale + (" (default)" if scale == "1" else ""),
                joints(fit["region"]["radius_x_order"], lambda v: f"{v:.3g}"),
                g(d["psi_f"]),
                g(d["psi_mu"]),
                "yes" if d["b_lower_refined"] > 3 * d["psi_mu"] else "no",
            ]
        )
    ctx.write_md(
        "bounds-tube",
        table(["tube scale", "half-widths q1, q̇1, q2, q̇2", "ψ_f [rad/s²]", "ψ_μ", "b̲ > 3ψ_μ"], rows),
        cmds,
    )


def section_auto(ctx: Context) -> None:
    """`pinadapt run --design auto` on the two-link arm: every constant from the tools."""
    qr = quick_run(ctx)
    rows = []
    for label, args in [
        ("bounds → ψ fit → design", ["--design", "auto"]),
        ("the same with the paper's ψ's", ["--design", "auto", "--psi-f", "1", "--psi-mu", "0.01"]),
    ]:
        key = "auto" if len(args) == 2 else "auto-paper-psi"
        _, s = run_report(ctx, [*IDEAL, *args, *qr], key, key)  # the procedure's own setting: Theorem 2 as stated
        src = s["params"]["constants_source"]
        c = {k: v["value"] for k, v in src.items()}
        rows.append(
            [
                label,
                f"{g(c['b_lower'], 6)}, {g(c['psi_f'])}, {g(c['psi_mu'])}",
                constants_text(c, 3),
                f3(s["params"]["guaranteed_bound_deg"][0]) + f"° ({s['bound_status']})",
                joints(s["max_abs_error_deg"]) + "°",
                "met" if s["met"] else "NOT met",
                ints(s["peak_torque_Nm"]),
            ]
        )
    ctx.write_md(
        "auto-two-link",
        table(
            ["design", "b̲, ψ_f, ψ_μ", "designed constants", "guarantee", "max \\|e\\|", "spec", "peak \\|τ\\| [N·m]"],
            rows,
        ),
    )
    src = json.loads((ctx.scratch / "auto/summary.json").read_text())["params"]["constants_source"]
    ctx.write_md(
        "auto-sources",
        table(["constant", "value", "source"], [[k, g(v["value"], 6), v["source"]] for k, v in src.items()]),
        [ctx.commands[0]],
    )
    bad = ["run", "--design", "auto", "--psi-mu", "0.06", *qr]
    proc = ctx.cli(bad, ok=(2,), key="auto-infeasible")
    ctx.write_txt(
        "auto-infeasible",
        "pinadapt " + shlex.join(bad),
        proc.stderr.strip().splitlines()[-1] + f"\n(exit code {proc.returncode})",
    )


def arm_row(label: str, s: dict) -> list[str]:
    c = s["params"]["controller"]["constants"]
    held = s["params"].get("design", {}).get("procedure", {}).get("inequalities")
    held_txt = f"{sum(1 for i in held if i['holds'])} of {len(held)}" if held else "-"
    return [
        label,
        g(c["b_lower"], 4),
        g(c["psi_f"], 4),
        g(c["psi_mu"], 3),
        constants_text(c, 2),
        held_txt,
        joints(s["max_abs_error_deg"]),
        "met" if s["met"] else "NOT met",
    ]


def section_arms(ctx: Context) -> None:
    """UR5 and Panda with their default set-up (1 kHz, limits on); torques, starts at home, refused trajectories."""
    qr = quick_run(ctx, two_link=False)
    sums = {}
    for robot in ("ur5", "panda"):
        _, sums[robot] = run_report(ctx, ["--robot", robot, *qr], robot, robot)
    rows = [arm_row(r, s) for r, s in sums.items()]
    ctx.write_md(
        "arms-spec",
        table(
            ["arm", "b̲", "ψ_f", "ψ_μ", "designed constants", "conditions", "max \\|e\\| per joint [deg]", "spec"], rows
        ),
    )
    # the default set-up of each arm
    rows = []
    for robot, s in sums.items():
        tr = s["params"]["trajectory"]
        rows.append(
            [
                robot,
                joints(s["params"]["setup"].get("q0_rad"), lambda v: f"{v:.3f}"),
                joints([math.degrees(a) for a in tr["amplitude_rad"]], lambda v: f"{v:.1f}"),
                g(tr["frequency_hz"][0]),
                joints(s["window_s"], g),
                s["params"]["setup"]["notes"].get("home", "-"),
            ]
        )
    ctx.write_md(
        "arms-setup",
        table(["arm", "q_d(0) = start [rad]", "amplitude [deg]", "f [Hz]", "window [s]", "home pose"], rows),
        ctx.commands[:2],
    )
    # torques against the effort limits, and the tube
    rows = []
    for robot, s in sums.items():
        t = s["torque"]
        r = s["operating_region"]
        rows.append(
            [
                robot,
                "; ".join(
                    f"{i + 1}: {p:.1f} / {q:.1f} / {lim:g}"
                    for i, (p, q, lim) in enumerate(zip(t["peak_Nm"], t["rms_Nm"], t["effort_limit_Nm"], strict=False))
                ),
                g(max(t["peak_over_limit"])),
                (
                    f"{100 * r['fraction_outside']:.1f}%, last at {g(r['last_outside_s'])} s, "
                    f"up to {g(max(r['max_deviation_over_radius']))}×"
                    if r
                    else "n/a (the conditioned design's tube is in z)"
                ),
                g(s["adaptation_last_active_s"]) + " s",
                f"{s['wall_time_s']:.1f} s",
                f"{ctx.walls[robot]:.1f} s",
            ]
        )
    ctx.write_md(
        "arms-torque",
        table(
            [
                "arm",
                "joint: peak / RMS / effort limit [N·m]",
                "largest peak/limit",
                "x(t) outside the tube",
                "adaptation last active",
                "sim wall",
                "whole command (design and run)",
            ],
            rows,
        ),
        ctx.commands[:2],
    )
    # from the home pose: the high-gain transient, without and with saturation
    rows = []
    cmds = []
    home = {"ur5": UR5_HOME_RAD}
    panda_home = sums["panda"]["params"]["trajectory"].get("offset_rad")
    if panda_home:
        home["panda"] = panda_home
    for robot, q0 in home.items():
        q0s = [f"{v:.6f}" for v in q0]
        unblended = ["--blend", "0", "--conditioning", "none"]  # the paper's start and law (51)
        cases = [
            ("continuous, unlimited, law (51), unblended", [*IDEAL, *unblended]),
            ("continuous, clipped at effort (`--saturate`), law (51), unblended", [*IDEAL, "--saturate", *unblended]),
            ("the default: 1 kHz, limits on, conditioned, blended", []),
        ]
        if robot == "panda":  # its transient from home is stiff in continuous time (minutes): the sampled loop
            cases = [
                (
                    "sampled 5 kHz, unlimited, law (51), unblended",
                    ["--rate", "5000", "--no-actuator-limits", *unblended],
                ),
                ("the default: 1 kHz, limits on, conditioned, blended", []),
            ]
        for label, extra in cases:
            key = f"{robot}-home" + ("-" + "-".join(x.strip("-") for x in extra) if extra else "")
            _, s = run_report(ctx, ["--robot", robot, "--q0", *q0s, *extra, *qr], key, key)
            cmds.append(ctx.commands[-1])
            t = s["torque"]
            sat = t.get("saturated_fraction")
            rows.append(
                [
                    robot + (f" ({label})" if label else ""),
                    ints(t["peak_Nm"]),
                    joints(t["peak_over_limit"], lambda v: f"{v:.1f}"),
                    joints([100 * v for v in sat], lambda v: f"{v:.1f}") + "%" if sat else "-",
                    f3(worst(s["max_abs_error_deg"])) + "°, " + ("met" if s["met"] else "NOT met"),
                    f"{s['wall_time_s']:.1f} s",
                    g(s["params"]["simulation"].get("nfev")),
                ]
            )
    ctx.write_md(
        "arms-home-start",
        table(
            [
                "start at home",
                "peak \\|τ\\| [N·m]",
                "peak / limit",
                "samples at the limit",
                "worst max \\|e\\| in the window",
                "sim wall",
                "RHS evaluations",
            ],
            rows,
        ),
        cmds,
    )
    # refused trajectories: one line, exit code 2
    lines = []
    cmds = []
    for extra in (["--amplitude", "200"], ["--frequency", "2"]):
        args = ["run", "--robot", "ur5", *extra]
        proc = ctx.cli(args, ok=(2,), key="refused-" + extra[0].strip("-"))
        cmds.append(ctx.commands[-1])
        lines.append(f"$ pinadapt {shlex.join(args)}\n{proc.stderr.strip().splitlines()[-1]}")
    (ctx.out / "arms-refused.txt").write_text("\n".join(lines) + "\n")
    # the example script: quintic move, a user callable, a refused move
    env = dict(os.environ, MPLBACKEND="Agg")
    if not ctx.installed:
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    if not ctx.quick:
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, str(REPO / "examples/other_arms.py")],
            cwd=ctx.scratch,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        ctx.commands.append("python examples/other_arms.py")
        ctx.write_txt(
            "arms-example", f"python examples/other_arms.py   # {time.perf_counter() - t0:.0f} s", proc.stdout
        )


def rates_table(rows: list[dict], with_constants: bool = True) -> str:
    out = []
    for r in rows:
        c = r["constants"]
        line = [f"{r['rate_hz']:g} Hz"]
        if with_constants:
            line += [g(c["lambdas"], 4), g(c["Phi"], 4), g(c["k_s"], 3)]
        line += [
            joints(r["max_abs_error_deg"]),
            ints(r["peak_torque_Nm"]) + " (" + ints(r.get("peak_torque_window_Nm")) + ")",
            *_torque_cells(r),
            ("met" if r["met"] else "no")
            + ("; rule said feasible, run missed" if r.get("rule_feasible") and not r["met"] else "")
            + ("; " + "; ".join(w.split(":")[0] for w in r["design_warnings"]) if r.get("design_warnings") else ""),
        ]
        out.append(line)
    header = (
        ["rate"]
        + (["λ", "Φ", "k_s"] if with_constants else [])
        + ["max \\|e\\| per joint [deg]", "peak \\|τ\\| [N·m] (in the window)", *TORQUE_HEADER, "spec; rule's warning"]
    )
    return table(header, out)


#: The torque columns of a rates row: worst joint of peak |τ|/E, peak |Δτ|/T / R and the chatter / E in the window.
TORQUE_HEADER = ["peak \\|τ\\|/E", "peak \\|Δτ\\|/T / R", "chatter/E"]


def _torque_cells(r: dict) -> list[str]:
    lim = r.get("actuator_limits") or {}
    if not lim.get("enforced"):
        return [g(worst(r.get("peak_torque_over_effort"))), "no limit", "-"]
    return [
        g(worst(r["peak_torque_over_effort"])),
        g(worst(r["peak_torque_rate_over_limit"])),
        f"{100 * worst(r['chatter_over_effort']):.3f}%",
    ]


def section_rates(ctx: Context) -> None:
    """`pinadapt rates`: error against the loop rate; paper's constants; no gain limit; noise, delay; UR5, Panda."""
    q = ctx.q([], ["--rates", "1000", "5000", "--t-final", "0.4", "--window", "0.2", "0.4"])
    qa = ctx.q([], ["--rates", "1000", "--t-final", "0.5", "--window", "0.25", "0.5"])
    rule = ctx.cli_json(["rates", *q], "rule")
    ctx.write_md("rates-two-link", rates_table(rule), [ctx.commands[-1]])
    tb = rule[0]["tube_bounds"]
    ctx.write_md(
        "rates-tube-bounds",
        table(
            ["robot", "b̲", "b̄", "F̄ = max‖f‖ [rad/s²]", "Q̄ = max‖q̈_d‖ [rad/s²]"],
            [["two_link", g(tb["b_lower"]), g(tb["b_upper"]), g(tb["f_max"]), g(tb["qdd_max"])]],
        ),
        [ctx.commands[-1]],
    )
    paper = ctx.cli_json(["rates", "--design", "paper", *q], "paper")
    nolim = ctx.cli_json(["rates", "--design", "paper", "--no-gain-limit", *q], "paper-no-gain-limit")
    ctx.write_md(
        "rates-paper",
        table(
            ["rate", *[f"{r['rate_hz']:g} Hz" for r in paper]],
            [
                [
                    "gain limit on",
                    *[joints(r["max_abs_error_deg"], g) + ("" if not r["met"] else " (met)") for r in paper],
                ],
                [
                    "off (`--no-gain-limit`)",
                    *[
                        joints(r["max_abs_error_deg"], g) + f" (peak {g(worst(r['peak_torque_Nm']), 2)} N·m)"
                        for r in nolim
                    ],
                ],
            ],
        ),
        ctx.commands[-2:],
    )
    q_nd = ctx.q(["--rates", "500", "1000", "2000", "5000"], q[:3])
    q_tail = q[3:] if ctx.quick else []
    conds = [
        ("none", []),
        ("noise 1e-4 rad, 1e-3 rad/s (seed 1)", ["--noise", "1e-4", "1e-3", "--seed", "1"]),
        ("one sample of delay", ["--delay", "1"]),
        ("noise and one sample of delay (seed 1)", ["--noise", "1e-4", "1e-3", "--seed", "1", "--delay", "1"]),
    ]
    rows = []
    cmds = []
    rates_seen: list[float] = []
    for label, extra in conds:
        res = ctx.cli_json(["rates", *q_nd, *q_tail, *extra], "conditions-" + (label.split()[0]))
        cmds.append(ctx.commands[-1])
        rates_seen = [r["rate_hz"] for r in res]
        peak_w = worst([worst(r.get("peak_torque_window_Nm")) for r in res])
        rows.append([label, *[joints(r["max_abs_error_deg"]) for r in res], g(peak_w)])
    ctx.write_md(
        "rates-noise-delay",
        table(["conditions", *[f"{r:g} Hz" for r in rates_seen], "largest peak \\|τ\\| in the window [N·m]"], rows),
        cmds,
    )
    # other arms
    for robot in ("ur5", "panda", "z1", "planar3"):
        arm = str(REPO / "examples" / "planar3.urdf") if robot == "planar3" else robot
        res = ctx.cli_json(["rates", "--robot", arm, *qa], robot)
        body = rates_table(res)
        tb = res[0]["tube_bounds"]
        body += "\n" + table(
            ["tube bounds of the rule: b̲", "b̄", "F̄ [rad/s²]", "Q̄ [rad/s²]"],
            [[g(tb["b_lower"]), g(tb["b_upper"]), g(tb["f_max"]), g(tb["qdd_max"])]],
        )
        cmds = [ctx.commands[-1]]
        if robot == "ur5":
            pap = ctx.cli_json(["rates", "--robot", robot, "--design", "paper", *qa], "ur5-paper")
            tight = ctx.cli_json(["rates", "--robot", robot, "--bound", "0.8", *qa], "ur5-bound-0.8")
            cmds += ctx.commands[-2:]
            body += "\n" + table(
                ["UR5", *[f"{r['rate_hz']:g} Hz" for r in pap]],
                [
                    [
                        "`--design paper`: worst joint",
                        *[f3(worst(r["max_abs_error_deg"])) + "°" + (" (met)" if r["met"] else "") for r in pap],
                    ],
                    [
                        "designed for 0.8°: worst joint",
                        *[f3(worst(r["max_abs_error_deg"])) + "°" + (" (met)" if r["met"] else "") for r in tight],
                    ],
                ],
            )
        ctx.write_md(f"rates-{robot}", body, cmds)


def section_sweep(ctx: Context) -> None:
    """`pinadapt sweep`: a 30-run campaign on the two-link arm; the summary, per rate; a resume."""
    n = ctx.q("30", "2")
    extra = ctx.q([], ["--t-final", "0.4"])
    args = ["sweep", "--robot", "two_link", "--n", n, "--seed", "0", "--out", "sweep.csv", *extra]
    proc = ctx.cli(args, key="sweep")
    elapsed = ctx.last_wall
    ctx.write_txt("sweep-report", "pinadapt " + shlex.join(args), proc.stdout)
    where = re.search(r"on (a local pool of \d+ process\(es\)|[^;\n]+?)\n", proc.stdout)
    summ = ctx.cli_json([*args, "--resume"], "summary")  # nothing left to run: the summary of the rows
    shutil.copyfile(ctx.scratch / "sweep.csv", ctx.out / "sweep.csv")
    # per rate, from the rows of the CSV
    with open(ctx.scratch / "sweep.csv", newline="") as fh:
        next(fh)
        csv_rows = list(csv.DictReader(fh))
    by_rate: dict[float, list[bool]] = {}
    for r in csv_rows:
        by_rate.setdefault(float(r["rate_hz"]), []).append(r["met"] in ("True", "true", "1"))
    body = table(
        [
            "runs",
            "spec met",
            "ended early",
            "errors",
            "median max \\|e\\| [deg]",
            "largest max \\|e\\| [deg]",
            "largest peak \\|τ\\| [N·m]",
            "wall of the runs (sum)",
            "whole command",
        ],
        [
            [
                str(summ["n"]),
                f"{summ['met']} ({100 * summ['fraction_met']:.1f}%)",
                str(summ["ended_early"]),
                str(summ["errors"]),
                joints(summ["median_max_abs_error_deg"]),
                joints(summ["max_max_abs_error_deg"]),
                ints(summ["max_peak_torque_Nm"]),
                f"{summ['run_wall_time_s']:.1f} s",
                f"{elapsed:.1f} s" + (f" on {where.group(1)}" if where else ""),
            ]
        ],
    )
    body += "\n" + table(
        ["rate", "runs", "met"], [[f"{k:g} Hz", str(len(v)), str(sum(v))] for k, v in sorted(by_rate.items())]
    )
    w = summ["worst"]
    body += "\n" + table(
        ["worst run", "rate", "max \\|e\\| [deg]", "payload", "noise σ_q, σ_q̇", "reason"],
        [
            [
                str(w["index"]),
                f"{w['rate_hz']:g} Hz",
                joints([v for k, v in w.items() if k.startswith("max_abs_error_deg_")]),
                f"{g(w['payload_kg'])} kg",
                f"{g(w['noise_q_rad'])} rad, {g(w['noise_qdot_rad_s'])} rad/s",
                w["reason"] or w["error"] or "-",
            ]
        ],
    )
    ctx.write_md("sweep-summary", body, [ctx.commands[0]])
    proc = ctx.cli(["sweep", "--show-config"])
    ctx.write_txt("sweep-config", "pinadapt sweep --show-config", proc.stdout)
    # single conditions, one at a time, by configurations whose ranges are points
    still = {
        "rates_hz": [1000.0],
        "initial_error_rad": [0.0, 0.0],
        "initial_error_rate_rad_s": [0.0, 0.0],
        "friction_Nms_rad": [0.0, 0.0],
        "step_torque_Nm": [0.0, 0.0],
        "noise_q_rad": [0.0, 0.0],
        "noise_qdot_rad_s": [0.0, 0.0],
    }
    rows: list[list[str]] = []
    cmds = []
    t_one = ctx.q("2", "0.4")
    for fraction in ctx.q(("0.5", "2", "10", "100"), ("0.5",)):
        conf = dict(still, payload_fraction=[float(fraction)] * 2)
        name = f"payload-{fraction}.toml"
        (ctx.scratch / name).write_text("".join(f"{k} = {json.dumps(v)}\n" for k, v in conf.items()))
        out = f"payload-{fraction}.csv"
        res = ctx.cli_json(
            ["sweep", "--n", "1", "--seed", "0", "--config", name, "--t-final", t_one, "--workers", "0", "--out", out],
            f"payload-{fraction}",
        )
        cmds.append(ctx.commands[-1])
        w = res["worst"]
        errs = [v for k, v in w.items() if k.startswith("max_abs_error_deg_")]
        rows.append(
            [
                f"{g(w['payload_kg'])} kg ({float(fraction):g} × the last link)",
                joints(errs),
                "met" if w["met"] else "NOT met",
                "ended early" if not w["completed"] else "ran to the end",
                w["reason"] or w["error"] or "-",
            ]
        )
    body = table(["payload at the tool, from rest, 1 kHz", "max \\|e\\| [deg]", "spec", "run", "reason"], rows)
    configs = "; ".join(f"`{k} = {json.dumps(v)}`" for k, v in still.items())
    body += f"\nEach configuration holds {configs} and one `payload_fraction` as a point range.\n"
    ctx.write_md("sweep-payload", body, cmds)


def peak_text(r: dict) -> str:
    """Peak |τ| of a comparison row; a run stopped at the input limit reached at least that."""
    if r["peak_torque_Nm"][0] is None:
        return "∞"
    return ("≥ " if r["blew_up"] else "") + ints(r["peak_torque_Nm"])


def compare_row(r: dict) -> list[str]:
    blew = f"**yes, t = {g(r['t_blowup_s'])} s**" if r["blew_up"] else "no"
    mu = r.get("min_mu_hat")
    mu_txt = (
        "-"
        if mu is None
        else g(mu) + (" (<= 0)" if r.get("mu_hat_crossed_zero") or (mu is not None and mu <= 0) else "")
    )
    return [
        r["label"],
        joints(r["max_abs_error_deg"]),
        joints(r["rms_error_deg"]),
        peak_text(r),
        joints(r["rms_torque_Nm"], lambda v: "n/a" if v is None else f"{v:.1f}"),
        "met" if r["met"] else "NOT met",
        blew,
        mu_txt,
    ]


def section_compare(ctx: Context) -> None:
    """`pinadapt compare`: (51) against the baselines, nominal and perturbed; (50) vs (51); Slotine-Li's Γ."""
    # the paper's setting (continuous, unlimited), where every law runs exactly as written; the comparison behind
    # the actuator limits, with the conditioned laws, is the actuator table's (section actuators)
    extra = [*IDEAL, *ctx.q([], ["--t-final", "0.4", "--window", "0.2", "0.4", "--no-demo"])]
    args = ["compare", "--out", "compare", *extra]
    proc = ctx.cli(args, key="compare")
    ctx.write_txt("compare-report", "pinadapt " + shlex.join(args), proc.stdout)
    d = ctx.read_json("compare/compare.json", "compare")
    for png in ("compare_error.png", "ce_vs_51.png"):
        if (ctx.scratch / "compare" / png).exists():
            ctx.copy_png(f"compare/{png}", "compare-" + png.replace("_", "-").replace("compare-", ""))
    header = [
        "controller",
        "max \\|e\\| [deg]",
        "RMS e [deg]",
        "peak \\|τ\\| [N·m]",
        "RMS τ [N·m]",
        "±bound",
        "input blew up",
        "min μ̂ (t > 0)",
    ]
    for cond in ("nominal", "perturbed"):
        ctx.write_md(
            f"compare-{cond}",
            table(header, [compare_row(r) for r in d["rows"] if r["condition"] == cond]),
            [ctx.commands[0]],
        )
    gains = [[c["key"], c["label"], c["law"], c["gains_chosen"]] for c in d["controllers"]]
    ctx.write_md(
        "compare-controllers",
        table(["key", "label", "law", "gains and how they were chosen"], gains),
        [ctx.commands[0]],
    )
    pert = d["settings"].get("perturbation") or d["settings"].get("perturbed") or {}
    ctx.write_md(
        "compare-perturbation",
        "```json\n" + json.dumps(slim(pert, ctx.scratch), indent=1, ensure_ascii=False) + "\n```\n",
        [ctx.commands[0]],
    )
    if d.get("ce_demonstration"):
        rows = []
        for r in d["ce_demonstration"]:
            rows.append(
                [
                    g(r["mu0_over_b_lower"]),
                    r["label"],
                    f"**yes**, t = {g(r['t_blowup_s'])} s" if r["blew_up"] else "no",
                    g(r.get("min_mu_hat")),
                    peak_text(r),
                    joints(r["max_abs_error_deg"]),
                    "met" if r["met"] else "NOT met",
                ]
            )
        ctx.write_md(
            "compare-ce-demo",
            table(
                [
                    "μ̂(0)/b̲",
                    "law",
                    "input blew up",
                    "min μ̂ (t > 0)",
                    "peak \\|τ\\| [N·m]",
                    "max \\|e\\| [deg]",
                    "±bound",
                ],
                rows,
            ),
            [ctx.commands[0]],
        )
    # Slotine-Li's sensitivity to Γ = γI
    rows = []
    cmds = []
    for gamma in ctx.q(("0.01", "0.1", "1", "10"), ("1",)):
        res = ctx.cli_json(
            [
                "compare",
                "--controllers",
                "slotine_li",
                "--gamma",
                gamma,
                "--no-demo",
                "--out",
                f"gamma-{gamma}",
                *extra,
            ],
            f"gamma-{gamma}",
        )
        cmds.append(ctx.commands[-1])
        by = {r["condition"]: r for r in res["rows"]}
        nom, per = by.get("nominal"), by.get("perturbed")

        def cell(r: dict | None) -> str:
            if r is None:
                return "n/a"
            if r["blew_up"]:
                return f"input blew up at t = {g(r['t_blowup_s'])} s"
            return joints(r["max_abs_error_deg"])

        rows.append(
            [
                gamma,
                cell(nom),
                cell(per),
                peak_text(nom) if nom else "n/a",
            ]
        )
    ctx.write_md(
        "compare-gamma",
        table(["γ", "max \\|e\\| nominal [deg]", "max \\|e\\| perturbed [deg]", "peak \\|τ\\| nominal [N·m]"], rows),
        cmds,
    )


def section_bench(ctx: Context) -> None:
    """`pinadapt bench`: the controller step, the closed loop, the bounds' sampling, the peers (if installed)."""
    extra = ctx.q(
        [],
        [
            "--robots",
            "two_link",
            "--steps",
            "100",
            "--repeats",
            "1",
            "--bounds-samples",
            "2000",
            "--t-final",
            "0.2",
            "--peers",
            "--object-calls",
            "2000",
        ],
    )
    args = ["bench", "--out", "bench.json", *extra]
    proc = ctx.cli(args, key="bench")
    ctx.write_txt("bench-report", "pinadapt " + shlex.join(args), proc.stdout)
    d = ctx.read_json("bench.json", "bench")
    m = d["machine"]
    blas = ", ".join(f"{b.get('internal_api')} {b.get('version')}" for b in m.get("blas", []))
    machine = table(
        ["CPU", "cores", "Python", "numpy", "BLAS", "numba", "Pinocchio", "load before → after", "total wall"],
        [
            [
                m["cpu"],
                str(m["cores"]),
                m["python"],
                m["numpy"],
                blas,
                m.get("numba", "-"),
                m.get("pinocchio", "-"),
                f"{d['load_before'][0]:.2f} → {d['load_after'][0]:.2f}",
                f"{d['total_wall_s']:.0f} s",
            ]
        ],
    )
    steps: dict[str, dict[str, dict]] = {}
    for r in d["controller_step"]:
        steps.setdefault(r["robot"], {})[r["kernel"]] = r
    rows = []
    for robot, k in steps.items():
        c = k.get("compiled") or next(iter(k.values()))
        ref = k.get("numpy")
        rows.append(
            [
                f"{robot}, {c['dof']} joints, {c['weights']} weights",
                f"{c['median_us']:.1f} µs",
                f"{c['cpu_median_us']:.1f} µs" if c.get("cpu_median_us") is not None else "-",
                f"{c['p99_us']:.1f} µs",
                f"{ref['median_us']:.1f} µs" if ref else "-",
            ]
        )
    body = (
        machine
        + "\n"
        + table(
            [
                "controller step, closed loop at 1 kHz",
                "median (wall)",
                "median (CPU)",
                "p99 (wall)",
                "numpy reference, median",
            ],
            rows,
        )
    )
    obj = d.get("controller_object") or {}
    if obj and "skipped" not in obj:
        rows = [
            [f"`{obj[k]['call']}`", f"{obj[k]['median_us']:.1f} µs", f"{obj[k]['p99_us']:.1f} µs"]
            for k in ("controller", "bare_law", "controller_numpy")
            if k in obj
        ]
        rows.append(
            [
                "ratio, controller object / bare law",
                f"{obj['ratio_median']:.2f}×",
                f"{obj['ratio_p99']:.2f}×",
            ]
        )
        cl = obj["closed_loop"]
        body += "\n" + table(
            [
                f"the controller object of `pinadapt.setup({obj['robot']!r})`, {obj['calls']:,} calls each, "
                "interleaved, closed loop at 1 kHz",
                "median (wall)",
                "p99 (wall)",
            ],
            rows,
        )
        body += (
            f"\nThe whole closed loop (`{cl['call']}`: sensors, the controller object, the drive, RK4 plant): "
            f"{cl['wall_s_per_simulated_s']:.3f} s of wall time per simulated second.\n"
        )
    sims: dict[str, dict[str, dict]] = {}
    for r in d["simulation"]:
        sims.setdefault(r["case"], {})[r["kernel"]] = r
    rows = []
    for case, k in sims.items():
        c = k.get("compiled") or next(iter(k.values()))
        ref = k.get("numpy")
        rows.append(
            [
                case,
                f"{c['wall_s']:.3f} s",
                f"{c['cpu_s']:.3f} s" if c.get("cpu_s") is not None else "-",
                g(c["real_time_factor"]),
                f"{ref['wall_s']:.3f} s" if ref else "-",
                g(c.get("nfev")),
            ]
        )
    body += "\n" + table(
        [
            f"the paper's case 1, {g(d['settings']['t_final_s'])} s simulated",
            "wall",
            "CPU",
            "× real time (wall)",
            "numpy reference (wall)",
            "RHS evaluations",
        ],
        rows,
    )
    tg = d.get("targets") or {}
    trows = []
    for robot, key in (("two_link", "step_us_two_link"), ("panda", "step_us_panda")):
        cs = steps.get(robot, {}).get("compiled")
        if cs and key in tg:
            trows.append(
                [
                    f"controller step, {robot}",
                    f"≤ {g(tg[key])} µs",
                    f"{cs['median_us']:.1f} µs" + (" (met)" if cs["median_us"] <= tg[key] else " (not met)"),
                    f"{cs['cpu_median_us']:.1f} µs" + (" (met)" if cs["cpu_median_us"] <= tg[key] else " (not met)"),
                ]
            )
    if obj and "skipped" not in obj and "object_over_law" in tg:
        lim = tg["object_over_law"]
        trows.append(
            [
                "controller object / bare law, median",
                f"≤ {g(lim)}×",
                f"{obj['ratio_median']:.2f}×" + (" (met)" if obj["ratio_median"] <= lim else " (not met)"),
                "-",
            ]
        )
    cs = sims.get("sampled 1 kHz", {}).get("compiled")
    if cs and "sampled_1khz_wall_s" in tg:
        lim = tg["sampled_1khz_wall_s"]
        trows.append(
            [
                "the paper's case 1 sampled at 1 kHz",
                f"≤ {g(lim)} s",
                f"{cs['wall_s']:.3f} s" + (" (met)" if cs["wall_s"] <= lim else " (not met)"),
                f"{cs['cpu_s']:.3f} s" + (" (met)" if cs["cpu_s"] <= lim else " (not met)"),
            ]
        )
    if trows:
        body += "\n" + table(["target", "asked", "measured (wall)", "measured (CPU)"], trows)
    body += "\n" + table(
        ["`pinadapt bounds` sampling", "configurations/s"],
        [[f"{r['robot']} ({r['dof']} joints)", f"{r['configurations_per_s']:,.0f}"] for r in d["bounds"]],
    )
    measured = [r for r in d.get("peers") or [] if "skipped" not in r]
    skipped = [r for r in d.get("peers") or [] if "skipped" in r]
    if measured:
        rows = [
            [
                r.get("integrator") or r.get("simulator", "?"),
                g(r.get("steps")),
                f"{r['wall_s']:.3f} s",
                g(r.get("ratio")),
                g(r.get("integration_error_deg"), 2) + "°",
                joints(r.get("max_abs_error_deg")),
            ]
            for r in measured
        ]
        body += "\n" + table(
            [
                "the sampled 1 kHz case: simulator, integrator",
                "steps",
                "wall",
                "ratio",
                "integration error",
                "max \\|e\\| [deg]",
            ],
            rows,
        )
    if skipped:
        body += (
            "\nPeers not measured on this machine: "
            + "; ".join(f"{r['simulator']} ({r['skipped']})" for r in skipped)
            + ".\n"
        )
    ctx.write_md("bench", body, [ctx.commands[0]])


def section_decisions(ctx: Context) -> None:
    """The evidence behind design decisions: direct vs structured μ̂, k_f and k_μ, numpy vs compiled kernels."""
    qr = quick_run(ctx)
    rows = []
    for label, args in [
        ("default: structured μ̂, k_f = 1, k_μ = 0.01", []),
        ("direct μ̂ (47b) on X = [x, y_d]", ["--mu-network", "direct"]),
        ("k_μ = 0.001", ["--k-mu", "0.001"]),
        ("k_μ = 0.1", ["--k-mu", "0.1"]),
        ("k_f = 0.1", ["--k-f", "0.1"]),
        ("k_f = 10", ["--k-f", "10"]),
    ]:
        key = "dec-" + ("-".join(a.strip("-") for a in args) or "default")
        _, s = run_report(ctx, [*IDEAL, *args, *qr], key, key)  # the paper's setting: RK45 counts its work
        rows.append(
            [
                label,
                joints(s["max_abs_error_deg"]) + "°",
                "met" if s["met"] else "NOT met",
                g(s["params"]["simulation"].get("nfev")),
                f"{s['wall_time_s']:.2f} s",
            ]
        )
    ctx.write_md(
        "decisions-gains",
        table(
            ["the paper's case 1 with", "max \\|e\\| in the window", "spec", "RHS evaluations (RK45)", "sim wall"], rows
        ),
    )
    rows = []
    cmds = []
    for label, args in [
        ("continuous (RK45), unlimited", IDEAL),
        ("sampled 1 kHz, the paper's constants, law (51), limits on", ["--rate", "1000", "--no-rate-rule"]),
        ("sampled 1 kHz, the default (conditioned, limits on)", ["--rate", "1000"]),
        ("sampled 5 kHz, the default (conditioned, limits on)", ["--rate", "5000"]),
    ]:
        res = {}
        for kernel in ("numpy", "compiled"):
            key = f"kernel-{kernel}-" + ("-".join(a.strip("-") for a in args) or "continuous")
            _, res[kernel] = run_report(
                ctx, [*args, *qr], key, key, env_extra={"PINADAPT_KERNEL": "numpy"} if kernel == "numpy" else None
            )
            cmds.append(ctx.commands[-1])
        pairs = zip(res["numpy"]["max_abs_error_deg"], res["compiled"]["max_abs_error_deg"], strict=True)
        diff = max(abs(a - b) for a, b in pairs)
        rows.append(
            [
                label,
                joints(res["numpy"]["max_abs_error_deg"]),
                joints(res["compiled"]["max_abs_error_deg"]),
                g(diff, 2) + "°",
            ]
        )
    ctx.write_md(
        "decisions-kernels",
        table(
            [
                "the paper's case 1",
                "max \\|e\\| numpy reference [deg]",
                "max \\|e\\| compiled [deg]",
                "largest difference",
            ],
            rows,
        ),
        cmds,
    )


ENGINE_SCRIPT = """
import json, sys
from pinadapt.studies.engine_table import engine_rows, loop_cost, markdown
arms = tuple(sys.argv[1].split(","))
rows, cost = engine_rows(arms), loop_cost(arms)
print(json.dumps({"markdown": markdown(rows, cost), "rows": rows, "cost": cost}, default=str))
"""


def section_engines(ctx: Context) -> None:
    """Each arm on Pinocchio and on MuJoCo (with and without armature, damping, friction loss); plant cost."""
    try:
        import importlib.util

        have = importlib.util.find_spec("mujoco") is not None
    except (ImportError, ValueError):
        have = False
    if not have:
        print("  mujoco is not installed (pip install '.[mujoco]'): engines.md is left as it is", file=sys.stderr)
        return
    arms = ctx.q("two_link,ur5,panda", "two_link")
    env = dict(os.environ, MPLBACKEND="Agg")
    if not ctx.installed:
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", ENGINE_SCRIPT, arms],
        cwd=ctx.scratch,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"engine_table exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    shown = (
        "pinadapt.studies.engine_table: engine_rows, loop_cost, markdown (as `python -m pinadapt.studies.engine_table`)"
    )
    if ctx.verbose:
        print(f"  [{time.perf_counter() - t0:6.1f} s] {shown}", file=sys.stderr)
    ctx.commands.append(shown)
    data = json.loads(proc.stdout)
    ctx.records.setdefault("results", {})["engines"] = slim({"rows": data["rows"], "cost": data["cost"]}, ctx.scratch)
    lines = data["markdown"].rstrip("\n").split("\n")
    if lines and lines[0].startswith("# "):  # the page gives the heading; its sub-headings go one level down
        lines = lines[1:]
    body = "\n".join("#" + line if line.startswith("## ") else line for line in lines).strip("\n")
    ctx.write_md("engines", body)


def _module_section(ctx: Context, argv: list[str], shown: str) -> None:
    """Run ``python -m MODULE ARGS`` from the repository (it writes its own outputs) and record the command."""
    env = dict(os.environ, MPLBACKEND="Agg")
    if not ctx.installed:
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", *argv], cwd=REPO, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{shown} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    if ctx.verbose:
        print(f"  [{time.perf_counter() - t0:6.1f} s] {shown}", file=sys.stderr)
    ctx.commands.append(shown)


def section_actuators(ctx: Context) -> None:
    """The actuator table: every arm at 1 kHz behind effort and rate limits, 20 perturbed starts (docs/actuators.md)."""
    if ctx.quick:
        return
    argv = ["pinadapt.studies.actuator_table", "--out", "docs/generated/actuators.md", "--embed", "docs/actuators.md"]
    _module_section(ctx, argv, "python -m " + " ".join(argv))


def section_gallery(ctx: Context) -> None:
    """The set-up call on two_link, UR5, Panda, Z1 and a user URDF: figures and numbers (docs/gallery.md)."""
    if ctx.quick:
        return
    _module_section(ctx, ["pinadapt.studies.gallery"], "python -m pinadapt.studies.gallery")


SECTIONS: dict[str, Callable[[Context], None]] = {
    "run": section_run,
    "design": section_design,
    "bounds": section_bounds,
    "auto": section_auto,
    "arms": section_arms,
    "rates": section_rates,
    "sweep": section_sweep,
    "compare": section_compare,
    "bench": section_bench,
    "decisions": section_decisions,
    "engines": section_engines,
    "actuators": section_actuators,
    "gallery": section_gallery,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--only",
        action="append",
        choices=sorted(SECTIONS),
        metavar="NAME",
        help=f"run this section only (repeatable): {', '.join(SECTIONS)}",
    )
    parser.add_argument(
        "--quick", action="store_true", help="short runs (to test the script; the numbers are not the documentation's)"
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default docs/generated)")
    parser.add_argument("--list", action="store_true", help="list the sections and exit")
    parser.add_argument("--quiet", action="store_true", help="do not print each command")
    parser.add_argument(
        "--installed",
        action="store_true",
        help="run the pinadapt this interpreter imports (default: this checkout's, by PYTHONPATH)",
    )
    args = parser.parse_args(argv)
    if args.list:
        for name, fn in SECTIONS.items():
            print(f"{name:8s} {(fn.__doc__ or '').strip()}")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    ctx = Context(args.out, args.quick, not args.quiet, installed=args.installed)
    t_all = time.perf_counter()
    try:
        for name in args.only or list(SECTIONS):
            t0 = time.perf_counter()
            print(f"[{name}] {(SECTIONS[name].__doc__ or '').strip()}", file=sys.stderr)
            ctx.start(name)
            SECTIONS[name](ctx)
            ctx.finish()
            print(f"[{name}] done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    finally:
        shutil.rmtree(ctx.scratch, ignore_errors=True)
    print(f"wrote {args.out} in {time.perf_counter() - t_all:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
