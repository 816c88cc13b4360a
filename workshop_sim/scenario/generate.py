"""Generated transport jobs: Poisson arrivals, random priorities, stations drawn from choices.

All randomness comes from the scenario seed through
:func:`workshop_sim.core.seeding.derive_rng` with keys ``("tasks", "arrivals")``,
``("tasks", "priorities")`` and ``("tasks", "stations")``: one independent
stream per aspect, so that e.g. changing the priority distribution does not
move the arrival times.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from workshop_sim.core.grid import Cell
from workshop_sim.core.limits import MAX_TASKS
from workshop_sim.core.seeding import derive_rng
from workshop_sim.scenario.model import TaskSpec

#: Safety cap on the number of generated jobs (a huge rate times a long horizon).
MAX_GENERATED = MAX_TASKS

#: Release times are rounded to this many decimals, so that traces stay readable.
TIME_DECIMALS = 3


def arrival_times(
    rng: np.random.Generator,
    rate: float,
    count: int | None = None,
    horizon: float | None = None,
    start: float = 0.0,
) -> list[float]:
    """Arrival times of a Poisson process of ``rate`` per T beginning at ``start``.

    Give ``count`` for that many arrivals, or ``horizon`` for every arrival
    strictly before that time (at most :data:`MAX_GENERATED`).

    Examples
    --------
    >>> from workshop_sim.core.seeding import derive_rng
    >>> t = arrival_times(derive_rng(1, "doc"), rate=0.5, count=4)
    >>> len(t), t == sorted(t), t[0] > 0
    (4, True, True)
    >>> all(x < 10 for x in arrival_times(derive_rng(1, "doc"), rate=2.0, horizon=10))
    True
    """
    if (count is None) == (horizon is None):
        raise ValueError("give exactly one of count or horizon")
    times: list[float] = []
    t = start
    limit = count if count is not None else MAX_GENERATED
    while len(times) < limit:
        t += float(rng.exponential(1.0 / rate))
        if horizon is not None and t >= horizon:
            break
        times.append(t)
    return times


def generate_tasks(
    seed: int,
    rate: float,
    dropoffs: Sequence[Cell],
    pickups: Sequence[Cell] | None = None,
    count: int | None = None,
    horizon: float | None = None,
    start: float = 0.0,
    priorities: Sequence[float] = (0,),
    weights: Sequence[float] | None = None,
    prefix: str = "G",
) -> tuple[TaskSpec, ...]:
    """Jobs ``{prefix}1, {prefix}2, ...`` released at Poisson arrival times.

    Parameters
    ----------
    seed : int
        The scenario seed; the same seed gives the same jobs.
    rate : float
        Mean arrivals per T.
    dropoffs, pickups : sequences of cells
        Choices, drawn uniformly.  ``pickups=None`` makes jobs without a pickup.
        Where possible the dropoff differs from the job's pickup.
    count, horizon : optional
        Exactly one: the number of jobs, or the time before which jobs arrive.
    start : float
        Time the arrival process begins.
    priorities, weights : sequences of float
        Priorities drawn with probabilities proportional to ``weights``
        (equal by default).
    prefix : str
        Prefix of the generated ids.

    Examples
    --------
    >>> jobs = generate_tasks(7, rate=1.0, dropoffs=[(0, 3), (2, 2)], pickups=[(0, 0)],
    ...                       count=3, priorities=[0, 1], weights=[1, 0])
    >>> [j.id for j in jobs], {j.pickup for j in jobs}, {j.priority for j in jobs}
    (['G1', 'G2', 'G3'], {(0, 0)}, {0.0})
    >>> jobs == generate_tasks(7, 1.0, [(0, 3), (2, 2)], [(0, 0)], count=3,
    ...                        priorities=[0, 1], weights=[1, 0])
    True
    """
    times = arrival_times(derive_rng(seed, "tasks", "arrivals"), rate, count, horizon, start)
    n = len(times)
    p = None
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        p = w / w.sum()
    prio = derive_rng(seed, "tasks", "priorities").choice(np.asarray(priorities, float), n, p=p)
    rng = derive_rng(seed, "tasks", "stations")
    jobs = []
    for i, t in enumerate(times):
        pickup = pickups[int(rng.integers(len(pickups)))] if pickups else None
        choices = [c for c in dropoffs if c != pickup] or list(dropoffs)
        dropoff = choices[int(rng.integers(len(choices)))]
        jobs.append(
            TaskSpec(
                id=f"{prefix}{i + 1}",
                dropoff=tuple(dropoff),
                pickup=None if pickup is None else tuple(pickup),
                priority=float(prio[i]),
                release=round(t, TIME_DECIMALS),
            )
        )
    return tuple(jobs)
