"""Evaluation of learned ATGs against ground truth (design §5)."""
