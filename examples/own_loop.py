"""Use the controller in your own 1 kHz loop: one set-up call, then ``step`` once per sample.

``pinadapt.setup`` runs the chain every pinadapt command runs (the robot's default trajectory and
design, the rate rule for a 1 kHz zero-order-hold loop, the honest label of the bound). The
controller sees only the measured state x = [q1, q̇1, q2, q̇2, ...] and the desired sample; the
model below (semi-implicit Euler over four substeps of each sample, the torque held) stands in for
your robot driver.

Run:  python examples/own_loop.py [ROBOT]     (ROBOT: two_link (default), ur5, panda, path/to/arm.urdf)
"""

import sys

import numpy as np

import pinadapt

robot = sys.argv[1] if len(sys.argv) > 1 else "two_link"
s = pinadapt.setup(robot, bound_deg=1.0, rate_hz=1000)  # or "ur5", "panda", "path/to/arm.urdf"
T, m = 1.0 / 1000, s.robot.m
q, qdot, worst = s.q0.copy(), np.zeros(m), np.zeros(m)  # at rest at the default start
for k in range(round(s.t_final / T)):
    t = k * T
    tau = s.digital.step(t, pinadapt.manipulator_state(q, qdot), s.trajectory.sample(t))  # N·m, held for T
    for _ in range(4):  # your robot: here the model s.robot stands in for it
        qdot = qdot + (T / 4) * s.robot.forward_dynamics(q, qdot, tau)
        q = q + (T / 4) * qdot
    if t + T >= s.window[0]:
        worst = np.maximum(worst, np.abs(q - s.trajectory.sample(t + T)[:, 0]))
print(f"max |e| in the window: {np.degrees(worst).round(3)} deg; bound ±{s.bound_deg}° ({s.bound_status})")

print(f"{s.robot.name}: {m} joints ({', '.join(s.robot.joint_names)}), window {s.window[0]:g}-{s.window[1]:g} s")
print(f"constants: Φ = {s.constants.Phi:.4g}, λ = {s.constants.lambdas}, k_s = {s.constants.k_s:.4g}")
print(f"bound: {s.report.bound_text}")
print(f"last ρ = {s.digital.last.rho:.3g}, weights learned: {np.count_nonzero(s.digital.weights)}")
