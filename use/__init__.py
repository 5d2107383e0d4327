"""Using the learned ATGs as forward models: object identification and swap monitoring."""

import atglab  # noqa: F401  (first: it pins the BLAS kernels before numpy loads)
