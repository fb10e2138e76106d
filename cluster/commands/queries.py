"""Turn the --task(s) / --start-cell / --goal-cell options into checked queries."""

from __future__ import annotations

from cmctd.errors import UserError
from cmctd.pointmaze.world import Query, World, cell_query, parse_cell, random_queries, task_query

#: The most random pairs one command draws.
MAX_RANDOM_PAIRS = 1000


def queries_from_args(world: World, tasks: list[int] | None, start_cell: str | None,
                      goal_cell: str | None, random_pairs: int = 0, pairs_seed: int = 0) -> list[Query]:
    if (start_cell is None) != (goal_cell is None):
        raise UserError("give both --start-cell and --goal-cell, or neither")
    if random_pairs:
        if tasks or start_cell is not None:
            raise UserError("give either --random-pairs or tasks / --start-cell, not both")
        if random_pairs > MAX_RANDOM_PAIRS:
            raise UserError(f"--random-pairs {random_pairs} is too many; at most {MAX_RANDOM_PAIRS}")
        return random_queries(world, random_pairs, pairs_seed)
    if start_cell is not None:
        if tasks:
            raise UserError("give either tasks or --start-cell/--goal-cell, not both")
        return [cell_query(world, parse_cell(start_cell), parse_cell(goal_cell))]
    ids = tasks if tasks else [t.task_id for t in world.tasks]
    return [task_query(world, k) for k in ids]
