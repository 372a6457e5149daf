"""Controller designs, callables ``plant -> K`` (``u = -K x``): LQR, H2, H-infinity, structured,
precomputed (gains files), the LCC static gains and the delay-aware LQR.
"""
