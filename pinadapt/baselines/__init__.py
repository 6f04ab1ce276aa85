"""Controllers to compare against:

Certainty equivalence (50), the known approximation (26), computed torque, PD and Slotine-Li.
"""
