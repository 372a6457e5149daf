"""The traffic vocabulary: platoon shapes and topologies, CAV placement and decomposition,
the delays of a setup, the platoon plants (eq. 8-14) and their closed loops as responses.
"""
