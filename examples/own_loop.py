"""Use the controller in your own 1 kHz loop: one set-up call, then ``step`` once per sample.

``pinadapt.setup`` runs the chain every pinadapt command runs (the robot's default trajectory and
design, the rate rule for a 1 kHz zero-order-hold loop, the conditioned design in z = D^(1/2) q,
the honest label of the bound). ``s.actuated_loop()`` gives the law behind the arm's actuator
limits (effort, 10 × effort per second) and the reference blended from the measured start; the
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
loop, reference = s.actuated_loop()
T, m = 1.0 / 1000, s.robot.m
q, qdot, worst, peak = s.q0.copy(), np.zeros(m), np.zeros(m), np.zeros(m)  # at rest at the default start
for k in range(round(s.t_final / T)):
    t = k * T
    tau = loop.step(t, pinadapt.manipulator_state(q, qdot), reference.sample(t))  # N·m the drive can give
    peak = np.maximum(peak, np.abs(tau))
    for _ in range(4):  # your robot: here the model s.robot stands in for it
        qdot = qdot + (T / 4) * s.robot.forward_dynamics(q, qdot, tau)
        q = q + (T / 4) * qdot
    if t + T >= s.window[0]:
        worst = np.maximum(worst, np.abs(q - s.trajectory.sample(t + T)[:, 0]))
print(f"max |e| in the window: {np.degrees(worst).round(3)} deg; bound ±{s.bound_deg}° ({s.bound_status})")

print(f"{s.robot.name}: {m} joints ({', '.join(s.robot.joint_names)}), window {s.window[0]:g}-{s.window[1]:g} s")
c = s.conditioned.constants if s.conditioned is not None else s.constants
print(f"constants in use (z): Φ = {c.Phi:.4g}, λ = {c.lambdas:.4g}, k_s = {c.k_s:.4g}")
print(f"bound: {s.describe()['bound_text']}")
print(f"peak |τ| / effort: {(peak / s.robot.effort_limit).round(3)}; limited samples: {loop.limited_samples}")
print(f"last ρ = {loop.last.rho:.3g}, weights learned: {np.count_nonzero(loop.weights)}")
