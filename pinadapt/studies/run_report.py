"""Lines of ``pinadapt run``'s report about the arm: trajectory, networks, joints, torques, region.

Plain functions of summary.json's data (:mod:`pinadapt.sim.arm_report`), so the
printed report and the file say the same thing.
"""

from __future__ import annotations

import math
from typing import Any


def _num(value: float | None, digits: int = 1) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def trajectory_lines(s: dict[str, Any]) -> list[str]:
    """The desired trajectory, where its defaults came from, and its limit check."""
    p = s["params"]
    tr = p["trajectory"]
    lines = [f"  trajectory: {tr.get('kind')}: " + _trajectory_text(tr)]
    setup = p.get("setup")
    if isinstance(setup, dict):
        notes = setup.get("notes", {})
        if "home" in notes:
            lines.append(f"    home: {notes['home']}; start: {notes.get('q0')}; window: {notes.get('window')}")
    check = p.get("trajectory_check")
    if check:
        lines.append(f"    inside the joint limits ({check['checked']}; {check['acceleration_rule']})")
    return lines


def _trajectory_text(tr: dict[str, Any]) -> str:
    if tr.get("kind") == "sinusoid":
        amp = ", ".join(f"{math.degrees(a):.3g}" for a in tr["amplitude_rad"])
        freq = sorted(set(tr["frequency_hz"]))
        return (
            f"q_d = offset + A cos(2π f t + φ), A = [{amp}] deg, f = {', '.join(f'{v:g}' for v in freq)} Hz, "
            f"offset = [{', '.join(f'{v:.4g}' for v in tr['offset_rad'])}] rad"
        )
    if tr.get("kind") == "quintic point-to-point moves":
        return f"{len(tr['waypoints_rad']) - 1} move(s) over {tr['duration_s']:g} s"
    return str({k: v for k, v in tr.items() if k != "kind"})


def network_line(s: dict[str, Any]) -> str:
    """Node counts and placement of f̂ and μ̂."""
    nets = s["params"]["controller"]["networks"]
    f, mu = nets["f"], nets["mu"]
    layer = mu["layer"]
    gauss = layer["nodes"] - int(bool(layer.get("constant_node")))
    const = f" ({gauss} Gaussians + 1 constant)" if layer.get("constant_node") else ""
    pairs = f" × {mu['pairs']} pairs b̂_ij" if "pairs" in mu else ""
    radius = nets.get("tube_radius_x_order")
    tube = "" if radius is None else f"; tube half-widths q [{_vec(radius[0::2])}] rad, q̇ [{_vec(radius[1::2])}] rad/s"
    return (
        f"  networks: f̂ {f['nodes']} nodes on x ({len(f['inputs'])} inputs); μ̂ {mu['kind']}: {layer['nodes']} nodes"
        f"{const} on {len(layer['inputs'])} inputs{pairs} = {mu['weights']} weights; weights start at zero{tube}"
    )


def joint_lines(s: dict[str, Any]) -> list[str]:
    """The per-joint table: error, bound, torque peak/RMS against the effort limit, saturation."""
    torque = s.get("torque")
    joints = s.get("joints")
    if not torque or not joints:
        return []
    sat = torque["saturated_fraction"]
    lines = [
        "  per joint (x = [q_1, q̇_1, ..., q_m, q̇_m] in rad, rad/s; τ in N·m; errors in deg):",
        f"    {'#':>2} {'joint':<22} {'max|e| deg':>10} {'bound':>6} {'peak|τ|':>9} {'RMS τ':>8} {'effort':>7} "
        f"{'peak/eff':>8} {'saturated':>9}",
    ]
    for i, j in enumerate(joints):
        ratio = torque["peak_over_limit"][i]
        lines.append(
            f"    {j['index']:>2} {j['name'][:22]:<22} {_num(s['max_abs_error_deg'][i], 3):>10} "
            f"{_num(s['bound_deg'][i], 2):>6} {_num(torque['peak_Nm'][i]):>9} {_num(torque['rms_Nm'][i]):>8} "
            f"{_num(torque['effort_limit_Nm'][i], 0):>7} {_num(ratio, 2):>8} "
            f"{'-' if sat is None or sat[i] is None else f'{100 * sat[i]:.1f}%':>9}"
        )
    over = [j["name"] for j, r in zip(joints, torque["peak_over_limit"], strict=True) if r is not None and r > 1]
    if torque["saturate"]:
        lines.append(
            "    torques clipped at the effort limits (--saturate); 'saturated' = share of samples at the limit"
        )
    elif over:
        lines.append(f"    peak torque above the effort limit on {', '.join(over)} (not clipped; --saturate clips)")
    return lines


def region_line(s: dict[str, Any]) -> str | None:
    """Whether x(t) stayed inside the operating region the ψ's were estimated over."""
    r = s.get("operating_region")
    if not r:
        return None
    dev = r["max_deviation_over_radius"]
    worst = max(range(len(dev)), key=lambda k: dev[k])
    name = f"{'q' if worst % 2 == 0 else 'q̇'}_{worst // 2 + 1}"
    if r["inside_throughout"]:
        return f"  operating region: x(t) stayed inside the tube (largest |x - x_d|/ρ: {dev[worst]:.2f}, {name})"
    return (
        f"  operating region: x(t) left the tube in {100 * r['fraction_outside']:.1f}% of the samples, last at "
        f"t = {r['last_outside_s']:.3g} s, by up to {dev[worst]:.2f}× the half-width in {name}"
    )


def _vec(values: list[float]) -> str:
    return ", ".join(f"{v:.3g}" for v in values)
