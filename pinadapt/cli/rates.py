"""``pinadapt rates``: steady-state max |e| against the loop rate, in sampled-data mode."""

from __future__ import annotations

import argparse
import math
from typing import Any

from pinadapt._atomic import json_text
from pinadapt.cli._common import (
    add_lock_option,
    add_plant_arguments,
    bound_type,
    finite_float,
    plant_choice,
    rate_type,
    t_final_type,
    whole_number,
)
from pinadapt.cli._common import nonnegative_float as _nonneg_float
from pinadapt.control.digital import DEFAULT_KAPPA
from pinadapt.control.sensing import Sensing
from pinadapt.studies.experiment import RUN_DEFAULTS


def _count(text: str) -> int:
    return whole_number(text, least=0)


def add_parser(sub: Any) -> None:
    """Register ``rates`` on the subparsers ``sub``."""
    from pinadapt.studies.rate_sweep import DEFAULT_RATES, DESIGNS

    p = sub.add_parser("rates", help="steady-state tracking error against the loop rate (zero-order hold)")
    p.add_argument("--robot", default="two_link", help="two_link (default), an example-robot-data name, or PATH.urdf")
    p.add_argument("--bound", type=bound_type, default=1.0, metavar="DEG", help="spec |e_i| <= DEG (default 1)")
    p.add_argument(
        "--rates",
        type=rate_type,
        nargs="+",
        default=list(DEFAULT_RATES),
        metavar="HZ",
        help="loop rates (default " + " ".join(f"{r:g}" for r in DEFAULT_RATES) + ")",
    )
    p.add_argument(
        "--design",
        choices=DESIGNS,
        default="conditioned",
        help="conditioned: the congruence-scaled design at each rate behind the actuator limits, blended start and "
        "command filter (default); rule: the law (51) in joint coordinates adapted to each rate by the ZOH "
        "boundary-layer rule; paper: the continuous-time constants",
    )
    p.add_argument(
        "--no-actuator-limits", action="store_true", help="the unlimited arm (default: effort and 10 × effort/s)"
    )
    p.add_argument(
        "--noise",
        type=_nonneg_float,
        nargs=2,
        metavar=("SQ", "SQD"),
        help="white measurement noise: std on q [rad] and on qdot [rad/s], e.g. 1e-4 1e-3",
    )
    p.add_argument(
        "--ideal-sensing",
        action="store_true",
        help="the exact state (no encoder, noise or velocity filter; --delay still applies): the ideal loop",
    )
    p.add_argument(
        "--delay",
        type=_count,
        default=None,
        metavar="N",
        help="torque delay in samples (default the loop's sensing: 1; see docs/real-loop.md)",
    )
    p.add_argument("--seed", type=_count, metavar="N", help="noise seed (default: drawn and printed)")
    p.add_argument("--no-gain-limit", action="store_true", help="evaluate the paper's law at the samples, unlimited")
    p.add_argument("--t-final", type=t_final_type, default=None, metavar="S", help="default: the robot's")
    p.add_argument("--window", type=finite_float, nargs=2, metavar=("T0", "T1"), help="default: second half")
    steps = RUN_DEFAULTS["substeps"]
    p.add_argument("--substeps", type=whole_number, default=steps, metavar="N", help="RK4 steps per sample")
    add_lock_option(p)
    p.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    add_plant_arguments(p)
    p.set_defaults(handler=rates_command)


def rates_command(args: argparse.Namespace) -> int:
    from pinadapt.studies.rate_sweep import rate_sweep

    sweep = rate_sweep(
        robot=args.robot,
        bound_deg=float(args.bound),
        rates=tuple(args.rates),
        design=args.design,
        noise=tuple(args.noise) if args.noise else None,
        delay_samples=args.delay,
        seed=args.seed,
        gain_limit=not args.no_gain_limit,
        t_final=args.t_final,
        window=tuple(args.window) if args.window else None,
        substeps=args.substeps,
        lock=args.lock,
        plant=plant_choice(args),
        actuators=False if args.no_actuator_limits else None,
        sensing=Sensing.exact() if args.ideal_sensing else None,
    )
    if args.json:
        print(json_text(sweep.rows))
    else:
        _print_table(sweep)
    return 0


def _print_table(sweep: Any) -> None:
    from pinadapt.design.setup import SETUP_DEFAULTS

    b = sweep.bounds
    st = sweep.settings
    rows = sweep.rows
    window = next((r["window_s"] for r in rows if r.get("window_s")), None)
    e_g = math.degrees(sweep.base_constants.Phi / float(sweep.base_constants.lambda_vector(1)[0]))
    print(
        f"pinadapt rates: robot {sweep.robot}, spec ±{sweep.bound_deg:g} deg in the window "
        f"{'-'.join(f'{w:g}' for w in window) if window else '?'} s, {st['start']}"
    )
    print(
        f"  loop: {st['mode']}, {st['substeps']} substeps; "
        + (f"ZOH gain limit on (kappa={DEFAULT_KAPPA})" if st["gain_limit"] else "no ZOH gain limit")
        + f"; noise {_noise(st['measurement_noise'])}; delay {st['delay_samples']} samples; "
        + f"seed {'none (deterministic)' if st['seed'] is None else st['seed']}"
    )
    pl = st.get("plant") or {}
    if pl.get("plant") == "mujoco":
        knobs = ", ".join(f"{k.replace('_', ' ')} {pl[k]}" for k in ("armature", "damping", "friction_loss") if pl[k])
        print(
            f"  plant: MuJoCo, integrator {pl['integrator']}"
            + (
                f"; {knobs} (model-mismatch experiment: the design uses the robot's model without them)"
                if knobs
                else ""
            )
        )
    print(f"  tube bounds: b̲={b.b_lower:.4g}, b̄={b.b_upper:.4g} 1/(kg·m²), F̄={b.f_max:.4g}, Q̄={b.qdd_max:.4g} rad/s²")
    if sweep.design == "conditioned":
        print(
            "  design: conditioned (pinadapt.design.conditioned): the procedure and the rate rule in z = D^(1/2) q at "
            "each rate; actuator limits "
            + (
                "NOT enforced (unlimited arm)"
                if rows and not (rows[0].get("actuator_limits") or {}).get("enforced")
                else "enforced (effort, 10 × effort per second)"
            )
            + "; 'rule' is the rate rule's verdict (a guide, neither sufficient nor necessary"
            " under the limits: the run decides)"
        )
    elif sweep.design == "rule":
        print(
            "  design: rule (pinadapt.setup at each rate, as `pinadapt run --mode sampled --rate R`): "
            f"Φ >= Φ_min = T·Ṡ_max/κ_Φ (R1, κ_Φ = {SETUP_DEFAULTS['kappa_layer']:g}), keeping the base design's "
            f"e_g = Φ/λ = {e_g:.3f}° and k_sΦ; a necessary-style rule, not a guarantee "
            "(`pinadapt design --robot R --rate HZ --verify N` simulates)"
        )
    else:
        print("  design: paper (the continuous-time constants at every rate)")
    common = {k: v for k, v in sweep.base_constants.to_dict().items() if k not in ("Phi", "lambdas", "k_s")}
    if sweep.design != "conditioned":
        print("  other constants: " + ", ".join(f"{k}={v}" for k, v in common.items()))
    print(
        f"  {'rate Hz':>8} {'λ':>7} {'Φ':>7} {'k_s':>6} {'T·K_BL':>7}  {'max |e| deg':<18} "
        f"{'peak |τ| N·m':<16} {'in window':<14} {'|τ|/E':>6} {'rate/R':>6} {'chat/E':>8} rule met"
    )
    for r in rows:
        if r.get("constants") is None:
            print(f"  {r['rate_hz']:>8g}  failed: {r['reason']}")
            continue
        c = r["constants"]
        lam = c["lambdas"] if isinstance(c["lambdas"], float) else max(c["lambdas"])
        err = _vec(r["max_abs_error_deg"], 3)
        pk = _vec(r["peak_torque_Nm"], 0)
        pkw = _vec(r["peak_torque_window_Nm"], 0)
        tags = sorted({w[:4] for w in r["design_warnings"] if w.startswith("(R")})
        note = "; ".join(
            ([_short(r["reason"])] if r["reason"] else []) + ([f"violates {', '.join(tags)}"] if tags else [])
        )
        gain_t = r["loop_gain_T"] if r.get("loop_gain_T") is not None else float("nan")
        feas = r.get("rule_feasible")
        rule = "  -  " if feas is None else (" ok  " if feas else "infea")
        if feas and not r["met"]:
            note = (note + "; " if note else "") + "rule said feasible, run missed"
        print(
            f"  {r['rate_hz']:>8g} {lam:>7.1f} {c['Phi']:>7.3f} {c['k_s']:>6.2f} {gain_t:>7.2f}  "
            f"{err:<18} {pk:<16} {pkw:<14} {_worst(r.get('peak_torque_over_effort')):>6} "
            f"{_worst(r.get('peak_torque_rate_over_limit')):>6} {_worst(r.get('chatter_over_effort'), pct=True):>8} "
            f"{rule} {'yes' if r['met'] else 'no '}  {note}".rstrip()
        )


def _worst(values: Any, *, pct: bool = False) -> str:
    vals = [v for v in (values or []) if v is not None]
    if not vals:
        return "n/a"
    return f"{100 * max(vals):.3f}%" if pct else f"{max(vals):.3f}"


def _short(reason: str) -> str:
    return "exceeds the bound" if "exceed the bound" in reason else reason


def _vec(values: Any, digits: int) -> str:
    if values is None:
        return "n/a"
    return "[" + ", ".join("n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}f}" for v in values) + "]"


def _noise(noise: Any) -> str:
    if not noise:
        return "none"
    return f"σ_q={noise['q_std_rad']:g} rad, σ_q̇={noise['qdot_std_rad_s']:g} rad/s"
