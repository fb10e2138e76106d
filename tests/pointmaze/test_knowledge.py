"""What a planner knows: the data estimate against the map on a tiny maze, walls the data never crosses,
the knowledge file and its bad forms, and the rule itself: planners given a poisoned map plan exactly
as before."""

import dataclasses
import zipfile

import numpy as np
import pytest

from tests.line_sampler import LineSampler

from cmctd.pointmaze import knowledge_file

from cmctd.pointmaze import occupancy
from cmctd.errors import UserError
from cmctd.pointmaze.knowledge import Knowledge, from_geometry
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.pointmaze.maze import MazeGeometry
from cmctd.pointmaze.reward import score_plans
from cmctd.search.tree import SearchSpec, SearchTree

# world xy = (4j - 4, 4i - 4); the straight line from (1, 1) to (3, 1) crosses the wall row 2
U_MAZE = np.array([[1, 1, 1, 1, 1],
                   [1, 0, 0, 0, 1],
                   [1, 1, 1, 0, 1],
                   [1, 0, 0, 0, 1],
                   [1, 1, 1, 1, 1]])
U = MazeGeometry("u", U_MAZE)
#: the same grid with walls and free cells swapped: its wall clearance is a point's depth inside a wall
U_WALLS = MazeGeometry("u-walls", 1 - U_MAZE)


def random_walks(g: MazeGeometry, episodes: int, steps: int, seed: int = 0) -> np.ndarray:
    """A stand-in dataset: noisy walks at up to 0.2 per axis per step that stop at walls (a move that
    would leave free space is dropped and the heading redrawn), from uniform free starts."""
    rng = np.random.default_rng(seed)
    cells = g.free_cells
    xy = g.ij_to_xy(cells[rng.integers(len(cells), size=episodes)]) + rng.uniform(-1, 1, (episodes, 2))
    heading = rng.normal(size=(episodes, 2))
    out = np.empty((episodes, steps, 2))
    for t in range(steps):
        out[:, t] = xy
        heading = heading + rng.normal(0, 0.6, heading.shape)
        new = xy + 0.2 * np.clip(heading, -1, 1)
        ok = g.is_free(new)
        xy = np.where(ok[:, None], new, xy)
        heading = np.where(ok[:, None], heading, rng.normal(size=heading.shape))
    return out


@pytest.fixture(scope="module")
def u_estimate():
    return occupancy.estimate(random_walks(U, 300, 200))


def data_knowledge(est, maze="u") -> Knowledge:
    return Knowledge(maze, "data", est.speed, est.free, key="test")


def test_estimate_reproduces_free_space_and_distances(u_estimate):
    est = u_estimate
    assert est.speed == pytest.approx(0.2, abs=1e-6)
    truth = U.wall_clearance(est.free.points)
    # never free inside or next to a wall: the closing bridges nothing
    assert truth[est.free.mask].min() > 0.4
    # covers the map's free lattice (agent centre >= 0.9 from walls) almost everywhere
    inner = truth >= 0.9
    assert est.free.mask[inner].mean() > 0.97
    # distances through the estimate match the map's within 5 %
    k = data_knowledge(est)
    cells = [(1, 1), (1, 3), (3, 3), (3, 1)]
    pts = U.ij_to_xy(cells)
    d_data = k.steps_between(pts)
    d_map = from_geometry(U).steps_between(pts)
    assert (d_data > 0)[~np.eye(4, dtype=bool)].all()
    assert np.allclose(d_data, d_map, rtol=0.05, atol=2)
    # round the wall, not through it: (1, 1) -> (3, 1) is 3 cells away along the U, 2 in a straight line
    assert d_data[0, 3] > 1.4 * np.linalg.norm(pts[0] - pts[3]) / 0.2


def test_a_wall_the_data_never_crosses_is_never_crossed_by_an_accepted_plan(u_estimate):
    k = data_knowledge(u_estimate)
    start, goal = U.ij_to_xy((1, 1)), U.ij_to_xy((3, 1))
    through = start + np.linspace(0, 1, 41)[:, None] * (goal - start)      # 0.2 per step, through row 2
    assert not score_plans(k, through[None], goal).valid[0]
    tree = SearchTree(k, start, SearchSpec(target=tuple(goal), guidance=(0.0, 1.0, 4.0), samples=12,
                                           budget=200, max_concat=10))
    tree.grow(LineSampler(), np.random.default_rng(0))
    assert tree.result().success
    # every plan the tree accepted, judged by the real map: it may cut into a wall block by the
    # plausibility tolerance (plus one lattice step), never as far as the block's middle, so never across
    depth = np.concatenate([U_WALLS.wall_clearance(node.segment) for node in tree.nodes[1:]])
    assert depth.max() <= occupancy.PLAN_TOLERANCE + u_estimate.free.step + 1e-9
    assert occupancy.PLAN_TOLERANCE + u_estimate.free.step < U.unit / 2
    # and the shortcut the planner executes stays in the known free space
    short = k.shortcut(tree.result().plan)
    assert not U.segment_hits_wall(short[:-1], short[1:]).any()
    assert np.abs(np.diff(short, axis=0)).max() <= k.speed + 1e-9


def test_leave_start_judges_a_plan_from_its_first_known_free_state(u_estimate):
    """A plan from a start deep in a wall (outside the known free space) into the free corridor is
    implausible by default and plausible with `leave_start`; a plan that is in free space and then
    crosses the wall is implausible either way."""
    k = data_knowledge(u_estimate)
    wall, free, goal = U.ij_to_xy((2, 1)), U.ij_to_xy((1, 1)), U.ij_to_xy((1, 3))
    out = np.concatenate([wall + np.linspace(0, 1, 21)[:, None] * (free - wall),
                          free + np.linspace(0, 1, 41)[1:, None] * (goal - free)])
    assert not score_plans(k, out[None], goal).valid[0]
    assert score_plans(k, out[None], goal, leave_start=True).valid[0]
    back = free + np.linspace(0, 1, 41)[:, None] * (U.ij_to_xy((3, 1)) - free)       # across row 2's wall
    assert not score_plans(k, back[None], U.ij_to_xy((3, 1)), leave_start=True).valid[0]


def test_too_small_or_sparse_datasets_are_refused():
    walks = random_walks(U, 300, 200)
    with pytest.raises(UserError, match="at least 100 episodes"):
        occupancy.estimate(walks[:10])
    rng = np.random.default_rng(1)
    scattered = rng.uniform(-2, 10, (150, 1, 2)) + np.zeros((1, 2, 2))     # 150 two-step episodes, apart
    scattered[:, 1] += 0.2
    with pytest.raises(UserError, match="too sparse"):
        occupancy.estimate(scattered)


def write_u(path, est):
    return knowledge_file.write(path, "u", "pointmaze-u-stitch-v0", "abc", est, {"close_radius": 0.4})


def test_knowledge_file_round_trip(tmp_path, u_estimate):
    path = tmp_path / "u.npz"
    key = write_u(path, u_estimate)
    k = knowledge_file.read(path, "u")
    assert k.mode == "data" and knowledge_file.read_header(path)["key"] == key
    assert k.key == knowledge_file.read(path, "u").key and k.speed == pytest.approx(u_estimate.speed)
    assert np.array_equal(k.free.mask, u_estimate.free.mask)
    assert np.array_equal(k.free.safe, occupancy.safe_part(u_estimate.free.mask))
    assert np.allclose(k.free.origin, u_estimate.free.origin)


def test_bad_knowledge_files_are_one_error(tmp_path, u_estimate):
    good = tmp_path / "u.npz"
    write_u(good, u_estimate)
    raw = good.read_bytes()
    cases = {"truncated": raw[: len(raw) // 2], "garbage": b"not a zip at all"}
    for name, data in cases.items():
        p = tmp_path / f"{name}.npz"
        p.write_bytes(data)
        with pytest.raises(UserError, match="damaged|cannot read"):
            knowledge_file.read(p, "u")
    with pytest.raises(UserError, match="for maze 'u', not 'medium'"):
        knowledge_file.read(good, "medium")
    # a changed mask fails the content hash; a newer version and another dataset are refused
    with np.load(good, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    import json

    header = json.loads(str(arrays["header"][()]))
    for name, change in {"flipped": {"mask": arrays["mask"] ^ 1},
                         "relabelled": {"header": np.array(json.dumps({**header, "dataset": "other"}))},
                         "newer": {"header": np.array(json.dumps({**header, "version": 99}))}}.items():
        p = tmp_path / f"{name}.npz"
        np.savez(p, **{**arrays, **change})
        with pytest.raises(UserError, match="version 99" if name == "newer" else "content hash"):
            knowledge_file.read(p, "u")
    other = tmp_path / "other.npz"           # a whole file, estimated from another world's dataset
    knowledge_file.write(other, "u", "cube-double-play-v0", "abc", u_estimate, {})
    with pytest.raises(UserError, match="estimated from dataset 'cube-double-play-v0'"):
        knowledge_file.read(other, "u")
    with pytest.raises(UserError, match="does not exist"):
        knowledge_file.read(tmp_path / "missing.npz", "u")
    assert zipfile.is_zipfile(good)


def test_shipped_knowledge_loads_for_every_maze():
    from cmctd.pointmaze.world import MAZES, load_world
    from cmctd.search.knowledge import MODES

    for maze in MAZES:
        world = load_world(maze)
        data = load_knowledge(world)
        assert data.mode == "data" and data.speed == pytest.approx(0.2, abs=1e-3)
        truth = world.geometry.wall_clearance(data.free.points[data.free.mask])
        assert truth.min() > 0.4                                   # nothing estimated free in a wall
        paper = load_knowledge(world, "paper")
        assert paper.free is None and paper.warp == 1.0 and paper.step_limit is None
        assert not paper.blocked(np.zeros((3, 2)), np.full((3, 2), 40.0)).any()
        assert load_knowledge(world, "map").privileged
        # the paper's agent (its Preplan query links to every waypoint, its graph builds all pairs)
        assert {m: load_knowledge(world, m).paper_agent for m in MODES} == {
            "data": False, "paper": True, "map": False, "paper-map": True}


def test_paper_map_is_the_papers_agent_refusing_exactly_the_wall_steps(u_estimate):
    from cmctd.pointmaze.knowledge import paper, paper_with_map
    from cmctd.search.knowledge import mode_label

    agent, ceiling = paper(data_knowledge(u_estimate)), paper_with_map(data_knowledge(u_estimate), U)
    through = (np.array([1.0, 0.0]), np.array([1.0, 8.0]))       # (1, 1) -> (3, 1) across wall row 2
    around = (np.array([0.0, 0.0]), np.array([0.9, 0.0]))         # along the free top row
    assert not agent.blocked(*through) and not agent.privileged
    assert ceiling.blocked(*through) and not ceiling.blocked(*around)
    # everything else is the paper's agent's: the warp test, no projection, raw plans, straight progress
    assert (ceiling.warp, ceiling.step_limit, ceiling.paper_agent) == (1.0, None, True)
    plan = np.array([[0.0, 0.0], [0.5, 0.0], [0.9, 0.1]])
    assert np.array_equal(ceiling.shortcut(plan), plan) and ceiling.executed_steps(plan, 2) == 2
    assert ceiling.privileged and ceiling.describe()["privileged"] and ceiling.key != agent.key
    assert "privileged" in ceiling.label and "privileged" in mode_label("paper-map")


# ---- the rule: planners never read the env's map ----------------------------------------------------

class PoisonedMap:
    """A world geometry that raises on any use: a planner that reads the map fails the test."""

    def __getattr__(self, name):
        raise AssertionError(f"a planner read the env map (geometry.{name})")


def poisoned(world):
    return dataclasses.replace(world, geometry=PoisonedMap())


def solve_plans(planner, world, query, seed=0):
    """The plans `planner` executes on `query` (its `solve` only: the evaluator reads the map)."""
    from cmctd.pointmaze.episode import MazeEpisode

    episode = MazeEpisode(world, query, seed=seed)
    try:
        planner.solve(episode, np.random.default_rng(seed))
    finally:
        episode.close()
    return episode.plans


def medium_setup(settings):
    """PointMaze medium's learned files, loaded as `eval` and `plan` load them."""
    from cmctd.pointmaze.family import FAMILY

    return FAMILY.load("pointmaze-medium", settings, {})


def small_inprocess_options():
    """The graph composers' runtime options for tests: in-process, a few expansions a tree."""
    from cmctd.cluster.composers import RuntimeOptions
    from cmctd.runtime.graph_search import SearchSettings

    return RuntimeOptions(backend="inprocess", dc=SearchSettings(iterations=4, per_call=2),
                          query=SearchSettings(iterations=4, per_call=1), neighbours=2)


def assert_same_plans_poisoned(planner, world, query):
    normal = solve_plans(planner, world, query)
    blind = solve_plans(planner, poisoned(world), query)
    assert len(normal) == len(blind) > 0
    assert all(np.array_equal(a, b) for a, b in zip(normal, blind))
    return normal


@pytest.fixture(scope="module")
def medium_query(medium):
    from cmctd.pointmaze.world import task_query

    return task_query(medium, 3)


@pytest.mark.parametrize("name", ["online", "replan", "df", "mctd", "mctd-replan"])
def test_in_process_planners_ignore_a_poisoned_map(medium, medium_query, name):
    from cmctd.planning.registry import make_planner
    from cmctd.planning.settings import PlannerSettings

    settings = PlannerSettings(budget=6, max_concat=4, samples=10)
    planner = make_planner(name, medium_setup(settings), settings)
    assert planner.knowledge.mode == "data"
    assert_same_plans_poisoned(planner, medium, medium_query)
    with pytest.raises(AssertionError, match="read the env map"):      # the poison works: map mode reads it
        load_knowledge(poisoned(medium), "map")


def test_graph_composers_and_a_graph_build_ignore_a_poisoned_map(medium, medium_query, tmp_path):
    from cmctd.cluster.composers import make_composer
    from cmctd.planning.registry import search_spec
    from cmctd.planning.settings import PlannerSettings
    from cmctd.search.waypoints import load_waypoints
    from cmctd.runtime.backend import LocalBackend
    from cmctd.runtime.graph_search import SearchSettings
    from cmctd.runtime.preplan import BuildSettings, build_graph

    settings = PlannerSettings(samples=10, max_concat=3)
    options = small_inprocess_options()
    setup = medium_setup(settings)
    dc = make_composer("distributed", setup, settings, options)
    assert_same_plans_poisoned(dc, medium, medium_query)
    pc = make_composer("preplan", setup, settings, options)
    assert_same_plans_poisoned(pc, medium, medium_query)
    # a graph build takes only the knowledge: two builds give the same graph, whatever the world holds
    knowledge = setup.knowledge
    spec = search_spec(setup, settings)
    waypoints = load_waypoints("medium")[:4]
    build = BuildSettings(iterations=2, max_concat=1)
    graphs = [build_graph(knowledge, waypoints, spec, 100, build, LocalBackend(LineSampler()),
                          tmp_path / f"g{k}.msgpack", "h") for k in range(2)]
    assert graphs[0].pairs == graphs[1].pairs and len(graphs[0].edges()) == len(graphs[1].edges())


def test_ray_tree_actors_receive_knowledge_not_the_map(medium, medium_query):
    """On Ray the trees get only a `TreeJob` (knowledge, origin, spec, seed): the same plans as in
    process, with the driver's world poisoned."""
    pytest.importorskip("ray")
    from functools import partial

    from tests import line_sampler
    import ray
    from ray import cloudpickle

    from cmctd.cluster.composers import ray_backend
    from cmctd.planning.registry import search_spec
    from cmctd.planning.settings import PlannerSettings
    from cmctd.search.waypoints import load_waypoints
    from cmctd.runtime.distributed import DistributedComposer
    from cmctd.runtime.backend import LocalBackend
    from cmctd.runtime.graph_search import SearchSettings

    settings = PlannerSettings(samples=10, max_concat=3)
    setup = medium_setup(settings)
    knowledge, spec = setup.knowledge, search_spec(setup, settings)
    waypoints = load_waypoints("medium")
    dc = SearchSettings(iterations=4, per_call=2)
    local = DistributedComposer(LocalBackend(LineSampler()), waypoints, spec, knowledge, dc)
    expected = solve_plans(local, medium, medium_query)
    cloudpickle.register_pickle_by_value(line_sampler)
    ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20,
             log_to_driver=False, logging_level="ERROR")
    try:
        a = ray_backend(partial(LineSampler), len(waypoints) + 1)
        try:
            remote = DistributedComposer(a, waypoints, spec, knowledge, dc)
            got = solve_plans(remote, poisoned(medium), medium_query)
        finally:
            a.close()
    finally:
        ray.shutdown()
    assert len(got) == len(expected) and all(np.array_equal(x, y) for x, y in zip(got, expected))


def test_knowledge_travels_whole_and_small():
    """It rides in every Ray tree call: pickled with its masks as bits and without its caches."""
    import pickle

    from cmctd.pointmaze.world import load_world

    k = load_knowledge(load_world("giant"), "data", None)
    k.distance(k.free.points[k.free.mask][0])          # fills a cache, which must not travel
    assert k.free._steps_cache or k.free._travel_cache
    data = pickle.dumps(k)
    back = pickle.loads(data)
    assert len(data) < 30_000 and back.key == k.key and back.speed == k.speed
    for name in ("mask", "safe", "near"):
        assert np.array_equal(getattr(back.free, name), getattr(k.free, name))
    assert not back.free._steps_cache and not back.free._travel_cache
