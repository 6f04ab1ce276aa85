"""Where the RBF nodes go: the default networks of the controller.

The paper gives no centres, widths or node counts (NOTES.md). pinadapt's
default places nodes in the *tube of the desired trajectory*: the steady
state lies on x = y_d(t), and a tube keeps the node count independent of
the number of joints m, where a grid over the 2m-dimensional state would
need n^(2m) nodes.

* f̂ (47a): ``n_f`` nodes at the desired states x_d(t_j) = [q_d, q̇_d] per
  joint, t_j evenly spaced over one period (or the given span); one shared
  layer for all m outputs.
* μ̂: :class:`~pinadapt.networks.StructuredMu` (Remark 5) by default, with
  b̂_ij on the joint positions only (for an arm B = M⁻¹(q) depends on q;
  this is structural knowledge, not model knowledge): ``n_b`` nodes at
  q_d(t_j). Or :class:`~pinadapt.networks.DirectMu` on X = [x, y_d] with
  ``n_mu`` nodes at [x_d(t_j), x_d(t_j)].
* Widths: σ_k = sqrt(ln 2/π) / (w · span_k), so a node's activation falls
  to one half at a distance of w·span_k along input k, where span_k is the
  range of input k over the trajectory (at least ``min_span_position`` rad
  or ``min_span_velocity`` rad/s) and w = ``width_fraction``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive
from pinadapt.errors import DesignConstantError
from pinadapt.networks import DirectMu, Networks, RBFLayer, StructuredMu, width_for_spacing
from pinadapt.trajectory import Trajectory, sample_many

FloatArray = NDArray[np.float64]

#: Defaults of :func:`default_networks` (printed with every result).
DEFAULTS: dict[str, Any] = {
    "mu_kind": "structured",
    "n_f": 25,
    "n_b": 15,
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
    ts = np.linspace(0.0, t_span, int(n), endpoint=False)
    d = sample_many(trajectory, ts)  # (n, m, order+1)
    return d[:, :, :2].reshape(int(n), -1)


def default_networks(
    trajectory: Trajectory,
    *,
    t_span: float | None = None,
    mu_kind: str = DEFAULTS["mu_kind"],
    n_f: int = DEFAULTS["n_f"],
    n_b: int = DEFAULTS["n_b"],
    n_mu: int = DEFAULTS["n_mu"],
    width_fraction: float = DEFAULTS["width_fraction"],
    min_span_position: float = DEFAULTS["min_span_position"],
    min_span_velocity: float = DEFAULTS["min_span_velocity"],
) -> Networks:
    """The default networks for an arm following ``trajectory`` (see the module docstring).

    Args:
        trajectory: y_d(t) with m outputs and order >= 2.
        t_span: time span for the nodes [s]; default the trajectory's period.
        mu_kind: ``"structured"`` (Remark 5) or ``"direct"`` (47b on X).
        n_f, n_b, n_mu: node counts of f̂, each b̂_ij, and direct μ̂.
        width_fraction: w, the half-activation distance as a fraction of the span.
        min_span_position, min_span_velocity: floors of span_k [rad], [rad/s].
    """
    if mu_kind not in ("structured", "direct"):
        raise DesignConstantError("mu_kind", mu_kind, "'structured' or 'direct'")
    for name, value in (("n_f", n_f), ("n_b", n_b), ("n_mu", n_mu)):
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

    xs_f = trajectory_states(trajectory, n_f, span_t)
    f_layer = RBFLayer(xs_f, widths(xs_f, floors))
    mu: StructuredMu | DirectMu
    if mu_kind == "structured":
        pos = np.arange(0, 2 * m, 2)
        qs = trajectory_states(trajectory, n_b, span_t)[:, pos]
        mu = StructuredMu(RBFLayer(qs, widths(qs, floors[pos]), inputs=pos), m)
    else:
        xs = trajectory_states(trajectory, n_mu, span_t)
        X = np.hstack([xs, xs])
        mu = DirectMu(RBFLayer(X, widths(X, np.concatenate([floors, floors]))))
    return Networks(f_layer, mu)
