"""UR5 with your own trajectories: a quintic point-to-point move, a user callable, and a limit check.

Each run is the default loop: 1 kHz behind the URDF's effort and torque-rate
limits, the law conditioned and designed in z = D^(1/2) q for the trajectory
given (bounds → ψ fit → procedure → the rate rule), from rest at q_d(0) with
zero weights and gravity on; it refuses to start if y_d leaves the URDF's limits.

Run:  python examples/other_arms.py        (about 30 s)
"""

import math

import numpy as np

from pinadapt.errors import TrajectoryError
from pinadapt.plant.robot import RobotModel
from pinadapt.studies.experiment import run_tracking
from pinadapt.trajectories.moves import CallableTrajectory, quintic_move
from pinadapt.trajectories.robot_defaults import home_pose

robot = RobotModel.load("ur5")
home, _ = home_pose(robot)  # [0, -90°, 90°, -90°, -90°, 0]
print("joints:", ", ".join(f"{i + 1} {n}" for i, n in enumerate(robot.joint_names)))

# 1. a rest-to-rest quintic move of 20° on every joint in 1.5 s, then hold; steady state in [2, 3] s
move = quintic_move(home, home + math.radians(20.0), 1.5)
run = run_tracking(robot=robot, trajectory=move, t_final=3.0, window=(2.0, 3.0))
s = run.summary
print(f"quintic move: max |e| in [2, 3] s {np.round(s['max_abs_error_deg'], 3)} deg, met: {s['met']}")
print(f"  peak |τ| {np.round(s['torque']['peak_Nm'], 1)} N·m against {s['torque']['effort_limit_Nm']}")


# 2. any function of t giving [q_d, q̇_d, q̈_d] per joint: here the elbow alone on a 0.4 Hz sinusoid
def elbow_wave(t: float) -> np.ndarray:
    w = 2 * math.pi * 0.4
    out = np.zeros((6, 3))
    out[:, 0] = home
    out[2] += 0.25 * np.array([math.sin(w * t), w * math.cos(w * t), -(w**2) * math.sin(w * t)])
    return out


wave = CallableTrajectory(elbow_wave, m=6, period=2.5, name="elbow wave")
run = run_tracking(robot=robot, trajectory=wave, t_final=5.0, window=(2.5, 5.0))
print(f"elbow wave: max |e| in [2.5, 5] s {np.round(run.summary['max_abs_error_deg'], 3)} deg")

# 3. a move the arm cannot make: refused before the run, naming the joint and the limit
try:
    run_tracking(robot=robot, trajectory=quintic_move(home, home + 1.0, 0.2), t_final=1.0)
except TrajectoryError as exc:
    print(f"refused: {exc}")
