"""Using the learned ATGs as forward models: object identification, swap monitoring, planning."""

import atglab  # noqa: F401  (first: it pins the BLAS kernels before numpy loads)
