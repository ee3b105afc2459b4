"""Benchmarks of the learning modules (``rearrange bench ...``)."""
