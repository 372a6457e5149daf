"""The string-stability criterion of a mixed flow and the studies built on it: sub-system
models and spectra (delays, drivers), verdicts and critical rates, realizations,
robustness, splits, critical delays, delay charts, controller comparison and Fig. 2.
"""
