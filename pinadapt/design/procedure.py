"""The paper's Design Parameter Procedure (after (78a-d)), and a checker of a given set.

Given b̲ (7), ψ_f, ψ_μ (25a-b), the number of outputs m and a desired
steady-state bound on |e_i|, :func:`design_constants` follows the five steps:

(1) check b̲ > 3ψ_μ; choose δ_μ, Δ with √δ_μ + Δ + 3ψ_μ < b̲           (77)
(2) choose λ_i and Φ with λ_i^(1-r_i) Φ ≤ bound_i (Remark 3)
(3) compute δ_1, δ_2, δ_3 by (65a-c)
(4) choose σ_μ ≥ max(δ_2, δ_3)                                         (78d)
(5) choose k_s ≥ √m ψ_f / ((1-δ_1)Φ), σ_v, σ_f ≥ δ_1/(1-δ_1)           (78a-c)

Choices where the paper leaves freedom (each printed with the result):

* δ_μ, Δ: Remark 3 shows that δ_1 depends on b̲ only through the ratios
  ψ_μ/b̲, √δ_μ/b̲, Δ/b̲. The default keeps the paper's ratios
  (√0.002/0.152 and 0.002/0.152), so b̲ = 0.152 gives δ_μ = Δ = 0.002. If
  those would use more than half of the slack b̲ - 3ψ_μ, both are scaled
  down until √δ_μ + Δ = ½(b̲ - 3ψ_μ). Rounded to 2 significant digits.
* λ: 20 1/s (the paper's case 1) unless given. Φ: the largest value with
  λ_i^(1-r_i) Φ ≤ bound_i for every i, rounded down to 2 significant digits
  (a larger Φ needs a smaller k_s by (78a)).
* k_s, σ_v, σ_f, σ_μ: ``margin`` × their lower bound, rounded up to 2
  significant digits (margin 1: the procedure's minimum).
* k_f, k_μ: not part of the procedure; pinadapt's defaults (scenarios.DEFAULT_K_F, DEFAULT_K_MU).

Any constant may be given instead of chosen; a given constant that breaks its
condition raises :class:`~pinadapt.errors.InfeasibleDesignError`.
:func:`check_design` never raises for a failed condition: it lists them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import nonnegative, numeric_array, positive, whole
from pinadapt.control.constants import DesignConstants
from pinadapt.design.paper import DEFAULT_K_F, DEFAULT_K_MU
from pinadapt.errors import DesignConstantError, InfeasibleDesignError, ShapeError

FloatArray = NDArray[np.float64]

#: Defaults of :func:`design_constants` (printed with every result).
#: The ψ_f [rad/s²] that (78a) uses for k_s when ψ_f = 0 (f ≡ 0: a 1-dof arm without gravity, a massless
#: outer link): the law needs k_s > 0, and k_s = √m ψ_f / ((1-δ_1)Φ) at this floor is the smallest
#: positive gain of the procedure's rule; any k_s >= 0 meets (78a) then.
PSI_F_FLOOR = 1e-9

DESIGN_DEFAULTS: dict[str, Any] = {
    "lambda": 20.0,
    "sqrt_delta_mu_over_b": math.sqrt(0.002) / 0.152,
    "Delta_over_b": 0.002 / 0.152,
    "margin": 1.0,
    "digits": 2,
}

ADVICE_STEP_1 = (
    "ψ_μ is too large for b̲ (step (1)): more nodes of μ̂ (it then approximates μ more closely over the "
    "operating region) or a narrower region make it smaller (auto_design's mu_nodes, tube_scale, width_fraction; "
    "`pinadapt bounds --mu-nodes N --tube-scale S --width-fraction W` shows the fit they give)"
)


@dataclass(frozen=True)
class Inequality:
    """One condition of the procedure with its two sides evaluated."""

    label: str  #: equation or step, e.g. "(77)"
    left: str  #: left-hand side in the paper's notation
    relation: str  #: ">", ">=", "<" or "<="
    right: str  #: right-hand side
    lhs: float
    rhs: float

    @property
    def holds(self) -> bool:
        """Whether lhs <relation> rhs."""
        a, b = self.lhs, self.rhs
        return bool({">": a > b, ">=": a >= b, "<": a < b, "<=": a <= b}[self.relation])

    @property
    def text(self) -> str:
        """``left relation right``."""
        return f"{self.left} {self.relation} {self.right}"

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "condition": self.text, "lhs": self.lhs, "rhs": self.rhs, "holds": self.holds}

    def error(self, advice: str) -> InfeasibleDesignError:
        """The InfeasibleDesignError that names this condition and its numbers."""
        return InfeasibleDesignError(f"{self.label} {self.text}", self.lhs, self.rhs, advice)


@dataclass(frozen=True)
class Deltas:
    """δ_1, δ_2, δ_3 of (65a-c)."""

    delta_1: float
    delta_2: float
    delta_3: float

    def to_dict(self) -> dict[str, float]:
        return {"delta_1": self.delta_1, "delta_2": self.delta_2, "delta_3": self.delta_3}


def deltas(*, b_lower: float, psi_mu: float, delta_mu: float, Delta: float) -> Deltas:
    """δ_1 (65a), δ_2 (65b), δ_3 (65c) from b̲, ψ_μ, δ_μ, Δ."""
    a = b_lower - psi_mu - Delta
    return Deltas(
        delta_1=psi_mu / a + delta_mu / (a**2 + delta_mu),  # (65a)
        delta_2=2.0 * delta_mu / (b_lower - psi_mu),  # (65b)
        delta_3=psi_mu / (b_lower - psi_mu),  # (65c)
    )


@dataclass(frozen=True)
class DesignReport:
    """A set of constants with the procedure's conditions evaluated on it.

    Attributes:
        constants: the constants (chosen or given).
        dof: m. relative_degrees: r_i. bound_deg: the requested bound per output, or None.
        deltas: δ_1, δ_2, δ_3 by (65a-c).
        inequalities: every condition with both sides.
        guaranteed_bound_deg: λ_i^(1-r_i) Φ per output [deg].
        steps: the procedure's steps as text (empty for a check).
        chosen: constant -> how it was obtained.
    """

    constants: DesignConstants
    dof: int
    relative_degrees: tuple[int, ...]
    bound_deg: FloatArray | None
    deltas: Deltas
    inequalities: tuple[Inequality, ...]
    guaranteed_bound_deg: FloatArray
    steps: tuple[str, ...] = ()
    chosen: tuple[tuple[str, str], ...] = ()

    @property
    def all_hold(self) -> bool:
        """Whether every condition holds."""
        return all(i.holds for i in self.inequalities)

    def to_dict(self) -> dict[str, Any]:
        return {
            "dof": self.dof,
            "relative_degrees": list(self.relative_degrees),
            "bound_deg": None if self.bound_deg is None else self.bound_deg.tolist(),
            "constants": self.constants.to_dict(),
            "deltas": self.deltas.to_dict(),
            "guaranteed_bound_deg": self.guaranteed_bound_deg.tolist(),
            "inequalities": [i.to_dict() for i in self.inequalities],
            "all_hold": self.all_hold,
            "steps": list(self.steps),
            "chosen": dict(self.chosen),
            "defaults": dict(DESIGN_DEFAULTS),
        }


def conditions(
    c: DesignConstants, *, dof: int, bound_deg: ArrayLike | None = None, relative_degrees: tuple[int, ...] | None = None
) -> tuple[Deltas, tuple[Inequality, ...], FloatArray]:
    """Evaluate every condition of the procedure on ``c``: (δ's, inequalities, λ_i^(1-r_i)Φ in deg)."""
    m = whole(dof, "dof", 1)
    if m < 1:
        raise DesignConstantError("dof", dof, ">= 1")
    rd = np.asarray(relative_degrees or (2,) * m, dtype=np.float64)
    if rd.shape != (m,):
        raise DesignConstantError("relative_degrees", rd.tolist(), f"{m} values")
    d = deltas(b_lower=c.b_lower, psi_mu=c.psi_mu, delta_mu=c.delta_mu, Delta=c.Delta)
    one = 1.0 - d.delta_1
    ratio = d.delta_1 / one if one > 0 else math.inf
    guaranteed = np.degrees(np.asarray(c.lambda_vector(m)) ** (1.0 - rd) * c.Phi)
    rows = [
        Inequality("step (1)", "b̲", ">", "3ψ_μ", c.b_lower, 3 * c.psi_mu),
        Inequality("(77)", "b̲", ">", "√δ_μ + 3ψ_μ + Δ", c.b_lower, math.sqrt(c.delta_mu) + 3 * c.psi_mu + c.Delta),
        Inequality("(74a)", "δ_1", "<", "1", d.delta_1, 1.0),
    ]
    if bound_deg is not None:
        bound = _bound_vector(bound_deg, m)
        for i in sorted({(g, b) for g, b in zip(guaranteed, bound, strict=True)}):
            joints = [k + 1 for k in range(m) if (guaranteed[k], bound[k]) == i]
            who = "" if len(joints) == m else f" (output {', '.join(map(str, joints))})"
            rows.append(Inequality("step (2)" + who, "λ^(1-r)Φ [deg]", "<=", "bound [deg]", float(i[0]), float(i[1])))
    ks_min = math.sqrt(m) * c.psi_f / (one * c.Phi) if one > 0 else math.inf
    rows += [
        Inequality("(78a)", "k_s", ">=", "√m ψ_f / ((1-δ_1)Φ)", c.k_s, ks_min),
        Inequality("(78b)", "σ_v", ">=", "δ_1/(1-δ_1)", c.sigma_v, ratio),
        Inequality("(78c)", "σ_f", ">=", "δ_1/(1-δ_1)", c.sigma_f, ratio),
        Inequality("(78d)", "σ_μ", ">=", "max(δ_2, δ_3)", c.sigma_mu, max(d.delta_2, d.delta_3)),
    ]
    return d, tuple(rows), guaranteed


def check_design(
    *,
    constants: DesignConstants,
    dof: int,
    bound_deg: ArrayLike | None = None,
    relative_degrees: tuple[int, ...] | None = None,
) -> DesignReport:
    """Evaluate every condition on a given set of constants (never raises for a failed one)."""
    d, rows, guaranteed = conditions(constants, dof=dof, bound_deg=bound_deg, relative_degrees=relative_degrees)
    m = whole(dof, "dof", 1)
    bound = None if bound_deg is None else _bound_vector(bound_deg, m)
    return DesignReport(constants, m, tuple(relative_degrees or (2,) * m), bound, d, rows, guaranteed)


def design_constants(
    *,
    b_lower: float,
    psi_f: float,
    psi_mu: float,
    dof: int,
    bound_deg: ArrayLike,
    lam: ArrayLike | None = None,
    delta_mu: float | None = None,
    Delta: float | None = None,
    Phi: float | None = None,
    k_s: float | None = None,
    sigma_v: float | None = None,
    sigma_f: float | None = None,
    sigma_mu: float | None = None,
    k_f: float = DEFAULT_K_F,
    k_mu: float = DEFAULT_K_MU,
    mu_sign: int = 1,
    margin: float = DESIGN_DEFAULTS["margin"],
    relative_degrees: tuple[int, ...] | None = None,
) -> DesignReport:
    """Follow the five steps (module docstring) to constants meeting ``bound_deg``.

    Args:
        b_lower: b̲ of (7). psi_f, psi_mu: ψ_f, ψ_μ of (25a-b), >= 0 [rad/s², 1/(kg·m²)]. ψ_f = 0
            (f ≡ 0, the best case) is accepted: k_s is then chosen by (78a) at ψ_f = :data:`PSI_F_FLOOR`.
        dof: m. bound_deg: the steady-state bound on |e_i|, scalar or shape (m,) [deg].
        lam: λ_i [1/s]; default 20. delta_mu, Delta, Phi, k_s, sigma_v, sigma_f,
            sigma_mu: give any to fix it instead of choosing it.
        k_f, k_mu: adaptive gains (not part of the procedure). mu_sign: sgn(μ).
        margin: factor (>= 1) on the lower bounds of k_s, σ_v, σ_f, σ_μ.
        relative_degrees: r_i; default 2 for every output (an arm).

    Raises:
        InfeasibleDesignError: a condition cannot be met; names it with both sides.
    """
    m = whole(dof, "dof", 1)
    b, pf, pm = positive(b_lower, "b_lower"), nonnegative(psi_f, "psi_f"), nonnegative(psi_mu, "psi_mu")
    if positive(margin, "margin") < 1.0:
        raise DesignConstantError("margin", margin, ">= 1")
    rd = tuple(relative_degrees or (2,) * m)
    bound = _bound_vector(bound_deg, m)
    steps, chosen = [], []

    step1 = Inequality("step (1)", "b̲", ">", "3ψ_μ", b, 3 * pm)
    if not step1.holds:
        raise step1.error(ADVICE_STEP_1)
    if delta_mu is None or Delta is None:
        sd, dl = DESIGN_DEFAULTS["sqrt_delta_mu_over_b"] * b, DESIGN_DEFAULTS["Delta_over_b"] * b
        shrink = min(1.0, 0.5 * (b - 3 * pm) / (sd + dl))
        sd, dl = sd * shrink, dl * shrink
        rule = "the paper's ratios √δ_μ/b̲, Δ/b̲ (Remark 3)" + (f", scaled by {shrink:.3g}" if shrink < 1 else "")
        if delta_mu is None:
            delta_mu = _round_sig(sd**2, mode="nearest")
            chosen.append(("delta_mu", f"step (1): {rule}"))
        if Delta is None:
            Delta = _round_sig(dl, mode="nearest")
            chosen.append(("Delta", f"step (1): {rule}"))
    dm, Dl = positive(delta_mu, "delta_mu"), positive(Delta, "Delta")
    eq77 = Inequality("(77)", "b̲", ">", "√δ_μ + 3ψ_μ + Δ", b, math.sqrt(dm) + 3 * pm + Dl)
    if not eq77.holds:
        raise eq77.error(
            "choose smaller δ_μ, Δ (step (1): --delta-mu, --Delta), or make ψ_μ smaller with more nodes of μ̂ or "
            "a narrower region (auto_design's mu_nodes, tube_scale, width_fraction; `pinadapt bounds --mu-nodes N "
            "--tube-scale S --width-fraction W`)"
        )
    steps.append(f"step (1): b̲ = {b:.6g} > 3ψ_μ = {3 * pm:.6g}; δ_μ = {dm:.6g}, Δ = {Dl:.6g}; (77) {_sides(eq77)}")

    lam_vec = np.broadcast_to(np.asarray(DESIGN_DEFAULTS["lambda"] if lam is None else lam, dtype=np.float64), (m,))
    lam_vec = np.array([positive(v, "lambda") for v in lam_vec])
    if lam is None:
        chosen.append(("lambdas", f"step (2): default {DESIGN_DEFAULTS['lambda']:g} 1/s (the paper's case 1)"))
    phi_max = float(np.min(lam_vec ** (np.asarray(rd) - 1.0) * np.radians(bound)))
    if Phi is None:
        Phi = _round_sig(phi_max, mode="down")
        chosen.append(("Phi", "step (2): largest Φ with λ^(1-r)Φ <= bound, rounded down"))
    lambdas: float | tuple[float, ...] = float(lam_vec[0]) if np.all(lam_vec == lam_vec[0]) else tuple(lam_vec)
    trial = DesignConstants(b, pf, pm, dm, Dl, positive(Phi, "Phi"), lambdas, 1.0, 0.0, 0.0, 0.0, k_f, k_mu, mu_sign)
    d, rows, guaranteed = conditions(trial, dof=m, bound_deg=bound, relative_degrees=rd)
    for row in rows:
        if row.label.startswith(("step (2)", "(74a)")) and not row.holds:
            raise row.error(
                "choose a smaller Φ or a larger λ (step (2): --phi, --lambda)" if "step" in row.label else "see (77)"
            )
    steps.append(f"step (2): λ = {_fmt(lambdas)}, Φ = {trial.Phi:.6g}: λ^(1-r)Φ = {_fmt(guaranteed)}° <= bound")
    steps.append(f"step (3): δ_1 = {d.delta_1:.6g}, δ_2 = {d.delta_2:.6g}, δ_3 = {d.delta_3:.6g} by (65a-c)")

    given = {"k_s": k_s, "sigma_v": sigma_v, "sigma_f": sigma_f, "sigma_mu": sigma_mu}
    lower = {row.left: row for row in rows if row.label in ("(78a)", "(78b)", "(78c)", "(78d)")}
    values: dict[str, float] = {}
    flags = {"sigma_mu": "--sigma-mu", "k_s": "--k-s", "sigma_v": "--sigma-v", "sigma_f": "--sigma-f"}
    for name, symbol in (("sigma_mu", "σ_μ"), ("k_s", "k_s"), ("sigma_v", "σ_v"), ("sigma_f", "σ_f")):
        row = lower[symbol]
        if given[name] is None:
            rhs = row.rhs
            if name == "k_s" and rhs <= 0.0:  # ψ_f = 0: (78a) asks k_s >= 0, the law needs k_s > 0: (78a) at the floor
                rhs = math.sqrt(m) * PSI_F_FLOOR / ((1.0 - d.delta_1) * trial.Phi)
            values[name] = _round_sig(margin * rhs, mode="up")
            chosen.append((name, f"{row.label}: {margin:g} × lower bound, rounded up"))
        else:
            values[name] = float(given[name])  # type: ignore[arg-type]
            fixed = Inequality(row.label, symbol, row.relation, row.right, values[name], row.rhs)
            if not fixed.holds:
                raise fixed.error(f"choose {symbol} >= {row.rhs:.6g} ({flags[name]}) or leave it to the procedure")
    c = trial.replace(**values)
    steps.append(f"step (4): σ_μ = {c.sigma_mu:.6g} >= max(δ_2, δ_3) = {lower['σ_μ'].rhs:.6g} (78d)")
    steps.append(
        f"step (5): k_s = {c.k_s:.6g} >= {lower['k_s'].rhs:.6g} (78a); σ_v = {c.sigma_v:.6g}, σ_f = {c.sigma_f:.6g}"
        f" >= δ_1/(1-δ_1) = {lower['σ_v'].rhs:.6g} (78b-c)"
    )
    report = check_design(constants=c, dof=m, bound_deg=bound, relative_degrees=rd)
    return DesignReport(
        c, m, rd, bound, report.deltas, report.inequalities, report.guaranteed_bound_deg, tuple(steps), tuple(chosen)
    )


def _bound_vector(bound_deg: ArrayLike, m: int) -> FloatArray:
    raw = numeric_array(bound_deg, "bound_deg")
    if raw.ndim > 1 or raw.size not in (1, m):
        raise ShapeError("bound_deg", tuple(raw.shape), (m,))
    arr = np.broadcast_to(raw.ravel() if raw.ndim else raw, (m,)).copy()
    for v in arr:
        positive(float(v), "bound_deg")
    return arr


def _round_sig(x: float, *, mode: str, digits: int = DESIGN_DEFAULTS["digits"]) -> float:
    """x to ``digits`` significant digits: ``"up"`` (result >= x), ``"down"`` (<= x) or ``"nearest"``."""
    if not math.isfinite(x) or x <= 0.0:
        return x
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    ratio = x / scale
    k = math.ceil(ratio) if mode == "up" else math.floor(ratio) if mode == "down" else round(ratio)

    def value(k: int) -> float:
        return float(f"{k * scale:.{digits + 1}g}")

    while mode == "up" and value(k) < x:
        k += 1
    while mode == "down" and value(k) > x:
        k -= 1
    return value(k)


def _sides(row: Inequality) -> str:
    return f"{row.left} = {row.lhs:.6g} {row.relation} {row.right} = {row.rhs:.6g}: {'holds' if row.holds else 'FAILS'}"


def _fmt(value: Any) -> str:
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    return f"{arr[0]:.4g}" if np.all(arr == arr[0]) else "[" + ", ".join(f"{v:.4g}" for v in arr) + "]"
