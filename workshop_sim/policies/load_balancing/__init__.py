"""The paper's load balancing (eqs. 7-9): segment counts over a window, and balanced lengths.

:mod:`~workshop_sim.policies.load_balancing.balancing` (the equations),
:mod:`~workshop_sim.policies.load_balancing.passage_window` (the compiled counts) and
:mod:`~workshop_sim.policies.load_balancing.policy` (the policy in the SimPy workshop).
"""
