"""Leading cruise control with static gains: the head-to-tail analysis, its affine structure,
gain-region maps and the D-subdivision plant stability of delayed maps.
"""
