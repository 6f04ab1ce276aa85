"""The plant side: robot models (Pinocchio), plants for simulation, perturbations, workspaces and the bound b̲.

This is where the model lives. It is used to simulate and, offline, to
estimate the constants the design needs; the controller never imports it.
Two engines simulate an arm (:mod:`pinadapt.plant.engines`): Pinocchio
(:mod:`pinadapt.plant.robot`) and, with the optional ``mujoco`` extra, MuJoCo
(:mod:`pinadapt.plant.mujoco_plant`: armature, damping, friction loss, MJCF files).
"""
