"""The real-loop table: every default arm in the loop a real arm has, from one command.

``python -m pinadapt.studies.real_loop_table [--arms ...] [--members N] [--embed docs/real-loop.md]``

1 kHz zero-order hold, actuator limits on (effort, 10 × effort per second), the
default sensing (:class:`~pinadapt.control.sensing.Sensing`: one sample of latency,
an 18-bit encoder with 1e-5 rad of noise, the finite-difference velocity low-passed
at 100 Hz), ten periods with the last as the window. Columns:

(a) the default loop; (b) + a payload at the tool (two-link 0.6 kg, 30 % of link 2;
UR5 1.7 kg, Panda 1 kg, Z1 0.7 kg: a third of each one's rated payload; planar3 30 %
of its last link), viscous friction 1 % of effort per rad/s and Coulomb friction 2 %
of effort; (c) MuJoCo as the plant with armature 0.1, damping 1 and friction loss 0.5
on every joint (the design stays the URDF's: a model mismatch); (d) 3 samples of
latency and 3× the angle noise; (e) (b) + a step torque of 10 % of effort on every
joint from the 3rd period, 20 periods.

Ensembles (worst and median over the members): member k has the sensor-noise seed k,
an initial velocity q̇(0) ~ N(0, 0.05²) rad/s per joint and, in (b) and (e), the
payload's mass drawn uniformly in ±20 % of its nominal (numpy ``default_rng(1000 + k)``).
The blended start erases the initial state's offset; what it cannot erase is what varies.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinadapt.studies.ensemble import fork_map, setup_or_named_bound

#: payload [kg] of column (b) per arm (None: 30 % of the last link's mass).
PAYLOAD_KG: dict[str, float | None] = {"two_link": 0.6, "ur5": 1.7, "panda": 1.0, "z1": 0.7, "planar3": None}
ARMS: tuple[tuple[str, str, float], ...] = (
    ("two_link", "two_link", 1.0),
    ("two_link", "two_link", 0.5),
    ("ur5", "ur5", 1.0),
    ("panda", "panda", 1.0),
    ("z1", "z1", 1.0),
    ("planar3", "examples/planar3.urdf", 1.0),
)
COLUMNS = ("a", "b", "c", "d", "e")
DEFAULT_MEMBERS = {"a": 20, "b": 8, "c": 8, "d": 8, "e": 8}


@dataclass
class Cell:
    arm: str
    bound: float
    column: str
    rows: list[dict[str, Any]]
    asked: float = 0.0

    def worst(self, key: str = "max_abs_error_deg") -> float:
        vals = [max(r[key]) if r[key] and None not in r[key] else np.inf for r in self.rows]
        return float(np.max(vals))

    def median(self, key: str = "max_abs_error_deg") -> float:
        vals = [max(r[key]) if r[key] and None not in r[key] else np.inf for r in self.rows]
        return float(np.median(vals))


_JOB: dict[str, Any] = {}


def _member(task: tuple[str, int]) -> dict[str, Any]:
    from pinadapt.plant.engines import PlantChoice
    from pinadapt.studies.ensemble import run_setup

    column, k = task
    s, name = _JOB["setup"], _JOB["name"]
    rng = np.random.default_rng(1000 + k)
    m = s.robot.m
    qdot0 = rng.normal(0.0, 0.05, m)
    period = float(getattr(s.trajectory, "period", 1.0))
    periods = 20 if column == "e" else 10
    perturbation = _perturbation(column, s, name, rng)
    options: dict[str, Any] = {"seed": k, "qdot0": qdot0, "perturbation": perturbation}
    if column == "c":
        options["plant"] = PlantChoice("mujoco", armature=0.1, damping=1.0, friction_loss=0.5)
    setup = _JOB["setup_d"] if column == "d" else s
    t_final = periods * period
    started = time.perf_counter()
    try:
        run = run_setup(setup, t_final=t_final, window=(t_final - period, t_final), **options)
    except Exception as exc:  # a failed member is a row, never a crash of the table
        return {"member": k, "max_abs_error_deg": None, "met": False, "reason": f"{type(exc).__name__}: {exc}"}
    su = run.summary
    return {
        "member": k,
        "max_abs_error_deg": su["max_abs_error_deg"],
        "met": bool(su["met"]),
        "reason": su["reason"],
        "period_max_error_deg": su["period_max_error_deg"],
        "peak_torque_over_effort": su.get("peak_torque_over_effort"),
        "peak_torque_rate_over_limit": su.get("peak_torque_rate_over_limit"),
        "chatter_over_effort": su.get("chatter_over_effort"),
        "wall_s": time.perf_counter() - started,
    }


#: The laws of the comparison rows: the adaptive law's own fixed-gain part (make_controller(learning=False)),
#: a PD at ω_n = 30 rad/s with the mean inertia's diagonal (K_P = ω² D_ii, K_D = 2ω D_ii), and computed
#: torque on the nominal model (K_P = ω², K_D = 2ω, ω = 30 rad/s), every one behind the same drive, sensing,
#: blended start, command filter and member variation as the adaptive law.
BASELINES = ("fixed-gain part", "PD (ω_n = 30 rad/s)", "computed torque, nominal model (ω_n = 30 rad/s)")
BASELINE_OMEGA = 30.0


def _perturbation(column: str, s: Any, name: str, rng: np.random.Generator) -> Any:
    """Column (b)/(e)'s perturbed arm for one member (its payload draw), or None."""
    from pinadapt.plant.perturbation import Payload, Perturbation, StepDisturbance, last_link_mass

    if column not in ("b", "e"):
        return None
    period = float(getattr(s.trajectory, "period", 1.0))
    E = np.asarray(s.robot.effort_limit, dtype=np.float64)
    mass = PAYLOAD_KG.get(name)
    mass = 0.3 * last_link_mass(s.robot) if mass is None else mass
    mass *= rng.uniform(0.8, 1.2)
    step = StepDisturbance(2.0 * period, tuple((0.1 * E).tolist())) if column == "e" else None
    return Perturbation(
        payload=Payload(float(mass)),
        friction_Nms_rad=tuple((0.01 * E).tolist()),
        coulomb_Nm=tuple((0.02 * E).tolist()),
        step=step,
    )


def _baseline_member(task: tuple[str, int, str]) -> dict[str, Any]:
    """One member of a comparison row: law ``key`` of :data:`BASELINES` on column ``column``'s arm."""
    from pinadapt.baselines.computed_torque import ComputedTorqueController
    from pinadapt.baselines.pd import PDController
    from pinadapt.control.layout import OutputLayout
    from pinadapt.plant.actuators import actuator_model
    from pinadapt.plant.engines import PlantChoice
    from pinadapt.sim.closed_loop import simulate_controller
    from pinadapt.studies.compare_runs import LoopSettings

    column, k, key = task
    s, name = _JOB["setup"], _JOB["name"]
    rng = np.random.default_rng(1000 + k)
    m = s.robot.m
    qdot0 = rng.normal(0.0, 0.05, m)
    pert = _perturbation(column, s, name, rng)
    period = float(getattr(s.trajectory, "period", 1.0))
    t_final = 10 * period
    choice = PlantChoice("mujoco", armature=0.1, damping=1.0, friction_loss=0.5) if column == "c" else PlantChoice()
    E = np.asarray(s.robot.effort_limit, dtype=np.float64)
    try:
        if key == BASELINES[0]:
            ctrl = s.make_controller(learning=False)
            res = simulate_controller(
                ctrl, plant=choice.build(s.robot), t_final=t_final, q0=s.q0, qdot0=qdot0, seed=k, perturbation=pert
            )
        else:
            w = BASELINE_OMEGA
            if key == BASELINES[1]:
                D = np.diag(s.robot.mass_matrix(s.q0))
                ctl: Any = PDController(OutputLayout.manipulator(m), w / 2.0, 2.0 * w * D, gain_note=key)
            else:
                ctl = ComputedTorqueController(s.robot, w, gain_note=key)
            loop = LoopSettings("sampled", 1000.0, t_final, None, actuator_model(E), 0.8, 0.005)
            res = loop.run(
                choice.build(s.robot, pert),
                ctl,
                s.trajectory,
                disturbance=None if pert is None else pert.disturbance(m),
                q0=s.q0,
                qdot0=qdot0,
                seed=k,
            )
    except Exception as exc:  # a failed member is a row, never a crash of the table
        return {"member": k, "max_abs_error_deg": None, "met": False, "reason": f"{type(exc).__name__}: {exc}"}
    w0, w1 = t_final - period, t_final
    mask = (res.t >= w0 - 1e-9) & (res.t <= w1 + 1e-9)
    err = np.degrees(np.abs(res.q[mask] - res.q_d[mask])).max(axis=0) if mask.any() else np.full(m, np.inf)
    err = np.where(np.isfinite(err), err, np.inf)
    reached = bool(res.completed and res.t[-1] >= w1 - 1.5e-3)
    return {
        "member": k,
        "max_abs_error_deg": err.tolist() if reached else [float("inf")] * m,
        "met": bool(reached and np.all(err <= _JOB["bound"])),
        "reason": None if reached else "the run stopped before the window's end",
        "peak_torque_over_effort": (np.abs(res.u).max(axis=0) / E).tolist(),
    }


def comparison_rows(columns: tuple[str, ...], members: int) -> list[str]:
    """The comparison rows of the arm in ``_JOB`` for ``columns``: each baseline's worst / median, met."""
    lines = []
    for col in columns:
        for key in BASELINES:
            rows = fork_map(_baseline_member, [(col, k, key) for k in range(members)])
            cell = Cell(_JOB["name"], _JOB["bound"], col, rows)
            met = sum(r["met"] for r in rows)
            lines.append(
                f"| {cell.arm} (±{cell.bound:g}°) | ({col}) | {key} | {cell.worst():.4g} / {cell.median():.4g} "
                f"| {met}/{len(rows)} |"
            )
            print(lines[-1], flush=True)
    return lines


COMPARISON_HEADER = "| arm (bound) | column | law | max \\|e\\| worst / median [deg] | met |\n|---|---|---|---|---|"


def run_arm(name: str, robot: str, bound: float, columns: tuple[str, ...], members: dict[str, int]) -> list[Cell]:
    from pinadapt.control.sensing import Sensing

    s, used, refusal = _design(robot, bound)
    _JOB.update(setup=s, name=name, robot=robot, bound=used)
    bounds = dict.fromkeys(columns, used)
    if "d" in columns:  # the design for the loop of (d): three samples of latency, three times the noise
        sens = Sensing(3, s.sensing.encoder_rad, 3.0 * s.sensing.noise_q_rad, s.sensing.velocity_filter_hz)
        _JOB["setup_d"], bounds["d"], refusal_d = _design(robot, bound, sensing=sens)
        if refusal_d:
            REFUSALS.append(f"{name} (±{bound:g}°) (d): {refusal_d}")
    if refusal:
        REFUSALS.append(f"{name} (±{bound:g}°): {refusal}")
        print(f"<!-- {name} (±{bound:g}°) refused: {refusal} -->", flush=True)
    print(f"<!-- {name}: {s.margins.text() if s.margins else 'no margins'} -->", flush=True)
    MARGINS.append(f"{name} (±{used:g}°): {s.margins.text() if s.margins else 'no margins'}")
    cells = []
    for col in columns:
        n = members[col]
        rows = fork_map(_member, [(col, k) for k in range(n)])
        cells.append(Cell(name, bounds[col], col, rows, asked=bound))
        print(_cell_line(cells[-1]), flush=True)
    return cells


#: What the designs refused, and the margins of the designs run (printed under the table).
REFUSALS: list[str] = []
MARGINS: list[str] = []


def _design(robot: str, bound: float, **kw: Any) -> tuple[Any, float, str]:
    """The setup for ``bound``, or, where the design refuses it, for the smallest bound it names."""
    s, refusal = setup_or_named_bound(robot, bound_deg=bound, rate_hz=1000, **kw)
    if refusal is None:
        return s, bound, ""
    b = refusal.smallest_bound_deg
    return s, b, f"refused, smallest bound ±{b:g}° ({refusal})"


def _cell_line(c: Cell) -> str:
    met = sum(r["met"] for r in c.rows)
    tq = [r for r in c.rows if r.get("peak_torque_over_effort")]
    peak = max((max(r["peak_torque_over_effort"]) for r in tq), default=float("nan"))
    rate = max((max(r["peak_torque_rate_over_limit"]) for r in tq), default=float("nan"))
    chat = max((max(r["chatter_over_effort"]) for r in tq), default=float("nan"))
    per = [r["period_max_error_deg"] for r in c.rows if r.get("period_max_error_deg")]
    second = last = worst_after_4th = float("nan")
    if per:
        curves = np.array([[max(p) for p in curve] for curve in per])
        second, last = float(np.max(curves[:, 1])), float(np.max(curves[:, -1]))
        if curves.shape[1] > 4:
            worst_after_4th = float(np.max(curves[:, 4:])) - float(np.max(curves[:, 3]))
    asked = c.asked or c.bound
    ran = "" if c.bound == asked else f", refused: run at ±{c.bound:g}°"
    return (
        f"| {c.arm} (±{asked:g}°{ran}) "
        f"| ({c.column}) | {c.worst():.4g} / {c.median():.4g} | {met}/{len(c.rows)} | "
        f"{peak:.3g} | {rate:.3g} | {100 * chat:.3g} % | {second:.3g} → {last:.3g} | {worst_after_4th:+.3g} |"
    )


HEADER = (
    "| arm (bound) | column | max \\|e\\| worst / median [deg] | met | peak \\|τ\\|/E | peak \\|Δτ\\|/T / R | "
    "chatter/E | 2nd → last period, worst [deg] | worst period after the 4th − 4th [deg] |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


BEGIN = "<!-- BEGIN GENERATED: python -m pinadapt.studies.real_loop_table -->"
END = "<!-- END GENERATED -->"


def embed(page: str, markdown: str, *, begin: str = BEGIN) -> None:
    """Replace the text between the ``begin`` and the next END GENERATED marker of ``page`` by ``markdown``."""
    from pathlib import Path

    path = Path(page)
    text = path.read_text()
    i = text.index(begin) + len(begin)
    j = text.index(END, i)
    path.write_text(text[:i] + "\n" + markdown + "\n" + text[j:])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pinadapt.studies.real_loop_table")
    p.add_argument("--arms", nargs="+", default=None, help="names among " + ", ".join(sorted({a[0] for a in ARMS})))
    p.add_argument("--columns", nargs="+", default=list(COLUMNS), choices=COLUMNS)
    p.add_argument("--members", type=int, default=None, help="members per cell (default 20 in (a), 8 elsewhere)")
    p.add_argument("--embed", metavar="PAGE.md", help="also write the table between the page's GENERATED markers")
    p.add_argument(
        "--compare",
        nargs="+",
        default=None,
        choices=COLUMNS,
        help="only the comparison rows (the baselines of BASELINES) for these columns, --members each (default 8)",
    )
    args = p.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv  # the command as given, for the page
    if args.compare:
        return _compare_main(args, argv)
    members = dict(DEFAULT_MEMBERS) if args.members is None else dict.fromkeys(COLUMNS, args.members)
    lines = [HEADER]
    print(HEADER, flush=True)
    for name, robot, bound in ARMS:
        if args.arms and name not in args.arms:
            continue
        for cell in run_arm(name, robot, bound, tuple(args.columns), members):
            lines.append(_cell_line(cell))
    cmd = "python -m pinadapt.studies.real_loop_table" + (" " + " ".join(argv) if argv else "")
    md = "\n".join(lines) + f"\n\nMade by `{cmd}` (1 kHz, limits on, default sensing; worst / median over the members)."
    md += "".join(f"\n\n* {line}" for line in MARGINS + REFUSALS)
    if args.embed:
        embed(args.embed, md.replace(" --embed " + args.embed, ""))
    return 0


def _compare_main(args: Any, argv: list[str] | None) -> int:
    lines = [COMPARISON_HEADER]
    print(COMPARISON_HEADER, flush=True)
    n = 8 if args.members is None else args.members
    for name, robot, bound in ARMS:
        if args.arms and name not in args.arms:
            continue
        s, used, _ = _design(robot, bound)
        _JOB.update(setup=s, name=name, robot=robot, bound=used)
        lines += comparison_rows(tuple(args.compare), n)
    cmd = "python -m pinadapt.studies.real_loop_table" + (" " + " ".join(argv) if argv else "")
    md = "\n".join(lines) + f"\n\nMade by `{cmd}`: the members of the table's column, each law on the same arm."
    if args.embed:
        embed(args.embed, md.replace(" --embed " + args.embed, ""), begin=COMPARE_BEGIN)
    return 0


COMPARE_BEGIN = "<!-- BEGIN GENERATED: python -m pinadapt.studies.real_loop_table --compare -->"


if __name__ == "__main__":
    sys.exit(main())
