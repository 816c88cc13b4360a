"""The options of the ``reservation`` policy: ``coordination.reservation`` in a scenario.

Examples
--------
>>> ReservationOptions.model_validate({"refine": 5, "detour": 8})
ReservationOptions(weights='length', refine=5, detour=8.0)
>>> ReservationOptions().model_dump(exclude_defaults=True)
{}
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from workshop_sim.core import limits


class ReservationOptions(BaseModel):
    """Which spatial weights the schedules are planned on, how batches are refined, and how
    much later a task may be ready to spare the parked AGVs an aside."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)

    weights: Literal["length", "load-balancing"] = Field(
        default="length",
        description="spatial weights of each schedule: geometric, or the balanced lengths "
        "of eqs. 7-9",
    )
    refine: Annotated[int, Field(ge=0, le=limits.MAX_REFINE)] = Field(
        default=0,
        description="plan the AGVs given tasks in one instant together, with this many "
        "refinement rounds (0: one after another)",
    )
    detour: Annotated[float, Field(ge=0, le=limits.MAX_UNTIL)] = Field(
        default=0.0,
        description="book a task's route that goes round the parked AGVs instead of moving "
        "them aside when it is ready at most this many T later (0: always move them aside)",
    )


def planner_text(options: ReservationOptions) -> str:
    """The planner a run under these options used, for its summary line.

    The policy plans with SIPP whatever ``planner.algorithm`` says.

    Examples
    --------
    >>> planner_text(ReservationOptions(weights="load-balancing"))
    'SIPP on load-balancing'
    """
    return f"SIPP on {options.weights}"
