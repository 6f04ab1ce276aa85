"""Record runs as standalone HTML pages (meshcat), which play offline in any browser.

1. The paper's case 1 on the two-link arm, simulated and recorded (as `pinadapt run --record`).
2. Any motion given as arrays t, q, q_d: here a synthetic 2 s motion of example-robot-data's
   UR5, whose visual meshes make the page much larger.

Run:  python examples/record_run.py   (writes ./paper-case-1.html and ./ur5-motion.html)
"""

import numpy as np

from pinadapt.plant.robot import RobotModel
from pinadapt.studies.experiment import run_tracking
from pinadapt.viz.viewer import record_html

run = run_tracking(robot="two_link", bound_deg=1.0)
r = run.result
rec = record_html(run.robot, t=r.t, q=r.q, q_d=r.q_d)  # measured arm, ghost at q_d, desired path
rec.save("paper-case-1.html")
print(f"paper-case-1.html: {rec.frames} frames at {rec.fps:g} fps, {rec.size_bytes / 1e6:.2f} MB")

ur5 = RobotModel.load("ur5")
t = np.linspace(0.0, 2.0, 2001)  # s
q_d = np.radians([30, -45, 60, -30, 45, 90]) * np.sin(np.pi * t)[:, None]  # rad, shape (2001, 6)
q = q_d + np.radians(10.0) * np.exp(-4.0 * t)[:, None]  # a decaying tracking error
rec = record_html(ur5, t=t, q=q, q_d=q_d)
rec.save("ur5-motion.html")
print(f"ur5-motion.html: {rec.frames} frames at {rec.fps:g} fps, {rec.size_bytes / 1e6:.2f} MB")
