"""The PointMaze worlds' queries: random start-goal pairs."""


def test_random_pairs_are_distinct_free_far_apart_and_seeded(medium):
    from cmctd.pointmaze.world import RANDOM_PAIR_MIN_CELLS, random_queries

    pairs = random_queries(medium, 12, seed=3)
    keys = [(q.start_ij, q.goal_ij) for q in pairs]
    assert len(set(keys)) == 12 and keys == [(q.start_ij, q.goal_ij) for q in random_queries(medium, 12, seed=3)]
    assert keys != [(q.start_ij, q.goal_ij) for q in random_queries(medium, 12, seed=4)]
    g = medium.geometry
    for q in pairs:
        assert g.is_free_cell(q.start_ij) and g.is_free_cell(q.goal_ij) and q.task_id is None
        assert g.bfs(q.goal_ij)[q.start_ij] >= RANDOM_PAIR_MIN_CELLS
