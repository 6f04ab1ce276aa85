"""The gallery: every arm pinadapt can load, designed for ±1° at 1 kHz in the real loop, met or refused.

``python -m pinadapt.studies.gallery [--starts N] [--arms NAME ...] [--out DIR] [--page FILE]`` runs,
for each arm of :func:`gallery_arms` (every arm of example-robot-data's table with three or more
revolute joints, :func:`~pinadapt.plant.catalogue.arm_catalogue`, one of each family, plus
``examples/planar3.urdf`` and ``examples/three_link_arm.xml`` on MuJoCo):

1. ``s = pinadapt.setup(arm, bound_deg=1.0, rate_hz=1000)`` with the default sensing (one sample
   of latency, an 18-bit encoder, the differenced velocity through 100 Hz) and drive (effort from
   the model, 10 × effort per second);
2. where the design refuses ±1° with a bound it names (:class:`~pinadapt.errors.BoundNotHeldError`),
   the same call with that bound: the row shows the refusal and then the run at the named bound;
3. :func:`~pinadapt.studies.ensemble.run_ensemble` over N members (default 8): the sensor-noise
   seed, q̇(0) ~ N(0, 0.05²) rad/s and q(0) off by N(0, 0.01²) rad per joint vary;
4. one PNG per arm (the tracking error of member 0) and the page with every number.

An arm whose design fails for another reason is a row that says why (a refusal that names no
bound is a miss of the gallery's promise, and is shown as one).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt._atomic import atomic_write_text, json_text
from pinadapt.errors import PinadaptError

ROOT = Path(__file__).resolve().parents[2]

#: The arms of example-robot-data's table the gallery skips, and why: a second loader of an arm it
#: has (the same kinematics with a gripper, narrower limits, a collision model, or mounted on a vehicle).
VARIANT_SUFFIXES = ("_gripper", "_limited", "_collision")
VARIANT_PREFIXES = ("falcon_", "bluevolta_")

#: Defaults of :func:`gallery` (printed on the page).
GALLERY_DEFAULTS: dict[str, Any] = {"bound_deg": 1.0, "rate_hz": 1000.0, "starts": 8, "seed": 0}


def gallery_arms() -> list[tuple[str, str, str]]:
    """(label, robot spec, plant) of the gallery: the catalogue's arms, one per family, and the two examples."""
    from pinadapt.plant.catalogue import arm_catalogue

    arms = [("two_link (the paper's arm)", "two_link", "pinocchio")]
    for entry in arm_catalogue(load=False):
        if entry.name.endswith(VARIANT_SUFFIXES) or entry.name.startswith(VARIANT_PREFIXES):
            continue
        arms.append((entry.name, entry.name, "pinocchio"))
    arms.append(("examples/planar3.urdf", str(ROOT / "examples" / "planar3.urdf"), "pinocchio"))
    arms.append(("examples/three_link_arm.xml (MuJoCo)", str(ROOT / "examples" / "three_link_arm.xml"), "mujoco"))
    return arms


def _figure(run: Any, s: Any, label: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = run.result
    e = np.degrees(r.q - r.q_d)
    fig, ax = plt.subplots(figsize=(7.5, 3.2), dpi=110)
    ax.axvspan(*s.window, color="0.92", label="steady-state window")
    for j, name in enumerate(s.robot.joint_names):
        ax.plot(r.t, e[:, j], lw=0.9, label=name)
    ax.axhline(s.bound_deg, color="k", ls="--", lw=0.8)
    ax.axhline(-s.bound_deg, color="k", ls="--", lw=0.8, label=f"±{s.bound_deg:g}°")
    ax.set_ylim(-3 * s.bound_deg, 3 * s.bound_deg)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("e = q - q_d [deg]")
    ax.set_title(f"{label}: pinadapt.setup(..., bound_deg={s.bound_deg:g}, rate_hz={s.rate_hz:g}), first start")
    ax.legend(fontsize=6, ncol=4, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _file_name(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label.split(" ")[0].split("/")[-1])


def gallery_row(label: str, spec: str, plant: str, *, starts: int, seed: int, out: Path) -> dict[str, Any]:
    """One arm: set-up (and the named bound where ±1° is refused), ensemble, figure; a failed design is a row."""
    from pinadapt.studies.ensemble import run_ensemble, run_setup, setup_or_named_bound

    row: dict[str, Any] = {"label": label, "plant": plant, "asked_deg": GALLERY_DEFAULTS["bound_deg"]}
    started, cpu = time.perf_counter(), time.process_time()
    rate = GALLERY_DEFAULTS["rate_hz"]
    engine: Any = None
    if plant == "mujoco":
        from pinadapt.plant.engines import PlantChoice

        engine = PlantChoice("mujoco", mjcf_actuators="replace")
    try:
        s, refusal = setup_or_named_bound(spec, bound_deg=GALLERY_DEFAULTS["bound_deg"], rate_hz=rate, plant=engine)
        if refusal is not None:
            row["refusal"] = str(refusal)
            row["named_bound_deg"] = refusal.smallest_bound_deg
    except PinadaptError as exc:
        return {**row, "error": f"{type(exc).__name__}: {exc}", "setup_s": time.perf_counter() - started}
    row["setup_s"] = time.perf_counter() - started
    row["setup_cpu_s"] = time.process_time() - cpu
    options: dict[str, Any] = {} if engine is None else {"plant": engine}
    ens = run_ensemble(s, starts=starts, seed=seed, **options)
    first = run_setup(s, seed=seed, **options)
    figure = out / f"{_file_name(label)}.png"
    _figure(first, s, label, figure)
    su = first.summary
    c = s.conditioned.constants if s.conditioned is not None else s.constants  # the constants in use
    worst = [v if v is not None else math.inf for v in ens.stats()["worst"]]
    median = [v if v is not None else math.inf for v in ens.stats()["median"]]
    row.update(
        {
            "joints": list(s.robot.joint_names),
            "locked": list(s.robot.locked),
            "bound_deg": s.bound_deg,
            "design": s.design_kind + (" conditioned" if s.conditioned is not None else ""),
            "rule": s.conditioned.rule_used if s.conditioned is not None else None,
            "design_bound_deg": list(s.conditioned.guaranteed_bound_deg) if s.conditioned is not None else None,
            "Phi": c.Phi,
            "lambda": float(max(c.lambda_vector(s.robot.m))),
            "k_s": c.k_s,
            "margins": s.margins.to_dict() if s.margins is not None else None,
            "bound_status": s.bound_status,
            "bound_text": s.report.bound_text,
            "ensemble": ens.to_dict(),
            "met": int(ens.to_dict()["met"]),
            "worst_deg": max(worst),
            "median_deg": max(median),
            "peak_over_effort": _peak_over_effort(ens, s.robot.effort_limit),
            "peak_rate_over_limit": su.get("peak_torque_rate_over_limit"),
            "chatter_over_effort": su.get("chatter_over_effort"),
            "figure": figure.name,
            "wall_s": time.perf_counter() - started,
        }
    )
    return row


def _peak_over_effort(ens: Any, effort: Any) -> float | None:
    peak = np.array([np.inf if v is None else v for v in ens.stats("peak_torque_Nm")["worst"]])
    E = np.asarray(effort, dtype=np.float64)
    return float(np.max(peak / E)) if np.all(np.isfinite(E)) else None


def gallery(
    *, starts: int, seed: int, out: Path, page: Path, only: list[str] | None = None, update: bool = False
) -> list[dict[str, Any]]:
    """Every arm of :func:`gallery_arms` (or those named in ``only``); writes the figures, gallery.json, the page.

    ``update``: keep the other arms' rows of the existing gallery.json (same starts and seed), so that a
    subset can be run again; the page is written from every row, in the gallery's order.
    """
    import json

    out.mkdir(parents=True, exist_ok=True)
    kept: dict[str, dict[str, Any]] = {}
    if update and (out / "gallery.json").is_file():
        kept = {r["label"]: r for r in json.loads((out / "gallery.json").read_text())}
    rows = []
    for label, spec, plant in gallery_arms():
        if only and label not in only and Path(spec).name not in only and spec not in only:
            if label in kept:
                rows.append(kept[label])
            continue
        row = gallery_row(label, spec, plant, starts=starts, seed=seed, out=out)
        print(f"  {label}: " + (row.get("error") or _verdict(row)), flush=True)
        rows.append(row)
    atomic_write_text(out / "gallery.json", json_text(rows) + "\n")  # strict JSON, written atomically
    atomic_write_text(page, _page(rows, starts=starts, seed=seed, out=out, page=page))
    return rows


def _verdict(r: dict[str, Any]) -> str:
    asked = f"±{r['asked_deg']:g}° refused, named ±{r['named_bound_deg']:g}°; " if "named_bound_deg" in r else ""
    return (
        f"{asked}run at ±{r['bound_deg']:g}°: worst {r['worst_deg']:.3g}°, median {r['median_deg']:.3g}°, "
        f"{r['met']}/{r['ensemble']['starts']} met"
    )


def _deg3(v: float | None) -> str:
    return "diverged" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _deg(v: float | None) -> str:
    """A per-joint error [deg] for the page: a member that diverged has none (its run stopped)."""
    return "diverged" if v is None or not math.isfinite(v) else f"{v:.3f}"


def _page(rows: list[dict[str, Any]], *, starts: int, seed: int, out: Path, page: Path) -> str:
    rel = out.relative_to(page.parent) if out.is_relative_to(page.parent) else out
    bound = GALLERY_DEFAULTS["bound_deg"]
    lines = [
        "# Gallery: every arm, met or refused with the bound it can hold",
        "",
        f"Each arm below is `s = pinadapt.setup(ARM, bound_deg={bound:g}, rate_hz=1000)` in the default real loop "
        "(zero-order hold at 1 kHz, one sample of latency, an 18-bit encoder with 1e-5 rad of noise, the "
        "differenced velocity through a 100 Hz low-pass, the drive's effort and 10 × effort per second), ten "
        "periods of the arm's default trajectory with the last as the window. Where the design refuses "
        f"±{bound:g}° it names the smallest bound it predicts it can hold (the error-loop rule of "
        "[A real loop](real-loop.md)); the row then shows the run at that bound. Each is run over "
        f"{starts} members: the sensor-noise seed, q̇(0) ~ N(0, 0.05²) rad/s and q(0) off the start by "
        f"N(0, 0.01²) rad per joint (seed {seed}). Made by `python -m pinadapt.studies.gallery` (this page, the "
        f"figures and `{rel}/gallery.json`).",
        "",
        f"| arm | joints (locked) | ±{bound:g}° asked | run at | design: rule, bound per joint [deg], label "
        "| max \\|e\\| worst / median [deg] | met | peak \\|τ\\|/E | peak \\|Δτ\\|/T / R | set-up [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['label']} | | refused, no bound named: {r['error']} | | | | | | | |")
            continue
        locked = f" ({', '.join(r['locked'])})" if r["locked"] else ""
        asked = f"refused (PM_e); names ±{r['named_bound_deg']:g}°" if "named_bound_deg" in r else "designed"
        db = ", ".join(f"{v:.2g}" for v in (r["design_bound_deg"] or []))
        peak = "n/a" if r["peak_over_effort"] is None else f"{r['peak_over_effort']:.2f}"
        rate = "n/a" if not r["peak_rate_over_limit"] else f"{max(r['peak_rate_over_limit']):.2f}"
        lines.append(
            f"| {r['label']} | {len(r['joints'])}{locked} | {asked} | ±{r['bound_deg']:g}° "
            f"| bound rule {r['rule']}; {db}; "
            f"{r['bound_status']} | {_deg3(r['worst_deg'])} / {_deg3(r['median_deg'])} | {r['met']}/{starts} | {peak} "
            f"| {rate} | {r['setup_s']:.1f} |"
        )
    lines += [
        "",
        "`met` counts the members whose every joint stays within the bound the row was run at over the last "
        "period. The design bound per joint is c_i Φ/λ of the conditioned design in z = D^(1/2) q; the label is "
        "computed from the rules evaluated for the constants in use ([the set-up call](setup.md)). Set-up is the "
        "wall time of `pinadapt.setup` (designs are cached on disk: a second run of the page reads them).",
        "",
    ]
    for r in rows:
        lines.append(f"## {r['label']}")
        lines.append("")
        if "error" in r:
            lines += [f"The set-up call stops: {r['error']}", ""]
            continue
        e = r["ensemble"]["max_abs_error_deg"]
        fmt = ", ".join
        lines += [
            f"![tracking error of {r['label']}]({rel}/{r['figure']})",
            "",
            f"* joints: {fmt(r['joints'])}" + (f"; locked: {fmt(r['locked'])}" if r["locked"] else ""),
        ]
        if "refusal" in r:
            lines.append(f"* ±{r['asked_deg']:g}° asked: {r['refusal']}")
        lines += [
            f"* bound: {r['bound_text']}",
            f"* max |e| per joint [deg], worst: {fmt(_deg(v) for v in e['worst'])}; median: "
            f"{fmt(_deg(v) for v in e['median'])}; {r['met']} of {starts} members meet ±{r['bound_deg']:g}°",
            f"* set-up {r['setup_s']:.1f} s wall ({r['setup_cpu_s']:.1f} s CPU), set-up and {starts + 1} runs "
            f"{r['wall_s']:.1f} s wall (2 shared cores)",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pinadapt.studies.gallery", description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=GALLERY_DEFAULTS["starts"], help="members per arm (default 8)")
    p.add_argument("--arms", nargs="+", default=None, help="only these arms (labels or file names)")
    p.add_argument("--update", action="store_true", help="with --arms: keep the other arms' rows of gallery.json")
    p.add_argument("--seed", type=int, default=GALLERY_DEFAULTS["seed"], help="seed of the perturbation")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "generated" / "gallery", help="figures directory")
    p.add_argument("--page", type=Path, default=ROOT / "docs" / "gallery.md", help="the Markdown page")
    args = p.parse_args(argv)
    if args.starts < 1:
        p.error(f"--starts: expected a whole number >= 1, got {args.starts}")
    gallery(
        starts=args.starts,
        seed=args.seed,
        out=args.out.resolve(),
        page=args.page.resolve(),
        only=args.arms,
        update=args.update,
    )
    print(f"wrote {args.page} and the figures in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
