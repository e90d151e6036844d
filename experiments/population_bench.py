"""The bench over a population of cells: every insertion leaf on N cells drawn from the ranges
of :mod:`tendtree.sim.population`.

Each drawn cell gets the oracle skill (:func:`tendtree.sim.oracle.oracle_skill`: what a perfect
teaching would give in that cell, built from its ground truth), so the rows measure the
insertion leaves, not the teaching. Each (cell, leaf, group) runs ``trials`` paired trials:
trial ``i`` of cell ``c`` has the same seed and displacement for every leaf, drawn as the
bench's trial ``c · trials + i`` (:func:`tendtree.experiments.bench.trial_cell`). The trials are
the bench's own (:func:`tendtree.experiments.bench.run_tasks`), each a pure function of its
task; the rows keep per-cell totals (``cells``), and :func:`cells_report` adds each cell's
parameters.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from tendtree.behaviours.insertion_leaves import check_insertions
from tendtree.experiments.bench import (
    OFFSET_RANGE_MM,
    ObserverFactory,
    Task,
    run_tasks,
    trial_cell,
)
from tendtree.experiments.table2 import GROUPS
from tendtree.experiments.tend_sim import TrialResult
from tendtree.sim.config import CellConfig
from tendtree.sim.population import cell_parameters
from tendtree.skills.errors import ConfigError

if TYPE_CHECKING:
    from tendtree.experiments.engine import Engine
    from tendtree.experiments.trial_store import TrialStore

#: The teaching of every population row: the oracle skill of its cell.
ORACLE = "oracle"


def population_tasks(
    cells: Sequence[CellConfig],
    *,
    insertions: Sequence[str],
    groups: Sequence[str] = GROUPS,
    trials: int = 1,
    seed: int = 0,
    timeout_s: float = 120.0,
    policy: str = "",
    offset_range_mm: Sequence[float] = OFFSET_RANGE_MM,
    only: Sequence[int] | None = None,
) -> list[Task]:
    """The tasks of a population bench, ordered by leaf, group, cell and trial.

    ``only``: the indices of the cells to bench (default all); a selected cell keeps its index,
    so its trials are the same (seeds, displacements) as in a bench of the whole population.

    Raises:
        ConfigError: no cells, bad counts, an unknown insertion or group, a bad offset range
            (``offset_range_mm``: the uncertainty group's displacement range [mm]), a selected
            index outside the population.
    """
    if not cells:
        raise ConfigError("a population bench needs at least one cell")
    if trials < 1:
        raise ConfigError(f"trials per cell must be >= 1, got {trials}")
    check_insertions(insertions)
    selected = range(len(cells)) if only is None else list(dict.fromkeys(only))
    outside = [c for c in selected if not 0 <= c < len(cells)]
    if outside or not selected:
        raise ConfigError(
            f"cell indices {outside or 'none'} not in the population of {len(cells)} cells "
            f"(0-{len(cells) - 1})"
        )
    return [
        Task(
            ins,
            grp,
            c * trials + i,
            trial_cell(cell, grp, seed, c * trials + i, offset_range_mm),
            timeout_s,
            ORACLE,
            f"{ins}-{grp}-cell{c:03d}-{i:03d}",
            skill_cell=cell,
            cell_index=c,
            policy=policy,
        )
        for ins in insertions
        for grp in groups
        for c, cell in ((c, cells[c]) for c in selected)
        for i in range(trials)
    ]


def run_population_bench(
    cells: Sequence[CellConfig],
    *,
    insertions: Sequence[str],
    groups: Sequence[str] = GROUPS,
    trials: int = 1,
    seed: int = 0,
    workers: int = 1,
    timeout_s: float = 120.0,
    on_result: Callable[[int, int], None] | None = None,
    observe: ObserverFactory | None = None,
    policy: str = "",
    engine: Engine | None = None,
    store: TrialStore | None = None,
    offset_range_mm: Sequence[float] = OFFSET_RANGE_MM,
    only: Sequence[int] | None = None,
) -> list[tuple[Task, TrialResult]]:
    """Run every (leaf, group, cell, trial) of the population; results in task order
    (``policy``: the RRRL leaf's checkpoint, "" for the shipped one; ``engine`` and ``store``
    as for :func:`~tendtree.experiments.bench.run_tasks`; ``offset_range_mm`` and ``only`` as
    for :func:`population_tasks`)."""
    tasks = population_tasks(
        cells,
        insertions=insertions,
        groups=groups,
        trials=trials,
        seed=seed,
        timeout_s=timeout_s,
        policy=policy,
        offset_range_mm=offset_range_mm,
        only=only,
    )
    return run_tasks(
        tasks,
        {},
        workers=workers,
        on_result=on_result,
        observe=observe,
        engine=engine,
        store=store,
    )


def cells_report(
    cells: Sequence[CellConfig], rows: Sequence[dict[str, Any]]
) -> list[dict[str, Any]]:
    """Each cell's parameters and its totals per ``insertion/group`` (from the summary rows;
    a cell not benched has none)."""
    out = [
        {"cell": c, "params": cell_parameters(cfg), "results": {}} for c, cfg in enumerate(cells)
    ]
    for row in rows:
        for cell in row.get("cells", []):
            key = f"{row['insertion']}/{row['group']}"
            out[cell["cell"]]["results"][key] = {k: v for k, v in cell.items() if k != "cell"}
    return out


def worst_cells(report: Sequence[dict[str, Any]], insertion: str, top: int = 5) -> list[Any]:
    """The ``top`` cells where ``insertion`` did worst: fewest successes over its groups, then
    the largest force; ``(cell, successes, trials, max_force_n)`` each."""
    scored = []
    for cell in report:
        res = [v for k, v in cell["results"].items() if k.split("/")[0] == insertion]
        if not res:
            continue
        k = sum(r["successes"] for r in res)
        n = sum(r["trials"] for r in res)
        f = max(r["max_force_n"] for r in res)
        scored.append((cell["cell"], k, n, f))
    scored.sort(key=lambda s: (s[1] / s[2], -s[3]))
    return scored[:top]


def cells_behind(report: Sequence[dict[str, Any]], leaf: str, other: str) -> list[int]:
    """Cells where ``leaf`` seated fewer parts than ``other`` (all groups together)."""
    behind = []
    for cell in report:
        res = cell["results"]

        def total(name: str, res: dict[str, Any] = res) -> int:
            return sum(v["successes"] for k, v in res.items() if k.split("/")[0] == name)

        if any(k.split("/")[0] == other for k in res) and total(leaf) < total(other):
            behind.append(cell["cell"])
    return behind
