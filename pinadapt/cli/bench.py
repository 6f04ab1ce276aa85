"""``pinadapt bench``: controller step time, simulation speed, ``bounds`` rate and peers, as a table and JSON.

The figures come from :func:`pinadapt.studies.benchmark.run_benchmark`; this module
prints them and writes the JSON file (under a temporary name, renamed when
complete). Exit code 0 whether or not the targets are met (a benchmark
reports; it does not judge a noisy machine), 2 for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from pinadapt._atomic import atomic_write_text, check_writable_dir, json_text
from pinadapt.cli._common import t_final_type, whole_number
from pinadapt.errors import DesignConstantError


def add_parser(sub: Any) -> None:
    """Register ``bench`` on the subparsers ``sub``."""
    from pinadapt.studies.benchmark import PEERS, ROBOTS

    p = sub.add_parser(
        "bench",
        help="how fast: controller step, simulation, bounds, and Drake/RTB side by side",
        description="Time the controller step (1 kHz closed loop), the controller object's step (ArmController, what "
        "your loop calls) beside the bare law's, the paper's 2 s case (continuous and sampled "
        "at 1 kHz), the bounds sampling stage, and the same sampled loop in Drake and Robotics Toolbox "
        "(pip install 'pinadapt[bench]'). One core; prints the machine and the load; writes JSON.",
    )
    p.add_argument(
        "--out", default="pinadapt-bench.json", metavar="FILE.json", help="JSON output (default %(default)s)"
    )
    p.add_argument(
        "--robots",
        nargs="+",
        default=list(ROBOTS),
        metavar="NAME",
        help="robots for the step time (default %(default)s)",
    )
    p.add_argument("--steps", type=whole_number, default=2000, metavar="N", help="samples per step run (default 2000)")
    p.add_argument(
        "--step-samples",
        type=whole_number,
        default=100_000,
        metavar="N",
        help="compiled step times over at least N steps per arm (default 100000)",
    )
    p.add_argument(
        "--rt-priority",
        type=lambda text: whole_number(text, 0),
        default=0,
        metavar="N",
        help="time the controller step under SCHED_FIFO priority N, as a real-time loop runs (needs the privilege; "
        "holds one core while timing; default 0: ordinary scheduler)",
    )
    p.add_argument(
        "--no-contract",
        action="store_true",
        help="skip the step-time contract's extra figures (allocations, bare loop, run wall time, import time)",
    )
    p.add_argument(
        "--object-calls",
        type=lambda text: whole_number(text, 0),
        default=20_000,
        metavar="N",
        help="timed calls of the controller object's step (ArmController.step, designs the two-link set-up "
        "first) beside the bare law's; 0: skip (default %(default)s)",
    )
    p.add_argument("--repeats", type=whole_number, default=3, metavar="K", help="runs per figure, median (default 3)")
    p.add_argument(
        "--peers", nargs="*", choices=PEERS, default=list(PEERS), help="peers to run (default both; none: --peers)"
    )
    p.add_argument(
        "--bounds-samples", type=whole_number, default=100_000, metavar="N", help="bounds configurations (default 1e5)"
    )
    p.add_argument("--no-reference", action="store_true", help="skip the numpy reference kernel")
    p.add_argument("--t-final", type=t_final_type, default=2.0, metavar="S", help="simulated time (default 2 s)")
    p.add_argument("--json", action="store_true", help="print the JSON to stdout instead of the tables")
    p.set_defaults(handler=bench_command)


def bench_command(args: argparse.Namespace) -> int:
    from pinadapt.studies.benchmark import run_benchmark

    out = Path(args.out)
    if out.suffix != ".json":
        raise DesignConstantError("--out", str(out), "a path ending in .json")
    check_writable_dir(out, "--out file")  # before the minute of work, not after it
    out.parent.mkdir(parents=True, exist_ok=True)
    report = run_benchmark(
        robots=tuple(args.robots),
        steps=args.steps,
        repeats=args.repeats,
        peers=tuple(args.peers),
        bounds_samples=args.bounds_samples,
        reference=not args.no_reference,
        t_final=args.t_final,
        step_samples=args.step_samples,
        contract=not args.no_contract,
        rt_priority=args.rt_priority,
        object_calls=args.object_calls,
        progress=None if args.json else lambda line: print(f"  ... {line}", file=sys.stderr),
    )
    report["options"] = {k: v for k, v in vars(args).items() if k not in ("handler", "command")}
    atomic_write_text(out, json_text(report) + "\n")
    if args.json:
        print(json_text(report))
    else:
        print_report(report)
        print(f"  wrote {out}")
    return 0


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _deg(values: list[float]) -> str:
    return ", ".join(f"{v:.3f}°" for v in values)


def print_report(r: dict[str, Any]) -> None:
    """Print the tables of a :func:`~pinadapt.studies.benchmark.run_benchmark` report."""
    mc, st, tg = r["machine"], r["settings"], r["targets"]
    blas = "; ".join(
        f"{b['package']}: {b['internal_api']} {b['version']} {b['architecture']}, {b['num_threads']} threads by default"
        for b in mc["blas"]
    )
    load = " ".join(f"{x:.2f}" for x in r["load_before"]) + " -> " + " ".join(f"{x:.2f}" for x in r["load_after"])
    print(f"pinadapt bench: one core (BLAS limited to 1 thread); load average (1, 5, 15 min) {load}")
    print("  wall time is what the targets use; CPU time (this process only) shows what other load took from it")
    print(
        f"  machine: {mc['cpu']}, {mc['cores']} cores; Python {mc['python']}, numpy {mc['numpy']} "
        f"(BLAS: {blas or 'none found'})"
    )
    env = ", ".join(f"{k}={v}" for k, v in mc["openblas_env"].items()) or "none"
    print(f"  numba {mc['numba'] or 'not available'}, pinocchio {mc['pinocchio']}; OpenBLAS environment: {env}")
    print(f"  kernel loaded in {r['kernel_warm_up_s']:.2f} s (compiled once after install, then from numba's cache)")
    print(
        f"\ncontroller step: DigitalController.step in a closed loop at 1 kHz, after warm-up, garbage collector off; "
        f"compiled over {st['step_samples']:,}+ steps, numpy {st['repeats']} x {st['steps']}; "
        f"{st.get('step_scheduler', 'ordinary scheduler')}{_load(r, 'controller_step')}"
    )
    print(
        f"  {'robot':<9} {'dof':>3} {'weights':>7} {'kernel':<9} {'steps':>7} {'median µs':>9} {'p99 µs':>8} "
        f"{'p99.9 µs':>8} {'max µs':>8} {'mean µs':>8} {'CPU µs':>7} {'CPU max':>8}  target"
    )
    for s in r["controller_step"]:
        target = {"two_link": tg["step_us_two_link"], "panda": tg["step_us_panda"]}.get(s["robot"])
        verdict = []
        if s["kernel"] == "compiled":
            if target:
                verdict.append(f"median <= {target:g} µs: {_met(s['median_us'] <= target)}")
            if s["robot"] in ("ur5", "panda"):
                verdict.append(f"max <= {tg['step_max_us']:g} µs: {_met(s['max_us'] <= tg['step_max_us'])}")
        print(
            f"  {s['robot']:<9} {s['dof']:>3} {s['weights']:>7} {s['kernel']:<9} {s['steps']:>7} "
            f"{s['median_us']:>9.1f} {s['p99_us']:>8.1f} {s['p999_us']:>8.1f} {s['max_us']:>8.1f} {s['mean_us']:>8.1f} "
            f"{s['cpu_median_us']:>7.1f} {s['cpu_max_us']:>8.1f}  {'; '.join(verdict)}".rstrip()
        )
    _print_object(r.get("controller_object") or {}, tg, _load(r, "controller_object"))
    print(
        f"\nclosed-loop simulation: the paper's case 1 on the two-link arm, {st['t_final_s']:g} s "
        f"(median of {st['repeats']}){_load(r, 'simulation')}"
    )
    print(
        f"  {'case':<14} {'kernel':<9} {'wall s':>7} {'CPU s':>6} {'x real time':>11}  {'integrator':<36} "
        "max |e| in the window"
    )
    for s in r["simulation"]:
        it = s["integrator"]
        desc = (
            f"RK45 rtol {it['rtol']:g}, {s['nfev']} evaluations"
            if s["mode"] == "continuous"
            else f"ZOH, RK4 {it['substeps']} substeps of {it['step_s'] * 1e3:g} ms"
        )
        print(
            f"  {s['case']:<14} {s['kernel']:<9} {s['wall_s']:>7.3f} {s['cpu_s']:>6.3f} "
            f"{s['real_time_factor']:>11.1f}  "
            f"{desc:<36} "
            f"{_deg(s['max_abs_error_deg'])}"
        )
        if s["mode"] == "sampled" and s["kernel"] == "compiled":
            scale = st["t_final_s"] / 2.0
            print(
                f"  {'':<14} target: <= {tg['sampled_1khz_wall_s'] * scale:g} s wall: "
                f"{_met(s['wall_s'] <= tg['sampled_1khz_wall_s'] * scale)}"
            )
    _print_contract(r.get("contract") or {}, tg, _load(r, "contract"))
    print(f"\nbounds sampling stage (estimate_b_bounds, no refinement, best of {st['repeats']}){_load(r, 'bounds')}")
    for b in r["bounds"]:
        print(f"  {b['robot']:<9} {b['dof']:>3} joints  {b['configurations_per_s']:>12,.0f} configurations/s")
    _print_peers(r["peers"], _load(r, "peers"))
    _print_same_work(r["same_work"])


def _print_object(o: dict[str, Any], tg: dict[str, Any], load: str) -> None:
    if not o or "skipped" in o:
        return
    print(
        f"\ncontroller object: pinadapt.setup({o['robot']!r}).make_controller(), its step (velocity filter, blended "
        f"reference, z = P q, law, feedforward, command filter, drive limits) interleaved with the bare law's step "
        f"on the same law, {o['calls']:,} calls each after {o['warm_up_calls']:,}, closed loop at 1 kHz{load}"
    )
    print(f"  {'call':<40} {'median µs':>9} {'p99 µs':>8} {'p99.9 µs':>8} {'max µs':>8}")
    for key in ("controller", "bare_law", "controller_numpy"):
        row = o[key]
        print(
            f"  {row['call']:<40} {row['median_us']:>9.1f} {row['p99_us']:>8.1f} {row['p999_us']:>8.1f} "
            f"{row['max_us']:>8.1f}"
        )
    lim = tg.get("object_over_law", 1.5)
    print(
        f"  ratio object / law: median {o['ratio_median']:.2f}x, p99 {o['ratio_p99']:.2f}x; target median <= {lim:g}x: "
        f"{_met(o['ratio_median'] <= lim)}"
    )
    cl = o["closed_loop"]
    print(
        f"  whole closed loop ({cl['call']}: sensors, controller, drive, RK4 plant): "
        f"{cl['wall_s_per_simulated_s']:.3f} s wall per simulated second (median of {len(cl['all_wall_s'])})"
    )


def _print_contract(c: dict[str, Any], tg: dict[str, Any], load: str) -> None:
    if not c or "skipped" in c:
        return
    print(f"\nstep-time contract{load}")
    a = c["allocations"]
    if "skipped" not in a:
        k = a.get("kernel") or {}
        kernel = (
            f"{k['allocations_per_step']:g} per step = {k['array_arguments']} argument wrappers of numba's dispatcher "
            f"+ {k['in_kernel_body']:g} in the kernel"
            if "allocations_per_step" in k
            else str(k.get("skipped"))
        )
        print(
            f"  memory of the compiled step over {a['steps']:,} steps (tracemalloc): net {a['net_bytes']} bytes, "
            f"transient peak {a['peak_transient_bytes']} bytes; numba's allocations (NUMBA_NRT_STATS=1): {kernel}"
        )
    ratio = c["simulate_over_bare"]
    print(
        f"  sampled 1 kHz, paper's case: simulate() {c['simulate_wall_s']:.3f} s, bare loop (step + hold, nothing "
        f"recorded) {c['bare_loop_wall_s']:.3f} s: {ratio:.2f}x; target <= {tg['simulate_over_bare']:g}x: "
        f"{_met(ratio <= tg['simulate_over_bare'])}"
    )
    run = c["run"]
    print(
        f"  {run['command']}: wall_time_s {run['wall_time_s']:.3f} s (CPU {run['cpu_time_s']:.3f} s; median of "
        f"{len(run['all'])}); target <= "
        f"{tg['run_sampled_wall_s']:g} s: {_met(run['wall_time_s'] <= tg['run_sampled_wall_s'])}"
    )
    imp = c["import"]
    heavy = ", ".join(f"{h['module']} {h['s']:.3f} s" for h in imp["largest_cumulative"][:3])
    print(
        f"  import pinadapt: {imp['wall_s']:.3f} s wall (best of {len(imp['all_s'])}), -X importtime total "
        f"{imp['importtime_total_s']:.3f} s (largest: {heavy}); target <= {tg['import_s']:g} s: "
        f"{_met(imp['wall_s'] <= tg['import_s'])}"
    )
    gaps = c.get("clock_gaps")
    if gaps:
        print(
            f"  this machine's stall floor: a busy loop reading the clock for {gaps['seconds']:g} s "
            f"({gaps['reads']:,} reads) saw a largest gap of {gaps['max_gap_us']:.0f} µs and "
            f"{gaps['gaps_over_threshold']} gaps over {gaps['threshold_us']:g} µs; no step's max can be below it"
        )


def _load(r: dict[str, Any], name: str) -> str:
    load = r.get("load_at_start_of", {}).get(name)
    return "" if load is None else f"; load {load[0]:.2f}"


def _print_peers(rows: list[dict[str, Any]], load: str) -> None:
    print(f"\npeers: the sampled 1 kHz case, same URDF, trajectory and DigitalController{load}")
    print("  ratio: wall time / pinadapt's (RK4, 4 steps per sample); CPU: the same for CPU time")
    print("  integration error: max |q - q_ref| when each replays pinadapt's torque sequence open-loop")
    print(
        f"  {'integrator':<52} {'steps':>6} {'wall s':>7} {'CPU s':>6} {'ratio':>6} {'CPU':>5} {'integr. err °':>13}  "
        "max |e| in the window"
    )
    for p in rows:
        if "skipped" in p:
            print(f"  {p['simulator']:<52} skipped: {p['skipped']}")
            continue
        steps = "" if p.get("steps") is None else str(p["steps"])
        print(
            f"  {p['integrator'][:52]:<52} {steps:>6} {p['wall_s']:>7.3f} {p['cpu_s']:>6.3f} {p['ratio']:>6.2f} "
            f"{p['cpu_ratio']:>5.2f} "
            f"{p['integration_error_deg']:>13.1e}  {_deg(p['max_abs_error_deg'])}"
        )


def _print_same_work(pairs: list[dict[str, Any]]) -> None:
    if not pairs:
        return
    print("\nsame work: each pinadapt setting against the peer's fastest setting at least as accurate (or its most")
    print("  accurate one), and against its default; ratio: peer wall / pinadapt wall; err: peer error / pinadapt's")
    print(f"  {'pinadapt':<34} {'peer':<52} {'ratio':>6} {'CPU':>6} {'err':>9}  target")
    for p in pairs:
        print(
            f"  {p['pinadapt'][:34]:<34} {p['peer'][:52]:<52} {p['ratio']:>6.2f} {p['cpu_ratio']:>6.2f} "
            f"{p['error_ratio']:>8.3g}x  >= {p['target']:g}: {_met(p['met'])} ({p['match']})"
        )
