"""Desired trajectories y_d(t), their limit checks, and each robot's default set-up.

Sinusoids (the paper's (87) and home-pose sinusoids), quintic moves and user
callables, checked against the joint limits before a run.
"""
