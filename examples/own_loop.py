"""Use the controller in your own fixed-rate loop (here a 5 kHz loop around a Pinocchio plant).

The controller sees only the measured state x = [q1, q̇1, q2, q̇2] and the
desired sample; the plant below stands in for your robot driver.

Run:  python examples/own_loop.py
"""

import numpy as np

import pinadapt
from pinadapt.plant.robot import RobotModel

robot = RobotModel.load("two_link")  # the "real" arm: the controller never sees it
trajectory = pinadapt.paper_trajectory()  # q_d = [30° cos 2πt, 45° cos 2πt]
controller = pinadapt.RobustAdaptiveController(
    pinadapt.paper_constants(1.0),
    pinadapt.default_networks(trajectory),
    pinadapt.OutputLayout.manipulator(robot.m),
)
T = 1.0 / 5000.0  # sample time [s]
loop = pinadapt.DigitalController(controller, T)  # weights start at zero

q, qdot = np.zeros(2), np.zeros(2)
worst = np.zeros(2)
for k in range(int(2.0 / T)):
    t = k * T
    desired = trajectory.sample(t)  # shape (2, 3): [q_d, q̇_d, q̈_d] per joint
    tau = loop.step(t, pinadapt.manipulator_state(q, qdot), desired)  # N·m, held for T
    for _ in range(4):  # the "robot": integrate its dynamics over one sample
        qddot = robot.forward_dynamics(q, qdot, tau)
        q, qdot = q + (T / 4) * qdot, qdot + (T / 4) * qddot
    if t >= 1.0:
        worst = np.maximum(worst, np.abs(q - trajectory.sample(t + T)[:, 0]))

print(f"max |e| over [1, 2] s: {np.degrees(worst).round(3)} deg (bound ±1°)")
print(f"last ρ = {loop.last.rho:.3g}, μ̂ = {loop.last.mu_hat:.4f}, weights learned: {np.count_nonzero(loop.weights)}")
