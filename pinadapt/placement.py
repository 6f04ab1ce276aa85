"""Where the RBF nodes go: the default networks of the controller.

The paper gives no centres, widths or node counts (NOTES.md). pinadapt's
default places nodes in the *tube of the desired trajectory*: the steady
state lies on x = y_d(t), and a tube keeps the node count independent of
the number of joints m, where a grid over the 2m-dimensional state would
need n^(2m) nodes.

* The tube: x = x_d(t) + δ with |δ_k| <= ρ_k = w·span_k, where span_k is
  the range of input k over the trajectory (at least ``min_span_position``
  rad or ``min_span_velocity`` rad/s) and w = ``width_fraction``. It is the
  operating region Ω over which :mod:`pinadapt.approximation` estimates ψ_f
  and ψ_μ (``Networks.tube_radius``).
* f̂ (47a): ``n_f`` nodes spread over the tube by a scrambled Sobol
  sequence (seed ``seed``) in (t, δ), t over one period and δ over
  ``spread``·ρ; one shared layer for all m outputs. A node's activation halves
  at the mean spacing span/n_f^(1/2m) per input. Measured on the two-link
  arm (held-out ψ_f over the tube): 164 rad/s² with 25 nodes on the path
  x_d(t_j) (``f_placement="path"``), 25.8 with 256 Sobol nodes, 13.4 with
  512: nodes on a curve cannot follow f across the tube.
* μ̂: :class:`~pinadapt.networks.StructuredMu` (Remark 5) by default, with
  b̂_ij on the joint positions only (for an arm B = M⁻¹(q) depends on q;
  this is structural knowledge, not model knowledge). For m <= ``grid_max_dof``
  (2) the b̂ nodes form a grid over the box that holds the trajectory's q
  range ± the tube half-width w·span_k (the region ψ_μ is estimated over,
  :mod:`pinadapt.approximation`), ``n_b_grid`` points per axis plus one
  more spacing beyond each edge, so the fit does not sag at the border; a
  node's activation halves at one spacing. Measured on the two-link arm:
  ψ_μ = 0.03 with the grid, 5.9 with 15 nodes along the path (nodes on a
  line cannot follow B across it). For larger m a grid needs n^m nodes and
  ``n_b`` nodes go at q_d(t_j) instead. Or :class:`~pinadapt.networks.DirectMu` on X = [x, y_d] with
  ``n_mu`` nodes at [x_d(t_j), x_d(t_j)].
* Path widths (``f_placement="path"``, b̂ tube, direct μ̂): σ_k =
  sqrt(ln 2/π) / (w·span_k), so a node's activation halves at w·span_k.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from pinadapt._validate import positive
from pinadapt.errors import DesignConstantError
from pinadapt.networks import DirectMu, Networks, RBFLayer, StructuredMu, grid_centres, width_for_spacing
from pinadapt.trajectory import Trajectory, sample_many

FloatArray = NDArray[np.float64]

#: Defaults of :func:`default_networks` (printed with every result).
DEFAULTS: dict[str, Any] = {
    "mu_kind": "structured",
    "f_placement": "tube",
    "n_f": 256,
    "spread": 1.2,
    "seed": 0,
    "n_b": 15,
    "n_b_grid": 9,
    "grid_max_dof": 2,
    "n_mu": 25,
    "width_fraction": 0.25,
    "min_span_position": 0.2,
    "min_span_velocity": 0.5,
}


def trajectory_span(trajectory: Trajectory, t_span: float | None = None) -> float:
    """The time span [s] the nodes are spread over: ``t_span``, else the trajectory's period or duration."""
    if t_span is not None:
        return positive(t_span, "t_span")
    for attr in ("period", "duration"):
        value = getattr(trajectory, attr, None)
        if value is not None:
            return positive(float(value), attr)
    raise DesignConstantError("t_span", None, "given for a trajectory with no period or duration")


def trajectory_states(trajectory: Trajectory, n: int, t_span: float) -> FloatArray:
    """x_d(t_j) = [q_d1, q̇_d1, ..., q_dm, q̇_dm] at n instants over [0, t_span), shape (n, 2m)."""
    return trajectory_states_at(trajectory, np.linspace(0.0, t_span, int(n), endpoint=False))


def default_networks(
    trajectory: Trajectory,
    *,
    t_span: float | None = None,
    mu_kind: str = DEFAULTS["mu_kind"],
    f_placement: str = DEFAULTS["f_placement"],
    n_f: int = DEFAULTS["n_f"],
    n_b: int = DEFAULTS["n_b"],
    n_b_grid: int = DEFAULTS["n_b_grid"],
    grid_max_dof: int = DEFAULTS["grid_max_dof"],
    n_mu: int = DEFAULTS["n_mu"],
    width_fraction: float = DEFAULTS["width_fraction"],
    min_span_position: float = DEFAULTS["min_span_position"],
    min_span_velocity: float = DEFAULTS["min_span_velocity"],
    spread: float = DEFAULTS["spread"],
    seed: int = DEFAULTS["seed"],
) -> Networks:
    """The default networks for an arm following ``trajectory`` (see the module docstring).

    Args:
        trajectory: y_d(t) with m outputs and order >= 2.
        t_span: time span for the nodes [s]; default the trajectory's period.
        mu_kind: ``"structured"`` (Remark 5) or ``"direct"`` (47b on X).
        f_placement: ``"tube"`` (Sobol over the tube, default) or ``"path"`` (on x_d(t_j)).
        n_f, n_b, n_mu: node counts of f̂, each b̂_ij (tube), and direct μ̂.
        n_b_grid: grid points per axis of b̂ over the q box (m <= grid_max_dof).
        grid_max_dof: the largest m that gets a grid for b̂.
        width_fraction: w, the half-activation distance as a fraction of the span.
        min_span_position, min_span_velocity: floors of span_k [rad], [rad/s].
        spread: how far beyond the tube the f̂ nodes reach, in units of ρ.
        seed: seed of the scrambled Sobol sequence.
    """
    if mu_kind not in ("structured", "direct"):
        raise DesignConstantError("mu_kind", mu_kind, "'structured' or 'direct'")
    if f_placement not in ("tube", "path"):
        raise DesignConstantError("f_placement", f_placement, "'tube' or 'path'")
    for name, value in (("n_f", n_f), ("n_b", n_b), ("n_mu", n_mu), ("n_b_grid", n_b_grid)):
        if int(value) < 1:
            raise DesignConstantError(name, value, ">= 1")
    w = positive(width_fraction, "width_fraction")
    span_t = trajectory_span(trajectory, t_span)
    m = trajectory.m
    floors = np.tile(
        [positive(min_span_position, "min_span_position"), positive(min_span_velocity, "min_span_velocity")], m
    )

    def widths(states: FloatArray, floor: FloatArray) -> FloatArray:
        span = np.maximum(states.max(axis=0) - states.min(axis=0), floor)
        return width_for_spacing(w * span)

    path = trajectory_states(trajectory, max(int(n_f), 200), span_t)
    radius = w * np.maximum(path.max(axis=0) - path.min(axis=0), floors)  # the tube ρ_k
    if f_placement == "tube":
        f_layer = _tube_layer(trajectory, span_t, radius * positive(spread, "spread"), int(n_f), int(seed))
    else:
        xs_f = trajectory_states(trajectory, n_f, span_t)
        f_layer = RBFLayer(xs_f, widths(xs_f, floors))
    mu: StructuredMu | DirectMu
    if mu_kind == "structured":
        pos = np.arange(0, 2 * m, 2)
        if m <= int(grid_max_dof) and int(n_b_grid) >= 2:
            q_path = trajectory_states(trajectory, max(n_f, 100), span_t)[:, pos]
            span_q = np.maximum(q_path.max(axis=0) - q_path.min(axis=0), floors[pos])
            lo = q_path.min(axis=0) - w * span_q  # the tube's q extent
            hi = q_path.max(axis=0) + w * span_q
            h = (hi - lo) / (int(n_b_grid) - 1)
            centres = grid_centres(lo - h, hi + h, int(n_b_grid) + 2)
            mu = StructuredMu(RBFLayer(centres, width_for_spacing(h), inputs=pos), m)
        else:
            qs = trajectory_states(trajectory, n_b, span_t)[:, pos]
            mu = StructuredMu(RBFLayer(qs, widths(qs, floors[pos]), inputs=pos), m)
    else:
        xs = trajectory_states(trajectory, n_mu, span_t)
        X = np.hstack([xs, xs])
        mu = DirectMu(RBFLayer(X, widths(X, np.concatenate([floors, floors]))))
    return Networks(f_layer, mu, tube_radius=radius)


def _tube_layer(trajectory: Trajectory, t_span: float, reach: FloatArray, n: int, seed: int) -> RBFLayer:
    """n nodes x_d(t) + δ, (t, δ) from a scrambled Sobol sequence, |δ_k| <= reach_k."""
    dim = reach.size
    with warnings.catch_warnings():  # Sobol prefers powers of two; other n are fine here
        warnings.simplefilter("ignore", UserWarning)
        u = qmc.Sobol(d=dim + 1, scramble=True, seed=seed).random(n)
    centres = trajectory_states_at(trajectory, u[:, 0] * t_span) + (2.0 * u[:, 1:] - 1.0) * reach
    span = np.maximum(centres.max(axis=0) - centres.min(axis=0), 1e-9)
    return RBFLayer(centres, width_for_spacing(span / n ** (1.0 / dim)))


def trajectory_states_at(trajectory: Trajectory, times: FloatArray) -> FloatArray:
    """x_d(t) = [q_d1, q̇_d1, ..., q_dm, q̇_dm] at the given times, shape (len(times), 2m)."""
    d = sample_many(trajectory, times)
    return d[:, :, :2].reshape(len(times), -1)
