"""Analysis of trained networks and of runs, on top of the core: ``alpha`` (what the gates'
α does: inside vs outside the labels, ablations), ``over_seeds`` (the spread over runs and
the rule for a gap beyond it) and ``claims`` (the paper's claims, each with a verdict).
"""
