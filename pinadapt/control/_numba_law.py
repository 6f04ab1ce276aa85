"""The law (51)-(56) and the adaptive laws (54a-b), compiled with numba (private).

The same arithmetic as the numpy reference (:mod:`pinadapt.control.controller`,
:mod:`pinadapt.control.digital`, :mod:`pinadapt.control.gain_estimator`, :mod:`pinadapt.control.mu_step`),
written as loops over small arrays so that numba compiles one machine-code
function per entry point. The results agree with the reference to rounding
(sums are taken in another order, exp comes from another libm); tests check
agreement to 1e-12 on random inputs. The sampled-data step is in
:mod:`pinadapt.control._numba_loop`. Use both only through :mod:`pinadapt.control.kernels`,
which packs the arrays and falls back to the reference when numba is missing.

Array arguments (shapes, for m outputs, state size r, f̂ nodes l_f on n_f
inputs, μ̂ nodes l on n inputs, P = m(m+1)/2 pairs):

* ``x`` (r,), ``desired`` flat (m (r̄+1),), ``weights`` θ (m l_f + l_0,).
* ``A_S``, ``A_v`` (m, r): S (8) and v (10) as matrices; ``state_idx`` (r,),
  ``top_idx`` (m,): indices of y_d and y_d^(r) in the flat desired sample.
* RBF layer: ``a`` = √π σ (n,), ``idx`` inputs (n,), ``sc`` = √π σ ξ (l, n); a layer's
  constant node (``RBFLayer(constant=True)``) is a last row of NaN in ``sc``.
* ``pairs`` (P, 2) int (i <= j) and ``pc`` (P,): c_ii = 1, c_ij = 2.
* ``prm``: the scalars, at the ``P_*`` indices below; ``k_f`` (m,) the gains of (54a).
* ``law``: the tuple (A_S, A_v, state_idx, top_idx, f_a, f_idx, f_sc, mu_a,
  mu_idx, mu_sc, pairs, pc, default_dir, prm, k_f) (:func:`pinadapt.control.kernels.law_arrays`).
* ``out`` (4m + 8,): u, S, v, f̂ (m each), then ‖S‖, S_Φ, μ̂, ū, u_0, u', ρ
  and the μ̂ that (53) used (the order of ``ControlTerms``' scalar fields).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# prm indices (floats)
P_PHI, P_KS, P_SIGV, P_SIGF, P_DMU, P_BLO, P_PSIMU, P_DELTA, P_KMU, P_SIGMU, P_SIGN, P_T, P_KAPPA = range(13)
P_ESTEP, P_DUREF, P_MUKIND, P_LIMIT, P_HASEST, P_APPLY, P_BSAME, P_GBAR = range(13, 21)
N_PRM = 21
# history rows of the gain estimator: y^(r-1)(t_{k-1}), a_{k-2}, u over the last and the one before
H_TOP, H_A, H_U, H_U2 = range(4)


@njit(cache=True)
def features(z, a, idx, sc, out):
    """ζ_j(z) = exp(-Σ_k (a_k z_{idx_k} - sc_jk)²) into out (l,); a row of NaN in sc is the constant node ζ = 1."""
    n = idx.size
    for j in range(sc.shape[0]):
        if sc[j, 0] != sc[j, 0]:  # NaN: RBFLayer(constant=True)'s node (pinadapt.control.kernels._layer_arrays)
            out[j] = 1.0
            continue
        s = 0.0
        for k in range(n):
            d = a[k] * z[idx[k]] - sc[j, k]
            s += d * d
        out[j] = math.exp(-s)


@njit(cache=True)
def rho(mu_hat, b_lower, psi_mu, Delta):
    """ρ (56)."""
    a = abs(mu_hat)
    top = b_lower - psi_mu
    if a >= top:
        return 0.0
    if a <= top - Delta:
        return 1.0
    return (top - a) / Delta


@njit(cache=True)
def mu_rate_factor(mu, ubar, sigma_mu, sign, delta_mu, b_lower, psi_mu, Delta):
    """G(μ̂) of :func:`pinadapt.control.mu_step.mu_rate_factor`."""
    return (mu * ubar + rho(mu, b_lower, psi_mu, Delta) * sigma_mu * sign * abs(ubar) * (abs(mu) + 1.0)) / (
        mu * mu + delta_mu
    )


@njit(cache=True)
def implicit_mu_step(mu0, ubar, h, sigma_mu, sign, delta_mu, b_lower, psi_mu, Delta):
    """:func:`pinadapt.control.mu_step.implicit_mu_step` (Illinois regula falsi), tol 1e-12, 100 iterations."""
    tol = 1e-12
    if h <= 0.0 or ubar == 0.0:
        return mu0
    r0 = mu0 - mu0 - h * mu_rate_factor(mu0, ubar, sigma_mu, sign, delta_mu, b_lower, psi_mu, Delta)
    if r0 == 0.0:
        return mu0
    bound = abs(ubar) * ((1.0 + sigma_mu) / (2.0 * math.sqrt(delta_mu)) + sigma_mu / delta_mu)
    a, fa = mu0, r0
    b = mu0 + (h * bound if r0 < 0.0 else -h * bound) * 1.01
    fb = b - mu0 - h * mu_rate_factor(b, ubar, sigma_mu, sign, delta_mu, b_lower, psi_mu, Delta)
    if fa * fb > 0.0:
        return mu0
    scale = max(1.0, abs(mu0), abs(b))
    for _ in range(100):
        den = fb - fa
        c = b - fb * (b - a) / den if den != 0.0 else 0.5 * (a + b)
        if not (min(a, b) <= c <= max(a, b)):
            c = 0.5 * (a + b)
        fc = c - mu0 - h * mu_rate_factor(c, ubar, sigma_mu, sign, delta_mu, b_lower, psi_mu, Delta)
        if fc == 0.0 or abs(c - b) < tol * scale:
            return c
        if fc * fb < 0.0:
            a, fa = b, fb
        else:
            fa *= 0.5
        b, fb = c, fc
    return 0.5 * (a + b)


@njit(cache=True)
def _law_terms(x, desired, weights, law, out, zeta_f, zeta_mu, zeta_0, scratch):
    """ControlTerms of :meth:`RobustAdaptiveController._evaluate` into out; ζ_f, ζ_μ (structured) and ζ_0.

    ``scratch``: at least 3r floats (e, and X = [x, y_d] of a direct μ̂), so that nothing is allocated.
    """
    A_S, A_v, state_idx, top_idx, f_a, f_idx, f_sc, mu_a, mu_idx, mu_sc, pairs, pc, default_dir, prm, _k_f = law
    m, r = A_S.shape
    e = scratch[:r]
    for k in range(r):
        e[k] = x[k] - desired[state_idx[k]]
    o_u, o_S, o_v, o_f = 0, m, 2 * m, 3 * m
    o_s = 4 * m
    nS2 = 0.0
    for i in range(m):
        s = 0.0
        w = 0.0
        for k in range(r):
            s += A_S[i, k] * e[k]  # (8)
            w += A_v[i, k] * e[k]
        out[o_S + i] = s
        out[o_v + i] = w - desired[top_idx[i]]  # (10)
        nS2 += s * s
    norm_S = math.sqrt(nS2)
    Phi = prm[P_PHI]
    sphi = norm_S - Phi if norm_S > Phi else 0.0  # (28)
    s1_den = norm_S if norm_S > Phi else Phi  # (27)
    features(x, f_a, f_idx, f_sc, zeta_f)
    l_f = zeta_f.size
    ff = 0.0
    for i in range(m):
        acc = 0.0
        for j in range(l_f):
            acc += weights[i * l_f + j] * zeta_f[j]  # (47a)
        out[o_f + i] = acc
        ff += acc * acc
    n_f = m * l_f
    if prm[P_MUKIND] == 0.0:  # structured (Remark 5)
        features(x, mu_a, mu_idx, mu_sc, zeta_mu)
        l = zeta_mu.size
        for p in range(pairs.shape[0]):
            if norm_S > 0.0:
                wp = pc[p] * (out[o_S + pairs[p, 0]] / norm_S) * (out[o_S + pairs[p, 1]] / norm_S)
            else:
                wp = pc[p] * default_dir[pairs[p, 0]] * default_dir[pairs[p, 1]]
            for j in range(l):
                zeta_0[p * l + j] = wp * zeta_mu[j]
    else:  # direct (47b) on X = [x, y_d]
        X = scratch[r : 3 * r]
        for k in range(r):
            X[k] = x[k]
            X[r + k] = desired[state_idx[k]]
        features(X, mu_a, mu_idx, mu_sc, zeta_0)
    mu_hat = 0.0
    for j in range(zeta_0.size):
        mu_hat += weights[n_f + j] * zeta_0[j]  # (47b)
    s1f, s1v, vv = 0.0, 0.0, 0.0
    for i in range(m):
        s1i = out[o_S + i] / s1_den
        s1f += s1i * out[o_f + i]
        s1v += s1i * out[o_v + i]
        vv += out[o_v + i] * out[o_v + i]
    ubar = -prm[P_KS] * norm_S - s1f - s1v - prm[P_SIGV] * math.sqrt(vv) - prm[P_SIGF] * math.sqrt(ff)  # (61)
    dmu = prm[P_DMU]
    u0 = mu_hat * ubar / (mu_hat * mu_hat + dmu)  # (53)
    up = ubar / (mu_hat * mu_hat + dmu)  # (55)
    rh = rho(mu_hat, prm[P_BLO], prm[P_PSIMU], prm[P_DELTA])  # (56)
    for i in range(m):
        out[o_u + i] = (out[o_S + i] / s1_den) * u0  # (52)
    out[o_s + 0] = norm_S
    out[o_s + 1] = sphi
    out[o_s + 2] = mu_hat
    out[o_s + 3] = ubar
    out[o_s + 4] = u0
    out[o_s + 5] = up
    out[o_s + 6] = rh
    out[o_s + 7] = mu_hat  # mu_law


@njit(cache=True)
def weight_rate(x, desired, weights, law, out, rate):
    """Continuous time: the terms into out and θ̇ (54a-b) into rate (n_weights,).

    Returns 0 if u and θ̇ are finite, 1 if they are not although x, y_d and θ
    are (the numpy reference would have met an overflow or an invalid
    operation: under ``np.errstate(..., "raise")`` it raises), 2 if the inputs
    were not finite already (numpy then returns the non-finite values quietly).
    """
    f_sc, mu_sc, prm, k_f = law[6], law[9], law[13], law[14]
    m = law[0].shape[0]
    l_f = f_sc.shape[0]
    zeta_f = np.empty(l_f)
    zeta_mu = np.empty(mu_sc.shape[0])
    n_0 = rate.size - m * l_f
    zeta_0 = np.empty(n_0)
    _law_terms(x, desired, weights, law, out, zeta_f, zeta_mu, zeta_0, np.empty(3 * law[0].shape[1]))
    o_s = 4 * m
    sphi = out[o_s + 1]
    rate[:] = 0.0
    if sphi <= 0.0:
        return _status(out[:m], rate[:0], x, desired, weights)  # dead zone
    Phi = prm[P_PHI]
    for i in range(m):
        gi = k_f[i] * out[m + i] * (sphi / (sphi + Phi))  # (54a)
        for j in range(l_f):
            rate[i * l_f + j] = gi * zeta_f[j]
    k_mu = prm[P_KMU]
    u0, up, rh = out[o_s + 4], out[o_s + 5], out[o_s + 6]
    g = k_mu * sphi * u0
    p = rh * k_mu * prm[P_SIGMU] * sphi * prm[P_SIGN] * (abs(u0) + abs(up))
    n_f = m * l_f
    for j in range(n_0):
        rate[n_f + j] = (g + p) * zeta_0[j]  # (54b)
    return _status(out[:m], rate, x, desired, weights)


@njit(cache=True)
def _status(u, rate, x, desired, weights):
    """2: the inputs were not finite (whatever the outputs); 1: outputs not finite from finite inputs; 0: finite."""
    if not (_finite(x) and _finite(desired) and _finite(weights)):
        return 2
    return 0 if _finite(u) and _finite(rate) else 1


@njit(cache=True)
def _finite(values):
    """True if every entry is finite."""
    for v in values:  # noqa: SIM110  # a plain loop: numba compiles no generator into all()
        if not math.isfinite(v):
            return False
    return True
