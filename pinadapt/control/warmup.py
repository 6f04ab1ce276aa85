"""Compile (or load from numba's cache) the control kernels before a loop needs them.

A real-time loop must never wait for a compiler in its first ``step``: call
:func:`warm_up` during start-up. It builds a one-joint controller, takes one
sampled-data step and one continuous-time ``weight_rate`` evaluation with the
compiled kernel, and returns whether the kernels are available.
"""

from __future__ import annotations

import numpy as np

from pinadapt.control import kernels
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks, RBFLayer, StructuredMu


def warm_up() -> bool:
    """Compile (or load from cache) the kernels now; True if they are available."""
    if kernels.compiled_module() is None:
        return False
    # Any valid constants do: the compiled code does not depend on their values.
    constants = DesignConstants(
        b_lower=0.152, psi_f=1.0, psi_mu=0.01, delta_mu=0.002, Delta=0.002, Phi=0.3,
        lambdas=20.0, k_s=20.0, sigma_v=0.15, sigma_f=0.15, sigma_mu=0.15, k_f=1.0, k_mu=0.01,
    )  # fmt: skip
    layer = RBFLayer(np.zeros((1, 2)), np.ones(2))
    nets = Networks(layer, StructuredMu(RBFLayer(np.zeros((1, 1)), np.ones(1), inputs=np.array([0])), 1))
    ctl = RobustAdaptiveController(constants, nets, OutputLayout.manipulator(1))
    DigitalController(ctl, 1e-3, kernel="compiled").step(0.0, np.array([0.1, 0.0]), np.zeros((1, 3)))
    ctl.weight_rate(np.array([0.1, 0.0]), np.zeros((1, 3)), ctl.initial_weights())
    return True
