"""Pure functions over a finished trace: what a run achieved and whether it is sound.

:mod:`~workshop_sim.analysis.metrics` (the figures of ``metrics.json``),
:mod:`~workshop_sim.analysis.operations` (utilisation and lead times),
:mod:`~workshop_sim.analysis.deadlock_kinds` (what each deadlock was),
:mod:`~workshop_sim.analysis.lower_bounds` (what no policy can beat),
:mod:`~workshop_sim.analysis.consistency` and :mod:`~workshop_sim.analysis.check`
(the collision check of a results folder, recomputed from its files).
"""
