"""Multi-agent path finding (MAPF) on MovingAI instances: ``workshop-sim mapf``.

Modules: :mod:`~workshop_sim.mapf.instance` (one-shot instances from ``.scen`` rows) and
:mod:`~workshop_sim.mapf.solve` (running any policy on an instance).  They use
:mod:`workshop_sim.planning.distances` (exact distance tables) and
:mod:`workshop_sim.policies.pibt.planner`
(Priority Inheritance with Backtracking).
"""
