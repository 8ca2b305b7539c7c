"""Operator and developer tools: benchmarks (``python -m tools.bench``), soak runs, exports."""
