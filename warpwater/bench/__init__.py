"""Benchmarks: time and error against a reference, per technique (`warpwater bench`)."""
