"""The options of the ``pibt`` policy: ``coordination.pibt`` in a scenario.

Examples
--------
>>> PibtOptions.model_validate({"weights": "highways"})
PibtOptions(weights='highways')
>>> PibtOptions().model_dump(exclude_defaults=True)
{}
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

#: What a move against its highway costs in PIBT's distance tables under ``weights: highways``,
#: in steps: enough that an AGV goes round by the next lane rather than against one.
AGAINST_HIGHWAY = 10


class PibtOptions(BaseModel):
    """Which distances lead the AGVs."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)

    weights: Literal["length", "highways"] = Field(
        default="length",
        description="the distance tables that lead every AGV: its shortest routes, or "
        "routes along highways (rows east and west in turn, columns south and north in turn; "
        f"a move against one costs {AGAINST_HIGHWAY} steps)",
    )

    @property
    def highways(self) -> int:
        """The ``highways`` cost of :class:`~workshop_sim.policies.pibt.planner.Pibt`.

        Examples
        --------
        >>> PibtOptions().highways, PibtOptions(weights="highways").highways
        (1, 10)
        """
        return AGAINST_HIGHWAY if self.weights == "highways" else 1
