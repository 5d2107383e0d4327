"""Benchmarks: `python -m bench.NAME` prints one figure a line as `name: value unit`."""
