"""The gallery: ``pinadapt.setup`` on several arms at 1 kHz, each with its figure and its numbers.

``python -m pinadapt.studies.gallery [--starts N] [--out DIR] [--page FILE]`` runs, for each arm
of :data:`GALLERY_ARMS` (the two-link arm, UR5, Panda, Unitree Z1 and a user's URDF,
``examples/planar3.urdf``), ``s = pinadapt.setup(arm, bound_deg=1.0, rate_hz=1000)`` and
:func:`~pinadapt.studies.ensemble.run_ensemble` over N perturbed starts (default 20), and writes
one PNG per arm (the tracking error of the first start, with the ±bound band and the
steady-state window) into ``docs/generated/gallery/`` and the page ``docs/gallery.md`` with
every number. An arm whose design cannot be made is a row that says why.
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

#: (label, robot spec) of the gallery; the URDF is the repository's example of a user's arm.
GALLERY_ARMS: tuple[tuple[str, str], ...] = (
    ("two-link (the paper's arm)", "two_link"),
    ("UR5", "ur5"),
    ("Panda", "panda"),
    ("Unitree Z1", "z1"),
    ("a user's URDF (examples/planar3.urdf)", str(ROOT / "examples" / "planar3.urdf")),
)

#: Defaults of :func:`gallery` (printed on the page).
GALLERY_DEFAULTS: dict[str, Any] = {"bound_deg": 1.0, "rate_hz": 1000.0, "starts": 20, "seed": 0}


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


def gallery_row(label: str, spec: str, *, starts: int, seed: int, out: Path) -> dict[str, Any]:
    """One arm: set-up, ensemble, figure; a failed design is a row with ``error``."""
    from pinadapt.design.setup import setup
    from pinadapt.studies.ensemble import ENSEMBLE_DEFAULTS, Ensemble, _row, map_starts, perturbed_starts, run_setup

    row: dict[str, Any] = {"label": label, "robot": Path(spec).name if spec.endswith(".urdf") else spec}
    started = time.perf_counter()
    try:
        s = setup(spec, bound_deg=GALLERY_DEFAULTS["bound_deg"], rate_hz=GALLERY_DEFAULTS["rate_hz"])
    except PinadaptError as exc:
        return {**row, "error": f"{type(exc).__name__}: {exc}", "setup_s": time.perf_counter() - started}
    row["setup_s"] = time.perf_counter() - started
    q0s = perturbed_starts(s.q0, starts=starts, sigma=ENSEMBLE_DEFAULTS["perturb_start_rad"], seed=seed)
    collect = map_starts(s, q0s, list(range(1, starts)), processes=ENSEMBLE_DEFAULTS["processes"])
    first = run_setup(s, q0=q0s[0])
    ens = Ensemble(
        s.robot.name,
        tuple(s.robot.joint_names),
        s.bound_deg,
        s.rate_hz,
        starts,
        ENSEMBLE_DEFAULTS["perturb_start_rad"],
        seed,
        [_row(first, 0, q0s[0]), *collect()],
    )
    figure = out / f"{s.robot.name}.png"
    _figure(first, s, label, figure)
    effort = s.robot.effort_limit
    peak = np.array([np.inf if v is None else v for v in ens.stats("peak_torque_Nm")["worst"]])
    c = s.conditioned.constants if s.conditioned is not None else s.constants  # the constants in use
    row.update(
        {
            "joints": list(s.robot.joint_names),
            "locked": list(s.robot.locked),
            "design": s.design_kind,
            "Phi": c.Phi,
            "lambda": float(max(c.lambda_vector(s.robot.m))),
            "k_s": c.k_s,
            "bound_status": s.bound_status,
            "bound_text": s.report.bound_text,
            "ensemble": ens.to_dict(),
            "worst_deg": max(v if v is not None else math.inf for v in ens.stats()["worst"]),
            "median_deg": max(v if v is not None else math.inf for v in ens.stats()["median"]),
            "peak_over_effort": float(np.max(peak / effort)) if np.all(np.isfinite(effort)) else None,
            "figure": figure.name,
            "wall_s": time.perf_counter() - started,
        }
    )
    return row


def gallery(*, starts: int, seed: int, out: Path, page: Path) -> list[dict[str, Any]]:
    """Every arm of :data:`GALLERY_ARMS`; writes the figures, ``gallery.json`` and the page."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for label, spec in GALLERY_ARMS:
        row = gallery_row(label, spec, starts=starts, seed=seed, out=out)
        print(f"  {label}: " + (row.get("error") or f"worst {row['worst_deg']:.3f}°, median {row['median_deg']:.3f}°"))
        rows.append(row)
    atomic_write_text(out / "gallery.json", json_text(rows) + "\n")  # strict JSON, written atomically
    atomic_write_text(page, _page(rows, starts=starts, seed=seed, out=out, page=page))
    return rows


def _page(rows: list[dict[str, Any]], *, starts: int, seed: int, out: Path, page: Path) -> str:
    rel = out.relative_to(page.parent) if out.is_relative_to(page.parent) else out
    lines = [
        "# Gallery: one set-up call on several arms",
        "",
        "Each arm below is `s = pinadapt.setup(ARM, bound_deg=1.0, rate_hz=1000)` and then the sampled loop "
        f"(zero-order hold at 1 kHz, the plant integrated by RK4 between samples) from {starts} starts "
        "q0 + N(0, σ²) per joint, σ = 1e-6 rad (seed "
        f"{seed}). Made by `python -m pinadapt.studies.gallery` (this page, the figures and "
        f"`{rel}/gallery.json`); the numbers are max |e_i| in the steady-state window, worst and median "
        "over the starts, the worst joint's.",
        "",
        "| arm | joints (locked) | design | Φ, λ, k_s | bound_status | max \\|e\\| worst / median "
        "| peak \\|τ\\| / effort |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['label']} | | | | no design | {r['error']} | |")
            continue
        locked = f" ({', '.join(r['locked'])})" if r["locked"] else ""
        ratio = "n/a" if r["peak_over_effort"] is None else f"{r['peak_over_effort']:.1f}×"
        met = "meets" if r["worst_deg"] <= 1.0 else "misses"
        lines.append(
            f"| {r['label']} | {len(r['joints'])}{locked} | {r['design']} | {r['Phi']:.3g}, {r['lambda']:.3g}, "
            f"{r['k_s']:.3g} | {r['bound_status']} | {r['worst_deg']:.3f}° / {r['median_deg']:.3f}° ({met} ±1°) "
            f"| {ratio} |"
        )
    lines += [
        "",
        "`bound_status` is the honest label of the bound (see [the set-up call](setup.md)): at a loop rate it "
        "is at best `rate-rule-only`, since the theorem is for continuous time. The constants are those in use: "
        "the conditioned design in z = D^(1/2) q. The runs apply the actuator limits (URDF effort, 10 × effort "
        "per second); peak torques are against the effort limits.",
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
            f"* bound: {r['bound_text']}",
            f"* max |e| per joint [deg], worst: {fmt(f'{v:.3f}' for v in e['worst'])}; median: "
            f"{fmt(f'{v:.3f}' for v in e['median'])}; {r['ensemble']['met']} of {starts} starts meet ±1°",
            f"* set-up {r['setup_s']:.1f} s, set-up and {starts} runs {r['wall_s']:.1f} s wall (2 shared cores)",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pinadapt.studies.gallery", description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=GALLERY_DEFAULTS["starts"], help="starts per arm (default 20)")
    p.add_argument("--seed", type=int, default=GALLERY_DEFAULTS["seed"], help="seed of the perturbation")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "generated" / "gallery", help="figures directory")
    p.add_argument("--page", type=Path, default=ROOT / "docs" / "gallery.md", help="the Markdown page")
    args = p.parse_args(argv)
    if args.starts < 1:
        p.error(f"--starts: expected a whole number >= 1, got {args.starts}")
    gallery(starts=args.starts, seed=args.seed, out=args.out.resolve(), page=args.page.resolve())
    print(f"wrote {args.page} and the figures in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
