import numpy as np
import pytest

from tests.core.test_tree import U_MAZE

from cmctd.pointmaze.maze import MazeGeometry
from cmctd.pointmaze.world import MAZES, load_world

# Measured on this machine (../shared/notes/measured-facts.md): mean physical minimum over the 5 tasks.
MEASURED_MEAN_MIN = {"medium": 108.4, "large": 219.0, "giant": 357.4}


def test_cells_and_xy_match_ogbench(giant):
    env = giant.make_env()
    u = env.unwrapped
    for i, j in giant.geometry.free_cells:
        assert np.allclose(giant.geometry.ij_to_xy((i, j)), u.ij_to_xy((i, j)))
        xy = u.ij_to_xy((i, j)) + np.array([1.9, -1.9])
        assert tuple(giant.geometry.xy_to_ij(xy)) == tuple(u.xy_to_ij(xy))
    assert np.array_equal(giant.geometry.grid, u.maze_map)


def test_free_space_respects_agent_radius(medium):
    g = medium.geometry
    centre = g.ij_to_xy((1, 1))  # walls at (0, 1) below and (1, 0) left
    assert g.is_free(centre)
    assert g.is_free(centre + [0, -1.3])            # 0.7 from the wall face
    assert not g.is_free(centre + [0, -1.35])       # closer than the radius
    assert not g.is_free(centre + [0, -2.5])        # inside the wall
    assert g.wall_clearance(centre + [0, -2.5]) == 0


def test_segment_through_wall(medium):
    g = medium.geometry
    a = g.ij_to_xy((1, 1))
    assert not g.segment_hits_wall(a, g.ij_to_xy((1, 2)))    # free neighbour
    assert g.segment_hits_wall(a, g.ij_to_xy((1, 5)))        # crosses the wall block at (1, 3)
    assert not g.segment_hits_wall(a, a)                     # a point in free space
    hits = g.segment_hits_wall(np.stack([a, a]), np.stack([g.ij_to_xy((2, 1)), g.ij_to_xy((3, 1))]))
    assert hits.tolist() == [False, True]


def test_bfs_and_cell_path(medium):
    g = medium.geometry
    d = g.bfs((1, 1))
    assert d[1, 1] == 0 and d[1, 2] == 1 and d[0, 0] == -1
    path = g.cell_path((1, 1), (6, 6))
    assert path[0] == (1, 1) and path[-1] == (6, 6)
    assert len(path) - 1 == d[6, 6]
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(path[:-1], path[1:]))


def test_tiny_custom_maze():
    grid = np.array([[1, 1, 1, 1], [1, 0, 0, 1], [1, 1, 1, 1]])
    g = MazeGeometry("tiny", grid)
    # two cells 4 apart, goal tolerance 1: (4 - 1) / 0.2 = 15 steps
    assert g.physical_min_steps(g.ij_to_xy((1, 1)), g.ij_to_xy((1, 2)), tolerance=1.0) == 15
    assert g.physical_min_steps(g.ij_to_xy((1, 1)), g.ij_to_xy((1, 2))) == 20


@pytest.mark.parametrize("maze", MAZES)
def test_physical_minimum_matches_measured(maze):
    w = load_world(maze)
    mins = [w.geometry.physical_min_steps(w.geometry.ij_to_xy(t.start_ij), w.geometry.ij_to_xy(t.goal_ij),
                                          w.goal_tolerance) for t in w.tasks]
    assert abs(np.mean(mins) - MEASURED_MEAN_MIN[maze]) < 1.5


def test_short_segment_fast_path_matches_full_test(giant):
    g = giant.geometry
    rng = np.random.default_rng(0)
    lo, hi = g.bounds
    a = rng.uniform(lo, hi, (4000, 2))
    b = a + rng.uniform(-1.9, 1.9, (4000, 2))
    for margin in (0.0, 0.75):
        fast = g.segment_hits_wall(a, b, margin=margin)
        # force the full test with one long segment in the batch, then drop it
        full = g.segment_hits_wall(np.vstack([a, [[0.0, 0.0]]]), np.vstack([b, [[40.0, 0.0]]]), margin=margin)[:-1]
        assert np.array_equal(fast, full)
        assert 0.05 < fast.mean() < 0.95


def test_travel_distance_goes_round_walls_and_reads_anywhere():
    g = MazeGeometry("u", U_MAZE)
    start, goal = g.ij_to_xy((1, 1)), g.ij_to_xy((3, 1))
    far = g.free_space.travel_distance(goal)
    assert far(start) == pytest.approx(0.2 * g.physical_min_steps(start, goal))
    assert far(start) > 2 * np.linalg.norm(start - goal)                     # round the wall, not through
    bend = g.ij_to_xy((1, 3))
    assert far(bend) < far(start) and np.linalg.norm(bend - goal) > np.linalg.norm(start - goal)
    hugging = start + np.array([0.0, -1.6])      # 0.4 from the wall below: no lattice value of its own
    assert not g.is_free(hugging)
    assert far(start) < far(hugging) < far(start) + 2.0
    assert far(np.stack([start, bend])).shape == (2,)
    assert g.free_space.travel_distance(goal) is far                                    # cached per target


def test_fastest_path_is_the_physical_minimum_at_top_speed():
    g = MazeGeometry("u", U_MAZE)
    start, goal = g.ij_to_xy((1, 1)), g.ij_to_xy((3, 1))
    path = g.free_space.fastest_path(start, goal)
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    assert len(path) - 1 == g.physical_min_steps(start, goal)
    assert np.abs(np.diff(path, axis=0)).max() <= 0.2 + 1e-9
    assert g.is_free(path).all()
    blocked = np.zeros_like(g.free_space.mask)
    assert g.free_space.fastest_path(start, goal, free=blocked) is None


def _queue_bfs(mask: np.ndarray, sources: list[tuple[int, int]]) -> np.ndarray:
    """Fewest 8-connected moves through `mask` from any of `sources`: a plain queue BFS, the reference."""
    from collections import deque

    dist = np.full(mask.shape, -1, dtype=np.int64)
    queue = deque(sources)
    for s in sources:
        dist[s] = 0
    while queue:
        i, j = queue.popleft()
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if 0 <= a < mask.shape[0] and 0 <= b < mask.shape[1] and mask[a, b] and dist[a, b] < 0:
                    dist[a, b] = dist[i, j] + 1
                    queue.append((a, b))
    return dist


def test_step_field_is_breadth_first_search_on_any_mask():
    from cmctd.pointmaze.free_space import FreeSpace

    rng = np.random.default_rng(3)
    most_sources = 0
    for _ in range(5):
        mask = rng.random((23, 31)) < 0.7            # cut into islands: some points are unreachable
        space = FreeSpace(np.zeros(2), 0.2, mask, mask)
        goal_ij = tuple(np.argwhere(mask)[rng.integers(mask.sum())])
        goal_xy = space.points[goal_ij]
        assert np.array_equal(space.step_field(goal_xy), _queue_bfs(mask, [goal_ij]))
        tolerance = 0.45                                 # every lattice point within 0.45: several sources
        sources = [tuple(ix) for ix in np.argwhere(mask & (np.linalg.norm(space.points - goal_xy, axis=-1) <= tolerance))]
        most_sources = max(most_sources, len(sources))
        assert np.array_equal(space.step_field(goal_xy, tolerance), _queue_bfs(mask, sources))
        narrowed = mask & (rng.random(mask.shape) < 0.8)
        narrowed[goal_ij] = True
        assert np.array_equal(space.step_field(goal_xy, free=narrowed), _queue_bfs(narrowed, [goal_ij]))
    assert most_sources > 1
    assert (space.step_field(goal_xy) == -1).sum() > 0                                     # islands exist
