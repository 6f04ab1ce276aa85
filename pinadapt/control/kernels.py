"""Which implementation evaluates the law: the compiled kernel (numba) or the numpy reference.

The numpy code in :mod:`pinadapt.control.controller`, :mod:`pinadapt.control.digital` and
:mod:`pinadapt.control.gain_estimator` is the reference: it is written after the
paper's equations and is what the tests of the law check. A 1 kHz loop cannot
afford it, though: on the two-link arm one sampled-data step with the default
networks and the ZOH gain limit costs about 90 µs in numpy. Line-profiled, a
third of it is the gain estimator (its normalised LMS step alone a quarter),
a third the law's evaluation (the RBF layers a fifth of the step, one of them
computed twice), and the rest the gain limit, the backward-Euler μ̂ step and
input checks: dozens of operations on arrays of 2-256 entries at ~0.3 µs of
numpy overhead each. :mod:`pinadapt.control._numba_law` and :mod:`pinadapt.control._numba_loop`
do the same arithmetic in one compiled call per step (~10 µs, of which ~2 µs
is numba's argument dispatch).

``kernel`` (an argument of :class:`~pinadapt.control.digital.DigitalController` and
:class:`~pinadapt.control.controller.RobustAdaptiveController`):

* ``"auto"`` (default): compiled when numba imports and the controller is
  made of pinadapt's own classes (RBF layers, structured or direct μ̂, the
  incremental gain estimator); the reference otherwise.
* ``"compiled"``: compiled, or :class:`~pinadapt.errors.DesignConstantError`
  saying why not.
* ``"numpy"``: the reference, always.

Both give the same torques and weights to rounding (1e-12 on random inputs,
``tests/test_kernels.py``); the environment variable ``PINADAPT_KERNEL=numpy``
makes ``"auto"`` mean ``"numpy"``. The law is not smooth (the boundary layer
‖S‖ = Φ, the ramp of ρ, the max of the gain limit), so in a long closed-loop
run a rounding-level difference can flip one of its branches at some sample,
after which the two runs differ by ~1e-3 rad: for the paper's case at 1 kHz,
max |e| in [1, 2] s is 1.323°, 0.529° with numpy and 1.280°, 0.514° compiled
(at 5 kHz and in continuous time they agree to 1e-4°). Any change of
rounding (another BLAS, another numpy) does the same.

The first use after installing compiles the kernels (about 5 s on a 2-core
machine) and stores them in numba's cache (``cache=True``); later processes
load them in well under a second. :func:`pinadapt.control.warmup.warm_up` does this ahead of a
real-time loop, so that no ``step`` call ever waits for a compiler.
"""

from __future__ import annotations

import hashlib
import importlib
import os
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.control.networks import RBFLayer, StructuredMu
from pinadapt.errors import DesignConstantError

if TYPE_CHECKING:
    from pinadapt.control.controller import RobustAdaptiveController
    from pinadapt.control.gain_estimator import IncrementalGainEstimator

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

KERNELS = ("auto", "compiled", "numpy")

#: Status bits returned by the compiled sampled-data step.
ST_NONFINITE_INPUT, ST_U_NONFINITE, ST_NLMS = 1, 2, 4
#: Status bits of the compiled controller-object step (``_numba_loop.arm_step``): a drive limit acted this
#: sample; nothing was changed and the numpy path must take this sample (a non-finite input or output).
ST_LIMITED, ST_FALLBACK = 8, 16

_module: ModuleType | None = None
_import_error: str | None = None


def compiled_module() -> ModuleType | None:
    """The compiled kernels (:mod:`pinadapt.control._numba_loop`, also serving ``weight_rate``); None without numba."""
    global _module, _import_error
    if _module is None and _import_error is None:
        try:
            _use_source_keyed_cache()
            _module = importlib.import_module("pinadapt.control._numba_loop")
        except ImportError as exc:  # numba missing, or too old/new for this numpy
            _import_error = f"{type(exc).__name__}: {exc}"
    return _module


#: The files the compiled kernels are built from (the loop inlines the law and reads this module's constants).
KERNEL_SOURCES = ("_numba_law.py", "_numba_loop.py", "kernels.py")


def kernel_cache_dir() -> Path:
    """numba's on-disk cache directory for these kernels: ``<base>/numba-<sha256 of the sources>``.

    numba's ``cache=True`` keys each compiled function on its own source file
    only, so a function that inlines code from another module (the sampled-data
    step inlines the law) would keep a stale compilation when only the other
    module changes, e.g. after an upgrade: wrong torques, silently. Keying the
    whole cache on the SHA-256 of every file in :data:`KERNEL_SOURCES` makes a
    change anywhere compile afresh. ``<base>`` is ``$NUMBA_CACHE_DIR`` if set,
    else ``$XDG_CACHE_HOME/pinadapt`` (``~/.cache/pinadapt``).
    """
    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in KERNEL_SOURCES:
        digest.update((here / name).read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "pinadapt"
    )
    return Path(base) / f"numba-{digest.hexdigest()[:16]}"


def _use_source_keyed_cache() -> None:
    import numba

    setattr(numba.config, "CACHE_DIR", str(kernel_cache_dir()))  # noqa: B010  (read at decoration)


def check_kernel(kernel: str) -> str:
    """Validate a ``kernel`` argument (one of :data:`KERNELS`)."""
    if kernel not in KERNELS:
        raise DesignConstantError("kernel", kernel, f"one of {KERNELS}")
    return kernel


def numpy_forced(kernel: str) -> bool:
    """True if ``kernel`` asks for the reference: ``"numpy"``, or ``"auto"`` with ``PINADAPT_KERNEL=numpy``."""
    return kernel == "numpy" or (kernel == "auto" and os.environ.get("PINADAPT_KERNEL", "").lower() == "numpy")


def use_compiled_or_raise(what: str) -> None:
    """Raise the error for ``kernel="compiled"`` when numba is missing."""
    if compiled_module() is None:
        raise DesignConstantError(
            "kernel",
            "compiled",
            f"'auto' or 'numpy' for {what}: numba is not available ({_import_error}); pip install numba",
        )


def use_compiled(kernel: str, obstacle: str | None) -> bool:
    """Resolve ``kernel``: True for the compiled kernel.

    ``obstacle`` is why the compiled kernel cannot evaluate this controller
    (None: it can), from :func:`pinadapt.control.controller.compiled_obstacle`;
    numba's absence is checked here.
    """
    check_kernel(kernel)
    if numpy_forced(kernel):
        return False
    why = obstacle
    if why is None and compiled_module() is None:
        why = f"numba is not available ({_import_error}); pip install numba"
    if why is not None and kernel == "compiled":
        raise DesignConstantError("kernel", kernel, f"'auto' or 'numpy' here: {why}")
    return why is None


def _owned(values: Any, dtype: Any = np.float64) -> Any:
    """A fresh, writable, C-contiguous copy: the one array type the kernels are compiled for.

    numba types a read-only array apart from a writable one (and a non-contiguous one apart from
    a contiguous one), so handing it the controller's read-only arrays for one arm and fresh ones for
    another would compile a second specialisation on the first step of the second arm.
    """
    return np.array(values, dtype=dtype, order="C", copy=True)


def _layer_arrays(layer: RBFLayer) -> tuple[FloatArray, IntArray, FloatArray]:
    """(a = √π σ, inputs, √π σ ξ) of an RBF layer, as the kernel reads them; its constant node a row of NaN."""
    a = _owned(np.sqrt(np.pi) * layer.sigma)
    sc = np.asarray(layer._scaled_centres, dtype=np.float64)
    if layer.constant:
        sc = np.vstack([sc, np.full((1, sc.shape[1]), np.nan)])
    return a, _owned(layer.inputs, np.int64), _owned(sc)


@dataclass(frozen=True)
class LawArrays:
    """The controller's constants packed for :mod:`pinadapt.control._numba_law` (argument order of its functions)."""

    law: tuple[Any, ...]  # (A_S, ..., prm, k_f): the ``law`` argument of the kernels
    prm: FloatArray
    m: int

    @property
    def out_size(self) -> int:
        """Length of the kernel's output: u, S, v, f̂ (each m) and 8 scalars."""
        return 4 * self.m + 8


def law_arrays(
    controller: RobustAdaptiveController,
    *,
    sample_time: float = 0.0,
    kappa: float = 1.0,
    gain_limit: bool = False,
    estimator: IncrementalGainEstimator | None = None,
    apply_in_kernel: bool = False,
    gain_bound: float = 0.0,
) -> LawArrays:
    """Pack a controller's constants (and the sampled-data settings) for the kernel."""
    from pinadapt.control.gain_estimator import ESTIMATOR_DEFAULTS

    c = controller.constants
    nets = controller.networks
    layout = controller.layout
    m = layout.m
    f_a, f_idx, f_sc = _layer_arrays(nets.f_layer)
    mu_a, mu_idx, mu_sc = _layer_arrays(nets.mu.layer)
    iu, ju = np.triu_indices(m)
    pairs = _owned(np.stack([iu, ju], axis=1), np.int64)
    pc = _owned(np.where(iu == ju, 1.0, 2.0))
    est_step = estimator.step if estimator is not None else ESTIMATOR_DEFAULTS["step"]
    est_ref = estimator.du_ref if estimator is not None else ESTIMATOR_DEFAULTS["du_ref"]
    prm = np.array(
        [
            c.Phi,
            c.k_s,
            c.sigma_v,
            c.sigma_f,
            c.delta_mu,
            c.b_lower,
            c.psi_mu,
            c.Delta,
            c.k_mu,
            c.sigma_mu,
            float(c.mu_sign),
            sample_time,
            kappa,
            est_step,
            est_ref,
            0.0 if isinstance(nets.mu, StructuredMu) else 1.0,
            1.0 if gain_limit else 0.0,
            0.0 if estimator is None else 1.0,
            1.0 if apply_in_kernel else 0.0,
            1.0
            if estimator is not None and estimator.layer is nets.mu.layer and isinstance(nets.mu, StructuredMu)
            else 0.0,
            float(gain_bound),
        ]
    )
    law = (
        _owned(controller.metric.A_S, dtype=np.float64),
        _owned(controller.metric.A_v, dtype=np.float64),
        _owned(layout.state_index, dtype=np.int64),
        _owned(layout.top_index, dtype=np.int64),
        f_a,
        f_idx,
        f_sc,
        mu_a,
        mu_idx,
        mu_sc,
        pairs,
        pc,
        _owned(controller._default_dir, dtype=np.float64),
        prm,
        _owned(controller.k_f, dtype=np.float64),
    )
    return LawArrays(law, prm, m)


def estimator_layer_arrays(estimator: IncrementalGainEstimator | None, m: int) -> tuple[Any, ...]:
    """The estimator's layer (a, inputs, scaled centres) and the indices of y^(r-1) in x, in kernel order."""
    if estimator is None:  # placeholders of the right types; the kernel does not read them
        return (np.zeros(1), np.zeros(1, dtype=np.int64), np.zeros((1, 1)), np.zeros(m, dtype=np.int64))
    return (*_layer_arrays(estimator.layer), _owned(estimator._top, np.int64))


def estimator_state(estimator: IncrementalGainEstimator | None, m: int) -> tuple[Any, ...]:
    """The estimator's mutable arrays (θ, history, ζ(x_{k-1}), set-flags) that the kernel updates in place."""
    if estimator is None:
        return (np.zeros((1, 1)), np.zeros((4, m)), np.zeros(1), np.zeros(4, dtype=np.int64))
    return (estimator.theta, estimator._hist, estimator._zeta_prev, estimator._set)


def work_size(module: ModuleType, pack: LawArrays, est: tuple[Any, ...], state: tuple[Any, ...], n_weights: int) -> int:
    """Floats of scratch the compiled sampled-data step needs (its ``work`` argument), so it allocates nothing."""
    law = pack.law
    m, r = law[0].shape
    l_f, l_mu = law[6].shape[0], law[9].shape[0]
    n_0 = int(n_weights) - m * l_f
    return int(module.work_size(m, r, l_f, l_mu, n_0, est[2].shape[0], state[0].shape[0]))


def terms_from_out(out: FloatArray, m: int) -> tuple[Any, ...]:
    """The fields of :class:`~pinadapt.control.controller.ControlTerms`, in order, from a kernel output (views)."""
    s = out[4 * m :].tolist()
    return (out[:m], out[m : 2 * m], s[0], s[1], out[2 * m : 3 * m], out[3 * m : 4 * m], *s[2:])
