"""Experiments in the simulated cell: benches, tables, action sets, training, the doctor's checks,
teaching and tending episodes judged by ground truth, and the end-to-end runs through ur_rtde."""
