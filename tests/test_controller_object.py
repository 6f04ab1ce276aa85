"""``ArmController.step``: the compiled sample (pinadapt.deploy._fast) against the numpy path it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.sensing import Sensing
from pinadapt.deploy.controller import ArmController
from pinadapt.design.paper import paper_constants
from pinadapt.design.placement import default_networks
from pinadapt.errors import NonFiniteError
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.sensors import SensorModel
from pinadapt.sim.zoh import HoldIntegrator, acceleration_function
from pinadapt.trajectories.base import paper_trajectory
from pinadapt.trajectories.blend import BlendedStart

T = 1e-3
P = np.array([[1.2, 0.1], [0.1, 0.8]])  # a congruence scaling z = P q (symmetric positive definite)


@pytest.fixture(scope="module")
def law() -> RobustAdaptiveController:
    return RobustAdaptiveController(
        paper_constants(1.0), default_networks(paper_trajectory()), OutputLayout.manipulator(2)
    )


def _controller(law: RobustAdaptiveController, compiled: bool) -> ArmController:
    """The two-link arm's controller with delay/noise sensing, feedforward, a command filter and tight limits."""
    ctrl = ArmController(
        law,
        sample_time=T,
        trajectory=paper_trajectory(),
        effort=[100.0, 40.0],
        rate=[2000.0, 500.0],
        scale=P,
        command_filter_s=0.005,
        feedforward=1.0,
        sensing=Sensing(),  # one sample late, 18-bit encoder, angle noise, 100 Hz velocity filter
        gain_bound=100.0,
    )
    ctrl._use_compiled = compiled
    return ctrl


def test_compiled_sample_matches_numpy_path_in_closed_loop(law: RobustAdaptiveController) -> None:
    """2,000 samples of a closed loop (the numpy path's torques drive the arm; both see the same measurements):
    the same torques and weights to 1e-12 (the law's terms relative to their size), the same limited samples."""
    ref, fast = _controller(law, False), _controller(law, True)
    robot = RobotModel.load("two_link")
    sensors = SensorModel(ref.sensing, T, seed=3)
    q, v = np.array([0.1, -0.2]), np.zeros(2)
    sensors.reset(q, v)
    hold = HoldIntegrator(acceleration_function(robot), 2, T / 4, 4)
    pending = [np.zeros(2)]
    worst_tau = worst_w = worst_terms = 0.0
    limited_differs = 0
    for k in range(2000):
        t = k * T
        q_m, v_m = sensors.measure(q, v)
        tau_r = ref.step(t, q_m.copy(), v_m.copy())
        tau_f = fast.step(t, q_m.copy(), v_m.copy())
        worst_tau = max(worst_tau, float(np.max(np.abs(tau_r - tau_f))))
        worst_w = max(worst_w, float(np.max(np.abs(ref.weights - fast.weights))))
        for a, b in zip(ref.last, fast.last, strict=True):  # relative: ū, u' reach 1e3
            worst_terms = max(worst_terms, float(np.max(np.abs(np.subtract(a, b)) / np.maximum(1.0, np.abs(a)))))
        limited_differs += not np.array_equal(ref.loop.last_limited, fast.loop.last_limited)
        pending.append(tau_r)
        q, v = hold(q, v, pending.pop(0), t)
    assert fast._fast is not None and ref._fast is None  # the compiled sample ran, the reference did not
    assert worst_tau <= 1e-12 and worst_w <= 1e-12 and worst_terms <= 1e-12
    assert limited_differs == 0
    assert (ref.loop.samples, ref.loop.limited_samples) == (fast.loop.samples, fast.loop.limited_samples)
    assert 0.05 < fast.loop.limited_samples / fast.loop.samples < 0.95  # the limits acted, not always
    assert np.linalg.norm(fast.weights) > 0.1  # and the networks learned
    # reset: both paths start again from the same state
    ref.reset(), fast.reset()
    for k in range(50):
        q_k, v_k = np.array([0.05, 0.1]) + 1e-3 * k, np.array([0.3, -0.2])
        np.testing.assert_allclose(fast.step(k * T, q_k, v_k), ref.step(k * T, q_k, v_k), rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.weights, ref.weights, rtol=0, atol=1e-12)


def test_compiled_reference_is_the_blended_start_bit_for_bit(law: RobustAdaptiveController) -> None:
    """The reference sampled inside the compiled call is BlendedStart(Sinusoid).sample, exactly."""
    from pinadapt.control import kernels
    from pinadapt.deploy._fast import reference_arrays

    mod = kernels.compiled_module()
    if mod is None:
        pytest.skip("numba not available")
    blend = BlendedStart(paper_trajectory(), [0.3, -0.4], [0.5, 1.0], 0.8)
    for reference in (blend, paper_trajectory()):
        kind, arrays = reference_arrays(reference, 2, 3)
        assert kind != 0
        out = np.empty((2, 3))
        for t in np.concatenate([np.linspace(0.0, 1.2, 1201), [0.8, 0.7999999, 1e-9, 5.0]]):
            mod._reference(float(t), arrays, kind, out)
            assert np.array_equal(out, reference.sample(float(t))), t


def test_non_finite_measurement_takes_the_numpy_path(law: RobustAdaptiveController) -> None:
    """A NaN measurement after the start: the compiled call changes nothing and the law's policy applies."""
    fast = _controller(law, True)
    fast.step(0.0, np.array([0.1, 0.0]), np.zeros(2))
    fast.step(T, np.array([0.1, 0.0]), np.zeros(2))
    weights = fast.weights.copy()
    assert fast._fast is not None  # the compiled sample took the finite samples
    with pytest.raises(NonFiniteError):
        fast.step(2 * T, np.array([np.nan, 0.0]), np.zeros(2))
    np.testing.assert_array_equal(fast.weights, weights)


def test_lists_and_other_dtypes_are_accepted(law: RobustAdaptiveController) -> None:
    """q and q̇ as lists give the torque of float64 arrays (converted, then the compiled sample)."""
    a, b = _controller(law, True), _controller(law, True)
    for k in range(20):
        q, v = [0.1 + 0.01 * k, -0.05], [0.2, 0.1]
        np.testing.assert_array_equal(a.step(k * T, q, v), b.step(k * T, np.array(q), np.array(v)))
    assert a._fast is not None  # both took the compiled sample
