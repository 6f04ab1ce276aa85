"""Simulation: the continuous and sampled-data loops, the hold integrator, the run guard, results and summaries."""
