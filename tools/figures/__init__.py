"""Benchmark figures, one module per area; each registers with :func:`tools.benchkit.figure`."""
