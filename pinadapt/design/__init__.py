"""From bounds to constants: the design procedure, the sampled-data rule and the automatic design.

The paper's design procedure (Section 3, steps (1)-(5)), the rate rule for a
sampled loop, the automatic design from estimated bounds, the ψ_f/ψ_μ fit and
the placement of the networks' nodes.
"""
