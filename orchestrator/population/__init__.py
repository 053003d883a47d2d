"""Simulated studies of a whole population: the fast path, the bands, study power."""
