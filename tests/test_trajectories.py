"""Trajectories for any arm: quintic moves, user callables, the home sinusoid rule, and the limit check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinadapt.errors import ShapeError, TrajectoryError
from pinadapt.trajectories.base import Sinusoid, sample_many
from pinadapt.trajectories.limits import JointLimits, check_trajectory
from pinadapt.trajectories.moves import CallableTrajectory, QuinticMoves, quintic_move
from pinadapt.trajectories.robot_defaults import SINUSOID_RULE, default_setup, home_sinusoid


def _numeric_derivative(traj, ts, k, h=1e-5):
    """Central difference of row k of the samples (checks that row k + 1 is its derivative)."""
    return (sample_many(traj, ts + h)[:, :, k] - sample_many(traj, ts - h)[:, :, k]) / (2 * h)


def test_quintic_moves_rest_at_the_waypoints_and_differentiate_consistently():
    pts = np.array([[0.0, 1.0], [0.5, -1.0], [0.5, 0.0]])
    traj = QuinticMoves(pts, [1.0, 2.0], order=4)
    assert traj.duration == 3.0 and traj.m == 2
    for t, q in ((0.0, pts[0]), (1.0, pts[1]), (3.0, pts[2]), (5.0, pts[2]), (-1.0, pts[0])):
        d = traj.sample(t)
        np.testing.assert_allclose(d[:, 0], q, atol=1e-12)
        np.testing.assert_allclose(d[:, 1:3], 0.0, atol=1e-9)  # at rest at every waypoint
    ts = np.linspace(0.05, 2.95, 40)
    for k in range(4):
        np.testing.assert_allclose(_numeric_derivative(traj, ts, k), sample_many(traj, ts)[:, :, k + 1], atol=2e-4)
    v_peak, a_peak = traj.peak_rates()
    dense = sample_many(traj, np.linspace(0, 3, 30001))
    np.testing.assert_allclose(np.abs(dense[:, :, 1]).max(axis=0), v_peak, rtol=1e-6)
    np.testing.assert_allclose(np.abs(dense[:, :, 2]).max(axis=0), a_peak, rtol=1e-4)


def test_quintic_and_callable_reject_bad_input():
    with pytest.raises(TrajectoryError, match="durations"):
        quintic_move([0.0], [1.0], 0.0)
    with pytest.raises(TrajectoryError, match="waypoints"):
        QuinticMoves(np.zeros((1, 2)), 1.0)
    wrong_shape = CallableTrajectory(lambda t: np.zeros((2, 2)), m=2)
    with pytest.raises(TrajectoryError, match=r"expected shape \(2, 3\), got \(2, 2\)"):
        wrong_shape.sample(0.5)
    nan = CallableTrajectory(lambda t: np.full((1, 3), np.nan), m=1, name="mine")
    with pytest.raises(TrajectoryError, match=r"'mine' at t = 0\.5 s: not finite"):
        nan.sample(0.5)


def test_a_user_callable_is_checked_like_any_trajectory():
    def circle(t):
        w = 2 * math.pi
        return np.array([[math.cos(w * t), -w * math.sin(w * t), -(w**2) * math.cos(w * t)]] * 2)

    traj = CallableTrajectory(circle, m=2, period=1.0)
    limits = JointLimits(("a", "b"), [-2, -2], [2, 2], [10, 5], np.inf, np.inf)
    with pytest.raises(
        TrajectoryError, match=r"joint 'b' \(joint 2\): desired velocity -5.013 rad/s at t = 0.147 s, beyond ±5 rad/s"
    ):
        check_trajectory(traj, limits, t_final=1.0)


LIMITS = JointLimits(("j1", "j2", "j3"), [-1.0, -3.0, -np.inf], [1.0, 0.5, np.inf], [2.0, 0.4, 0.0], np.inf, [5, 5, 5])


def test_home_sinusoid_keeps_its_fractions_of_the_limits():
    home = np.array([0.2, 0.0, 4.0])  # j3 is continuous (no position limits), velocity limit 0 = none
    traj = home_sinusoid(LIMITS, home)
    room = np.array([0.8, 0.5, np.inf])
    np.testing.assert_allclose(traj.amplitude, np.minimum(SINUSOID_RULE["amplitude_max_rad"], 0.5 * room))
    f = float(np.asarray(traj.frequency)[0])
    assert f == pytest.approx(min(0.5, 0.5 * 0.4 / (2 * math.pi * 0.25)))  # j2's velocity limit binds
    check = check_trajectory(traj, LIMITS, t_final=2 / f)
    assert np.all(check.qdot_peak <= 0.5 * np.where(np.isfinite(LIMITS.velocity), LIMITS.velocity, np.inf) + 1e-9)
    with pytest.raises(TrajectoryError, match="home pose of joint 'j1' is 1 rad, not strictly inside"):
        home_sinusoid(LIMITS, [1.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "traj,kwargs,needle",
    [
        (
            Sinusoid(amplitude=[0.9, 0.1, 1.0], offset=[0.2, 0, 0], frequency=0.1),
            {},
            "'j1' (joint 1): desired position",
        ),
        (Sinusoid(amplitude=[0.1, 0.1, 1.0], frequency=1.0), {}, "'j2' (joint 2): desired velocity"),
        (
            Sinusoid(amplitude=[0.1, 0.01, 1.0], frequency=1.0),
            {"acceleration": [10, 10, 3]},
            "'j3' (joint 3): desired acceleration -39.48 rad/s² at t = 0 s, beyond ±3 rad/s² (given)",
        ),
        (
            Sinusoid(amplitude=[0.1, 0.01, 1.0], frequency=1.0),
            {"inverse_dynamics": lambda q, qd, qdd: 0.2 * qdd},
            "'j3' (joint 3): desired torque (inverse dynamics of q_d) -7.896 N·m at t = 0 s, beyond the effort "
            "limit ±5 N·m",
        ),
    ],
)
def test_limit_violations_name_the_joint_the_limit_and_the_value(traj, kwargs, needle):
    accel = kwargs.pop("acceleration", None)
    limits = (
        LIMITS
        if accel is None
        else JointLimits(LIMITS.joint_names, LIMITS.lower, LIMITS.upper, LIMITS.velocity, accel, LIMITS.effort)
    )
    with pytest.raises(TrajectoryError) as info:
        check_trajectory(traj, limits, t_final=2.0, **kwargs)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_limits_take_one_value_or_one_per_joint():
    with pytest.raises(ShapeError, match=r"acceleration: expected shape \(3,\), got \(2,\)"):
        JointLimits(LIMITS.joint_names, LIMITS.lower, LIMITS.upper, LIMITS.velocity, [1.0, 2.0], LIMITS.effort)


def test_default_setups_of_the_shipped_and_other_arms():
    from pinadapt.plant.robot import RobotModel

    paper = default_setup(RobotModel.load("two_link"))
    # the paper's case, ten periods of 1 s with the last as the window (long enough to learn)
    assert (paper.design, paper.t_final, paper.window) == ("paper", 10.0, (9.0, 10.0)) and not paper.q0.any()
    ur5 = RobotModel.load("ur5")
    setup = default_setup(ur5)
    np.testing.assert_allclose(setup.trajectory.sample(0.0)[:, 0], setup.q0)  # at rest on q_d(0)
    np.testing.assert_allclose(setup.trajectory.sample(0.0)[:, 1], 0.0, atol=1e-12)
    assert setup.design == "auto" and setup.window == (18.0, 20.0) and "home pose for ur5" in setup.notes["home"]
    check_trajectory(setup.trajectory, JointLimits.from_robot(ur5), t_final=4.0, inverse_dynamics=ur5.inverse_dynamics)


def test_a_long_run_is_checked_over_one_period_only_where_the_motion_repeats():
    """Whole-multiple frequencies repeat after one period; 0.5 and 0.7 Hz do not, and are checked to the end."""
    limits = JointLimits(("a", "b"), [-1, -1], [1, 1], [np.inf, np.inf], np.inf, [1.2, np.inf])

    def coupled(q, qd, qdd):  # a torque that needs both joints at once: only the pair repeats, not each joint
        return np.array([q[0] + q[1], 0.0])

    # |q_a + q_b| reaches 1.37 at t = 3.09 s, after 1/f_min = 2 s (0.68 before)
    traj = Sinusoid(np.array([0.5, 0.9]), np.array([0.5, 0.7]), np.array([0.0, 2.0]), 0.0)
    with pytest.raises(TrajectoryError, match="torque"):
        check_trajectory(traj, limits, t_final=20.0, inverse_dynamics=coupled)
    check_trajectory(traj, limits, t_final=2.0, inverse_dynamics=coupled)  # inside the limit up to 2 s
    # whole multiples: the 20 s check gives the one-period check's peaks
    rep = Sinusoid(np.array([0.5, 0.9]), np.array([0.5, 1.0]), np.array([0.0, 2.0]), 0.0)
    wide = JointLimits(("a", "b"), [-1, -1], [1, 1], [np.inf, np.inf], np.inf, [2.0, np.inf])
    a = check_trajectory(rep, wide, t_final=20.0, inverse_dynamics=coupled)
    b = check_trajectory(rep, wide, t_final=2.0, inverse_dynamics=coupled)
    assert np.allclose(a.q_max, b.q_max) and np.allclose(a.torque_peak, b.torque_peak)
