"""What the commands run: an experiment, rate sweeps, campaigns, comparisons, the benchmark.

Each study composes the layers below (plant, design, controller, simulation,
outputs); the command line is a thin layer over them.
"""
