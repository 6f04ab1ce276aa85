"""The compiled kernels give what the numpy reference gives; the choice of kernel is explicit and safe."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt import (
    DesignConstantError,
    DigitalController,
    NonFiniteError,
    OutputLayout,
    RobustAdaptiveController,
    ShapeError,
    Sinusoid,
    default_networks,
    paper_constants,
    paper_trajectory,
)
from pinadapt.control import kernels
from pinadapt.control.layout import manipulator_state
from pinadapt.sim.zoh import HoldIntegrator, rk4_hold

pytest.importorskip("numba")

FIELDS = ("norm_S", "s_phi", "mu_hat", "u_bar", "u0", "u_prime", "rho", "mu_law")


def _controller(m: int, mu_kind: str, kernel: str = "auto") -> RobustAdaptiveController:
    traj = paper_trajectory() if m == 2 else Sinusoid(amplitude=np.full(m, 0.3), frequency=0.5, offset=0.2)
    nets = default_networks(traj, mu_kind=mu_kind, n_f=32, n_b=6)
    return RobustAdaptiveController(paper_constants(1.0), nets, OutputLayout.manipulator(m), kernel=kernel)


def _close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    scale = max(1.0, float(np.abs(a).max()))
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * scale, err_msg=what)


@pytest.mark.parametrize(
    ("m", "mu_kind", "options"),
    [
        (2, "structured", {}),
        (2, "structured", {"gain_limit": False}),
        (3, "direct", {"input_delay": 1}),
        (3, "structured", {"kappa": 0.25}),
    ],
)
def test_a_compiled_step_matches_the_numpy_step(m, mu_kind, options):
    ctl = _controller(m, mu_kind)
    rng = np.random.default_rng(m + len(options))
    w0 = 0.5 * rng.standard_normal(ctl.n_weights)
    ref = DigitalController(ctl, 1e-3, weights=w0, kernel="numpy", **options)
    fast = DigitalController(ctl, 1e-3, weights=w0, kernel="compiled", **options)
    assert fast.compiled and not ref.compiled
    if ref.estimator is not None:  # a learnt B̂, not zeros
        theta = rng.standard_normal(ref.estimator.theta.shape)
        ref.estimator.theta[:] = theta
        fast.estimator.theta[:] = theta
    for k in range(12):  # random states around the trajectory: both branches (adapting, dead zone)
        d = Sinusoid(amplitude=np.full(m, 0.4), frequency=0.7).sample(0.01 * k)
        spread = 0.5 if k % 3 else 0.002
        x = manipulator_state(d[:, 0] + spread * rng.standard_normal(m), d[:, 1] + spread * rng.standard_normal(m))
        u_ref, u_fast = ref.step(0.0, x, d), fast.step(0.0, x, d)
        _close(u_ref, u_fast, f"u at step {k}")
        _close(ref.weights, fast.weights, f"weights at step {k}")
        for name in FIELDS:
            _close(np.array(getattr(ref.last, name)), np.array(getattr(fast.last, name)), f"{name} at step {k}")
        if ref.estimator is not None:
            _close(ref.estimator.theta, fast.estimator.theta, f"B̂ weights at step {k}")
            assert ref.estimator.updates == fast.estimator.updates
    assert any(abs(w) > 0 for w in ref.weights - w0)  # the weights did adapt


@pytest.mark.parametrize(("m", "mu_kind"), [(2, "structured"), (3, "direct"), (7, "structured")])
def test_the_compiled_weight_rate_matches_the_numpy_one(m, mu_kind):
    fast, ref = _controller(m, mu_kind, kernel="compiled"), _controller(m, mu_kind, kernel="numpy")
    assert fast.compiled and not ref.compiled
    rng = np.random.default_rng(m)
    for _ in range(5):
        w = rng.standard_normal(fast.n_weights)
        x, d = rng.uniform(-1, 1, 2 * m), rng.uniform(-1, 1, (m, 3))
        (u_a, r_a), (u_b, r_b) = ref.weight_rate(x, d, w), fast.weight_rate(x, d, w)
        _close(u_a, u_b, "u")
        _close(r_a, r_b, "θ̇")


def test_the_compiled_closed_loop_follows_the_numpy_one(two_link):
    # Only up to 60 ms: near t = 0.08 s a rounding-level difference flips a branch of the non-smooth law
    # (the boundary layer, the ρ ramp, the gain limit's max), and the two runs then differ by ~1e-3 rad.
    from pinadapt.sim.simulate import simulate

    traj = paper_trajectory()
    runs = {}
    for kernel in ("numpy", "compiled"):
        ctl = RobustAdaptiveController(
            paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2), kernel=kernel
        )
        runs[kernel] = simulate(plant=two_link, controller=ctl, trajectory=traj, t_final=0.06, mode="sampled")
    np.testing.assert_allclose(runs["compiled"].q, runs["numpy"].q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs["compiled"].weights_final, runs["numpy"].weights_final, rtol=0, atol=1e-9)
    assert runs["compiled"].info["digital"]["kernel"] == "compiled (numba)"
    assert runs["numpy"].info["digital"]["kernel"] == "numpy"


@pytest.mark.parametrize("disturbed", [False, True])
def test_the_hold_integrator_is_bit_identical_to_the_reference(two_link, disturbed):
    def push(t, q, v):
        return np.array([np.sin(40 * t), q[0] - v[1]])

    disturbance = push if disturbed else None
    fd = two_link.forward_dynamics
    fast = HoldIntegrator(two_link.forward_dynamics_function(), 2, 2.5e-4, 4, disturbance, kernel="compiled")
    assert fast.compiled
    rng = np.random.default_rng(1)
    q, v = rng.uniform(-1, 1, 2), rng.uniform(-3, 3, 2)
    for k in range(20):
        tau = rng.uniform(-800, 800, 2)
        q_ref, v_ref = rk4_hold(fd, q, v, tau, 1e-3 * k, 2.5e-4, 4, disturbance)
        q, v = fast(q, v, tau, 1e-3 * k)
        assert np.array_equal(q, q_ref) and np.array_equal(v, v_ref)


def test_the_compiled_step_keeps_the_checks_and_the_nonfinite_policy():
    ctl = _controller(2, "structured", kernel="compiled")
    d = paper_trajectory().sample(0.0)
    x = manipulator_state(np.array([0.1, 0.2]), np.array([0.0, 0.3]))
    dig = DigitalController(ctl, 1e-3)
    assert dig.compiled
    with pytest.raises(ShapeError, match=r"x: expected shape \(4,\)"):
        dig.step(0.0, x[:3], d)
    u = dig.step(0.0, list(x), d.tolist())  # lists take the validating path, then the kernel
    with pytest.raises(NonFiniteError):
        dig.step(0.001, np.array([np.nan, 0, 0, 0.0]), d)
    hold = DigitalController(ctl, 1e-3, on_nonfinite="hold")
    u = hold.step(0.0, x, d)
    w = hold.weights.copy()
    np.testing.assert_array_equal(hold.step(0.001, np.array([0.1, np.inf, 0.2, 0.3]), d), u)
    np.testing.assert_array_equal(hold.weights, w)


def test_the_kernel_is_chosen_explicitly(monkeypatch):
    monkeypatch.delenv("PINADAPT_KERNEL", raising=False)  # "auto" as without the variable
    assert _controller(2, "structured").compiled
    reference = _controller(2, "structured", kernel="numpy")
    assert not reference.compiled
    assert not DigitalController(reference, 1e-3).compiled  # the loop follows its controller's choice
    assert DigitalController(reference, 1e-3, kernel="compiled").compiled
    monkeypatch.setenv("PINADAPT_KERNEL", "numpy")
    assert not _controller(2, "structured").compiled  # "auto" follows the environment
    assert _controller(2, "structured", kernel="compiled").compiled  # an explicit choice does not
    monkeypatch.delenv("PINADAPT_KERNEL")
    with pytest.raises(DesignConstantError, match="kernel"):
        _controller(2, "structured", kernel="fast")

    class OwnLaw(RobustAdaptiveController):
        def _evaluate(self, x, desired, weights):
            return super()._evaluate(x, desired, weights)

    nets = default_networks(paper_trajectory(), n_f=8)
    mine = OwnLaw(paper_constants(1.0), nets, OutputLayout.manipulator(2))
    assert not mine.compiled  # "auto": a subclass that changes the law runs its own code
    with pytest.raises(DesignConstantError, match="overrides the law"):
        OwnLaw(paper_constants(1.0), nets, OutputLayout.manipulator(2), kernel="compiled")


def test_without_numba_auto_falls_back_and_compiled_says_why(monkeypatch):
    monkeypatch.setattr(kernels, "_module", None)
    monkeypatch.setattr(kernels, "_import_error", "ModuleNotFoundError: No module named 'numba'")
    ctl = _controller(2, "structured")
    assert not ctl.compiled and not DigitalController(ctl, 1e-3).compiled
    with pytest.raises(DesignConstantError, match="pip install numba"):
        DigitalController(ctl, 1e-3, kernel="compiled")
    assert not HoldIntegrator(np.add, 1, 1e-3, 1).compiled


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_an_overflowing_continuous_run_stops_with_a_reason(two_link, kernel):
    # simulate() integrates under np.errstate(over="raise"); the compiled law must stop the run as numpy does
    from pinadapt.sim.simulate import simulate

    traj = paper_trajectory()
    ctl = RobustAdaptiveController(
        paper_constants(1.0), default_networks(traj, n_f=16), OutputLayout.manipulator(2), kernel=kernel
    )
    res = simulate(
        plant=two_link, controller=ctl, trajectory=traj, t_final=0.5, disturbance=lambda t, q, v: np.full(2, 1e150 * t)
    )
    assert not res.completed and "overflow" in res.failure


def test_the_compiled_cache_is_keyed_on_every_kernel_source(tmp_path, monkeypatch):
    """numba keys a cache on one file; pinadapt keys it on all of them, so a change to the law recompiles the loop."""
    module = kernels.compiled_module()
    assert module is not None
    cache_path = module.digital_step._cache._cache_path  # where numba stores this process's compilations
    assert str(kernels.kernel_cache_dir()) in cache_path
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    keyed = kernels.kernel_cache_dir()
    assert keyed.parent == tmp_path and keyed.name.startswith("numba-") and len(keyed.name) == len("numba-") + 16
    extra = tmp_path / "extra_source.py"  # an absolute name joins as itself
    monkeypatch.setattr(kernels, "KERNEL_SOURCES", (*kernels.KERNEL_SOURCES, str(extra)))
    extra.write_text("a = 1\n")
    first = kernels.kernel_cache_dir()
    extra.write_text("a = 2\n")
    assert kernels.kernel_cache_dir() != first  # any change to any source gives a fresh cache
