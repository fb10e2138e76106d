"""The PointMaze family: OGBench's medium / large / giant mazes on stitch data, behind `family.FAMILY`. Everything
that knows a maze lives here: the env's map (privileged: evaluator, generator, oracle, the `map` ablation) and
what a planner learns of the maze from its dataset alone.

- `family` — its `FAMILY` record: world names, the `Setup` loader, planner defaults, the hooks shared code calls.
- `world` — the three worlds read from OGBench's env: geometry, the five evaluation tasks, checked queries.
- `maze` — the env's map as plain numpy (privileged): cell ↔ xy, wall tests, BFS, the physical minimum.
- `dataset` — stitch datasets generated in the real env by OGBench's protocol; their checks and statistics.
- `knowledge` — what a planner knows of the maze: the `data` / `paper` / `map` modes behind one `Knowledge`.
- `occupancy` — the `data` estimate: speed limit and free space from the dataset's positions alone.
- `knowledge_file` — the `data` knowledge on disk: npz + JSON header, dataset fingerprint, content hash.
- `free_space` — free space on a lattice one top-speed step apart: step counts, fastest paths, travel distance.
- `paths` — paths at the speed limit: densified polylines, the corridor shortcut of a plan.
- `reward` — the planar plan reward: warp or leaving known free space ⇒ 0, else (H - t) / H at first arrival.
- `objective` — `TargetObjective`: a target point for the shared search tree (Visual PointMaze's too).
- `controller` — the waypoint tracker: a planned xy trajectory to actions (gain 5, clipped to [-1, 1]).
- `episode` — one PointMaze episode: reset to a query, plans of positions tracked by the waypoint tracker.
- `oracle` — the scripted oracle: the BFS cell path at the speed limit (reads the map: a check, not a planner).
- `plotting` — PNGs of a maze with plans and the executed path.
"""
