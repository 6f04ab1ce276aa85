"""The Design Parameter Procedure: (65a-c), every inequality on the result, named failures."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pinadapt import InfeasibleDesignError, check_design, deltas, design_constants, paper_constants


def test_deltas_follow_65a_c_not_the_papers_printed_values():
    d = deltas(b_lower=0.152, psi_mu=0.01, delta_mu=0.002, Delta=0.002)
    # (65a): 0.01/0.14 + 0.002/(0.14² + 0.002) = 1/14 + 5/54; (65b): 0.004/0.142 = 2/71; (65c): 0.01/0.142 = 5/71
    assert d.delta_1 == pytest.approx(float(Fraction(1, 14) + Fraction(5, 54)), rel=1e-12)
    assert d.delta_2 == pytest.approx(2 / 71, rel=1e-12) and d.delta_3 == pytest.approx(5 / 71, rel=1e-12)
    printed = (0.12, 0.141, 0.141)  # Section 4 prints these; they do not follow from (65a-c)
    assert all(abs(a - b) > 0.04 for a, b in zip((d.delta_1, d.delta_2, d.delta_3), printed, strict=True))


def test_design_on_the_papers_inputs_satisfies_every_inequality():
    r = design_constants(b_lower=0.152, psi_f=1.0, psi_mu=0.01, dof=2, bound_deg=1.0)
    c, d = r.constants, r.deltas
    assert r.all_hold and [i.label for i in r.inequalities] == [
        *("step (1)", "(77)", "(74a)", "step (2)", "(78a)", "(78b)", "(78c)", "(78d)")
    ]
    assert (c.delta_mu, c.Delta) == (0.002, 0.002)  # the paper's ratios to b̲ give the paper's values
    assert c.Phi / c.lambdas <= math.radians(1.0)  # λ^(1-r)Φ with r = 2, in rad
    assert (1 - d.delta_1) * c.k_s * c.Phi >= math.sqrt(2) * 1.0  # (74b)
    assert (1 - d.delta_1) * c.sigma_v >= d.delta_1 and (1 - d.delta_1) * c.sigma_f >= d.delta_1  # (74c-d)
    assert c.sigma_mu >= max(d.delta_2, d.delta_3)  # (78d)
    assert len(r.steps) == 5 and r.steps[2].startswith("step (3): δ_1 = 0.164021")


@settings(max_examples=60, deadline=None)
@given(
    b=st.floats(0.01, 10.0),
    ratio=st.floats(0.001, 0.33),
    psi_f=st.floats(0.01, 500.0),
    m=st.integers(1, 7),
    bound=st.floats(0.05, 5.0),
    lam=st.one_of(st.none(), st.floats(1.0, 100.0)),
    margin=st.floats(1.0, 3.0),
)
def test_every_feasible_request_gives_constants_meeting_every_inequality(b, ratio, psi_f, m, bound, lam, margin):
    r = design_constants(b_lower=b, psi_f=psi_f, psi_mu=ratio * b, dof=m, bound_deg=bound, lam=lam, margin=margin)
    failed = [(i.label, i.lhs, i.rhs) for i in r.inequalities if not i.holds]
    assert not failed
    assert max(r.guaranteed_bound_deg) <= bound


def test_check_lists_the_papers_set_with_both_sides():
    r = check_design(constants=paper_constants(1.0), dof=2, bound_deg=1.0)
    rows = {i.label: i for i in r.inequalities}
    assert not rows["(78b)"].holds and not rows["(78c)"].holds  # σ_v = σ_f = 0.15 < δ_1/(1-δ_1) = 0.196
    assert rows["(78b)"].lhs == 0.15 and rows["(78b)"].rhs == pytest.approx(0.1962025, abs=1e-6)
    assert all(rows[k].holds for k in ("step (1)", "(77)", "(74a)", "step (2)", "(78a)", "(78d)"))
    assert rows["step (2)"].lhs == pytest.approx(math.degrees(0.3 / 20))


def test_psi_mu_too_large_names_step_1_with_its_numbers_and_advice():
    with pytest.raises(InfeasibleDesignError, match=r"step \(1\) b̲ > 3ψ_μ fails: 0.15 vs 0.18.*nodes") as info:
        design_constants(b_lower=0.15, psi_f=1.0, psi_mu=0.06, dof=2, bound_deg=1.0)
    assert (info.value.lhs, info.value.rhs) == (0.15, pytest.approx(0.18))


@pytest.mark.parametrize(
    "given,label",
    [
        ({"delta_mu": 0.02}, r"\(77\)"),
        ({"Phi": 1.0}, r"step \(2\)"),
        ({"k_s": 1.0}, r"\(78a\)"),
        ({"sigma_mu": 0.01}, r"\(78d\)"),
    ],
)
def test_a_given_constant_that_breaks_its_condition_is_named(given, label):
    with pytest.raises(InfeasibleDesignError, match=label + ".* fails: "):
        design_constants(b_lower=0.152, psi_f=1.0, psi_mu=0.01, dof=2, bound_deg=1.0, **given)
