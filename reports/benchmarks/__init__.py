"""Benchmarks run by ``make bench`` (see ``reports/bench.py``)."""
