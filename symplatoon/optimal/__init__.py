"""Criterion-optimal platoon gains: the CasADi NLP, the search on the penetration rate and its
figures.
"""
