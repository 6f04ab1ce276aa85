"""The figures' data: the true μ of the plant (for mu.png only) and which figures are written."""

from __future__ import annotations

import numpy as np
from conftest import closed_form_H

from pinadapt.design.paper import paper_constants
from pinadapt.sim.result import SimulationResult
from pinadapt.viz.figures import true_mu, write_figures


def test_true_mu_is_lemma_1_with_the_plants_inverse_inertia(two_link):
    rng = np.random.default_rng(4)
    q = rng.uniform(-np.pi, np.pi, size=(20, 2))
    S = rng.normal(size=(20, 2))
    S[0] = 0.0  # undefined direction: the controller's default (1, 1)/√2
    mu = true_mu(two_link.B, q, S)
    for k in range(20):
        s_e = S[k] / np.linalg.norm(S[k]) if k else np.full(2, 2**-0.5)
        assert np.isclose(mu[k], s_e @ np.linalg.inv(closed_form_H(q[k])) @ s_e, rtol=1e-9)
    assert mu.min() > 0.152 - 1e-3  # b̲ of Section 4 bounds μ from below


def _result(n: int = 50) -> SimulationResult:
    t = np.linspace(0.0, 1.0, n)
    z = np.zeros((n, 2))
    e = 0.01 * np.column_stack([np.cos(t), np.sin(t)])
    return SimulationResult(
        t=t, q=e, qdot=z, q_d=z, qdot_d=z, e=e, S=20 * e, norm_S=np.linalg.norm(20 * e, axis=1), u=z,
        rho=np.ones(n), mu_hat=np.full(n, 0.14), f_hat=z, weights_final=np.zeros(3),
    )  # fmt: skip


def test_norm_s_and_mu_figures_need_constants_and_the_true_mu(tmp_path):
    r = _result()
    kw = {"bound_deg": [1.0, 1.0], "window": (0.5, 1.0)}
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
    names = {p.name for p in write_figures(r, tmp_path / "a", **kw)}
    assert names == {"tracking_error.png", "rho.png", "torque.png"}
    paths = write_figures(r, tmp_path / "b", **kw, constants=paper_constants(1.0), mu_true=np.full(r.t.size, 0.3))
    assert {p.name for p in paths} == names | {"norm_S.png", "mu.png"}
    assert all(p.stat().st_size > 10_000 for p in paths) and not list((tmp_path / "b").glob("*.part*"))
