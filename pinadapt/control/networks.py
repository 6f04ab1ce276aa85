"""One-layer Gaussian RBF networks for f̂ (47a) and μ̂ (47b).

Basis function (Section 4), with a width σ_k per input dimension (the paper's
scalar σ is the special case σ_k = σ):

    ζ_j(z) = exp(-π Σ_k σ_k² (z_k - ξ_jk)²)

* f̂_i(x) = Σ_j θ_ij ζ_j(x)                                           (47a)
  All m outputs share one layer of l_f centres; weights Θ_f: shape (m, l_f).
* μ̂(X) = Σ_j θ_0j ζ_0j(X), X = [x, y_d]                              (47b)
  :class:`DirectMu`: a layer on X (2r inputs), weights shape (l_0,).
* μ̂ = Σ_{i,j} S_ei S_ej b̂_ij(x), S_e = S/‖S‖                          (Remark 5, (81)-(82))
  :class:`StructuredMu`: b̂_ij = Θ_ijᵀ ζ(x) with one shared layer; only the
  symmetric part of B enters μ (SᵀBS = Sᵀ ½(B+Bᵀ) S), so b̂_ij = b̂_ji and
  the regressor is ζ_0(X) = [c_ij S_ei S_ej ζ(x)]_{i<=j}, c_ii = 1, c_ij = 2.
  Weights shape (m(m+1)/2 · l,).

A layer reads only the input components listed in ``inputs`` (indices into
x, or into X for :class:`DirectMu`), so b̂_ij may depend on positions only.
A layer may add one constant node ζ = 1 (``constant=True``): the limit of a
Gaussian of width σ = 0, so the network is still of the form (22a). It carries
the mean of the function (an arm's M⁻¹ entries reach 60-230 on wrist joints
that vary by a few units over the tube), which Gaussians alone represent
only with large weights of opposite sign.
All weights start at zero: the plant is unknown.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import DesignConstantError, ShapeError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class RBFLayer:
    """A layer of l Gaussian nodes over selected inputs.

    Args:
        centres: ξ_j, shape (l, n), in the units of the selected inputs.
        sigma: σ_k, shape (n,) or scalar, in 1/(input unit).
        inputs: indices of the n inputs used, into the vector the layer is
            evaluated on; default ``range(n)``.
        constant: append one constant node ζ_l = 1 after the Gaussians (its
            centre and width are not listed in ``centres`` and ``sigma``).
    """

    centres: FloatArray
    sigma: FloatArray
    inputs: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    constant: bool = False
    _scaled_centres: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.centres, dtype=np.float64)
        if c.ndim != 2 or c.shape[0] < 1 or c.shape[1] < 1:
            raise ShapeError("centres", tuple(c.shape), (-1, -1))
        n = c.shape[1]
        s = np.asarray(self.sigma, dtype=np.float64)
        if s.ndim == 0:
            s = np.full(n, float(s))
        if s.shape != (n,):
            raise ShapeError("sigma", tuple(s.shape), (n,))
        if not np.all(np.isfinite(s)) or np.any(s < 0):
            raise DesignConstantError("sigma (RBF width)", s.tolist(), ">= 0 and finite")
        idx = np.asarray(self.inputs, dtype=np.intp)
        if idx.size == 0:
            idx = np.arange(n, dtype=np.intp)
        if idx.shape != (n,):
            raise ShapeError("inputs", tuple(idx.shape), (n,))
        for a in (c, s, idx):
            a.setflags(write=False)
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "sigma", s)
        object.__setattr__(self, "inputs", idx)
        sc = np.sqrt(np.pi) * s * c
        sc.setflags(write=False)
        object.__setattr__(self, "_scaled_centres", sc)

    @property
    def size(self) -> int:
        """Number of nodes l (the Gaussians, plus the constant node if there is one)."""
        return int(self.centres.shape[0]) + int(bool(self.constant))

    def features(self, z: FloatArray) -> FloatArray:
        """ζ(z), shape (l,), for one input vector z (all components; ``inputs`` selects)."""
        d = np.sqrt(np.pi) * self.sigma * z[self.inputs] - self._scaled_centres
        out = np.exp(-np.einsum("ij,ij->i", d, d))
        return np.append(out, 1.0) if self.constant else out

    def features_batch(self, Z: FloatArray) -> FloatArray:
        """ζ for many inputs: Z shape (N, dim) to shape (N, l)."""
        zs = np.sqrt(np.pi) * self.sigma * Z[:, self.inputs]
        sq = (
            np.einsum("ij,ij->i", zs, zs)[:, None]
            - 2.0 * zs @ self._scaled_centres.T
            + np.einsum("ij,ij->i", self._scaled_centres, self._scaled_centres)[None, :]
        )
        out = np.exp(-np.maximum(sq, 0.0))
        return np.hstack([out, np.ones((out.shape[0], 1))]) if self.constant else out

    def describe(self) -> dict[str, object]:
        """Plain-data description for summaries: node count, widths, inputs, centre box."""
        return {
            "nodes": self.size,
            "constant_node": bool(self.constant),
            "inputs": self.inputs.tolist(),
            "sigma": self.sigma.tolist(),
            "centre_min": self.centres.min(axis=0).tolist(),
            "centre_max": self.centres.max(axis=0).tolist(),
            "centres": self.centres.tolist(),
        }


class MuNetwork(Protocol):
    """The μ̂ approximator: μ̂ = θ_0ᵀ ζ_0(X) with a regressor ζ_0 (shape (l_0,))."""

    kind: str

    @property
    def n_weights(self) -> int:
        """l_0."""
        ...

    def regressor(self, x: FloatArray, y_d: FloatArray, S_e: FloatArray) -> FloatArray:
        """ζ_0(X) for x (r,), y_d (r,) in x order and the unit vector S_e (m,)."""
        ...

    def describe(self) -> dict[str, object]:
        """Plain-data description for summaries."""
        ...


@dataclass(frozen=True)
class DirectMu:
    """μ̂(X) = θ_0ᵀ ζ_0(X) on X = [x, y_d] (47b); ``layer.inputs`` index X (shape (2r,))."""

    layer: RBFLayer
    kind: str = "direct"

    @property
    def n_weights(self) -> int:
        return self.layer.size

    def regressor(self, x: FloatArray, y_d: FloatArray, S_e: FloatArray) -> FloatArray:
        return self.layer.features(np.concatenate([x, y_d]))

    def describe(self) -> dict[str, object]:
        return {"kind": self.kind, "weights": self.n_weights, "layer": self.layer.describe()}


@dataclass(frozen=True)
class StructuredMu:
    """μ̂ = Σ_ij S_ei S_ej b̂_ij(x) (Remark 5) with symmetric b̂_ij = Θ_ijᵀ ζ(x).

    Args:
        layer: the shared layer on x (``layer.inputs`` index x, shape (r,)).
        m: number of outputs.
    """

    layer: RBFLayer
    m: int
    kind: str = "structured"
    _iu: IntArray = field(init=False, repr=False, compare=False)
    _ju: IntArray = field(init=False, repr=False, compare=False)
    _c: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if int(self.m) < 1:
            raise DesignConstantError("m", self.m, ">= 1")
        iu, ju = np.triu_indices(int(self.m))
        object.__setattr__(self, "_iu", iu)
        object.__setattr__(self, "_ju", ju)
        object.__setattr__(self, "_c", np.where(iu == ju, 1.0, 2.0))

    @property
    def pairs(self) -> int:
        """Number of distinct b̂_ij, m(m+1)/2."""
        return int(self._iu.size)

    @property
    def n_weights(self) -> int:
        return self.pairs * self.layer.size

    def regressor(self, x: FloatArray, y_d: FloatArray, S_e: FloatArray) -> FloatArray:
        w = self._c * S_e[self._iu] * S_e[self._ju]
        return np.outer(w, self.layer.features(x)).ravel()

    def b_hat(self, x: FloatArray, theta_0: FloatArray) -> FloatArray:
        """The estimate B̂_sym(x) = [b̂_ij(x)], shape (m, m), from weights θ_0."""
        vals = theta_0.reshape(self.pairs, self.layer.size) @ self.layer.features(x)
        out = np.zeros((self.m, self.m))
        out[self._iu, self._ju] = vals
        out[self._ju, self._iu] = vals
        return out

    def describe(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "weights": self.n_weights,
            "pairs": self.pairs,
            "layer": self.layer.describe(),
        }


@dataclass(frozen=True)
class Networks:
    """The controller's network layout: f̂ layer (on x) and μ̂ network.

    Args:
        f_layer: layer shared by f̂_1..f̂_m, evaluated on x (shape (r,)).
        mu: :class:`StructuredMu` (default) or :class:`DirectMu`.
        tube_radius: half-widths ρ_k of the tube around the desired trajectory
            that the nodes were placed for, shape (r,) in x order; the operating
            region of :mod:`pinadapt.design.approximation`. None for user layouts.
    """

    f_layer: RBFLayer
    mu: DirectMu | StructuredMu
    tube_radius: FloatArray | None = None

    def describe(self) -> dict[str, object]:
        out: dict[str, object] = {"f": self.f_layer.describe(), "mu": self.mu.describe()}
        if self.tube_radius is not None:
            out["tube_radius_x_order"] = np.asarray(self.tube_radius).tolist()
        return out


def grid_centres(lower: ArrayLike, upper: ArrayLike, counts: ArrayLike) -> FloatArray:
    """Centres on a regular grid over the box [lower, upper]; counts nodes per axis.

    Returns shape (Π counts, n).
    """
    lo = np.atleast_1d(np.asarray(lower, dtype=np.float64))
    hi = as_array(upper, lo.shape, "upper")
    cnt = np.broadcast_to(np.asarray(counts, dtype=np.intp), lo.shape)
    axes = [
        np.linspace(a, b, int(c)) if c > 1 else np.array([(a + b) / 2]) for a, b, c in zip(lo, hi, cnt, strict=False)
    ]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in mesh], axis=1)


def width_for_spacing(spacing: ArrayLike, overlap: float = 0.5) -> FloatArray:
    """σ_k such that ζ falls to ``overlap`` at distance ``spacing`` along axis k.

    exp(-π σ² h²) = overlap  ⇒  σ = sqrt(-ln(overlap)/π) / h.
    """
    h = np.asarray(spacing, dtype=np.float64)
    return np.sqrt(-np.log(overlap) / np.pi) / np.maximum(h, 1e-12)
