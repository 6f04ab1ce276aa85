"""Each arm on both engines, with and without armature, damping and friction loss, at 1 kHz; and the loop's cost.

:func:`engine_rows` runs every shipped/example arm (two_link, UR5, Panda) in
the sampled loop at ``rate_hz`` (default 1 kHz, zero-order hold) with the
robot's default design adapted to the rate (as ``pinadapt run --mode sampled``):
once on the Pinocchio plant, then on MuJoCo without knobs and with each knob of
:data:`KNOBS`. The design is the same for every row of an arm (the Pinocchio
model of its URDF), so every knobbed row is a model-mismatch experiment.

:func:`loop_cost` measures the plant alone, same work on both engines: one
simulated second of zero-order holds (``rate_hz`` holds of ``substeps`` RK4
steps each: Pinocchio's ABA inside :class:`~pinadapt.sim.zoh.HoldIntegrator`,
MuJoCo's mj_step with its RK4 integrator).

``python -m pinadapt.studies.engine_table`` writes ``docs/generated/engines.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt._atomic import atomic_write_text
from pinadapt.plant.engines import PlantChoice
from pinadapt.plant.mujoco_plant import mujoco_version
from pinadapt.plant.robot import RobotModel

#: The arms of the table.
ARMS = ("two_link", "ur5", "panda")

#: The realism settings of the table: name -> (armature [kg·m²], damping [N·m·s/rad], friction loss [N·m]),
#: every joint. Orders of a geared arm's rotor inertia, viscous and Coulomb friction.
KNOBS: dict[str, tuple[float, float, float]] = {
    "none": (0.0, 0.0, 0.0),
    "armature": (0.1, 0.0, 0.0),
    "damping": (0.0, 1.0, 0.0),
    "friction loss": (0.0, 0.0, 0.5),
    "all three": (0.1, 1.0, 0.5),
}


def engine_rows(
    arms: tuple[str, ...] = ARMS, *, rate_hz: float = 1000.0, knobs: dict[str, tuple[float, float, float]] = KNOBS
) -> list[dict[str, Any]]:
    """One row per (arm, plant): max |e| [deg] in the window, met, peak |τ| [N·m], wall time per simulated second.

    Each arm's set-up is :func:`pinadapt.setup` at ``rate_hz`` (the conditioned law in z behind the
    actuator limits, as ``pinadapt run --mode sampled``), made once on the Pinocchio model and run
    on every plant.
    """
    from pinadapt.design.setup import setup as make_setup
    from pinadapt.studies.ensemble import run_setup

    rows = []
    for name in arms:
        robot = RobotModel.load(name)
        s_arm = make_setup(robot, bound_deg=1.0, rate_hz=rate_hz)
        plants: list[tuple[str, PlantChoice]] = [("pinocchio", PlantChoice())]
        for label, (a, d, f) in knobs.items():
            plants.append((f"mujoco, {label}", PlantChoice(kind="mujoco", armature=a, damping=d, friction_loss=f)))
        for label, choice in plants:
            run = run_setup(s_arm, plant=choice)
            s = run.summary
            rows.append(
                {
                    "arm": name,
                    "plant": label,
                    "knobs": choice.describe(),
                    "max_abs_error_deg": s["max_abs_error_deg"],
                    "met": s["met"],
                    "completed": s["completed"],
                    "peak_torque_Nm": s["peak_torque_Nm"],
                    "wall_per_sim_s": s["wall_time_s"] / max(s["sim_time_s"], 1e-12),
                    "t_final_s": s["sim_time_s"],
                }
            )
    return rows


def loop_cost(arms: tuple[str, ...] = ARMS, *, rate_hz: float = 1000.0, substeps: int = 4) -> list[dict[str, Any]]:
    """Wall time [s] of the plant alone over one simulated second (``rate_hz`` holds), on both engines.

    Same work: ``substeps`` RK4 steps per hold from the same state with the same held torque.
    Best of 3 repetitions (the machine's other load inflates, never deflates, a timing).
    """
    from pinadapt.plant.mujoco_plant import MujocoPlant
    from pinadapt.sim.zoh import HoldIntegrator, acceleration_function

    out = []
    T = 1.0 / rate_hz
    n = round(rate_hz)
    for name in arms:
        robot = RobotModel.load(name)
        q0, v0, tau = np.zeros(robot.m), np.zeros(robot.m), np.zeros(robot.m)
        pin_hold = HoldIntegrator(acceleration_function(robot), robot.m, T / substeps, substeps)
        mj = MujocoPlant.from_robot(robot)
        mj.set_hold(T, substeps)
        times = {}
        for engine, step in (("pinocchio", pin_hold), ("mujoco", mj.hold)):
            best = float("inf")
            for _ in range(3):
                q, v = q0.copy(), v0.copy()
                started = time.perf_counter()
                for k in range(n):
                    q, v = step(q, v, tau, k * T)
                best = min(best, time.perf_counter() - started)
            times[engine] = best
        out.append(
            {
                "arm": name,
                "dof": robot.m,
                "pinocchio_s": times["pinocchio"],
                "mujoco_s": times["mujoco"],
                "ratio": times["mujoco"] / times["pinocchio"],
            }
        )
    return out


def markdown(rows: list[dict[str, Any]], cost: list[dict[str, Any]], *, rate_hz: float = 1000.0) -> str:
    """The tables as Markdown, with every setting."""
    import platform

    lines = [
        "# Each arm on both engines at 1 kHz",
        "",
        f"Generated by `python -m pinadapt.studies.engine_table` (MuJoCo {mujoco_version()}, "
        f"{platform.machine()}, Python {platform.python_version()}).",
        "",
        f"Sampled loop at {rate_hz:g} Hz, zero-order hold, 4 substeps per hold (Pinocchio: RK4 on ABA; "
        f"MuJoCo: its RK4, timestep {1e3 / rate_hz / 4:g} ms); each robot's default trajectory, start and "
        "window; the set-up is `pinadapt.setup(arm, rate_hz)` as `pinadapt run --mode sampled` makes it (the "
        "conditioned law in z = D^(1/2) q behind the actuator limits: effort, 10 × effort per second; the "
        "reference blended from the start), made once on the Pinocchio model of the URDF and used "
        "for every row of the arm. Knobs on every joint: armature 0.1 kg·m², damping 1 N·m·s/rad, friction "
        "loss 0.5 N·m; a knobbed row is a model-mismatch experiment (the design has none of them). Spec ±1°.",
        "",
        "| arm | plant | max \\|e\\| in window [deg] | met | peak \\|τ\\| [N·m] | wall s per simulated s |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        err = ", ".join("n/a" if v is None else f"{v:.3f}" for v in r["max_abs_error_deg"])
        pk = ", ".join("n/a" if v is None else f"{v:.0f}" for v in r["peak_torque_Nm"])
        met = "yes" if r["met"] else ("no" if r["completed"] else "no (ended early)")
        lines.append(f"| {r['arm']} | {r['plant']} | {err} | {met} | {pk} | {r['wall_per_sim_s']:.2f} |")
    lines += [
        "",
        "## Plant cost per simulated second (same work)",
        "",
        f"{rate_hz:g} zero-order holds of 4 RK4 steps each, from rest with zero torque, best of 3; the plant alone "
        "(no controller). Pinocchio: ABA inside pinadapt's compiled RK4 stage arithmetic; MuJoCo: mj_step.",
        "",
        "| arm | joints | Pinocchio [s] | MuJoCo [s] | MuJoCo / Pinocchio |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in cost:
        lines.append(f"| {c['arm']} | {c['dof']} | {c['pinocchio_s']:.4f} | {c['mujoco_s']:.4f} | {c['ratio']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the tables (default docs/generated/engines.md) and print them."""
    parser = argparse.ArgumentParser(prog="python -m pinadapt.studies.engine_table", description=__doc__)
    parser.add_argument("--out", default="docs/generated/engines.md", help="Markdown file to write")
    parser.add_argument("--arms", nargs="+", default=list(ARMS), help="arms (default: two_link ur5 panda)")
    args = parser.parse_args(argv)
    arms = tuple(args.arms)
    text = markdown(engine_rows(arms), loop_cost(arms))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
