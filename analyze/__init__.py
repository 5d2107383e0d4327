"""Evaluation of learned ATGs against ground truth (design §5)."""

import atglab  # noqa: F401  (first: it pins the BLAS kernels before numpy loads)
