"""The controllability bound b̲ of Assumption 1, estimated over the workspace.

Assumption 1 asks that ½(B(x) + Bᵀ(x)) be uniformly definite on Ω, with

    σ_min(½(B + Bᵀ)) ≥ b̲ > 0   for all x ∈ Ω                              (7)

and its sign is the sgn(μ) of (54b). For an arm B(x) = M⁻¹(q): it depends on
the joint positions only, so Ω is sampled as a box of joint positions.

The estimate has two stages:

1. **Sampling.** Configurations are drawn uniformly from the workspace box
   (URDF limits; [-π, π] for continuous joints or joints without limits;
   user ranges override). B = M⁻¹(q) comes from Pinocchio
   (``computeMinverse``) and the eigenvalues of ½(B + Bᵀ) of the whole
   sample array are computed in one batched ``numpy.linalg.eigvalsh`` call
   per chunk.
2. **Refinement.** A sampled minimum overestimates the true minimum, so the
   ``refine_starts`` best samples start a bounded local search
   (``scipy.optimize.minimize``, L-BFGS-B) of the smallest |eigenvalue|.
   The refined b̲ is the smallest value found, never above the sampled one.
   The largest |eigenvalue| (b_upper) is refined the same way.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import threadpool_limits

from pinadapt._validate import whole
from pinadapt.errors import AssumptionError, DesignConstantError, PinadaptTypeError
from pinadapt.plant.workspace import BatchInputMatrix, Workspace, robot_input_matrices, robot_workspace

if TYPE_CHECKING:
    from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

#: Defaults of :func:`estimate_b_bounds` (printed with every result).
BOUNDS_DEFAULTS: dict[str, Any] = {
    "samples": 100_000,
    "seed": 0,
    "refine_starts": 8,
    "chunk": 32_768,
    "optimizer": "L-BFGS-B",
    "optimizer_options": {"ftol": 1e-12, "gtol": 1e-10},
}


def symmetric_part_eigenvalues(B: ArrayLike) -> FloatArray:
    """Eigenvalues of ½(B + Bᵀ) for a batch: B shape (N, m, m) -> shape (N, m), ascending.

    One batched LAPACK call (``numpy.linalg.eigvalsh`` over the leading axis).
    """
    Ba = np.asarray(B, dtype=np.float64)
    if Ba.ndim != 3 or Ba.shape[1] != Ba.shape[2]:
        raise DesignConstantError("B", f"shape {Ba.shape}", "shape (N, m, m)")
    return np.asarray(np.linalg.eigvalsh(0.5 * (Ba + np.swapaxes(Ba, 1, 2))), dtype=np.float64)


@dataclass(frozen=True)
class BBounds:
    """The estimate of Assumption 1's bounds over a workspace.

    Attributes:
        definite: ``"positive"``, ``"negative"`` or ``"indefinite"`` (Assumption 1 fails).
        mu_sign: sgn(μ) for (54b): +1, -1, or None if indefinite.
        b_lower_sampled: smallest |eigenvalue| of ½(B+Bᵀ) over the samples (None if indefinite).
        b_lower_refined: the same after local refinement, ≤ b_lower_sampled (None if indefinite).
        argmin_q: where b_lower_refined occurs, shape (m,) [rad]; if indefinite,
            the configuration with the eigenvalue of the minority sign farthest from zero.
        b_upper_sampled, b_upper: largest |eigenvalue| over the samples, and refined.
        eig_min, eig_max: smallest and largest (signed) eigenvalue over the samples.
        argmin_eig_q, argmax_eig_q: where they occur, shape (m,) [rad].
        samples: number of sampled configurations. seed: the RNG seed.
        rate_per_s: configurations per second of stage 1 (sampling, B, eigenvalues).
        refine: settings and cost of stage 2.
        workspace: the sampled box.
    """

    definite: str
    mu_sign: int | None
    b_lower_sampled: float | None
    b_lower_refined: float | None
    argmin_q: FloatArray
    b_upper_sampled: float
    b_upper: float
    eig_min: float
    eig_max: float
    argmin_eig_q: FloatArray
    argmax_eig_q: FloatArray
    samples: int
    seed: int
    rate_per_s: float
    refine: dict[str, Any]
    workspace: Workspace

    def require_definite(self) -> BBounds:
        """Return self, or raise AssumptionError if ½(B+Bᵀ) is not uniformly definite."""
        if self.definite == "indefinite":
            raise AssumptionError(self.indefinite_message())
        return self

    def indefinite_message(self) -> str:
        """One line naming the eigenvalues of both signs and where they occur."""
        lo = np.array2string(self.argmin_eig_q, precision=4, separator=", ")
        hi = np.array2string(self.argmax_eig_q, precision=4, separator=", ")
        return (
            f"Assumption 1 fails: ½(B+Bᵀ) is not uniformly definite over the workspace: smallest eigenvalue "
            f"{self.eig_min:.6g} at q = {lo}, largest {self.eig_max:.6g} at q = {hi}"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready)."""
        return {
            "definite": self.definite,
            "mu_sign": self.mu_sign,
            "b_lower_sampled": self.b_lower_sampled,
            "b_lower_refined": self.b_lower_refined,
            "argmin_q": self.argmin_q.tolist(),
            "b_upper_sampled": self.b_upper_sampled,
            "b_upper": self.b_upper,
            "eig_min": self.eig_min,
            "eig_max": self.eig_max,
            "argmin_eig_q": self.argmin_eig_q.tolist(),
            "argmax_eig_q": self.argmax_eig_q.tolist(),
            "samples": self.samples,
            "seed": self.seed,
            "rate_per_s": self.rate_per_s,
            "refine": self.refine,
            "workspace": self.workspace.describe(),
        }


class _Best:
    """The k smallest values of a stream with their configurations."""

    def __init__(self, k: int, m: int) -> None:
        self.k = k
        self.values = np.empty(0)
        self.q = np.empty((0, m))

    def push(self, values: FloatArray, Q: FloatArray) -> None:
        if values.size > self.k:
            part = np.argpartition(values, self.k - 1)[: self.k]
            values, Q = values[part], Q[part]
        v = np.concatenate([self.values, values])
        q = np.concatenate([self.q, Q])
        keep = np.argsort(v, kind="stable")[: self.k]
        self.values, self.q = v[keep], q[keep]


def estimate_b_bounds(
    *,
    input_matrices: BatchInputMatrix,
    workspace: Workspace,
    samples: int = BOUNDS_DEFAULTS["samples"],
    seed: int = BOUNDS_DEFAULTS["seed"],
    refine_starts: int = BOUNDS_DEFAULTS["refine_starts"],
    chunk: int = BOUNDS_DEFAULTS["chunk"],
) -> BBounds:
    """Estimate b̲ (7), the sign of μ and the largest |eigenvalue| of ½(B+Bᵀ) over ``workspace``.

    Args:
        input_matrices: q shape (N, m) [rad] -> B(q) shape (N, m, m); see
            :func:`robot_input_matrices` and :func:`per_sample`.
        workspace: the box of joint positions to sample.
        samples: number of uniform samples (>= 1).
        seed: seed of ``numpy.random.default_rng``.
        refine_starts: how many of the best samples start a local search (0: none).
        chunk: samples per batched eigenvalue call (bounds the memory).

    Returns:
        A :class:`BBounds`; ``definite == "indefinite"`` reports that
        Assumption 1 fails (it does not raise; see :meth:`BBounds.require_definite`).
    """
    counts = [
        whole(v, name, least)
        for name, v, least in (("samples", samples, 1), ("refine_starts", refine_starts, 0), ("chunk", chunk, 1))
    ]
    seed_i = whole(seed, "seed", 0)
    if not callable(input_matrices):
        raise PinadaptTypeError(
            f"input_matrices: expected a callable q (N, m) -> B(q) (N, m, m), got {type(input_matrices).__name__}"
        )
    if not isinstance(workspace, Workspace):
        raise PinadaptTypeError(f"workspace: expected a Workspace (pinadapt.plant.workspace), got {workspace!r}")
    with single_threaded_blas():  # many tiny LAPACK/BLAS calls: threads only contend (README)
        return _estimate(input_matrices, workspace, counts[0], seed_i, counts[1], counts[2])


_blas_lock = threading.Lock()
_blas_users = 0
_blas_limiter: Any = None


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """BLAS/LAPACK on one thread while inside; shared by concurrent callers (threads) of this process.

    A BLAS library's thread count is process-wide, so this cannot be private to one thread; what it
    guarantees is that concurrent estimates do not race: the first one in sets the count to 1,
    the last one out restores the count that was in force before the first (a plain
    ``threadpool_limits(1)`` per call, overlapping in two threads, would leave it at 1).
    """
    global _blas_users, _blas_limiter
    with _blas_lock:
        if _blas_users == 0:
            _blas_limiter = threadpool_limits(limits=1)
        _blas_users += 1
    try:
        yield
    finally:
        with _blas_lock:
            _blas_users -= 1
            if _blas_users == 0:
                _blas_limiter.restore_original_limits()
                _blas_limiter = None


def _finite_B(B: FloatArray, Q: FloatArray) -> FloatArray:
    """B itself, or AssumptionError: a NaN or inf B(q) is no evidence of definiteness (a singular M(q))."""
    ok = np.isfinite(B).all(axis=(1, 2))
    if not ok.all():
        i = int(np.argmin(ok))
        raise AssumptionError(
            f"B(q) = M(q)⁻¹ is not finite at q = {np.round(Q[i], 6).tolist()} rad ({int(np.count_nonzero(~ok))} of "
            f"{ok.size} samples): the inertia matrix is singular there (a link with zero mass and inertia?); "
            "Assumption 1 cannot be checked"
        )
    return B


def _estimate(
    input_matrices: BatchInputMatrix, workspace: Workspace, n: int, seed: int, refine_starts: int, chunk: int
) -> BBounds:
    m, k = workspace.m, max(refine_starts, 1)
    rng = np.random.default_rng(seed)
    low, high = _Best(k, m), _Best(k, m)  # smallest λ_min and largest λ_max (as -λ_max)
    n_nonpos = n_nonneg = 0
    started = time.perf_counter()
    for start in range(0, n, chunk):
        Q = workspace.sample(min(chunk, n - start), rng)
        lam = symmetric_part_eigenvalues(_finite_B(input_matrices(Q), Q))  # (N, m) ascending
        low.push(lam[:, 0], Q)
        high.push(-lam[:, -1], Q)
        n_nonpos += int(np.count_nonzero(lam[:, 0] <= 0.0))
        n_nonneg += int(np.count_nonzero(lam[:, -1] >= 0.0))
    rate = n / max(time.perf_counter() - started, 1e-12)
    eig_min, eig_max = float(low.values[0]), float(-high.values[0])
    argmin_eig, argmax_eig = low.q[0].copy(), high.q[0].copy()
    definite = "positive" if n_nonpos == 0 else "negative" if n_nonneg == 0 else "indefinite"
    refine: dict[str, Any] = {
        "optimizer": BOUNDS_DEFAULTS["optimizer"],
        "options": dict(BOUNDS_DEFAULTS["optimizer_options"]),
        "starts": refine_starts,
        "evaluations": 0,
    }
    t_refine = time.perf_counter()
    sign: int | None = None
    b_sampled = b_refined = None
    argmin_q = argmin_eig
    b_upper_sampled = b_upper = max(abs(eig_min), abs(eig_max))
    if definite != "indefinite":
        s = 1.0 if definite == "positive" else -1.0
        sign = int(s)
        # "near": the |eigenvalue| closest to 0 (λ_min if positive, -λ_max if negative); "far": the largest
        near, far = (low, high) if sign == 1 else (high, low)
        i_near, i_far = (0, -1) if sign == 1 else (-1, 0)
        box = list(zip(workspace.lower, workspace.upper, strict=True))

        def eig(q: FloatArray, i: int) -> float:
            return float(symmetric_part_eigenvalues(input_matrices(q[None, :]))[0, i])

        b_sampled, b_upper_sampled = float(near.values[0]), float(-far.values[0])
        b_refined, argmin_q, nfev_near = _refine(lambda q: s * eig(q, i_near), near, refine_starts, box)
        neg_upper, _, nfev_far = _refine(lambda q: -s * eig(q, i_far), far, refine_starts, box)
        b_upper = -neg_upper
        refine["evaluations"] = nfev_near + nfev_far
        if b_refined <= 0.0:  # the local search crossed zero: not definite after all
            if sign == 1:
                eig_min, argmin_eig = b_refined, argmin_q
            else:
                eig_max, argmax_eig = -b_refined, argmin_q
            definite, sign, b_sampled, b_refined = "indefinite", None, None, None
            argmin_q = argmin_eig
    refine["wall_time_s"] = time.perf_counter() - t_refine
    return BBounds(
        definite=definite,
        mu_sign=sign,
        b_lower_sampled=b_sampled,
        b_lower_refined=b_refined,
        argmin_q=np.asarray(argmin_q, dtype=np.float64),
        b_upper_sampled=b_upper_sampled,
        b_upper=float(b_upper),
        eig_min=eig_min,
        eig_max=eig_max,
        argmin_eig_q=argmin_eig,
        argmax_eig_q=argmax_eig,
        samples=n,
        seed=int(seed),
        rate_per_s=rate,
        refine=refine,
        workspace=workspace,
    )


def _refine(
    objective: Callable[[FloatArray], float], best: _Best, starts: int, box: list[tuple[float, float]]
) -> tuple[float, FloatArray, int]:
    """Minimise ``objective`` in ``box`` from the first ``starts`` samples of ``best``.

    Returns (value, argmin, evaluations); never worse than the best sample.
    """
    from scipy.optimize import minimize  # imported here: it costs 0.3 s, and only refinement needs it

    value, arg = float(best.values[0]), best.q[0].copy()
    lo, hi = np.array(box).T
    nfev = 0
    for q0 in best.q[:starts]:
        res = minimize(
            objective, q0, method=BOUNDS_DEFAULTS["optimizer"], bounds=box, options=BOUNDS_DEFAULTS["optimizer_options"]
        )
        nfev += int(res.nfev)
        if float(res.fun) < value:
            value, arg = float(res.fun), np.clip(np.asarray(res.x, dtype=np.float64), lo, hi)
    return value, arg, nfev


def robot_b_bounds(
    *,
    robot: RobotModel,
    samples: int = BOUNDS_DEFAULTS["samples"],
    seed: int = BOUNDS_DEFAULTS["seed"],
    ranges: Mapping[str, tuple[float, float]] | None = None,
    refine_starts: int = BOUNDS_DEFAULTS["refine_starts"],
) -> BBounds:
    """:func:`estimate_b_bounds` for a Pinocchio robot: B = M⁻¹(q) over its :func:`robot_workspace`."""
    return estimate_b_bounds(
        input_matrices=robot_input_matrices(robot),
        workspace=robot_workspace(robot, ranges=ranges),
        samples=samples,
        seed=seed,
        refine_starts=refine_starts,
    )
