"""Benchmarks: the offline simulator against a C loop, the nodes, the bags (make bench)."""
