"""The controllers of ``pinadapt compare``, each with its gains and how they were chosen.

Every gain derives from the paper's design constants in use (λ, k_s, b̲, and
for the network laws all of them), by a rule stated here and printed with
every comparison; nothing is tuned per controller:

=================== ===================================================== ======================
controller          law                                                   gains
=================== ===================================================== ======================
robust_adaptive     (51), (54a-b), (56): the paper                        the design constants
ce_zero             (50) with (54a-b), θ(0) = 0                           the same
ce_prior            (50) with (54a-b), μ̂(0) ≈ b̲ (:func:`prior_mu_weights`) the same
known_approx        (26), f^a, μ^a fitted offline (``estimate_psi``)       the same
computed_torque     M(q)(q̈_d - K_D ė - K_P e) + h, exact nominal model    K_P = λ², K_D = 2λ
pd                  -K_D(ė + λe)                                          K_D = k_s/b̲, K_P = λK_D
slotine_li          Y θ̂ - K_D s, θ̂̇ = -ΓYᵀs, θ̂(0) = 0                     Λ = λ, K_D = k_s/b̲, Γ = γI
slotine_li_nominal  the same, θ̂(0) = π of the nominal URDF (a good guess) the same
=================== ===================================================== ======================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.baselines.ce import CertaintyEquivalenceController, prior_mu_weights
from pinadapt.baselines.computed_torque import ComputedTorqueController
from pinadapt.baselines.known import KnownApproximationController
from pinadapt.baselines.pd import PDController, pd_gain_from_design
from pinadapt.baselines.slotine_li import SlotineLiController, inertial_parameters
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.interface import Controller
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks
from pinadapt.design.approximation import ApproximationFit, OperatingRegion, estimate_psi
from pinadapt.errors import DesignConstantError
from pinadapt.plant.robot import RobotModel
from pinadapt.trajectories.base import Trajectory

FloatArray = NDArray[np.float64]

#: Every controller key, in table order.
CONTROLLER_KEYS = (
    "robust_adaptive",
    "ce_zero",
    "ce_prior",
    "known_approx",
    "computed_torque",
    "pd",
    "slotine_li",
    "slotine_li_nominal",
)

#: Γ = γ I of Slotine-Li (pinadapt's choice: unit gain, the first value tried; see the README's sensitivity).
DEFAULT_GAMMA = 1.0

#: Samples of the b̲ prior's fit (and its seed); the offline fit of (26) uses estimate_psi's defaults.
PRIOR_SAMPLES = {"fit_samples": 5_000, "seed": 0}


@dataclass(frozen=True)
class Entry:
    """One controller of the comparison.

    Attributes:
        key: its name in tables and files (:data:`CONTROLLER_KEYS`).
        label: a human-readable name with the equation.
        controller: the law (a :class:`~pinadapt.control.interface.Controller`).
        gains: every gain and setting, as plain data (``controller.describe()``).
        chosen: how the gains were chosen.
    """

    key: str
    label: str
    controller: Controller
    gains: dict[str, Any]
    chosen: str


def prior_weights(networks: Networks, trajectory: Trajectory, m: int, mu0: float) -> FloatArray:
    """θ(0) with Θ_f = 0 and μ̂ ≈ mu0 in every direction over the networks' tube (seeded samples)."""
    region = OperatingRegion.around(trajectory, networks)
    x, _ = region.sample(PRIOR_SAMPLES["fit_samples"], np.random.default_rng(PRIOR_SAMPLES["seed"]))
    return prior_mu_weights(networks, m, mu0, x[:, 0::2])


def offline_fit(robot: RobotModel, networks: Networks, trajectory: Trajectory) -> ApproximationFit:
    """f^a, μ^a of (26): the least-squares fit of the networks to the nominal plant over the tube (as ``bounds``)."""
    return estimate_psi(plant=robot, networks=networks, region=OperatingRegion.around(trajectory, networks))


def build_entries(
    *,
    robot: RobotModel,
    trajectory: Trajectory,
    constants: DesignConstants,
    networks: Networks,
    keys: tuple[str, ...] = CONTROLLER_KEYS,
    gamma: float = DEFAULT_GAMMA,
    fit: ApproximationFit | None = None,
) -> list[Entry]:
    """The controllers ``keys`` for ``robot`` with gains from ``constants`` (module docstring).

    Args:
        robot: the nominal arm (computed torque's model, Slotine-Li's kinematics, the fit's plant).
        trajectory: y_d(t) (the networks' tube, for the fit and the prior).
        constants: the design constants of (51).
        networks: the RBF layout of (51), shared by (50) and (26).
        keys: which controllers, a subset of :data:`CONTROLLER_KEYS`.
        gamma: γ of Slotine-Li's Γ = γI.
        fit: the offline fit for (26); computed if needed and not given.

    Raises:
        DesignConstantError: an unknown key.
    """
    unknown = [k for k in keys if k not in CONTROLLER_KEYS]
    if unknown:
        raise DesignConstantError("controllers", unknown, f"names from {list(CONTROLLER_KEYS)}")
    m = robot.m
    layout = OutputLayout.manipulator(m)
    lam = np.asarray(constants.lambda_vector(m))
    k_d = pd_gain_from_design(constants.k_s, constants.b_lower)
    same = "the design constants of (51), unchanged"
    pd_rule = f"K_D = k_s/b̲ = {constants.k_s:g}/{constants.b_lower:g} = {k_d:.4g} (the k_s term of (51) at μ̂ = b̲)"
    out: list[Entry] = []
    for key in keys:
        ctl: Controller
        if key == "robust_adaptive":
            ctl, label, chosen = RobustAdaptiveController(constants, networks, layout), "(51) robust adaptive", same
        elif key == "ce_zero":
            ctl = CertaintyEquivalenceController(constants, networks, layout, weights0_note="zero (as (51))")
            label, chosen = "(50) CE, θ(0) = 0", same
        elif key == "ce_prior":
            w0 = prior_weights(networks, trajectory, m, constants.b_lower)
            note = f"Theta_f = 0; theta_0 fitted to b_ij = b_lower*delta_ij (mu_hat ~ {constants.b_lower:g})"
            ctl = CertaintyEquivalenceController(constants, networks, layout, weights0=w0, weights0_note=note)
            label, chosen = "(50) CE, μ̂(0) ≈ b̲", same
        elif key == "known_approx":
            fit = fit or offline_fit(robot, networks, trajectory)
            note = (
                f"estimate_psi on the nominal plant: psi_f = {fit.psi_f:.4g} rad/s^2, psi_mu = {fit.psi_mu:.4g} "
                f"({fit.fit_samples} fit, {fit.held_out_samples} held-out samples, seed {fit.seed})"
            )
            ctl = KnownApproximationController(constants, networks, layout, fit.weights, fit_note=note)
            label, chosen = "(26) known f^a, μ^a (offline fit)", f"{same}; f^a, μ^a from {note}"
        elif key == "computed_torque":
            rule = f"K_P = λ², K_D = 2λ with λ = {_vec(lam)} (both error poles at -λ)"
            ctl = ComputedTorqueController(robot, lam, gain_note=rule)
            label, chosen = "computed torque (exact model)", rule
        elif key == "pd":
            chosen = pd_rule + f", K_P = λK_D with λ = {_vec(lam)}"
            ctl, label = PDController(layout, lam, k_d, gain_note=chosen), "PD"
        else:  # slotine_li, slotine_li_nominal
            nominal = key == "slotine_li_nominal"
            theta0 = inertial_parameters(robot) if nominal else None
            start = "the nominal URDF's π" if nominal else "0"
            chosen = f"Λ = λ = {_vec(lam)}, {pd_rule}, Γ = {gamma:g}·I (pinadapt's unit choice), θ̂(0) = {start}"
            ctl = SlotineLiController(robot, lam, k_d, gamma, theta0=theta0, gain_note=chosen)
            label = "Slotine-Li, θ̂(0) = nominal π" if nominal else "Slotine-Li, θ̂(0) = 0"
        out.append(Entry(key, label, ctl, ctl.describe(), chosen))
    return out


def _vec(values: FloatArray) -> str:
    vals = np.unique(values)
    return f"{vals[0]:g}" if vals.size == 1 else "[" + ", ".join(f"{v:g}" for v in values) + "]"
