"""Where the RBF nodes go: the default networks of the controller.

The paper gives no centres, widths or node counts. pinadapt's
default places nodes in the *tube of the desired trajectory*: the steady
state lies on x = y_d(t), and a tube keeps the node count independent of
the number of joints m, where a grid over the 2m-dimensional state would
need n^(2m) nodes.

* The tube: x = x_d(t) + δ with |δ_k| <= ρ_k = w·span_k, where span_k is
  the range of input k over the trajectory (at least ``min_span_position``
  rad or ``min_span_velocity`` rad/s) and w = ``width_fraction``. It is the
  operating region Ω over which :mod:`pinadapt.design.approximation` estimates ψ_f
  and ψ_μ (``Networks.tube_radius``).
* f̂ (47a): ``n_f`` nodes spread over the tube by a scrambled Sobol
  sequence (seed ``seed``) in (t, δ), t over one period and δ over
  ``spread``·ρ; one shared layer for all m outputs. A node's activation halves
  at the mean spacing span/n_f^(1/2m) per input. Measured on the two-link
  arm (held-out ψ_f over the tube): 164 rad/s² with 25 nodes on the path
  x_d(t_j) (``f_placement="path"``), 25.8 with 256 Sobol nodes, 13.4 with
  512: nodes on a curve cannot follow f across the tube.
* μ̂: :class:`~pinadapt.control.networks.StructuredMu` (Remark 5) by default, with
  b̂_ij on the joint positions only (for an arm B = M⁻¹(q) depends on q;
  this is structural knowledge, not model knowledge). For m <= ``grid_max_dof``
  (2) the b̂ nodes form a grid over the box that holds the trajectory's q
  range ± the tube half-width w·span_k (the region ψ_μ is estimated over,
  :mod:`pinadapt.design.approximation`), ``n_b_grid`` points per axis plus one
  more spacing beyond each edge, so the fit does not sag at the border; a
  node's activation halves at one spacing. Measured on the two-link arm:
  ψ_μ = 0.03 with the grid, 5.9 with 15 nodes along the path (nodes on a
  line cannot follow B across it). For larger m a grid needs n^m nodes, so
  (``b_placement="tube"``, the default for m > ``grid_max_dof``) ``n_b_tube``
  b̂ nodes are spread over the tube's q-part by a scrambled Sobol sequence in
  (t, δ_q), as f̂'s are, plus one constant node (:class:`~pinadapt.control.networks.RBFLayer`
  ``constant=True``); a node's activation halves at ``b_spacing_factor`` mean
  spacings span/n_b_tube^(1/m). ``b_placement="path"`` puts ``n_b`` nodes
  at q_d(t_j) (the earlier rule). Measured (held-out ψ_μ over the default
  tube, w = 0.1; README "Other arms"): UR5 0.0035 with 256 Sobol nodes and
  the constant node, 0.024 without it, 144 with 15 path nodes; Panda 0.040,
  0.088 and 374 (b̲/3 = 0.072). The constant node carries the mean of an M⁻¹
  entry (up to 60 on UR5's wrist, 230 on Panda's). Weights: m(m+1)/2 pairs ×
  (n_b_tube + 1), UR5 5397, Panda 7196; f̂ has m × n_f.
  Or :class:`~pinadapt.control.networks.DirectMu` on X = [x, y_d] with
  ``n_mu`` nodes at [x_d(t_j), x_d(t_j)].
* The tube width: w = ``width_fraction``, default 0.25 for m <= 2 and 0.1
  for m > 2 (``width_fraction=None``). Over a 25% tube the b̂ fit misses
  b̲/3 on Panda (ψ_μ = 0.33) and leaves UR5 little slack (0.061 against
  0.070); the closed loops stay inside the narrower tube after the first
  30 ms (README "Other arms").
* Path widths (``f_placement="path"``, ``b_placement="path"``, direct μ̂): σ_k =
  sqrt(ln 2/π) / (w·span_k), so a node's activation halves at w·span_k.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive
from pinadapt.control.networks import DirectMu, Networks, RBFLayer, StructuredMu, grid_centres, width_for_spacing
from pinadapt.errors import DesignConstantError
from pinadapt.trajectories.base import Trajectory, sample_many

FloatArray = NDArray[np.float64]

#: Tube width w by number of joints (``width_fraction=None``), see the module docstring.
WIDTH_FRACTION = {"m<=2": 0.25, "m>2": 0.1}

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
    "b_placement": "grid for m <= grid_max_dof, else tube",
    "n_b_tube": 256,
    "b_spacing_factor": 2.0,
    "n_mu": 25,
    "width_fraction": "0.25 for m <= 2, else 0.1",
    "min_span_position": 0.2,
    "min_span_velocity": 0.5,
}


def region_options(
    m: int, *, f_nodes: int | None = None, mu_nodes: int | None = None, width_fraction: float | None = None
) -> dict[str, Any]:
    """Keyword arguments of :func:`default_networks` for the design-region options, None ones left out.

    The options ``pinadapt bounds`` and :func:`~pinadapt.design.auto.auto_design` take to make ψ smaller
    or the region narrower, by name:

    * ``f_nodes``: f̂'s node count ``n_f``;
    * ``mu_nodes``: b̂'s nodes: ``n_b_tube`` (the Sobol nodes over the tube, m > ``grid_max_dof``) or,
      for m <= ``grid_max_dof``, ``n_b_grid`` (grid points per axis);
    * ``width_fraction``: w, the tube's half-width as a fraction of each input's span (smaller: narrower).

    Raises:
        DesignConstantError: a count below 1 (2 for a grid), a width not positive.
    """
    out: dict[str, Any] = {}
    if f_nodes is not None:
        if int(f_nodes) != f_nodes or int(f_nodes) < 1:
            raise DesignConstantError("f_nodes", f_nodes, "a whole number >= 1")
        out["n_f"] = int(f_nodes)
    if mu_nodes is not None:
        grid = m <= int(DEFAULTS["grid_max_dof"])
        if int(mu_nodes) != mu_nodes or int(mu_nodes) < (2 if grid else 1):
            raise DesignConstantError("mu_nodes", mu_nodes, f"a whole number >= {2 if grid else 1}")
        out["n_b_grid" if grid else "n_b_tube"] = int(mu_nodes)
    if width_fraction is not None:
        out["width_fraction"] = positive(width_fraction, "width_fraction")
    return out


def resolved_defaults(m: int) -> dict[str, Any]:
    """:data:`DEFAULTS` with the rules that depend on m resolved (b_placement, width_fraction), for summaries."""
    out = dict(DEFAULTS)
    out["b_placement"] = "grid" if m <= DEFAULTS["grid_max_dof"] and DEFAULTS["n_b_grid"] >= 2 else "tube"
    out["width_fraction"] = WIDTH_FRACTION["m<=2" if m <= 2 else "m>2"]
    return out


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
    b_placement: str | None = None,
    n_b_tube: int = DEFAULTS["n_b_tube"],
    b_spacing_factor: float = DEFAULTS["b_spacing_factor"],
    n_mu: int = DEFAULTS["n_mu"],
    width_fraction: float | None = None,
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
        n_f, n_b, n_mu: node counts of f̂, each b̂_ij on the path, and direct μ̂.
        n_b_grid: grid points per axis of b̂ over the q box (m <= grid_max_dof).
        grid_max_dof: the largest m that gets a grid for b̂.
        b_placement: ``"grid"``, ``"tube"`` (Sobol over the q-tube plus a constant
            node) or ``"path"``; default grid for m <= grid_max_dof, else tube.
        n_b_tube: Gaussian b̂ nodes of the tube placement (one constant node more).
        b_spacing_factor: the tube placement's b̂ activation halves at this many mean spacings.
        width_fraction: w, the tube half-width (and path widths) as a fraction of the span;
            default 0.25 for m <= 2, 0.1 for m > 2 (:data:`WIDTH_FRACTION`).
        min_span_position, min_span_velocity: floors of span_k [rad], [rad/s].
        spread: how far beyond the tube the f̂ nodes reach, in units of ρ.
        seed: seed of the scrambled Sobol sequence.
    """
    if mu_kind not in ("structured", "direct"):
        raise DesignConstantError("mu_kind", mu_kind, "'structured' or 'direct'")
    if f_placement not in ("tube", "path"):
        raise DesignConstantError("f_placement", f_placement, "'tube' or 'path'")
    for name, value in (("n_f", n_f), ("n_b", n_b), ("n_mu", n_mu), ("n_b_grid", n_b_grid), ("n_b_tube", n_b_tube)):
        if int(value) < 1:
            raise DesignConstantError(name, value, ">= 1")
    m = trajectory.m
    if b_placement is None:
        b_placement = "grid" if m <= int(grid_max_dof) and int(n_b_grid) >= 2 else "tube"
    if b_placement not in ("grid", "tube", "path"):
        raise DesignConstantError("b_placement", b_placement, "'grid', 'tube' or 'path'")
    if b_placement == "grid" and int(n_b_grid) < 2:
        raise DesignConstantError("n_b_grid", n_b_grid, ">= 2 for the grid placement")
    if width_fraction is None:
        width_fraction = WIDTH_FRACTION["m<=2" if m <= 2 else "m>2"]
    w = positive(width_fraction, "width_fraction")
    span_t = trajectory_span(trajectory, t_span)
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
        if b_placement == "tube":
            reach = radius[pos] * positive(spread, "spread")
            factor = positive(b_spacing_factor, "b_spacing_factor")
            b_layer = _tube_layer(trajectory, span_t, reach, int(n_b_tube), int(seed), columns=pos, spacing=factor)
            mu = StructuredMu(b_layer, m)
        elif b_placement == "grid":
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


def _tube_layer(
    trajectory: Trajectory,
    t_span: float,
    reach: FloatArray,
    n: int,
    seed: int,
    *,
    columns: NDArray[np.intp] | None = None,
    spacing: float = 1.0,
) -> RBFLayer:
    """n nodes x_d(t) + δ, (t, δ) from a scrambled Sobol sequence, |δ_k| <= reach_k.

    A node's activation halves at ``spacing`` mean spacings. ``columns`` selects
    components of x (the positions, for b̂; one ``reach`` entry per column), and
    such a layer gets the constant node too.
    """
    from scipy.stats import qmc  # imported here: scipy.stats costs ~0.5 s, and only placement needs it

    dim = reach.size
    with warnings.catch_warnings():  # Sobol prefers powers of two; other n are fine here
        warnings.simplefilter("ignore", UserWarning)
        u = qmc.Sobol(d=dim + 1, scramble=True, seed=seed).random(n)
    states = trajectory_states_at(trajectory, u[:, 0] * t_span)
    if columns is not None:
        states = states[:, columns]
    centres = states + (2.0 * u[:, 1:] - 1.0) * reach
    span = np.maximum(centres.max(axis=0) - centres.min(axis=0), 1e-9)
    sigma = width_for_spacing(spacing * span / n ** (1.0 / dim))
    if columns is None:
        return RBFLayer(centres, sigma)
    return RBFLayer(centres, sigma, np.asarray(columns, dtype=np.intp), constant=True)


def trajectory_states_at(trajectory: Trajectory, times: FloatArray) -> FloatArray:
    """x_d(t) = [q_d1, q̇_d1, ..., q_dm, q̇_dm] at the given times, shape (len(times), 2m)."""
    d = sample_many(trajectory, times)
    return d[:, :, :2].reshape(len(times), -1)
