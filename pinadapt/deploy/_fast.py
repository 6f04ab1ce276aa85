"""The compiled sample of :class:`~pinadapt.deploy.controller.ArmController` (private).

:meth:`ArmController.step <pinadapt.deploy.controller.ArmController.step>` in numpy is the reference:
the velocity filter (:class:`~pinadapt.control.sensing.VelocityFilter`), the reference sample, and
:class:`~pinadapt.control.actuated.ActuatedLoop` around the compiled law, a few dozen numpy operations
on arrays of two to six entries at a fraction of a microsecond each, which together cost more than the
law itself. :class:`CompiledStep` does the same sample in one call of
:func:`pinadapt.control._numba_loop.arm_step`: the filter, z = P q, ż = P q̇_f, the law's kernel, the
learned feedforward, τ = P v, the command filter, the drive's limits and the weights restored while a
limit acts, on the very state arrays of the numpy path (the filter's, the loop's, the law's), so that
either path can take any sample. A :class:`~pinadapt.trajectories.base.Sinusoid` reference, or a
:class:`~pinadapt.trajectories.blend.BlendedStart` of one, is sampled inside the call with the same
operations in the same order (bit-identical); any other trajectory is sampled in Python and passed in.

The two paths give the same torques and weights to rounding: the numpy path's matrix products go through
BLAS, which may fuse a multiply and an add; the compiled one adds the products in order
(``tests/test_controller_object.py`` checks 1e-12 over a closed loop). It is used when the wrapped law is a
compiled :class:`~pinadapt.control.digital.DigitalController` without a gain estimator (a design's
controller: its gain bound ḡ replaces the estimator); otherwise, or with ``PINADAPT_KERNEL=numpy``, the
numpy path runs. A sample whose measurement, reference or law output is not finite is left to the numpy
path (which applies the law's ``on_nonfinite``); the compiled call changes nothing then.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.control import kernels
from pinadapt.control.digital import DigitalController
from pinadapt.trajectories.base import Sinusoid
from pinadapt.trajectories.blend import BlendedStart

if TYPE_CHECKING:
    from pinadapt.deploy.controller import ArmController

FloatArray = NDArray[np.float64]

__all__ = ["CompiledStep", "compiled_step"]

_F64 = np.dtype(np.float64)
# _numba_loop's constants (not imported here: importing that module compiles or loads the kernels)
_REF_GIVEN, _REF_SINUSOID, _REF_BLENDED = 0, 1, 2


def compiled_step(ctrl: ArmController) -> CompiledStep | None:
    """The compiled sample of ``ctrl``, or None where the numpy path must run (module docstring)."""
    digital = ctrl.loop.law
    if not (isinstance(digital, DigitalController) and digital.compiled and digital.estimator is None):
        return None
    mod = digital._kernel_module
    if mod is None or not hasattr(mod, "arm_step"):
        return None
    return CompiledStep(ctrl, digital, mod)


def reference_arrays(reference: Any, m: int, k: int) -> tuple[int, FloatArray]:
    """(kind, constants) of ``reference`` for the compiled call: a sinusoid, a blended start of one, or given."""
    base = reference.base if type(reference) is BlendedStart else reference
    if type(base) is not Sinusoid or base.m != m or base.order + 1 != k:
        return _REF_GIVEN, np.zeros(1)
    omega_col, phase_col, quarter_turns, scale = base._terms
    parts = [omega_col.ravel(), phase_col.ravel(), quarter_turns.ravel(), scale.ravel(), np.asarray(base.offset)]
    if reference is base:
        return _REF_SINUSOID, np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)
    dur = reference.duration
    poly = np.array([[reference._poly[j][kk] for kk in range(k)] for j in range(3)], dtype=np.float64)  # (3, K, 6)
    dur_k = np.array([dur**kk for kk in range(k)], dtype=np.float64)  # as BlendedStart.sample divides
    parts += [np.array([dur]), reference._c.ravel(), poly.ravel(), dur_k, np.arange(6.0)]
    return _REF_BLENDED, np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)


class CompiledStep:
    """:meth:`step` = one ``ArmController.step`` after its start, compiled (module docstring)."""

    def __init__(self, ctrl: ArmController, digital: DigitalController, module: Any) -> None:
        loop = ctrl.loop
        self.ctrl, self.loop, self.digital = ctrl, loop, digital
        self._arm_step = module.arm_step
        m = ctrl.m
        self.m = m
        self.k = digital.controller.layout.desired_shape[1]
        self._desired_shape = (m, self.k)
        self._arm_c = self._constants(_REF_GIVEN)
        args = digital._kernel_args
        assert args is not None  # digital.compiled
        self._law, self._est = args
        self._state = digital._no_estimator
        self._out_size = digital._out_size
        self._work = digital._work
        self._vf_y = ctrl.velocity_filter._y
        self._aw = np.zeros(int(module.arm_work_size(m, self.k, digital.controller.n_weights)))
        self._desired = np.zeros(self._desired_shape)
        self._ref = np.zeros(1)
        self._reference: Any = None
        self._given = True

    def _constants(self, kind: int) -> FloatArray:
        """The ``arm_c`` argument: the filters', feedforward's and limits' constants, read from the objects now."""
        ctrl, loop = self.ctrl, self.loop
        head = [
            ctrl.velocity_filter.alpha,
            loop._alpha,
            loop.feedforward,
            1.0 if loop.enforced else 0.0,
            1.0 if loop.adaptation == "frozen" else 0.0,
            float(kind),
        ]
        parts = [
            np.array(head),
            loop.scale.ravel(),
            loop.effort,
            loop.rate * loop.sample_time,  # the step of apply_limits
            1e-12 * loop.effort,  # the tolerance of "limited"
        ]
        return np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)

    def set_reference(self, reference: Any) -> None:
        """Use ``reference`` (the controller's r(t)) from now on; the constants are read again (at every start)."""
        kind, arrays = reference_arrays(reference, self.m, self.k)
        self._arm_c = self._constants(kind)
        self._ref = arrays
        self._reference = reference
        self._given = kind == _REF_GIVEN

    def step(self, t: float, q: Any, qdot: Any) -> FloatArray | None:
        """The torque [N·m], shape (m,); None: this sample is the numpy path's (nothing was changed)."""
        m = self.m
        if not (
            type(q) is np.ndarray
            and type(qdot) is np.ndarray
            and q.dtype is _F64
            and qdot.dtype is _F64
            and q.shape == (m,)
            and qdot.shape == (m,)
            and q.strides == (8,)
            and qdot.strides == (8,)
            and self.ctrl.velocity_filter._set
        ):
            return None  # converted, checked and run by the numpy path
        tf = float(t)
        if self._given:
            desired = self._reference.sample(tf)
            if not (type(desired) is np.ndarray and desired.dtype is _F64 and desired.shape == self._desired_shape):
                return None
            desired = np.ascontiguousarray(desired)
        else:
            desired = self._desired
        digital, loop = self.digital, self.loop
        out = np.empty(self._out_size)
        tau = np.empty(m)
        status = self._arm_step(
            tf,
            q,
            qdot,
            desired,
            digital.weights,
            self._law,
            self._est,
            self._state,
            out,
            self._work,
            self._arm_c,
            self._ref,
            self._vf_y,
            loop._tau,
            loop._counts,
            loop._limited,
            self._aw,
            tau,
        )
        if status & kernels.ST_FALLBACK:
            self.sync()
            return None
        digital._last, digital._last_out = None, out
        return tau

    def sync(self) -> None:
        """Before a sample of the numpy path: the held torque of the law's ``on_nonfinite`` is the last u."""
        digital = self.digital
        if digital._last_out is not None:
            digital._u_hold = digital._last_out[: self.m]
