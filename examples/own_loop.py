"""Use the controller in your own 1 kHz loop: one set-up call, then ``ctrl.step(t, q, qdot)`` once per sample.

``pinadapt.setup`` runs the chain every pinadapt command runs (the robot's default trajectory and
design, the conditioned design in z = D^(1/2) q, the margin design for the loop's latency and
sensing, the label of the bound). ``s.make_controller()`` is the controller ``pinadapt run`` runs:
it takes the measured q and q̇ apart, low-passes q̇, blends the reference from the first measured
state, and returns a torque the drive can give (effort, 10 × effort per second). The model below
(Pinocchio's forward dynamics, RK4 over each sample with the torque held), the sensors (18-bit
encoder, differenced velocity) and one sample of latency stand in for your robot driver.

Run:  python examples/own_loop.py [ROBOT]     (ROBOT: two_link (default), ur5, panda, path/to/arm.urdf)
"""

import sys

import numpy as np

import pinadapt

robot = sys.argv[1] if len(sys.argv) > 1 else "two_link"
s = pinadapt.setup(robot, bound_deg=1.0, rate_hz=1000)  # or "ur5", "panda", "path/to/arm.urdf"
ctrl = s.make_controller()
T, m = ctrl.sample_time, s.robot.m
sensors = pinadapt.SensorModel(ctrl.sensing, T, seed=0)
q, qdot = s.q0.copy(), np.zeros(m)  # at rest at the default start
sensors.reset(q, qdot)
late = [np.zeros(m)] * ctrl.sensing.delay_samples
worst, peak = np.zeros(m), np.zeros(m)
period = float(getattr(s.trajectory, "period", s.t_final))
per_period = []
for k in range(round(s.t_final / T) + 1):
    t = k * T
    late.append(ctrl.step(t, *sensors.measure(q, qdot)))  # N·m the drive can give
    tau = late.pop(0)
    peak = np.maximum(peak, np.abs(tau))
    e = np.abs(q - s.trajectory.sample(t)[:, 0])
    if t >= s.window[0] - 1e-9:
        worst = np.maximum(worst, e)
    n = min(int(t / period + 1e-9), round(s.t_final / period) - 1)
    per_period += [0.0] * (n + 1 - len(per_period))
    per_period[n] = max(per_period[n], float(np.degrees(e.max())))
    q, qdot = pinadapt.rk4_hold(s.robot.forward_dynamics, q, qdot, tau, t, T / 4, 4)
print(f"max |e| in the window: {np.degrees(worst).round(3)} deg; bound ±{s.bound_deg}° ({s.bound_status})")
print(f"{s.robot.name}: {m} joints ({', '.join(s.robot.joint_names)}), window {s.window[0]:g}-{s.window[1]:g} s")
print(f"learning curve, max |e| per period [deg]: {', '.join(f'{v:.3g}' for v in per_period)}")
print(f"label: {ctrl.info['bound_text']}")
print(f"sensing: {ctrl.sensing.text()}")
print(f"peak |τ| / effort: {(peak / s.robot.effort_limit).round(3)}; limited samples: {ctrl.loop.limited_samples}")
print(f"weights learned: {np.count_nonzero(ctrl.weights)} of {ctrl.weights.size}")
