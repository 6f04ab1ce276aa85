"""The controller side: the law of the paper (51)-(56), its networks, the sampled-data step and the kernels.

Everything here works on arrays and design constants only. It imports no
robotics library (Pinocchio, example-robot-data, meshcat, MuJoCo) and nothing
of :mod:`pinadapt.plant` or any package above it: the controller never sees
the plant. ``lint-imports`` checks this on every CI run.
"""
