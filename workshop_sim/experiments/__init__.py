"""Experiments built on the planners and the simulator: the paper's tables, comparisons, examples.

Submodules are imported on demand (``workshop_sim.experiments.reproduce`` and friends), so importing
this package stays cheap.
"""
