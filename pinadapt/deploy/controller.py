"""``tau = ctrl.step(t, q, qdot)``: the controller of ``pinadapt run`` as one object for your own loop.

Per sample k, with the measured angle q_k [rad] and velocity q̇_k [rad/s]
(shape (m,) each, in the order of :attr:`ArmController.joint_names`):

1. the velocity filter of the loop's sensing (:class:`~pinadapt.control.sensing.VelocityFilter`;
   none with ideal sensing);
2. the reference r(t): y_d(t) blended from the first measured state over
   ``blend_s`` seconds (:class:`~pinadapt.trajectories.blend.BlendedStart`);
3. the law in z = P q (:class:`~pinadapt.control.digital.DigitalController`: (51),
   (54a-b), (56), the zero-order-hold gain limit with the design's margin constant
   κ and gain bound ḡ) and the learned feedforward, behind the command filter and
   the drive's effort and rate limits (:class:`~pinadapt.control.actuated.ActuatedLoop`);
4. the torque returned is the one the drive will apply, τ_k [N·m], shape (m,);
   the adaptation learns from it.

The first call of :meth:`ArmController.step` after construction or :meth:`ArmController.reset`
starts the reference at the measured state (or give the start to ``reset``). ``t`` is the time
since that start [s]; a loop that counts samples passes k·T. Nothing here knows the
robot's model: the object holds constants only (:meth:`ArmController.describe` lists them, with
what the design computed offline from the model and how).

Steps 1-4 run in one compiled call per sample (:mod:`pinadapt.deploy._fast`) where the law has the
compiled kernel and no gain estimator (a design's controller); the numpy code of this module and of
:class:`~pinadapt.control.actuated.ActuatedLoop` is the reference it reproduces (to rounding) and the
path everything else takes.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive
from pinadapt.control.actuated import ActuatedLoop
from pinadapt.control.controller import ControlTerms, RobustAdaptiveController
from pinadapt.control.digital import DEFAULT_KAPPA, DigitalController
from pinadapt.control.sensing import Sensing, VelocityFilter
from pinadapt.deploy._fast import CompiledStep, compiled_step
from pinadapt.errors import DesignConstantError, NonFiniteError
from pinadapt.trajectories.base import Trajectory
from pinadapt.trajectories.blend import DEFAULT_BLEND_S, blended

FloatArray = NDArray[np.float64]

__all__ = ["ArmController", "load_controller"]


class ArmController:
    """The sampled controller of one arm (module docstring).

    Args:
        law: the law and networks (designed in z = P q when ``scale`` is given).
        sample_time: T [s] (1e-3 for a 1 kHz loop).
        trajectory: y_d(t) in joint coordinates; ``sample(t)`` has shape (m, 3) [rad, rad/s, rad/s²].
        effort: E_i [N·m], shape (m,). rate: R_i [N·m/s], shape (m,).
        enforced: False: the drive's limits are not modelled (an unlimited arm).
        scale: P, shape (m, m), symmetric positive definite; None = identity (the law in joint space).
        command_filter_s: τ_c [s] of the command low-pass (0: none).
        blend_s: the blended start's duration [s] (0: the unblended reference y_d).
        adaptation: ``"frozen"`` or ``"free"`` while a drive limit acts.
        feedforward: c_ff of the learned feedforward (:class:`ActuatedLoop`), 0 = none.
        sensing: the loop's sensing; the controller applies its velocity filter and tells the
            law its delay. Default :class:`Sensing` () (one sample, 18-bit encoder, 100 Hz).
        kappa: κ of the zero-order-hold gain limit (T K <= κ).
        gain_bound: ḡ, the upper bound of the input gain along S used by the gain limit
            (offline, from the design); None = the measured gain (the gain estimator).
        joint_names: the joints, in the order of q; default ``joint1..m``.
        info: plain data kept with the controller (the design's label, reasons, provenance).
        weights: initial θ, shape (n_weights,); default zero.
    """

    def __init__(
        self,
        law: RobustAdaptiveController,
        *,
        sample_time: float,
        trajectory: Trajectory,
        effort: ArrayLike,
        rate: ArrayLike,
        enforced: bool = True,
        scale: ArrayLike | None = None,
        command_filter_s: float = 0.0,
        blend_s: float = DEFAULT_BLEND_S,
        adaptation: str = "frozen",
        feedforward: float = 0.0,
        sensing: Sensing | None = None,
        kappa: float = DEFAULT_KAPPA,
        gain_bound: float | None = None,
        joint_names: tuple[str, ...] | list[str] | None = None,
        info: dict[str, Any] | None = None,
        weights: ArrayLike | None = None,
        law_loop: Any = None,
    ) -> None:
        m = law.layout.m
        if law.layout.relative_degrees != (2,) * m:
            raise DesignConstantError("law layout", law.layout.relative_degrees, f"a manipulator's (2,)*{m}")
        if trajectory.m != m or trajectory.order < 2:
            raise DesignConstantError("trajectory", f"m={trajectory.m}, order={trajectory.order}", f"m={m}, order>=2")
        self.law = law
        self.m = m
        self.sample_time = positive(sample_time, "sample_time")
        self.trajectory = trajectory
        self.sensing = Sensing() if sensing is None else sensing
        if not isinstance(self.sensing, Sensing):
            raise DesignConstantError("sensing", type(sensing).__name__, "a pinadapt.control.sensing.Sensing")
        self.blend_s = float(blend_s)
        if not (np.isfinite(self.blend_s) and self.blend_s >= 0.0):
            raise DesignConstantError("blend_s", blend_s, ">= 0 s")
        self.kappa = float(kappa)
        self.gain_bound = None if gain_bound is None else float(gain_bound)
        names = tuple(joint_names) if joint_names is not None else tuple(f"joint{i + 1}" for i in range(m))
        if len(names) != m:
            raise DesignConstantError("joint_names", list(names), f"{m} names")
        self.joint_names = names
        self.info = copy.deepcopy(info) if info is not None else {}
        # the wrapped law: the paper's digital law, or (baselines) any law in a ForwardEulerLoop
        digital = (
            law_loop
            if law_loop is not None
            else DigitalController(
                law,
                self.sample_time,
                weights=weights,
                kappa=self.kappa,
                input_delay=self.sensing.delay_samples,
                gain_bound=self.gain_bound,
            )
        )
        self.loop = ActuatedLoop(
            digital,
            sample_time=self.sample_time,
            effort=effort,
            rate=rate,
            enforced=enforced,
            scale=scale,
            filter_time=command_filter_s,
            adaptation=adaptation,
            feedforward=feedforward,
        )
        self.velocity_filter = VelocityFilter(self.sensing.velocity_filter_hz, self.sample_time, m)
        self._x = np.zeros(2 * m)
        self.reference: Trajectory = trajectory
        self._started = False
        self.start_q: FloatArray | None = None
        self.start_qdot: FloatArray | None = None

    # ------------------------------------------------------------------ state
    @property
    def weights(self) -> FloatArray:
        """θ, the networks' weights (updated by every :meth:`step`)."""
        return self.loop.weights

    @property
    def last(self) -> ControlTerms | None:
        """The law's terms at the last step (in z)."""
        return self.loop.last

    @property
    def digital(self) -> Any:
        """The wrapped digital law."""
        return self.loop.law

    @property
    def estimator(self) -> Any:
        return self.loop.estimator

    def reset(self, q: ArrayLike | None = None, qdot: ArrayLike | None = None) -> None:
        """Back to the start: weights zero (or the initial ones), zero torque, filters empty.

        Args:
            q, qdot: the measured start, shape (m,) [rad, rad/s]: the blended reference starts there.
                None: the next :meth:`step` starts it at the state it is given.
        """
        self.loop.reset()
        self.velocity_filter.reset()
        self._started = False
        self.reference = self.trajectory
        if q is not None:
            qa = as_array(q, (self.m,), "q")
            va = np.zeros(self.m) if qdot is None else as_array(qdot, (self.m,), "qdot")
            self._start(qa, va)

    #: the compiled sample (:mod:`pinadapt.deploy._fast`), built at the first start (``_use_compiled``
    #: False: the numpy path only)
    _use_compiled = True
    _fast: CompiledStep | None = None
    _fast_built = False

    def _start(self, q: FloatArray, qdot: FloatArray) -> None:
        self.start_q, self.start_qdot = q.copy(), qdot.copy()
        self.reference = blended(self.trajectory, q, qdot, self.blend_s)
        self.velocity_filter.reset(qdot)
        self._started = True
        if not self._fast_built:
            self._fast = compiled_step(self) if self._use_compiled else None
            self._fast_built = True
        if self._fast is not None:
            self._fast.set_reference(self.reference)

    # ------------------------------------------------------------------ the sample
    def step(self, t: float, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """One sample: the torque to send now [N·m], shape (m,), one the drive can give.

        Args:
            t: time since the start [s].
            q: measured joint angles, shape (m,) [rad].
            qdot: measured joint velocities, shape (m,) [rad/s] (the controller low-passes them).
        """
        fast = self._fast
        if fast is not None and self._started:
            tau = fast.step(t, q, qdot)
            if tau is not None:
                return tau
        return self._step_numpy(t, q, qdot)

    def _step_numpy(self, t: float, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """:meth:`step` with q, q̇ converted and checked, the start made: the compiled sample
        (:mod:`pinadapt.deploy._fast`) where it applies, else the numpy reference below it."""
        m = self.m
        if not (type(q) is np.ndarray and q.shape == (m,) and q.dtype == np.float64):
            q = as_array(q, (m,), "q", finite=False)
        if not (type(qdot) is np.ndarray and qdot.shape == (m,) and qdot.dtype == np.float64):
            qdot = as_array(qdot, (m,), "qdot", finite=False)
        if not self._started:
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
                raise NonFiniteError(
                    f"the first sample (the start) must be finite: q={q.tolist()}, qdot={qdot.tolist()}"
                )
            self._start(q, qdot)
        fast = self._fast
        if fast is not None:  # q, q̇ converted and the start done: the compiled sample if it can take it
            tau = fast.step(t, q, qdot)
            if tau is not None:
                return tau
            fast.sync()
        v = self.velocity_filter(qdot)
        x = self._x
        x[0::2] = q
        x[1::2] = v
        return self.loop._step(x.copy(), self.reference.sample(float(t)))

    # ------------------------------------------------------------------ plain data
    def describe(self) -> dict[str, Any]:
        """Every constant of the controller and its sampled-data settings, as plain data."""
        return {
            "kind": "pinadapt.ArmController",
            "joint_names": list(self.joint_names),
            "sample_time_s": self.sample_time,
            "rate_hz": 1.0 / self.sample_time,
            "law": self.law.describe(),
            "loop": self.loop.describe(),
            "sensing": self.sensing.to_dict(),
            "kappa": self.kappa,
            "gain_bound": self.gain_bound,
            "blend_s": self.blend_s,
            "trajectory": self.trajectory.describe(),
            "effort_Nm": self.loop.effort.tolist(),
            "rate_Nm_per_s": self.loop.rate.tolist(),
            "limits_enforced": self.loop.enforced,
            "info": self.info,
        }

    def save(self, path: Any) -> Any:
        """Write the controller to ``path`` (TOML, arrays beside it): :func:`pinadapt.deploy.files.save_controller`."""
        from pinadapt.deploy.files import save_controller

        return save_controller(self, path)


def load_controller(path: Any) -> ArmController:
    """The controller saved by :meth:`ArmController.save` (or ``pinadapt design --save``) at ``path``.

    Reads the TOML file and the arrays beside it (:mod:`pinadapt.deploy.files`); needs no model library.

    Raises:
        ConfigError: the file is missing, not TOML, of another format, or an entry is missing or mistyped.
    """
    from pinadapt.deploy.files import read_controller

    law, kwargs = read_controller(path)
    return ArmController(law, **kwargs)
