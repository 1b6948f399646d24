"""Torque pre-shaping: the basis, the problem and its solvers."""
