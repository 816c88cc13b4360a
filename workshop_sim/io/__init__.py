"""Files in and out: MovingAI maps and scenarios (:mod:`~workshop_sim.io.movingai`) and
results folders written atomically, only where this tool may write
(:mod:`~workshop_sim.io.results`).
"""
