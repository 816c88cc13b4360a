"""Multi-agent path finding (MAPF) on MovingAI instances: PIBT and ``workshop-sim mapf``.

Modules (beside :mod:`workshop_sim.distances`, the exact distance tables):
:mod:`~workshop_sim.mapf.instance` (one-shot instances from ``.scen`` rows),
:mod:`~workshop_sim.mapf.pibt` (Priority Inheritance with Backtracking) and
:mod:`~workshop_sim.mapf.solve` (running any policy on an instance).
"""
