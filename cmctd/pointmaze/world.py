"""The three PointMaze worlds, their evaluation tasks, and start/goal queries.

A `World` is read once from the real OGBench environment (its `maze_map` and `task_infos`), so the
geometry the planners use is the one MuJoCo simulates.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from cmctd.envs import make_env
from cmctd.errors import UserError
from cmctd.planning.family import ItemSpec
from cmctd.pointmaze.maze import GOAL_TOLERANCE, MazeGeometry

MAZES = ("medium", "large", "giant")


@dataclass(frozen=True)
class Task:
    """One of OGBench's five evaluation tasks (1-based `task_id`); cells are (row, column)."""

    task_id: int
    start_ij: tuple[int, int]
    goal_ij: tuple[int, int]


@dataclass(frozen=True, eq=False)
class World:
    """A PointMaze world: env id, geometry and tasks."""

    name: str
    env_id: str
    geometry: MazeGeometry
    tasks: tuple[Task, ...]
    goal_tolerance: float = GOAL_TOLERANCE

    def make_env(self, **kwargs):
        """A fresh real OGBench env for this world (MuJoCo, headless)."""
        return make_env(self.env_id, **kwargs)




@dataclass(frozen=True)
class Query:
    """A start/goal pair to plan for, in cells and in world xy; `task_id` is None for a custom pair."""

    maze: str
    start_ij: tuple[int, int]
    goal_ij: tuple[int, int]
    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    task_id: int | None = None

    @property
    def label(self) -> str:
        if self.task_id is not None:
            return f"task{self.task_id}"
        return f"{self.start_ij[0]},{self.start_ij[1]}-{self.goal_ij[0]},{self.goal_ij[1]}"


def check_maze(name: str) -> str:
    if name not in MAZES:
        raise UserError(f"unknown maze {name!r}; choose one of: {', '.join(MAZES)}")
    return name


@lru_cache(maxsize=None)
def load_world(name: str) -> World:
    """Read the world `name` (medium, large or giant) from OGBench's env."""
    check_maze(name)
    return read_world(name, f"pointmaze-{name}-v0")


def read_world(name: str, env_id: str) -> World:
    """A maze world read from OGBench's env `env_id` (a point or an ant in a maze): its map, unit, tasks
    and success radius."""
    env = make_env(env_id)
    u = env.unwrapped
    geometry = MazeGeometry(name, np.array(u.maze_map, dtype=np.int8), unit=float(u._maze_unit),
                            offset=float(u._offset_x))
    tasks = tuple(Task(k + 1, tuple(map(int, t["init_ij"])), tuple(map(int, t["goal_ij"])))
                  for k, t in enumerate(u.task_infos))
    tol = float(u._goal_tol)
    env.close()
    return World(name, env_id, geometry, tasks, tol)


def task_query(world: World, task_id: int) -> Query:
    """The query of evaluation task `task_id` (1-based)."""
    if not 1 <= task_id <= len(world.tasks):
        raise UserError(f"task {task_id} is out of range for {world.name}; tasks are 1-{len(world.tasks)}")
    t = world.tasks[task_id - 1]
    return _query(world, t.start_ij, t.goal_ij, task_id)


def cell_query(world: World, start_ij, goal_ij) -> Query:
    """A query between two arbitrary cells, checked to be free, inside the maze and connected."""
    for what, ij in (("start", start_ij), ("goal", goal_ij)):
        rows, cols = world.geometry.shape
        if not world.geometry.in_bounds(ij):
            raise UserError(f"{what} cell {tuple(ij)} is outside the {world.name} maze "
                            f"(rows 0-{rows - 1}, columns 0-{cols - 1})")
        if not world.geometry.is_free_cell(ij):
            raise UserError(f"{what} cell {tuple(ij)} is inside a wall of the {world.name} maze")
    if world.geometry.bfs(goal_ij)[tuple(start_ij)] < 0:
        raise UserError(f"cell {tuple(start_ij)} cannot reach {tuple(goal_ij)} in {world.name}")
    return _query(world, tuple(map(int, start_ij)), tuple(map(int, goal_ij)), None)


#: Random query pairs are at least this many BFS cells apart (no trivial queries).
RANDOM_PAIR_MIN_CELLS = 4


def random_queries(world: World, n: int, seed: int = 0) -> list[Query]:
    """`n` distinct random pairs of free cells at least RANDOM_PAIR_MIN_CELLS BFS cells apart, drawn
    with `seed` (the evaluator's queries beyond OGBench's five tasks)."""
    g = world.geometry
    free = [tuple(map(int, c)) for c in g.free_cells]
    tasks = {(t.start_ij, t.goal_ij) for t in world.tasks}
    rng = np.random.default_rng(seed)
    out: list[Query] = []
    seen = set()
    while len(out) < n:
        s, t = (free[k] for k in rng.choice(len(free), 2, replace=False))
        if (s, t) in seen or (s, t) in tasks or g.bfs(t)[s] < RANDOM_PAIR_MIN_CELLS:
            continue
        seen.add((s, t))
        out.append(_query(world, s, t, None))
    return out


def _query(world: World, start_ij, goal_ij, task_id) -> Query:
    g = world.geometry
    return Query(world.name, start_ij, goal_ij, tuple(map(float, g.ij_to_xy(start_ij))),
                 tuple(map(float, g.ij_to_xy(goal_ij))), task_id)


def parse_cell(text: str) -> tuple[int, int]:
    """'I,J' -> (I, J)."""
    try:
        i, j = (int(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"cannot read cell {text!r}: write it as ROW,COLUMN, e.g. 1,1") from None
    return i, j


#: The most random pairs one command draws.
MAX_RANDOM_PAIRS = 1000


def queries_of(world: World, spec: ItemSpec) -> list[Query]:
    """The queries `spec` names on `world`, checked: OGBench's tasks (default: all five), one cell pair
    or random cell pairs."""
    tasks, start_cell, goal_cell = spec.tasks, spec.start_cell, spec.goal_cell
    random_pairs, pairs_seed = spec.random_pairs, spec.pairs_seed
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
