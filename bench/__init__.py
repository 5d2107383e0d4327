"""Benchmarks: `python -m bench.NAME` prints one figure a line as `name: value unit`."""

import atglab  # noqa: F401  (first: it pins the BLAS kernels before numpy loads)
