"""The foundation every layer stands on: what a cell, a grid, a segment and a trace are.

:mod:`~workshop_sim.core.cell` (cells and lengths), :mod:`~workshop_sim.core.grid`
(the map and its graph), :mod:`~workshop_sim.core.segment` (the paper's segments),
:mod:`~workshop_sim.core.trace` (moves and events, and their CSV files),
:mod:`~workshop_sim.core.seeding` (one root seed, many streams),
:mod:`~workshop_sim.core.errors` (user errors with a place) and
:mod:`~workshop_sim.core.limits` (the documented bounds on input).
"""
