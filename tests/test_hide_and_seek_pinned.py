"""Tests that pin behaviour the mutation benchmark (benchmarks/mutation.py) found unpinned."""
