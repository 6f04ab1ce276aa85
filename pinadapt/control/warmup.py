"""Compile (or load from numba's cache) the control kernels before a loop needs them.

A real-time loop must never wait for a compiler in its first ``step``: call
:func:`warm_up` during start-up. Without an argument it builds a one-joint
controller, takes one sampled-data step and one continuous-time
``weight_rate`` evaluation with the compiled kernel, and returns whether the
kernels are available.

numba compiles one specialisation per argument *type*: dtype, number of
dimensions, layout and whether an array is read-only, not its length. So the
one-joint warm-up serves any arm size m as long as the arrays handed to the
kernel have the same types, which :func:`pinadapt.control.kernels.law_arrays`
ensures (fresh writable copies). Loading a specialisation from the cache still
costs tens of milliseconds on its first call in a process, so a real-time
loop passes its own :class:`~pinadapt.control.digital.DigitalController` to
:func:`warm_up`: a throw-away copy of it (same controller, sample time and
settings) takes a few steps, so the loop's first step runs code already loaded
and run. :func:`compiled_signatures` counts the specialisations compiled or
loaded so far; a loop can compare it before and after its first cycle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pinadapt.control import kernels
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks, RBFLayer, StructuredMu

if TYPE_CHECKING:
    from numpy.typing import NDArray

#: The controller's compiled functions (:mod:`pinadapt.control._numba_loop`; the RK4 ones are the plant's).
KERNEL_FUNCTIONS = ("digital_step", "weight_rate")


def warm_up(digital: DigitalController | None = None, *, steps: int = 5) -> bool:
    """Compile (or load from cache) the kernels now; True if they are available.

    Args:
        digital: the controller a loop is about to run; a copy of it (same
            controller and settings, its own weights and estimator) takes
            ``steps`` steps, at x = 0 and a zero desired sample, so that the
            exact specialisation it needs is loaded and has run. The argument
            itself is not changed. None: the one-joint warm-up only.
        steps: steps of the copy (>= 1).
    """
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
    if digital is not None:
        twin = DigitalController(
            digital.controller,
            digital.sample_time,
            gain_limit=digital.gain_limit,
            kappa=digital.kappa,
            input_delay=digital.input_delay,
            kernel=digital.kernel,
        )
        layout = digital.controller.layout
        x: NDArray[np.float64] = np.zeros(layout.r)
        desired: NDArray[np.float64] = np.zeros(layout.desired_shape)
        for k in range(max(1, int(steps))):
            twin.step(k * digital.sample_time, x, desired)
    return True


def compiled_signatures() -> int:
    """Specialisations of the controller's kernels compiled or loaded in this process (0 without numba)."""
    mod = kernels.compiled_module()
    if mod is None:
        return 0
    return sum(len(getattr(mod, name).signatures) for name in KERNEL_FUNCTIONS)
