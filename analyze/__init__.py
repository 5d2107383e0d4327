"""Evaluation of learned ATGs against ground truth (GUIDE section 5)."""
