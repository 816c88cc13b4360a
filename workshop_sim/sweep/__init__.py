"""Sweeps: one scenario over a cartesian product of factors, replicated, on any executor.

:mod:`~workshop_sim.sweep.design` reads and checks the sweep file into runs
with their seeds; :mod:`~workshop_sim.sweep.worker` holds the one run function
every executor calls; :mod:`~workshop_sim.sweep.executors` opens a process
pool or a Dask client; :mod:`~workshop_sim.sweep.engine` runs the sweep and
records each run in :mod:`~workshop_sim.sweep.results_file`;
:mod:`~workshop_sim.sweep.summary` writes the means, CIs, knee and figure.
"""
