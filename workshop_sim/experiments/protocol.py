"""The paper's protocol (Sections IV–V): what Tables 1 and 2 compare, and on which maps.

20 x 20 maps with 30 % random obstacles, start and goal from the paper's MATLAB
coordinates, 50 ants, 140 iterations, alpha 1, beta 7, rho 0.4; the variants
(table columns) and comparisons (reduction columns) of each table, with the
numbers the paper printed.

Coordinates: the paper gives the start as ``(3, 18)`` and the goal as
``(17, 3)`` in 1-based MATLAB ``(x, y)`` with ``x`` = column and ``y`` = row.
The 0-based ``(row, col)`` cells are therefore ``(y - 1, x - 1)``: start
``(17, 2)`` and goal ``(2, 16)`` (see :func:`paper_cell`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from workshop_sim.core.grid import Cell, GridMap


def paper_cell(x: int, y: int) -> Cell:
    """The 0-based ``(row, col)`` cell of the paper's 1-based MATLAB point ``(x, y)``.

    Examples
    --------
    >>> paper_cell(3, 18), paper_cell(17, 3)
    ((17, 2), (2, 16))
    """
    return (y - 1, x - 1)


#: The paper's start and goal as printed, 1-based ``(x, y)``.
PAPER_START_XY: tuple[int, int] = (3, 18)
PAPER_GOAL_XY: tuple[int, int] = (17, 3)
START: Cell = paper_cell(*PAPER_START_XY)
GOAL: Cell = paper_cell(*PAPER_GOAL_XY)

#: The paper's parameters for every variant (Section IV-B); ``rho_max``/``rho_min`` for eq. 6.
PAPER_PARAMS: dict[str, float] = {
    "alpha": 1.0,
    "beta": 7.0,
    "rho": 0.4,
    "q": 1.0,
    "rho_max": 0.9,
    "rho_min": 0.1,
}
MAP_ROWS = MAP_COLS = 20
OBSTACLE_DENSITY = 0.3
#: A map is redrawn at most this often before the protocol gives up (never reached at 30 %).
MAX_REDRAWS = 1000


@dataclass(frozen=True)
class Variant:
    """One column of a table: a planner configuration.

    ``planner`` is a registry name of :func:`workshop_sim.planning.plan` and
    ``params`` are extra keywords for it (on top of :data:`PAPER_PARAMS`).
    """

    column: str
    planner: str
    params: tuple[tuple[str, Any], ...] = ()
    description: str = ""

    @property
    def key(self) -> tuple[str, tuple[tuple[str, Any], ...]]:
        """What makes two columns the same computation (run once, reported twice)."""
        return (self.planner, tuple(sorted(self.params)))


@dataclass(frozen=True)
class Comparison:
    """``improved`` against ``baseline``: a paper column ``100 (1 - improved / baseline)``.

    Comparisons the paper did not print (e.g. CACOS vs CACO) are labelled
    ``"IMPROVED vs BASELINE"`` and get statistics but no CSV column.
    """

    column: str
    baseline: str
    improved: str


@dataclass(frozen=True)
class TableSpec:
    """What one of the paper's tables compares and what the paper reported (per map, averages)."""

    name: str
    title: str
    variants: tuple[Variant, ...]
    comparisons: tuple[Comparison, ...]
    paper_columns: dict[str, tuple[float, ...]]
    paper_average: tuple[float, ...]
    figure: str
    extra_comparisons: tuple[Comparison, ...] = ()
    #: ``ablation=True``: more configurations, compared with ``ablation_baseline``.
    ablation: tuple[Variant, ...] = ()
    ablation_baseline: str = ""
    ablation_title: str = ""

    @property
    def all_comparisons(self) -> tuple[Comparison, ...]:
        return self.comparisons + self.extra_comparisons


TABLE1 = TableSpec(
    name="table1",
    title="Simulation of the ACO algorithm with adaptive search step length",
    variants=(
        Variant("CACO", "aco", (), "classic ACO (eqs. 1-5)"),
        Variant("CACOS", "aco-simplify", (), "classic + path simplification (Alg. 2)"),
        # Step + simplification without eq. 6 is the improved colony with a constant rho;
        # the double step's test is the paper's literal one, not the colony's default guard.
        Variant(
            "CACOIS",
            "aco-improved",
            (("rho_schedule", "constant"), ("step_guard", "paper")),
            "adaptive step length (Alg. 1 as printed) + simplification (Alg. 2), constant rho 0.4",
        ),
    ),
    comparisons=(
        Comparison("RPC1", "CACO", "CACOIS"),
        Comparison("RPNCT2", "CACOS", "CACOIS"),
    ),
    paper_columns={
        "CACO": (17, 23, 21, 22, 21, 22, 20, 17, 24, 14, 15, 16, 14, 16, 29),
        "CACOS": (12, 12, 12, 20, 12, 17, 12, 14, 12, 13, 9, 11, 11, 11, 13),
        "CACOIS": (9, 9, 13, 13, 10, 10, 11, 10, 11, 10, 11, 10, 9, 15, 12),
    },
    paper_average=(19.4, 12.73, 10.87, 43.97, 14.61),
    figure="fig5",
    extra_comparisons=(Comparison("CACOS vs CACO", "CACO", "CACOS"),),
    ablation=tuple(
        Variant(
            guard,
            "aco-improved",
            (("rho_schedule", "constant"), ("step_guard", guard)),
            f"CACOIS with step_guard={guard!r}",
        )
        for guard in ("paper", "reinforced", "lookahead", "closer")
    ),
    ablation_baseline="paper",
    ablation_title="double-step guards of CACOIS",
)

TABLE2 = TableSpec(
    name="table2",
    title="Simulation of the improved ACO algorithm with adaptive pheromone volatilization",
    variants=(
        Variant("MNCTACO", "aco", (), "classic ACO, constant rho 0.4"),
        Variant(
            "MNCTACOIPVC",
            "aco-adaptive",
            (("rho_schedule", "falling"),),
            "adaptive rho (eq. 6, falling from rho_max to rho_min)",
        ),
    ),
    comparisons=(Comparison("RPMNCT", "MNCTACO", "MNCTACOIPVC"),),
    ablation=tuple(
        Variant(name, "aco-adaptive", (("rho_schedule", name),), f"adaptive colony, {name} rho")
        for name in ("constant", "falling", "literal", "rising")
    ),
    ablation_baseline="constant",
    ablation_title="rho schedules of the adaptive colony",
    paper_columns={
        "MNCTACO": (18, 19, 18, 24, 16, 14, 18, 23, 15, 17, 20, 14, 17, 20, 22),
        "MNCTACOIPVC": (7, 7, 7, 9, 12, 5, 6, 8, 8, 8, 6, 5, 7, 7, 10),
    },
    paper_average=(18.33, 7.47, 59.25),
    figure="fig7",
)

TABLES: dict[str, TableSpec] = {"table1": TABLE1, "table2": TABLE2}


@dataclass(frozen=True)
class ProtocolMap:
    """One random map of the protocol, with its A* optimum.

    ``index`` is 1-based like the paper's ``No.``; ``redraws`` counts the maps
    drawn and rejected (goal unreachable) before this one.
    """

    index: int
    grid: GridMap
    redraws: int
    optimum_length: float
    optimum_path: list[Cell]
