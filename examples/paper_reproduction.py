"""Reproduce the paper's Section 4: both cases on the shipped two-link URDF, in the paper's setting.

The paper's setting is continuous time, an arm without actuator limits and the
unblended start (the arm at rest at q = 0, 30° and 45° from q_d(0)); pinadapt's
default loop is 1 kHz behind the limits (``pinadapt run``), so this script says so.

Run:  python examples/paper_reproduction.py   (writes ./paper-case-1 and ./paper-case-2)
"""

from pinadapt.studies.experiment import run_tracking, write_outputs

for case, bound in ((1, 1.0), (2, 0.5)):
    run = run_tracking(robot="two_link", bound_deg=bound, mode="continuous", actuators=False, blend_s=0.0)
    s = run.summary
    c = s["params"]["controller"]["constants"]
    print(f"case {case}: bound ±{bound}°, λ = {c['lambdas']}, Φ = {c['Phi']}, k_s = {c['k_s']}")
    print(f"  max |e| over {s['window_s']} s: {[round(v, 3) for v in s['max_abs_error_deg']]} deg, met: {s['met']}")
    print(f"  peak |τ|: {[round(v, 1) for v in s['peak_torque_Nm']]} N·m")
    write_outputs(run, f"paper-case-{case}")
