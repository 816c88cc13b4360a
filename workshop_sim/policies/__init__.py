"""Coordination policies, one subpackage each, and the registry that names them.

:mod:`~workshop_sim.policies.registry` maps a scenario's ``coordination.policy`` to a
policy; :mod:`~workshop_sim.policies.load_balancing` is the paper's eqs. 7-9,
:mod:`~workshop_sim.policies.reservation` plans ahead in time (SIPP over a reservation
table) and :mod:`~workshop_sim.policies.pibt` moves the fleet one step at a time.
"""
