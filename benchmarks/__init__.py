"""Benchmarks of the μ bounds (run with ``python -m benchmarks``; not part of the test suite)."""
