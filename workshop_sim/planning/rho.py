"""Pheromone volatilisation schedules: rho as a function of the iteration ``t`` of ``K``.

The paper's eq. 6 prints ``rho = (rho_max - rho_min) * (2x - x**2)`` with
``x = t / K``, which *rises* from 0 to ``rho_max - rho_min``; its text and
Fig. 6 say rho *falls* from ``rho_max`` to ``rho_min``.  The default adaptive
schedule is therefore the falling one; the printed formula and a rising
variant stay available for ablations.

========== ==========================================================
name       rho at iteration ``t`` of ``K`` (``x = t / K``)
========== ==========================================================
constant   ``rho``
falling    ``rho_max - (rho_max - rho_min) * (2x - x**2)`` (default)
literal    ``(rho_max - rho_min) * (2x - x**2)`` (eq. 6 as printed)
rising     ``rho_min + (rho_max - rho_min) * (2x - x**2)``
========== ==========================================================
"""

from __future__ import annotations

from collections.abc import Callable

RhoSchedule = Callable[[int, int], float]

#: The selectable schedule names, in documentation order.
SCHEDULES: tuple[str, ...] = ("constant", "falling", "literal", "rising")


def _ease(t: int, K: int) -> float:
    """``2x - x**2`` with ``x = t / K``: 0 at ``t = 0``, 1 at ``t = K``, steepest early."""
    x = t / K
    return 2.0 * x - x * x


def rho_schedule(
    name: str = "falling", rho: float = 0.4, rho_max: float = 0.9, rho_min: float = 0.1
) -> RhoSchedule:
    """The schedule ``name`` as a function ``(t, K) -> rho``.

    Parameters
    ----------
    name : {"constant", "falling", "literal", "rising"}
        Which schedule (see the module docstring).
    rho : float
        The constant rate (used by ``"constant"`` only).
    rho_max, rho_min : float
        End points of the adaptive schedules.

    Raises
    ------
    ValueError
        For an unknown name or a rate outside ``[0, 1]``.

    Examples
    --------
    >>> falling = rho_schedule("falling")
    >>> round(falling(0, 140), 6), round(falling(70, 140), 6), round(falling(140, 140), 6)
    (0.9, 0.3, 0.1)
    >>> round(rho_schedule("literal")(140, 140), 6)
    0.8
    >>> rho_schedule("constant", rho=0.4)(17, 140)
    0.4
    """
    for key, value in (("rho", rho), ("rho_max", rho_max), ("rho_min", rho_min)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{key} must be in [0, 1], got {value}")
    span = rho_max - rho_min
    if name == "constant":
        return lambda t, K: rho
    if name == "falling":
        return lambda t, K: rho_max - span * _ease(t, K)
    if name == "literal":
        return lambda t, K: span * _ease(t, K)
    if name == "rising":
        return lambda t, K: rho_min + span * _ease(t, K)
    raise ValueError(f"unknown rho schedule {name!r}; choose from {', '.join(SCHEDULES)}")


def rho_values(schedule: RhoSchedule, K: int) -> list[float]:
    """The rates used in iterations ``t = 1 .. K`` (evaporation closes each iteration).

    Examples
    --------
    >>> [round(r, 4) for r in rho_values(rho_schedule("falling"), 4)]
    [0.55, 0.3, 0.15, 0.1]
    """
    return [schedule(t, K) for t in range(1, K + 1)]
