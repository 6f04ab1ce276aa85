"""The sampled-data step and the RK4 hold step, compiled with numba (private; see :mod:`pinadapt.control._numba_law`).

:func:`digital_step` is one :meth:`DigitalController._step
<pinadapt.control.digital.DigitalController>`: the law (:func:`pinadapt.control._numba_law._law_terms`),
the gain estimator's update and normalised LMS step
(:class:`~pinadapt.control.gain_estimator.IncrementalGainEstimator`), the ZOH gain limit and
the weight updates (54a) (forward Euler) and (54b) (backward Euler,
:func:`~pinadapt.control._numba_law.implicit_mu_step`). :func:`rk4_stage` and :func:`rk4_finish`
are the stage arithmetic of :func:`pinadapt.sim.zoh.rk4_hold`, operation by operation.
:mod:`pinadapt.control.kernels` loads this module; ``weight_rate`` is re-exported so that one
module serves every caller.
"""

from __future__ import annotations

import math

from numba import njit

from pinadapt.control._numba_law import (
    H_A,
    H_TOP,
    H_U,
    H_U2,
    P_APPLY,
    P_BLO,
    P_BSAME,
    P_DELTA,
    P_DMU,
    P_DUREF,
    P_ESTEP,
    P_GBAR,
    P_HASEST,
    P_KAPPA,
    P_KMU,
    P_LIMIT,
    P_PHI,
    P_PSIMU,
    P_SIGMU,
    P_SIGN,
    P_T,
    _law_terms,
    features,
    implicit_mu_step,
    weight_rate,
)
from pinadapt.control.kernels import ST_FALLBACK, ST_LIMITED, ST_NLMS, ST_NONFINITE_INPUT, ST_U_NONFINITE

__all__ = ["arm_step", "arm_work_size", "digital_step", "rk4_finish", "rk4_stage", "weight_rate", "work_size"]


@njit(cache=True)
def _nlms(theta, pairs, da, du, zeta, step, du_ref, scratch):
    """:meth:`IncrementalGainEstimator._nlms`; returns True if θ was updated. ``scratch``: m P + 2P + m floats."""
    m = da.size
    P, l = theta.shape
    C = scratch[: m * P].reshape((m, P))
    for i in range(m):
        for p in range(P):
            C[i, p] = 0.0
    for p in range(P):
        a, b = pairs[p, 0], pairs[p, 1]
        C[a, p] += du[b]
        if a != b:
            C[b, p] += du[a]
    bz = scratch[m * P : m * P + P]
    zz = 0.0
    for j in range(l):
        zz += zeta[j] * zeta[j]
    for p in range(P):
        acc = 0.0
        for j in range(l):
            acc += theta[p, j] * zeta[j]
        bz[p] = acc
    eps = scratch[m * P + P : m * P + P + m]
    cc = 0.0
    for i in range(m):
        acc = 0.0
        for p in range(P):
            acc += C[i, p] * bz[p]
            cc += C[i, p] * C[i, p]
        eps[i] = da[i] - acc
    scale = step / (du_ref * du_ref + cc * zz)
    g = scratch[m * P + P + m : m * P + 2 * P + m]
    for p in range(P):
        acc = 0.0
        for i in range(m):
            acc += C[i, p] * eps[i]
        g[p] = acc * scale
    for p in range(P):
        for j in range(l):
            if not math.isfinite(g[p] * zeta[j]):
                return False
    for p in range(P):
        for j in range(l):
            theta[p, j] += g[p] * zeta[j]
    return True


@njit(cache=True)
def work_size(m, r, l_f, l_mu, n_0, l_b, n_p):
    """Floats of scratch :func:`digital_step` needs: ζ_f, ζ_μ, ζ_0, the law's (3r), ζ_b, four m-vectors, NLMS's."""
    return l_f + l_mu + n_0 + 3 * r + l_b + 4 * m + m * n_p + 2 * n_p + m


@njit(cache=True)
def digital_step(x, desired, weights, law, est, state, out, work):
    """One :meth:`DigitalController._step`: u and the terms into out, θ and the estimator updated in place.

    ``law``: the law's arrays (:mod:`pinadapt.control._numba_law`). ``est`` = (b_a, b_idx,
    b_sc, b_top): the estimator's layer and the indices of y^(r-1) in x (m,);
    ``state`` = (theta_b (P, l_b), hist (4, m), zeta_prev (l_b,), flags (4,) int):
    its weights, sample history and the set-flags of the history rows; ``work``: scratch of at least
    :func:`work_size` floats, so that the step allocates nothing. Returns status bits ``ST_*``; with
    ``ST_NONFINITE_INPUT`` nothing was changed, with ``ST_U_NONFINITE`` the law's terms and the gain
    estimator's update are done, the weights and the applied-torque record are not.
    """
    for k in range(x.size):
        if not math.isfinite(x[k]):
            return ST_NONFINITE_INPUT
    for k in range(desired.size):
        if not math.isfinite(desired[k]):
            return ST_NONFINITE_INPUT
    f_sc, mu_sc, pairs, pc, default_dir, prm, k_f = law[6], law[9], law[10], law[11], law[12], law[13], law[14]
    b_a, b_idx, b_sc, b_top = est
    theta_b, hist, zeta_prev, flags = state
    m, r = law[0].shape
    l_f = f_sc.shape[0]
    n_f = m * l_f
    l_mu, n_0, l_b, n_p = mu_sc.shape[0], weights.size - n_f, b_sc.shape[0], theta_b.shape[0]
    if work.size < work_size(m, r, l_f, l_mu, n_0, l_b, n_p):
        raise ValueError("digital_step: work array too small")
    o = 0
    zeta_f = work[o : o + l_f]
    o += l_f
    zeta_mu = work[o : o + l_mu]
    o += l_mu
    zeta_0 = work[o : o + n_0]
    o += n_0
    law_scratch = work[o : o + 3 * r]
    o += 3 * r
    zeta_b_own = work[o : o + l_b]
    o += l_b
    top = work[o : o + m]
    a = work[o + m : o + 2 * m]
    da = work[o + 2 * m : o + 3 * m]
    du = work[o + 3 * m : o + 4 * m]
    o += 4 * m
    nlms_scratch = work[o : o + m * n_p + 2 * n_p + m]
    _law_terms(x, desired, weights, law, out, zeta_f, zeta_mu, zeta_0, law_scratch)
    o_s = 4 * m
    norm_S, sphi, mu_hat, ubar = out[o_s], out[o_s + 1], out[o_s + 2], out[o_s + 3]
    Phi, T, dmu, sign = prm[P_PHI], prm[P_T], prm[P_DMU], prm[P_SIGN]
    status = 0
    zeta_b = zeta_b_own
    if prm[P_HASEST] != 0.0:
        # IncrementalGainEstimator.update(x)
        if prm[P_BSAME] != 0.0:  # the estimator shares μ̂'s layer: ζ(x) is already known
            zeta_b = zeta_mu
        else:
            zeta_b = zeta_b_own
            features(x, b_a, b_idx, b_sc, zeta_b)
        for i in range(m):
            top[i] = x[b_top[i]]
        if flags[H_TOP] != 0 and flags[H_U] != 0:
            for i in range(m):
                a[i] = (top[i] - hist[H_TOP, i]) / T  # a_{k-1}
            if flags[H_A] != 0 and flags[H_U2] != 0:
                for i in range(m):
                    da[i] = a[i] - hist[H_A, i]
                    du[i] = hist[H_U, i] - hist[H_U2, i]
                if _nlms(theta_b, pairs, da, du, zeta_prev, prm[P_ESTEP], prm[P_DUREF], nlms_scratch):
                    status |= ST_NLMS
            for i in range(m):
                hist[H_A, i] = a[i]
            flags[H_A] = 1
        else:
            flags[H_A] = 0
        for i in range(m):
            hist[H_TOP, i] = top[i]
        for j in range(l_b):
            zeta_prev[j] = zeta_b[j]
        flags[H_TOP] = 1
    if prm[P_LIMIT] != 0.0 and (prm[P_HASEST] != 0.0 or prm[P_GBAR] > 0.0):  # the ZOH gain limit (digital.py, 2)
        mu_b = 0.0
        if prm[P_HASEST] != 0.0:  # the measured gain along S (the estimator's zeta_b is set above)
            for p in range(pairs.shape[0]):
                acc = 0.0
                for j in range(l_b):
                    acc += theta_b[p, j] * zeta_b[j]
                i0, j0 = pairs[p, 0], pairs[p, 1]
                if norm_S > 0.0:
                    mu_b += pc[p] * (out[m + i0] / norm_S) * (out[m + j0] / norm_S) * acc
                else:
                    mu_b += pc[p] * default_dir[i0] * default_dir[j0] * acc
        edge = norm_S if norm_S > Phi else Phi  # the loop gain of u = S_1 u_0 at max(‖S‖, Φ)
        mu_t = T * max(max(abs(mu_b), prm[P_BLO]), prm[P_GBAR]) * abs(ubar) / (prm[P_KAPPA] * edge)
        if sign * mu_hat < mu_t:
            mu_star = sign * mu_t
            u0 = mu_star * ubar / (mu_star * mu_star + dmu)  # (53) with μ̂*
            out[o_s + 4] = u0
            out[o_s + 5] = ubar / (mu_star * mu_star + dmu)  # (55) with μ̂*
            out[o_s + 7] = mu_star
            s1_den = norm_S if norm_S > Phi else Phi
            for i in range(m):
                out[i] = (out[m + i] / s1_den) * u0  # (52)
    for i in range(m):
        if not math.isfinite(out[i]):  # before the weights move; the caller applies on_nonfinite
            return status | ST_U_NONFINITE
    if sphi > 0.0:
        ratio = sphi / (sphi + Phi)
        for i in range(m):
            gi = k_f[i] * out[m + i] * ratio
            for j in range(l_f):
                weights[i * l_f + j] += T * (gi * zeta_f[j])  # (54a), Euler
        zz = 0.0
        for j in range(zeta_0.size):
            zz += zeta_0[j] * zeta_0[j]
        if zz > 0.0:
            mu_next = implicit_mu_step(
                mu_hat,
                ubar,
                T * prm[P_KMU] * sphi * zz,
                prm[P_SIGMU],
                sign,
                dmu,
                prm[P_BLO],
                prm[P_PSIMU],
                prm[P_DELTA],
            )
            step0 = (mu_next - mu_hat) / zz
            for j in range(zeta_0.size):
                weights[n_f + j] += step0 * zeta_0[j]  # (54b), backward Euler
    if prm[P_APPLY] != 0.0:  # no input delay: the estimator records u as the applied torque
        for i in range(m):
            hist[H_U2, i] = hist[H_U, i]
            hist[H_U, i] = out[i]
        flags[H_U2] = flags[H_U]
        flags[H_U] = 1
    return status


# ---------------------------------------------------------------- the controller object's sample (pinadapt.deploy)
# arm_c: A_* scalars, then P (m*m, row-major), E (m), R T (m), 1e-12 E (m).
A_ALPHA_V, A_ALPHA_C, A_FF, A_ENFORCED, A_FROZEN, A_REF = range(6)
N_ARM = 6
#: A_REF: the reference sample is given (0), a sinusoid (1) or a blended start of one (2), computed here.
REF_GIVEN, REF_SINUSOID, REF_BLENDED = 0, 1, 2


@njit(cache=True)
def arm_work_size(m, k, n_weights):
    """Floats of scratch :func:`arm_step` needs besides :func:`digital_step`'s: z, z_d, the torques, θ, the filter."""
    return 2 * m + m * k + 4 * m + n_weights


@njit(cache=True)
def _reference(t, ref, kind, d):
    """Sinusoid.sample(t) (and BlendedStart.sample(t) for kind 2) into d (m, K), operation by operation.

    ``ref``: ω (m), φ (m), k π/2 (K), A ω^k (m K), offset (m); for kind 2 then t_b, c (m 3),
    the shapes' derivative tables (3 K 6), t_b^k (K) and the exponents 0..5 (:mod:`pinadapt.trajectories`).
    """
    m, K = d.shape
    o_ph, o_qt = m, 2 * m
    o_sc = o_qt + K
    o_off = o_sc + m * K
    for i in range(m):
        wt = ref[i] * t + ref[o_ph + i]
        for k in range(K):
            d[i, k] = ref[o_sc + i * K + k] * math.cos(wt + ref[o_qt + k])
        d[i, 0] += ref[o_off + i]
    if kind != REF_BLENDED:
        return
    o_b = o_off + m
    dur = ref[o_b]
    if t >= dur:
        return
    o_c = o_b + 1
    o_poly = o_c + 3 * m
    o_dk = o_poly + 3 * K * 6
    o_pw = o_dk + K
    s = max(t, 0.0) / dur
    for j in range(3):
        for k in range(K):
            acc = 0.0
            for p in range(6):
                # the exponents are read, not constants: LLVM would turn pow(s, 2.0) into s * s, which
                # differs from libm's pow (numpy's s ** arange(6)) in the last bit
                acc += ref[o_poly + (j * K + k) * 6 + p] * math.pow(s, ref[o_pw + p])
            scaled = acc / ref[o_dk + k]
            for i in range(m):
                d[i, k] += ref[o_c + i * 3 + j] * scaled


@njit(cache=True)
def arm_step(
    t, q, qdot, desired, weights, law, est, state, out, work, arm_c, ref, vf_y, tau, counts, limited, aw, tau_out
):
    """One :meth:`ArmController.step <pinadapt.deploy.controller.ArmController.step>` after its start, in one call.

    The velocity filter (its state ``vf_y``, already started), the reference (``arm_c[A_REF]``: given in
    ``desired``, or computed into it from ``ref`` by :func:`_reference`), z = P q, ż = P q̇, z_d = P y_d,
    :func:`digital_step` (no gain estimator), the learned feedforward, τ = P v, the command filter, the
    drive's rate and effort limits and the weights restored while a limit acts, as
    :class:`~pinadapt.control.actuated.ActuatedLoop` does them; the torque into ``tau_out`` and the
    loop's state (``tau``, ``counts`` = [samples, limited samples], ``limited``) updated in place.
    ``aw``: scratch of :func:`arm_work_size` floats. Returns ``ST_LIMITED`` if a limit acted; with
    ``ST_FALLBACK`` (a non-finite measurement, reference or law output) nothing was changed.
    """
    m = q.size
    K = desired.shape[1]
    for i in range(m):
        if not (math.isfinite(q[i]) and math.isfinite(qdot[i])):
            return ST_FALLBACK
    kind = int(arm_c[A_REF])
    if kind != REF_GIVEN:
        _reference(t, ref, kind, desired)
    o_p = N_ARM
    o_e = o_p + m * m
    o_r = o_e + m
    o_tol = o_r + m
    z = aw[: 2 * m]
    dz = aw[2 * m : 2 * m + m * K]
    o = 2 * m + m * K
    vv = aw[o : o + m]
    tauv = aw[o + m : o + 2 * m]
    cmd = aw[o + 2 * m : o + 3 * m]
    y_old = aw[o + 3 * m : o + 4 * m]
    frozen = aw[o + 4 * m : o + 4 * m + weights.size]
    # the velocity filter (VelocityFilter.__call__), its state kept to undo a fallback
    alpha_v = arm_c[A_ALPHA_V]
    for i in range(m):
        y_old[i] = vf_y[i]
        if alpha_v == 1.0:
            vv[i] = qdot[i]
        else:
            vf_y[i] += alpha_v * (qdot[i] - vf_y[i])
            vv[i] = vf_y[i]
    # z = P q, ż = P q̇_f (interleaved), z_d = P y_d
    for i in range(m):
        aq = 0.0
        av = 0.0
        for j in range(m):
            pij = arm_c[o_p + i * m + j]
            aq += pij * q[j]
            av += pij * vv[j]
        z[2 * i] = aq
        z[2 * i + 1] = av
        for k in range(K):
            acc = 0.0
            for j in range(m):
                acc += arm_c[o_p + i * m + j] * desired[j, k]
            dz[i * K + k] = acc
    frozen_mode = arm_c[A_FROZEN] != 0.0
    if frozen_mode:
        for j in range(weights.size):
            frozen[j] = weights[j]
    status = digital_step(z, dz, weights, law, est, state, out, work)
    if status & (ST_NONFINITE_INPUT | ST_U_NONFINITE):  # the weights have not moved (no gain estimator)
        for i in range(m):
            vf_y[i] = y_old[i]
        return ST_FALLBACK
    c_ff = arm_c[A_FF]
    for i in range(m):
        vv[i] = out[i]
        if c_ff != 0.0:
            vv[i] = out[i] - c_ff * (out[3 * m + i] - dz[i * K + K - 1])  # -c_ff (f̂ - z̈_d)
    for i in range(m):
        acc = 0.0
        for j in range(m):
            acc += arm_c[o_p + i * m + j] * vv[j]
        tauv[i] = acc
    alpha_c = arm_c[A_ALPHA_C]
    for i in range(m):
        cmd[i] = tauv[i] if alpha_c == 1.0 else tau[i] + alpha_c * (tauv[i] - tau[i])
    any_limited = False
    enforced = arm_c[A_ENFORCED] != 0.0
    scale = 1.0  # one factor s for every joint's step (ActuatedLoop.apply_limits, item 3 of its module)
    dcl = tauv  # scratch: τ_v is spent (the command is formed)
    if enforced:
        for i in range(m):
            e = arm_c[o_e + i]
            ce = cmd[i]
            ce = max(ce, -e) if not math.isnan(ce) else ce  # clip(c, ±E), as np.clip
            ce = min(ce, e) if not math.isnan(ce) else ce
            dcl[i] = ce - tau[i]
            ad = abs(dcl[i])
            step = arm_c[o_r + i]
            if ad > step and step / ad < scale:
                scale = step / ad
    for i in range(m):
        c = cmd[i]
        a = tau[i] + scale * dcl[i] if enforced else c  # τ_prev + s (clip(c, ±E) - τ_prev)
        tau_out[i] = a
        lim = abs(a - c) > arm_c[o_tol + i]
        limited[i] = lim
        any_limited = any_limited or lim
    counts[0] += 1
    if any_limited:
        counts[1] += 1
        if frozen_mode:
            for j in range(weights.size):
                weights[j] = frozen[j]
    for i in range(m):
        tau[i] = tau_out[i]
    return ST_LIMITED if any_limited else 0


# ---------------------------------------------------------------- RK4 with the torque held (pinadapt.sim.zoh)
# Z (5, 2m): row 0 the state [q, q̇] at the start of the RK4 step, rows 1-3 the stage states, row 4 spare;
# K (4, m): the stage accelerations. The arithmetic is that of pinadapt.sim.zoh.rk4_hold, operation by operation.


@njit(cache=True)
def rk4_stage(Z, K, i, acc, c):
    """K[i-1] = acc; Z[i] = [q + c q̇_{i-1}, q̇ + c acc] from row 0 and the velocities of row i-1."""
    m = acc.size
    for j in range(m):
        K[i - 1, j] = acc[j]
    for j in range(m):
        Z[i, j] = Z[0, j] + c * Z[i - 1, m + j]
        Z[i, m + j] = Z[0, m + j] + c * acc[j]


@njit(cache=True)
def rk4_finish(Z, K, acc, h, c_q, c_v):
    """Row 0 = q + h q̇ + c_q (k1 + k2 + k3), q̇ + c_v (k1 + 2 k2 + 2 k3 + k4), with k4 = acc."""
    m = acc.size
    for j in range(m):
        q = Z[0, j]
        v = Z[0, m + j]
        k1, k2, k3 = K[0, j], K[1, j], K[2, j]
        Z[0, j] = q + h * v + c_q * (k1 + k2 + k3)
        Z[0, m + j] = v + c_v * (k1 + 2.0 * k2 + 2.0 * k3 + acc[j])
