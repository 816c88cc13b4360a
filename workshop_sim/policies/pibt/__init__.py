"""Priority inheritance with backtracking (Okumura et al.): one step for the whole fleet at a time.

:mod:`~workshop_sim.policies.pibt.planner` (the algorithm, without SimPy) and
:mod:`~workshop_sim.policies.pibt.policy` (the traffic controller in the SimPy workshop).
"""
