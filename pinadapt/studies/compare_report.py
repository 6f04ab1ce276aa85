"""The comparison as plain data (compare.json), as Markdown (compare.md) and as two figures.

* ``compare_error.png``: max_i |e_i(t)| [deg] of every controller, overlaid,
  one panel per plant (nominal, perturbed), with the bound and the window.
* ``ce_vs_51.png``: ‖u(t)‖_∞ [N·m] and μ̂(t) of (50) and (51) from the same
  initial weights, one column per start of the demonstration.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt.studies.compare import CONDITIONS, Comparison, finite_or_none
from pinadapt.viz.figures import _pyplot, _save  # matplotlib with the Agg backend; PNG under a temporary name


def to_json(cmp: Comparison) -> dict[str, Any]:
    """Everything of the comparison as JSON-ready data (NaN and inf as null)."""
    return finite_or_none(
        {
            "robot": cmp.robot,
            "settings": cmp.settings,
            "controllers": [
                {"key": e.key, "label": e.label, "gains_chosen": e.chosen, **_without_networks(e.gains)}
                for e in cmp.entries
            ],
            "rows": cmp.rows,
            "ce_demonstration": cmp.demo,
        }
    )


def _without_networks(gains: dict[str, Any]) -> dict[str, Any]:
    """A controller's description without its network layout (recorded once, in settings.networks)."""
    return {k: ("settings.networks" if k == "networks" else v) for k, v in gains.items()}


def _vec(values: Any, digits: int) -> str:
    """Per-joint values: NaN (no sample in the window) as n/a, inf (an infinite input) as ∞."""
    if values is None:
        return "n/a"
    return ", ".join(
        "n/a" if v is None or math.isnan(v) else "∞" if math.isinf(v) else f"{v:.{digits}f}" for v in values
    )


def _blew(row: dict[str, Any]) -> str:
    if not row["blew_up"]:
        return "no"
    return f"**yes**, t = {row['t_blowup_s']:.3g} s"


def _mu(row: dict[str, Any]) -> str:
    if row["min_mu_hat"] is None:
        return "-"
    return f"{row['min_mu_hat']:.3g}" + (" (<= 0)" if row["mu_hat_crossed_zero"] else "")


def table(cmp: Comparison, condition: str) -> str:
    """The Markdown table of one condition."""
    head = (
        "| controller | max \\|e\\| [deg] | RMS e [deg] | peak \\|τ\\| [N·m] | RMS τ [N·m] | spec | input blew up "
        "| min μ̂ (t > 0) | peak \\|τ\\|/E | peak \\|Δτ\\|/T / R | chatter/E |"
        "\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    lines = [head]
    for r in (r for r in cmp.rows if r["condition"] == condition):
        spec = "met" if r["met"] else "NOT met"
        lines.append(
            f"| {r['label']} | {_vec(r['max_abs_error_deg'], 3)} | {_vec(r['rms_error_deg'], 3)} | "
            f"{_vec(r['peak_torque_Nm'], 0)} | {_vec(r['rms_torque_Nm'], 1)} | {spec} | {_blew(r)} | {_mu(r)} | "
            f"{_worst(r.get('peak_torque_over_effort'))} | {_worst(r.get('peak_torque_rate_over_limit'))} | "
            f"{_worst(r.get('chatter_over_effort'), pct=True)} |"
        )
    return "\n".join(lines)


def _worst(values: Any, *, pct: bool = False) -> str:
    """The largest of per-joint ratios (n/a without a limit)."""
    vals = [v for v in (values or []) if v is not None and math.isfinite(v)]
    if not vals:
        return "n/a"
    return f"{100 * max(vals):.3f} %" if pct else f"{max(vals):.3f}"


def demo_table(cmp: Comparison) -> str:
    """The Markdown table of the (50)-vs-(51) demonstration."""
    lines = [
        "| μ̂(0)/b̲ | law | input blew up | min μ̂ (t > 0) | peak \\|τ\\| [N·m] | max \\|e\\| [deg] | spec |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in cmp.demo:
        spec = "met" if r["met"] else "NOT met"
        lines.append(
            f"| {r['mu0_over_b_lower']:g} | {r['label']} | {_blew(r)} | {_mu(r)} | "
            f"{_vec(r['peak_torque_Nm'], 0)} | {_vec(r['max_abs_error_deg'], 3)} | {spec} |"
        )
    return "\n".join(lines)


def _engine_line(e: dict[str, Any], mismatch: str | None) -> str:
    """Which engine simulated the plant, with every setting (and the model-mismatch label)."""
    if e.get("plant") != "mujoco":
        return f"Plant engine: {e.get('engine', 'Pinocchio (ABA)')} {e.get('version') or ''}".rstrip() + "."
    r = e["realism"]
    stepping = f"; timestep = the hold interval / {e['substeps']}" if e.get("substeps") else ""
    text = (
        f"Plant engine: MuJoCo {e['version']} ({e['integrator']}{stepping}), "
        f"armature {r['armature_kgm2']} kg·m², damping {r['damping_Nms_rad']} N·m·s/rad, friction loss "
        f"{r['friction_loss_Nm']} N·m (perturbed plant: its viscous friction D adds to the damping)."
    )
    return text + (f" {mismatch[0].upper()}{mismatch[1:]}." if mismatch else "")


def markdown(cmp: Comparison) -> str:
    """compare.md: the settings, both tables, every controller's gains and the demonstration."""
    s = cmp.settings
    p = s["perturbation"]
    loop = s["loop"]
    c = s["constants_51"]
    out = [
        f"# pinadapt compare: {cmp.robot}",
        "",
        f"Trajectory {s['trajectory'].get('kind', '?')}, from {s['initial_state']}; spec |e_i| <= "
        f"{s['bound_deg']:g} deg in the window {s['window_s'][0]:g}-{s['window_s'][1]:g} s.",
        "Loop: " + ", ".join(f"{k}={v}" for k, v in loop.items()) + ".",
        _engine_line(s.get("plant") or {}, s.get("model_mismatch")),
        f"Perturbed plant (pinadapt.plant.perturbation): payload {p['payload']['mass_kg']:.4g} kg "
        f"({p['rule']['payload_fraction_of_last_link']:.0%} of the last link's {p['rule']['last_link_mass_kg']:.4g} kg)"
        f" at the {p['payload']['position_m']} point; viscous friction D = [{_vec(p['friction_Nms_rad'], 3)}] "
        f"N·m·s/rad; step torque [{_vec(p['step']['torque_Nm'], 2)}] N·m from t = {p['step']['t0_s']:g} s.",
        "Design constants of (51): " + ", ".join(f"{k}={v}" for k, v in c.items()) + ".",
        "",
        "## Nominal plant",
        "",
        table(cmp, "nominal"),
        "",
        "## Perturbed plant",
        "",
        table(cmp, "perturbed"),
        "",
        "## Gains and how they were chosen",
        "",
    ]
    out += [
        f"* **{e.label}** (`{e.key}`): {e.chosen}; initial state: {e.gains.get('initial_weights')}" for e in cmp.entries
    ]
    if cmp.demo:
        out += ["", "## (50) against (51) from the same initial weights (nominal plant)", "", demo_table(cmp)]
    return "\n".join(out) + "\n"


def error_figure(cmp: Comparison, path: Path) -> Path:
    """compare_error.png: max_i |e_i(t)| of every controller, one panel per condition."""
    plt = _pyplot()
    s = cmp.settings
    fig, axes = plt.subplots(1, len(CONDITIONS), figsize=(13, 4.6), sharey=True)
    colours = plt.get_cmap("tab10")
    for ax, condition in zip(axes, CONDITIONS, strict=True):
        ax.axvspan(*s["window_s"], color="0.92", label="steady-state window")
        for i, entry in enumerate(cmp.entries):
            res = cmp.results[(entry.key, condition)]
            err = np.degrees(np.abs(res.e).max(axis=1))
            if res.t.size < 2:
                ax.plot([0.0], [max(err[0], 1e-3)], "x", color=colours(i), ms=9, label=f"{entry.label} (blew up at 0)")
                continue
            ax.semilogy(res.t, np.maximum(err, 1e-4), color=colours(i), lw=1.2, label=entry.label)
            if not res.completed:
                ax.plot(res.t[-1], max(err[-1], 1e-4), "x", color=colours(i), ms=9)
        ax.axhline(s["bound_deg"], color="k", ls="--", lw=1, label=f"bound {s['bound_deg']:g}°")
        if condition == "perturbed":
            ax.axvline(s["perturbation"]["step"]["t0_s"], color="0.4", ls=":", lw=1, label="torque step")
        ax.set_title(f"{cmp.robot}: {condition} plant")
        ax.set_xlabel("t [s]")
        ax.set_ylim(1e-4, 200.0)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max_i |e_i| [deg] (floor 1e-4)")
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, bbox_to_anchor=(0.5, -0.12))
    return _save(fig, path)


def ce_figure(cmp: Comparison, path: Path) -> Path:
    """ce_vs_51.png: ‖u‖_∞ and μ̂ of (50) and (51), one column per start μ̂(0)/b̲ of the demonstration."""
    plt = _pyplot()
    starts = sorted({s for _, s in cmp.demo_results})
    b = cmp.settings["constants_51"]["b_lower"]
    limit = cmp.settings["loop"]["input_limit_Nm"]
    fig, axes = plt.subplots(2, len(starts), figsize=(4.6 * len(starts), 6.4), sharex=True, squeeze=False)
    styles = {"ce": ("tab:red", "(50) CE"), "robust_adaptive": ("tab:blue", "(51) robust adaptive")}
    for j, start in enumerate(starts):
        top, bottom = axes[0, j], axes[1, j]
        for key, (colour, label) in styles.items():
            res = cmp.demo_results[(key, start)]
            u = np.abs(np.where(np.isfinite(res.u), res.u, limit)).max(axis=1)
            if res.t.size < 2:
                top.plot([0.0], [limit], "x", color=colour, ms=10, label=f"{label}: u(0) = ∞")
                continue
            top.semilogy(res.t, np.maximum(u, 1e-2), color=colour, lw=1.1, label=label)
            bottom.plot(res.t, res.mu_hat, color=colour, lw=1.1, label=label)
            if not res.completed:
                top.plot(res.t[-1], u[-1], "x", color=colour, ms=10)
                bottom.plot(res.t[-1], res.mu_hat[-1], "x", color=colour, ms=10)
        top.axhline(limit, color="k", ls="--", lw=1, label=f"input limit {limit:g} N·m")
        top.set_title("θ(0) = 0" if start == 0 else f"μ̂(0) ≈ {start:g}·b̲ = {start * b:.3g}")
        top.set_ylabel("max_i |u_i| [N·m]")
        bottom.axhline(0.0, color="k", lw=0.8)
        bottom.axhline(b, color="0.5", ls=":", lw=1, label=f"b̲ = {b:g}")
        bottom.set_ylabel("μ̂ [1/(kg·m²)]")
        bottom.set_xlabel("t [s]")
        for ax in (top, bottom):
            ax.grid(True, which="both", alpha=0.3)
        top.legend(fontsize=7, loc="upper right")
        bottom.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{cmp.robot}: the certainty-equivalence law (50) against (51), same networks, laws and start")
    return _save(fig, path)
