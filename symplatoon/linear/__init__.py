"""Linear-systems mathematics that knows nothing of traffic: rational and state-space SISO
responses, frequency grids, delayed state spaces and the rightmost roots of their
quasi-polynomials. The lowest layer above :mod:`symplatoon.errors`.
"""
