"""Metrics against ground truth: trajectory errors (ATE, RPE); navigation metrics follow."""
