"""Torques a real actuator can give: the measured table, from one function and one command.

:func:`actuator_table` runs every arm at 1 kHz zero-order hold with the
actuator limits on (effort clip, torque rate 10 × effort per second), the
conditioned design (:mod:`pinadapt.design.conditioned`), the blended start and
the command filter, from ``starts`` initial states perturbed by N(0, σ²) rad
per joint, and reports the worst and the median over the starts of max |e| in
the window, peak |τ|/E, peak |Δτ|/T over the rate limit and the chatter
(largest |τ_{k+1} - 2τ_k + τ_{k-1}| in the window) over E. Each row is one
arm, one law (the adaptive law, or the fixed-gain (k_s/b̲)·S feedback alone
under the same scaling, start, filter and limits) and one loop variant (ideal,
or one sample of delay with measurement noise 1e-4 rad, 1e-3 rad/s). A second
table holds the continuous-time results of the paper's cases (the paper's
constants, its unlimited arm, its unblended start).

Command::

    python -m pinadapt.studies.actuator_table --out docs/generated/actuators.md

writes the Markdown and, beside it, ``actuators.json`` (every row, every
setting). Runs go over ``processes`` worker processes (default 2).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt.baselines.pd import PDController, pd_gain_from_design
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.sensing import Sensing
from pinadapt.design.conditioned import BOUND_RULES, CONDITIONING_DEFAULTS, ConditionedDesign, conditioned_design
from pinadapt.plant.actuators import DEFAULT_RATE_PER_EFFORT, actuator_model
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.simulate import simulate
from pinadapt.sim.torque import torque_metrics
from pinadapt.studies.ensemble import fork_map
from pinadapt.trajectories.blend import DEFAULT_BLEND_S
from pinadapt.trajectories.robot_defaults import RobotSetup, default_setup

__all__ = [
    "ARMS",
    "TABLE_DEFAULTS",
    "ActuatorTable",
    "ArmCase",
    "actuated_controller",
    "actuator_table",
    "continuous_paper_rows",
    "main",
    "run_case",
]

#: Settings of the table (printed with it).
TABLE_DEFAULTS: dict[str, Any] = {
    "rate_hz": 1000.0,
    "starts": 20,
    "sigma_rad": 1e-6,
    "blend_s": DEFAULT_BLEND_S,
    "filter_s": 0.005,
    "rate_per_effort": DEFAULT_RATE_PER_EFFORT,
    "noise": (1e-4, 1e-3),
    "delay_samples": 1,
    "chatter_spec": 1e-3,
    "perturbed_starts": 4,
}


@dataclass(frozen=True)
class ArmCase:
    """One row group: an arm, its joints locked, the bound, and a label."""

    key: str
    robot: str
    bound_deg: float
    label: str
    lock: tuple[str, ...] | None = None


#: The repository (the user's URDF of the table is its ``examples/planar3.urdf``).
ROOT = Path(__file__).resolve().parents[2]

#: The arms of the table.
ARMS: tuple[ArmCase, ...] = (
    ArmCase("two_link_case1", "two_link", 1.0, "two-link, paper's case 1 (from q = 0)"),
    ArmCase("two_link_case2", "two_link", 0.5, "two-link, paper's case 2 (±0.5°)"),
    ArmCase("ur5", "ur5", 1.0, "UR5"),
    ArmCase("panda", "panda", 1.0, "Panda (fingers locked)"),
    ArmCase("z1", "z1", 1.0, "Z1 (gripper locked)", ("jointGripper",)),
    ArmCase("planar3", str(ROOT / "examples" / "planar3.urdf"), 1.0, "a user's 3-link URDF (examples/planar3.urdf)"),
)

LAWS = ("adaptive", "fixed_gain")
_VARIANT_LABEL = {"ideal": "ideal", "delay_noise": "1-sample delay + noise", "perturbed": "payload + friction + step"}
VARIANTS = ("ideal", "delay_noise", "perturbed")


def actuated_controller(design: ConditionedDesign, law: str, m: int) -> Any:
    """The paper's law with the conditioned constants, or the fixed-gain (k_s/b̲)·S feedback in z."""
    layout = OutputLayout.manipulator(m)
    c = design.constants
    if law == "adaptive":
        return RobustAdaptiveController(c, design.networks, layout)
    if law == "fixed_gain":
        k_d = pd_gain_from_design(c.k_s, c.b_lower)
        return PDController(layout, c.lambda_vector(m), k_d, gain_note="k_s/b_lower in z: the k_s term of (51)")
    raise ValueError(f"law must be one of {LAWS}, got {law!r}")


def run_case(
    robot: RobotModel,
    setup: RobotSetup,
    design: ConditionedDesign,
    *,
    law: str = "adaptive",
    seed: int = 0,
    sigma: float = TABLE_DEFAULTS["sigma_rad"],
    rate_hz: float = TABLE_DEFAULTS["rate_hz"],
    blend_s: float = TABLE_DEFAULTS["blend_s"],
    filter_s: float = TABLE_DEFAULTS["filter_s"],
    delay: int = 0,
    noise: tuple[float, float] | None = None,
    enforced: bool = True,
    perturbed: bool = False,
) -> dict[str, Any]:
    """One run of the table: max |e| per joint [deg] and the torque figures (:mod:`pinadapt.sim.torque`)."""
    rng = np.random.default_rng(seed)
    q0 = np.asarray(setup.q0, dtype=np.float64) + rng.normal(0.0, sigma, robot.m)
    act = actuator_model(robot.effort_limit, enforced=enforced)
    plant: Any = robot
    disturbance = None
    if perturbed:
        from pinadapt.studies.compare_runs import default_perturbation

        pert, _ = default_perturbation(robot, setup.window)
        plant, disturbance = pert.plant(robot), pert.disturbance(robot.m)
    res = simulate(
        plant=plant,
        disturbance=disturbance,
        controller=actuated_controller(design, law, robot.m),
        trajectory=setup.trajectory,
        t_final=setup.t_final,
        q0=q0,
        mode="sampled",
        rate_hz=rate_hz,
        actuators=act,
        blend_s=blend_s,
        scale=design.scale,
        filter_time=filter_s,
        delay_samples=delay,
        noise=noise,
        seed=None if noise is None else 1000 + seed,
        sensing=Sensing.exact(),  # this table is the ideal sampled loop's (the real loop's: real_loop_table)
    )
    w = res.window(*setup.window)
    err = np.degrees(np.abs(res.e[w]).max(axis=0)) if w.any() and res.completed else np.full(robot.m, math.inf)
    tm = torque_metrics(res.t, res.u, window=setup.window, effort=act.effort, rate=act.rate, enforced=enforced)
    active = res.norm_S > design.constants.Phi
    return {
        "max_abs_error_deg": err.tolist(),
        "completed": res.completed,
        "failure": res.failure,
        "adaptation_active_fraction": float(np.mean(active)) if law == "adaptive" else None,
        "adaptation_last_active_s": float(res.t[active][-1]) if law == "adaptive" and active.any() else None,
        **tm,
    }


_WORK: dict[str, Any] = {}


def _worker(job: tuple[str, str, int, str]) -> tuple[str, str, str, int, dict[str, Any]]:
    key, law, seed, variant = job
    robot, setup, design = _WORK[key]
    extra: dict[str, Any] = {}
    if variant == "delay_noise":
        extra = {"delay": TABLE_DEFAULTS["delay_samples"], "noise": TABLE_DEFAULTS["noise"]}
    elif variant == "perturbed":
        extra = {"perturbed": True}
    return key, law, variant, seed, run_case(robot, setup, design, law=law, seed=seed, **extra)


def _summarise(case: ArmCase, law: str, variant: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    e = np.array([max(r["max_abs_error_deg"]) for r in runs])
    peak = np.array([max(r["peak_torque_over_effort"]) for r in runs])
    rate = np.array([max(r["peak_torque_rate_over_limit"]) for r in runs])
    chat = np.array([max(r["chatter_over_effort"]) for r in runs])
    met = int(np.sum(e <= case.bound_deg))
    return {
        "arm": case.key,
        "label": case.label,
        "law": law,
        "variant": variant,
        "bound_deg": case.bound_deg,
        "starts": len(runs),
        "max_abs_error_deg": {"worst": float(e.max()), "median": float(np.median(e))},
        "met": met,
        "peak_torque_over_effort": {"worst": float(peak.max()), "median": float(np.median(peak))},
        "peak_torque_rate_over_limit": {"worst": float(rate.max()), "median": float(np.median(rate))},
        "chatter_over_effort": {"worst": float(chat.max()), "median": float(np.median(chat))},
        "failures": [r["failure"] for r in runs if r["failure"]],
        "worst_joint_errors_deg": runs[int(np.argmax(e))]["max_abs_error_deg"],
        "adaptation_active_fraction": runs[0]["adaptation_active_fraction"],
        "adaptation_last_active_s": max((r["adaptation_last_active_s"] or 0.0) for r in runs)
        if law == "adaptive"
        else None,
    }


def continuous_paper_rows() -> list[dict[str, Any]]:
    """The paper's cases 1 and 2 in continuous time: its constants, unlimited arm, unblended start."""
    from pinadapt.studies.experiment import run_tracking

    rows = []
    for case, bound in ((1, 1.0), (2, 0.5)):
        run = run_tracking(robot="two_link", bound_deg=bound, mode="continuous", actuators=False, blend_s=0.0)
        s = run.summary
        rows.append(
            {
                "case": case,
                "bound_deg": bound,
                "max_abs_error_deg": s["max_abs_error_deg"],
                "met": bool(s["met"]),
                "peak_torque_over_effort": s["peak_torque_over_effort"],
                "actuator_limits": s["actuator_limits"],
                "solver": s["params"]["simulation"]["solver"],
            }
        )
    return rows


@dataclass
class ActuatorTable:
    """The rows of :func:`actuator_table`, the settings, the designs and the continuous-time rows."""

    rows: list[dict[str, Any]]
    settings: dict[str, Any]
    designs: dict[str, dict[str, Any]]
    continuous: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "settings": self.settings,
            "rows": self.rows,
            "designs": self.designs,
            "continuous": self.continuous,
            "wall_s": self.wall_s,
        }

    def markdown(self) -> str:
        """The tables as Markdown (a generated page: every number measured by :func:`actuator_table`)."""
        st = self.settings
        spec = st["chatter_spec"]
        out = [
            "<!-- generated by python -m pinadapt.studies.actuator_table; do not edit -->",
            f"Settings: {st['rate_hz']:g} Hz zero-order hold, actuator limits on (effort E from the URDF, torque "
            f"rate {st['rate_per_effort']:g} × E per second), {st['starts']} starts perturbed by "
            f"N(0, {st['sigma_rad']:g}²) rad per joint, blended start {st['blend_s']:g} s, command low-pass "
            f"{1e3 * st['filter_s']:g} ms, conditioned design (congruence scaling, bound rule "
            f"`{st['bound_rule']}`). Delay + noise: {st['delay_samples']} sample, σ_q = {st['noise'][0]:g} rad, "
            f"σ_q̇ = {st['noise'][1]:g} rad/s. Perturbed: the controller designed for the nominal arm drives an arm "
            "with a payload of 30 % of the last link's mass at the tool, viscous friction of 1 % of each joint's "
            "effort per rad/s and a step torque of 10 % of effort from a quarter into the window "
            f"({st['perturbed_starts']} starts). "
            "Worst / median over the starts; a miss is marked ✗. "
            "'adapting': share of samples with ‖S‖ > Φ, where the weights move.",
            "",
            "| arm | law | loop | bound | max \\|e\\| worst / median [°] | met | peak \\|τ\\|/E | "
            "peak \\|Δτ\\|/T / rate limit | chatter/E worst / median | adapting |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            e, p, q, c = (
                r["max_abs_error_deg"],
                r["peak_torque_over_effort"],
                r["peak_torque_rate_over_limit"],
                r["chatter_over_effort"],
            )
            ok_e = "" if e["worst"] <= r["bound_deg"] else " ✗"
            ok_c = "" if c["worst"] <= spec else " ✗"
            ok_p = "" if p["worst"] <= 1 + 1e-9 else " ✗"
            ok_q = "" if q["worst"] <= 1 + 1e-9 else " ✗"
            out.append(
                f"| {r['label']} | {r['law'].replace('_', ' ')} | {_VARIANT_LABEL.get(r['variant'], r['variant'])} | "
                f"±{r['bound_deg']:g}° | {e['worst']:.3f} / {e['median']:.3f}{ok_e} | {r['met']}/{r['starts']} | "
                f"{p['worst']:.3f}{ok_p} | {q['worst']:.3f}{ok_q} | "
                f"{100 * c['worst']:.4f} % / {100 * c['median']:.4f} %{ok_c} | {_adapting(r)} |"
            )
        out += [
            "",
            "Design in z per arm (condition number of ½(B+Bᵀ) over the operating tube before and after the scaling; "
            "design bound c_i Φ/λ per joint, which Theorem 2 guarantees in continuous time without actuator "
            "limits only; the bound rule used, and the largest ‖P_i‖(k_s/b̲_z)λΦ/R_i of the drive's torque-rate "
            "condition (R3) of each rule tried, which holds at <= κ_R = 1/2):",
            "",
            "| arm | cond. before | cond. after | b̲_z | ψ_μ,z | 3ψ_μ < b̲ | Φ | λ | k_s | "
            "rule (R3 ratio per rule tried) | design bound per joint [°] |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for key, d in self.designs.items():
            c = d["constants"]
            lam = c["lambdas"] if isinstance(c["lambdas"], float) else max(c["lambdas"])
            g = ", ".join(f"{v:.2f}" for v in d["guaranteed_bound_deg_per_joint"])
            cands = d.get("bound_rule_candidates", [])
            tried = ", ".join(f"{t['rule']} {t.get('drive_rate_ratio_max', math.inf):.2f}" for t in cands)
            rule = f"{d.get('bound_rule_used', d['bound_rule'])} ({tried})" if tried else d["bound_rule"]
            out.append(
                f"| {key} | {d['condition_unscaled']:.0f} | {d['condition_z']:.2f} | {d['b_lower_z']:.3f} | "
                f"{d['psi_mu_z']:.4f} | {'yes' if 3 * d['psi_mu_z'] < d['b_lower_z'] else 'no'} | "
                f"{c['Phi']:.3g} | {lam:.3g} | {c['k_s']:.3g} | {rule} | {g} |"
            )
        if self.continuous:
            out += [
                "",
                "Continuous time, the paper's cases as published (its constants, no actuator limits, start at rest "
                "at q = 0 with no blend; solver RK45):",
                "",
                "| case | bound | max \\|e\\| [°] | met | peak \\|τ\\|/E (not enforced) |",
                "|---|---|---|---|---|",
            ]
            for r in self.continuous:
                e = ", ".join(f"{v:.3f}" for v in r["max_abs_error_deg"])
                p = ", ".join(f"{v:.2f}" for v in r["peak_torque_over_effort"])
                out.append(f"| {r['case']} | ±{r['bound_deg']:g}° | {e} | {'yes' if r['met'] else 'no'} | {p} |")
        out.append("")
        out.append(f"Measured in {self.wall_s:.0f} s wall.")
        return "\n".join(out) + "\n"


def _adapting(row: dict[str, Any]) -> str:
    """How much of the run the weights moved (‖S‖ > Φ), for the adaptive law."""
    frac = row.get("adaptation_active_fraction")
    if frac is None:
        return "-"
    return f"{100 * frac:.1f} % of samples, last at {row['adaptation_last_active_s'] or 0.0:.2f} s"


def from_json(data: dict[str, Any]) -> ActuatorTable:
    """An :class:`ActuatorTable` back from its ``to_dict()`` (to re-render without re-measuring)."""
    return ActuatorTable(data["rows"], data["settings"], data["designs"], data["continuous"], data["wall_s"])


def actuator_table(
    arms: tuple[ArmCase, ...] | list[ArmCase] = ARMS,
    *,
    starts: int = TABLE_DEFAULTS["starts"],
    laws: tuple[str, ...] = LAWS,
    variants: tuple[str, ...] = VARIANTS,
    processes: int = 2,
    continuous: bool = True,
    bound_rule: str = CONDITIONING_DEFAULTS["bound_rule"],
    log: Any = None,
) -> ActuatorTable:
    """Measure the table (module docstring). ``log``: a callable for progress lines, or None."""
    started = time.perf_counter()
    say = log or (lambda _line: None)
    rows: list[dict[str, Any]] = []
    designs: dict[str, dict[str, Any]] = {}
    for case in arms:
        robot = RobotModel.load(case.robot, lock=list(case.lock) if case.lock else None)
        setup = default_setup(robot)
        design = conditioned_design(
            robot=robot,
            trajectory=setup.trajectory,
            bound_deg=case.bound_deg,
            rate_hz=TABLE_DEFAULTS["rate_hz"],
            bound_rule=bound_rule,
        )
        designs[case.key] = design.to_dict()
        _WORK[case.key] = (robot, setup, design)
        jobs = [
            (case.key, law, s, v)
            for v in variants
            for law in laws
            for s in range(min(int(starts), TABLE_DEFAULTS["perturbed_starts"]) if v == "perturbed" else int(starts))
        ]
        results = fork_map(_worker, jobs, processes)
        for v in variants:
            for law in laws:
                runs = [r[4] for r in results if r[1] == law and r[2] == v]
                row = _summarise(case, law, v, runs)
                rows.append(row)
                say(
                    f"{case.key:15s} {law:10s} {v:11s} e {row['max_abs_error_deg']['worst']:.3f}/"
                    f"{row['max_abs_error_deg']['median']:.3f} peak {row['peak_torque_over_effort']['worst']:.3f} "
                    f"rate {row['peak_torque_rate_over_limit']['worst']:.3f} "
                    f"chatter {100 * row['chatter_over_effort']['worst']:.4f}%"
                )
        _WORK.pop(case.key, None)
    cont = continuous_paper_rows() if continuous else []
    settings = {**TABLE_DEFAULTS, "starts": int(starts), "bound_rule": bound_rule, "laws": list(laws)}
    settings["noise"] = list(TABLE_DEFAULTS["noise"])
    return ActuatorTable(rows, settings, designs, cont, time.perf_counter() - started)


BEGIN, END = "<!-- BEGIN GENERATED: python -m pinadapt.studies.actuator_table -->", "<!-- END GENERATED -->"


def embed(page: Path, markdown: str) -> None:
    """Replace the text between the BEGIN/END GENERATED markers of ``page`` by ``markdown``."""
    text = page.read_text()
    i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
    page.write_text(text[:i] + "\n" + markdown + text[j:])


def main(argv: list[str] | None = None) -> int:
    """``python -m pinadapt.studies.actuator_table --out FILE.md``."""
    ap = argparse.ArgumentParser(prog="python -m pinadapt.studies.actuator_table", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs/generated/actuators.md", help="Markdown file (actuators.json beside it)")
    ap.add_argument("--starts", type=int, default=TABLE_DEFAULTS["starts"])
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--arms", nargs="+", choices=[a.key for a in ARMS], help="a subset of the arms")
    ap.add_argument("--no-continuous", action="store_true", help="skip the continuous-time table")
    ap.add_argument(
        "--bound-rule",
        choices=BOUND_RULES,
        default=CONDITIONING_DEFAULTS["bound_rule"],
        help="the conditioned design's bound rule (pinadapt.design.conditioned; default %(default)s)",
    )
    ap.add_argument("--embed", metavar="PAGE.md", help="also replace the generated block of this page")
    args = ap.parse_args(argv)
    arms = [a for a in ARMS if args.arms is None or a.key in args.arms]
    table = actuator_table(
        arms,
        starts=args.starts,
        processes=args.processes,
        continuous=not args.no_continuous,
        bound_rule=args.bound_rule,
        log=lambda line: print(line, file=sys.stderr, flush=True),
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(table.markdown())
    out.with_suffix(".json").write_text(json.dumps(table.to_dict(), indent=1, default=float))
    if args.embed:
        embed(Path(args.embed), table.markdown())
    print(table.markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
