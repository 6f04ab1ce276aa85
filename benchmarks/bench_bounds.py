"""Benchmark of `pinadapt bounds`' sampling stage: configurations per second on one core.

Run:  python benchmarks/bench_bounds.py [--samples N] [--repeats K]

For Panda (7 joints, fingers locked) and the two-link arm it times
:func:`pinadapt.plant.bounds.estimate_b_bounds` without refinement (the rate it
reports: sampling + B = M⁻¹(q) from Pinocchio + batched eigenvalues of
½(B+Bᵀ)), its two parts separately, and for comparison the same eigenvalue
work done per sample in the Python loop. Everything runs in one thread (BLAS
limited to 1 thread, as estimate_b_bounds does), so the rates are per core.
Target: >= 50,000 configurations/s for a 7-joint arm.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from threadpoolctl import threadpool_limits

from pinadapt.plant.bounds import estimate_b_bounds, symmetric_part_eigenvalues
from pinadapt.plant.robot import RobotModel
from pinadapt.plant.workspace import robot_input_matrices, robot_workspace


def best_rate(fn, n: int, repeats: int) -> float:
    """Best of ``repeats`` runs of fn() on n configurations, in configurations/s."""
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - started)
    return n / best


def bench_robot(name: str, n: int, k: int) -> None:
    """Print the rates for one robot."""
    import pinocchio as pin

    robot = RobotModel.load(name)
    ws = robot_workspace(robot)
    B_of = robot_input_matrices(robot)
    Q = ws.sample(n, np.random.default_rng(0))

    def crba_then_batch() -> None:  # the alternative: M by CRBA per sample, λ(B) = 1/λ(M) in one batch
        M = np.empty((n, robot.m, robot.m))
        for i in range(n):
            M[i] = pin.crba(robot.model, robot.data, Q[i])
        1.0 / np.linalg.eigvalsh(np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2))

    with threadpool_limits(limits=1):
        B = B_of(Q)
        total = best_rate(
            lambda: estimate_b_bounds(input_matrices=B_of, workspace=ws, samples=n, refine_starts=0), n, k
        )
        minv = best_rate(lambda: B_of(Q), n, k)
        eig = best_rate(lambda: symmetric_part_eigenvalues(B), n, k)
        loop = best_rate(lambda: [np.linalg.eigvalsh(0.5 * (b + b.T)) for b in B], n, k)
        crba = best_rate(crba_then_batch, n, k)
    print(f"{name} ({robot.m} joints):")
    print(f"  estimate_b_bounds, sampling stage:      {total:12,.0f} configurations/s")
    print(f"    B = M⁻¹(q), Pinocchio loop:           {minv:12,.0f} /s")
    print(f"    eigenvalues of ½(B+Bᵀ), one batch:    {eig:12,.0f} /s")
    print(f"  for comparison: eigenvalues per sample  {loop:12,.0f} /s (Python loop)")
    print(f"  for comparison: CRBA loop + 1/λ(M)      {crba:12,.0f} /s (no M⁻¹; B symmetric only)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} CPUs, one thread used")
    print(f"{args.samples} configurations per run, best of {args.repeats} runs")
    for name in ("panda", "two_link"):
        bench_robot(name, args.samples, args.repeats)


if __name__ == "__main__":
    main()
