"""ψ_f and ψ_μ of Assumption 5, estimated by an offline least-squares fit.

Assumption 5 asks for weights Θ with

    sup_{x ∈ Ω} |f_i(x) - f_i^a(x)| ≤ ψ_f                                  (25a)
    sup_{X ∈ Ω×Ω_d} |μ(X) - μ^a(X)| ≤ ψ_μ                                   (25b)

for the controller's networks. pinadapt fits the weights of a given
:class:`~pinadapt.control.networks.Networks` (by default the controller's
:func:`~pinadapt.design.placement.default_networks`) by linear least squares on
samples of the operating region, and reports the largest absolute residual
on a separate set of *held-out* samples. Least squares minimises the mean
square, not the sup of (24a-b), so the estimate is an upper estimate of the
optimal weights' error on the samples, and a sampled estimate of the sup.

**The operating region** (:class:`OperatingRegion`) is the tube that the
default networks were placed for: y_d = x_d(t) with t uniform over one
period, and x = y_d + δ with δ_k uniform in [-ρ_k, ρ_k], ρ_k the placement's
tube half-width w·span_k (``Networks.tube_radius``). The transient from rest
(e(0) = -y_d(0)) starts outside it.

**The ridge** of the least-squares fits is chosen by validation: each
candidate of ``ridge`` is fitted on 80% of the fit samples and scored by its
largest residual on the other 20% (the criterion is a sup, as ψ is); the
best is refitted on all fit samples. The held-out samples that give ψ take
no part in the choice. A ridge of 1e-8 per sample keeps wide Gaussians on the
two-link grid from overfitting its edge (ψ_μ = 0.069 without it, 0.017 with
1e-12); on UR5 and Panda, whose M⁻¹ entries reach 60-230, every ridge above 0
raises ψ_μ (UR5: 0.21 with 1e-8, 0.06 with 0), so no one value serves both.

**μ.** For an arm μ(X) = S_eᵀ B(q) S_e with S_e = S/‖S‖ (Lemma 1).

* Structured μ̂ (Remark 5, the default): each b̂_ij is fitted to the entry
  b_ij of ½(B+Bᵀ) over the sampled q; then d_μ = S_eᵀ D(q) S_e with
  D = ½(B+Bᵀ) - B̂, and sup over unit S_e of |d_μ| is the largest |eigenvalue|
  of D(q), computed exactly for every held-out q. No direction is sampled.
* Direct μ̂ (47b): μ(X) is fitted over samples of X = [x, y_d], S_e taken
  from S = A_S (x - y_d), which needs λ_i (``lambdas``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._atomic import atomic_file, json_text
from pinadapt._validate import as_array, positive
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks, StructuredMu
from pinadapt.design.placement import trajectory_span
from pinadapt.errors import DesignConstantError, ShapeError
from pinadapt.plant.base import Plant
from pinadapt.plant.bounds import symmetric_part_eigenvalues
from pinadapt.trajectories.base import Trajectory, sample_many

FloatArray = NDArray[np.float64]

#: Defaults of :func:`estimate_psi` (printed with every result).
#: The fewest fit samples: the validated ridge fits on part of them and checks on the rest.
MIN_FIT_SAMPLES = 10

PSI_DEFAULTS: dict[str, Any] = {
    "fit_samples": 5_000,  # at least MIN_FIT_SAMPLES
    "held_out_samples": 20_000,
    "seed": 0,
    "ridge": (1e-8, 1e-10, 1e-12, 0.0),
    "validation_fraction": 0.2,
}

Ridge = float | tuple[float, ...]


def ridge_lstsq(Z: FloatArray, Y: FloatArray, ridge: float) -> FloatArray:
    """argmin_W ‖Z W - Y‖² + ridge·N‖W‖², N = len(Z): the least-squares fit with a small ridge.

    Plain least squares overfits the nodes at the edge of the region (large
    weights of opposite sign), which shows in the *held-out* maximum error;
    a ridge of 1e-8 per sample removes that without changing the fit inside.
    ``ridge = 0`` is plain least squares (exact for a representable plant).
    """
    if ridge <= 0.0:
        return np.asarray(np.linalg.lstsq(Z, Y, rcond=None)[0], dtype=np.float64)
    n = Z.shape[1]
    A = Z.T @ Z + ridge * Z.shape[0] * np.eye(n)
    return np.asarray(np.linalg.solve(A, Z.T @ Y), dtype=np.float64)


def validated_ridge(
    Z: FloatArray, Y: FloatArray, candidates: Ridge, score: Any, fraction: float = PSI_DEFAULTS["validation_fraction"]
) -> tuple[FloatArray, float]:
    """Weights of :func:`ridge_lstsq` with the candidate ridge that validates best, and that ridge.

    Args:
        Z: features, shape (N, l). Y: targets, shape (N, k).
        candidates: one ridge (used as given) or several to choose from.
        score: (weights, rows) -> the largest residual on those rows of (Z, Y); the smallest wins.
        fraction: share of the rows held back to score the candidates (the last rows).
    """
    options = (float(candidates),) if isinstance(candidates, (int, float)) else tuple(float(c) for c in candidates)
    if not options or any(not (math.isfinite(c) and c >= 0.0) for c in options):
        raise DesignConstantError("ridge", list(options), "one or more finite values >= 0")
    if len(options) == 1:
        return ridge_lstsq(Z, Y, options[0]), options[0]
    n_val = max(1, round(fraction * Z.shape[0]))
    train, val = slice(0, Z.shape[0] - n_val), slice(Z.shape[0] - n_val, None)
    errors = [score(ridge_lstsq(Z[train], Y[train], c), val) for c in options]
    best = options[int(np.argmin(errors))]
    return ridge_lstsq(Z, Y, best), best


@dataclass(frozen=True)
class OperatingRegion:
    """Ω × Ω_d: the tube of half-widths ``radius`` around a desired trajectory.

    Args:
        trajectory: y_d(t) of an arm (order >= 2).
        t_span: the time span [s] y_d is sampled over (one period).
        radius: ρ_k, shape (2m,) in x order [rad, rad/s].
    """

    trajectory: Trajectory
    t_span: float
    radius: FloatArray

    def __post_init__(self) -> None:
        positive(self.t_span, "t_span")
        rad = as_array(self.radius, (2 * self.trajectory.m,), "radius")
        if np.any(rad < 0):
            raise DesignConstantError("radius", rad.tolist(), ">= 0 for every component")
        object.__setattr__(self, "radius", rad)

    @classmethod
    def around(
        cls, trajectory: Trajectory, networks: Networks, *, t_span: float | None = None, scale: float = 1.0
    ) -> OperatingRegion:
        """The tube the networks were placed for: ρ_k = ``scale`` × ``networks.tube_radius``.

        For networks without a tube (user layouts), ρ_k is the half-activation
        distance of f̂'s nodes along input k.
        """
        if networks.tube_radius is not None:
            radius = as_array(networks.tube_radius, (2 * trajectory.m,), "networks.tube_radius")
            return cls(trajectory, trajectory_span(trajectory, t_span), positive(scale, "scale") * radius)
        layer = networks.f_layer
        r = 2 * trajectory.m
        if layer.inputs.tolist() != list(range(r)):
            raise DesignConstantError("networks.f_layer.inputs", layer.inputs.tolist(), f"all of x, 0..{r - 1}")
        half = np.sqrt(np.log(2.0) / np.pi) / np.maximum(layer.sigma, 1e-300)  # exp(-π σ² ρ²) = 1/2
        return cls(trajectory, trajectory_span(trajectory, t_span), positive(scale, "scale") * half)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """n samples (x, y_d), each shape (n, 2m) in x order [rad, rad/s]."""
        ts = rng.uniform(0.0, self.t_span, int(n))
        y_d = sample_many(self.trajectory, ts)[:, :, :2].reshape(int(n), -1)
        return y_d + rng.uniform(-1.0, 1.0, y_d.shape) * self.radius, y_d

    def describe(self) -> dict[str, Any]:
        """Plain data: the trajectory, the time span and the tube's half-widths."""
        return {
            "kind": "tube around the desired trajectory",
            "t_span_s": self.t_span,
            "radius_x_order": self.radius.tolist(),
            "trajectory": self.trajectory.describe(),
        }


@dataclass(frozen=True)
class ApproximationFit:
    """Fitted weights and the held-out error bounds of (25a-b).

    Attributes:
        psi_f: max over outputs and held-out samples of |f_i - f̂_i| [rad/s²].
        psi_f_per_output: the same per output, shape (m,).
        psi_mu: max over held-out samples (and, structured, all unit S_e) of |μ - μ̂|.
        rms_f, rms_mu: held-out RMS errors (for comparison).
        theta_f: Θ_f, shape (m, l_f). theta_0: θ_0, shape (l_0,).
        mu_kind: ``"structured"`` or ``"direct"``.
        fit_samples, held_out_samples, seed: the sample counts and the RNG seed.
        region: the operating region sampled.
        ridge: the ridge candidates offered; ridge_f, ridge_mu: the ones chosen by validation.
    """

    psi_f: float
    psi_f_per_output: FloatArray
    psi_mu: float
    rms_f: float
    rms_mu: float
    theta_f: FloatArray
    theta_0: FloatArray
    mu_kind: str
    fit_samples: int
    held_out_samples: int
    seed: int
    region: OperatingRegion
    ridge: Ridge = PSI_DEFAULTS["ridge"]
    ridge_f: float = 0.0
    ridge_mu: float = 0.0

    @property
    def weights(self) -> FloatArray:
        """θ = [vec(Θ_f), θ_0] in the controller's layout (a warm start; the default start is zero)."""
        return np.concatenate([self.theta_f.ravel(), self.theta_0])

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready), without the weights."""
        return {
            "psi_f": self.psi_f,
            "psi_f_per_output": self.psi_f_per_output.tolist(),
            "psi_mu": self.psi_mu,
            "rms_f_held_out": self.rms_f,
            "rms_mu_held_out": self.rms_mu,
            "mu_kind": self.mu_kind,
            "fit_samples": self.fit_samples,
            "held_out_samples": self.held_out_samples,
            "seed": self.seed,
            "ridge_candidates": list(np.atleast_1d(self.ridge).tolist()),
            "ridge_f": self.ridge_f,
            "ridge_mu": self.ridge_mu,
            "theta_f_sq_sum": float(np.sum(self.theta_f**2)),  # Σ θ_f², for V(0) of (57) from zero weights
            "theta_0_sq_sum": float(np.sum(self.theta_0**2)),
            "method": "linear least squares with a ridge (ridge_lstsq), the ridge chosen by the largest residual on "
            f"{PSI_DEFAULTS['validation_fraction']:.0%} of the fit samples; psi = max |residual| on held-out samples",
            "region": self.region.describe(),
        }


def plant_f_and_B(plant: Plant, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """f(x) (N, m) [rad/s²] and B(x) (N, m, m) from q̈ = forward_dynamics(q, q̇, τ) for x shape (N, 2m).

    f = q̈(τ = 0); column j of B is q̈(τ = e_j) - f (q̈ is affine in τ, (1)).
    """
    n, m = x.shape[0], plant.m
    if x.shape != (n, 2 * m):
        raise ShapeError("x", tuple(x.shape), (n, 2 * m))
    eye, zero = np.eye(m), np.zeros(m)
    f = np.empty((n, m))
    B = np.empty((n, m, m))
    for k in range(n):
        q, qd = x[k, 0::2], x[k, 1::2]
        f[k] = plant.forward_dynamics(q, qd, zero)
        for j in range(m):
            B[k, :, j] = plant.forward_dynamics(q, qd, eye[j]) - f[k]
    return f, B


def estimate_psi(
    *,
    plant: Plant,
    networks: Networks,
    region: OperatingRegion,
    fit_samples: int = PSI_DEFAULTS["fit_samples"],
    held_out_samples: int = PSI_DEFAULTS["held_out_samples"],
    seed: int = PSI_DEFAULTS["seed"],
    lambdas: ArrayLike | None = None,
    ridge: Ridge = PSI_DEFAULTS["ridge"],
) -> ApproximationFit:
    """Fit the networks' weights to the plant on ``region`` and bound the held-out errors (25a-b).

    Args:
        plant: the arm (only used offline, here).
        networks: the controller's network layout.
        region: the operating region Ω × Ω_d (:meth:`OperatingRegion.around`).
        fit_samples, held_out_samples: sample counts of the fit and of the held-out check.
        seed: seed of ``numpy.random.default_rng`` (fit and held-out sets are independent draws).
        lambdas: λ_i, shape (m,) or scalar [1/s]; needed only for direct μ̂ (S_e depends on λ).
        ridge: ridge per sample of the least-squares fits (:func:`ridge_lstsq`): one value,
            or candidates chosen by validation (:func:`validated_ridge`).
    """
    m = plant.m
    if region.trajectory.m != m:
        raise DesignConstantError("region.trajectory.m", region.trajectory.m, f"= plant dof {m}")
    n_fit, n_test = int(fit_samples), int(held_out_samples)
    for name, value, least in (("fit_samples", n_fit, MIN_FIT_SAMPLES), ("held_out_samples", n_test, 1)):
        if value < least:  # the validated ridge splits the fit samples in two: each part needs rows
            raise DesignConstantError(name, value, f">= {least}")
    rng = np.random.default_rng(int(seed))
    x_fit, yd_fit = region.sample(n_fit, rng)
    x_test, yd_test = region.sample(n_test, rng)
    f_fit, B_fit = plant_f_and_B(plant, x_fit)
    f_test, B_test = plant_f_and_B(plant, x_test)

    # f̂ (47a): one shared layer, Θ_f (m, l_f)
    Z_f = networks.f_layer.features_batch(x_fit)
    W_f, ridge_f = validated_ridge(Z_f, f_fit, ridge, lambda W, rows: float(np.abs(f_fit[rows] - Z_f[rows] @ W).max()))
    theta_f = W_f.T
    d_f = f_test - networks.f_layer.features_batch(x_test) @ theta_f.T
    psi_f_out = np.abs(d_f).max(axis=0)

    mu = networks.mu
    if isinstance(mu, StructuredMu):
        theta_0, d_mu, ridge_mu = _fit_structured(mu, x_fit, B_fit, x_test, B_test, ridge)
    else:
        if lambdas is None:
            raise DesignConstantError("lambdas", None, "given for direct μ̂ (S_e = S/‖S‖ depends on λ)")
        A_S = _metric_matrix(m, lambdas)
        theta_0, d_mu, ridge_mu = _fit_direct(mu.layer, A_S, (x_fit, yd_fit, B_fit), (x_test, yd_test, B_test), ridge)
    return ApproximationFit(
        psi_f=float(psi_f_out.max()),
        psi_f_per_output=psi_f_out,
        psi_mu=float(np.abs(d_mu).max()),
        rms_f=float(np.sqrt(np.mean(d_f**2))),
        rms_mu=float(np.sqrt(np.mean(d_mu**2))),
        theta_f=theta_f,
        theta_0=theta_0,
        mu_kind=mu.kind,
        fit_samples=n_fit,
        held_out_samples=n_test,
        seed=int(seed),
        region=region,
        ridge=ridge,
        ridge_f=ridge_f,
        ridge_mu=ridge_mu,
    )


def _fit_structured(
    mu: StructuredMu, x_fit: FloatArray, B_fit: FloatArray, x_test: FloatArray, B_test: FloatArray, ridge: Ridge
) -> tuple[FloatArray, FloatArray, float]:
    """Fit b̂_ij to ½(B+Bᵀ)_ij; d_μ on held-out q: the largest |eigenvalue| of ½(B+Bᵀ) - B̂ (sup over unit S_e)."""
    iu, ju = np.triu_indices(mu.m)
    sym_fit = 0.5 * (B_fit + np.swapaxes(B_fit, 1, 2))
    Z = mu.layer.features_batch(x_fit)

    def sup_error(W: FloatArray, B_sym: FloatArray, features: FloatArray) -> FloatArray:
        D = B_sym.copy()
        D[:, iu, ju] -= features @ W
        D[:, ju, iu] = D[:, iu, ju]
        lam = symmetric_part_eigenvalues(D)
        return np.maximum(np.abs(lam[:, 0]), np.abs(lam[:, -1]))

    W, chosen = validated_ridge(
        Z, sym_fit[:, iu, ju], ridge, lambda W, rows: float(sup_error(W, sym_fit[rows], Z[rows]).max())
    )  # W: (l, pairs)
    theta_0 = np.asarray(W.T.ravel(), dtype=np.float64)  # block (i, j) = weights of b̂_ij, the layout of StructuredMu
    D_test = 0.5 * (B_test + np.swapaxes(B_test, 1, 2))
    return theta_0, sup_error(W, D_test, mu.layer.features_batch(x_test)), chosen


def _fit_direct(
    layer: Any, A_S: FloatArray, fit: tuple[FloatArray, ...], test: tuple[FloatArray, ...], ridge: Ridge
) -> tuple[FloatArray, FloatArray, float]:
    """Fit μ̂(X) = θ_0ᵀ ζ_0(X) to μ(X) = S_eᵀ B S_e over samples of X = [x, y_d]; residuals on the test set."""

    def mu_and_X(x: FloatArray, y_d: FloatArray, B: FloatArray) -> tuple[FloatArray, FloatArray]:
        S = (x - y_d) @ A_S.T
        S_e = S / np.maximum(np.linalg.norm(S, axis=1, keepdims=True), 1e-300)
        return np.einsum("ni,nij,nj->n", S_e, B, S_e), np.hstack([x, y_d])

    mu_fit, X_fit = mu_and_X(*fit)
    mu_test, X_test = mu_and_X(*test)
    Z = layer.features_batch(X_fit)
    theta_0, chosen = validated_ridge(Z, mu_fit, ridge, lambda w, rows: float(np.abs(mu_fit[rows] - Z[rows] @ w).max()))
    return theta_0, np.asarray(mu_test - layer.features_batch(X_test) @ theta_0, dtype=np.float64), chosen


def _metric_matrix(m: int, lambdas: ArrayLike) -> FloatArray:
    from pinadapt.control.error_metric import ErrorMetric

    lam = np.broadcast_to(np.asarray(lambdas, dtype=np.float64), (m,))
    return np.asarray(ErrorMetric(OutputLayout.manipulator(m), lam).A_S)


def save_weights(path: str | Path, fit: ApproximationFit, networks: Networks) -> Path:
    """Write the fitted θ (controller layout) with its provenance to ``path`` (.npz), atomically.

    Keys: ``weights`` (θ = [vec(Θ_f), θ_0]), ``theta_f`` (m, l_f), ``theta_0`` (l_0,), ``info`` (JSON).
    """
    p = Path(path)
    info = {**fit.to_dict(), "networks": networks.describe(), "layout": "weights = [Theta_f.ravel(), theta_0]"}
    with atomic_file(p, "wb") as fh:
        np.savez(
            fh,
            weights=fit.weights,
            theta_f=fit.theta_f,
            theta_0=fit.theta_0,
            info=np.array(json_text(info, indent=None)),
        )
    return p


def load_weights(path: str | Path, *, n_weights: int) -> FloatArray:
    """θ from a file of :func:`save_weights`, checked against the controller's ``n_weights``.

    Pass it as ``weights0`` to :func:`~pinadapt.sim.simulate.simulate` for a warm start.
    """
    with np.load(path, allow_pickle=False) as data:
        weights = np.asarray(data["weights"], dtype=np.float64)
    if weights.shape != (int(n_weights),) or not np.all(np.isfinite(weights)):
        raise ShapeError(f"weights in {path}", tuple(weights.shape), (int(n_weights),))
    return weights
