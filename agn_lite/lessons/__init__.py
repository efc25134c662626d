"""What the notebooks use beyond the core, one module per lesson where it splits by lesson:
``figures`` (every figure), ``exercises`` (the self-checks and their engine), ``explorers``
(sliders wired to a figure), ``examples`` (the held-out examples they show) and ``findings``
(what the shipped measurements say, as sentences computed from them).
"""
