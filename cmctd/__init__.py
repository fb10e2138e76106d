"""cmctd: Compositional Monte Carlo Tree Diffusion, long-horizon planning by composing diffusion plans with tree search.

Four layers, each importing only those before it: `cmctd` ← `cmctd.runtime` ← `cmctd.actors` ← `cmctd.cluster`.
The repository keeps the last three in the top-level folders `runtime/`, `actors/` and `cluster/`; installed,
they are sub-packages of `cmctd`.

- `cmctd` — the pure algorithm and the worlds; never imports Ray.
- `cmctd.runtime` — the execution seam: one back-end interface, the graph composers written once; never imports Ray.
- `cmctd.actors` — thin Ray actor shells around plain classes, the Ray back end that owns them, the Ray tree pool.
- `cmctd.cluster` — the `cmctd-cluster` command line, planners by name, the Ray connection, actor placement.

Shared sub-packages, the same for every world family:

- `diffusion` — the learned planner: network, checkpoint, schedule, guidance, sampling, model server, training.
- `search` — the Monte Carlo tree over plans, its seams to a world (objective, knowledge), plan reward, the graph
  composers' plan graph and waypoints.
- `planning` — what surrounds the search: planners and their registry, the one episode loop, the evaluation
  runner, offline dataset files, the family seam.

World families, each one sub-package behind the family seam `cmctd.planning.family.Family` (its `FAMILY` record in
its `family` module), registered in `cmctd.families`:

- `pointmaze` — OGBench's PointMaze medium / large / giant mazes, on stitch data.
- `cube` — OGBench's cube-single ... cube-quadruple manipulation, on play data, executed by a learned controller.
- `visual` — PointMaze medium and large seen as 64×64 frames, planned over a learned vision's states.

Top-level modules:

- `errors` — `UserError`, the one exception that means "the user asked for something we cannot do".
- `artifacts` — where a planner's files are found (named, else built under `$CMCTD_HOME`, else shipped); the cache.
- `envs` — OGBench's real envs, made by id (MuJoCo, headless).
- `families` — the world families, and the one place a world name is turned into its family.
"""

import os

__version__ = "0.1.0"

# Offscreen rendering (the visual worlds' frames) goes through EGL unless the user chose another MuJoCo GL
# back end; MuJoCo reads this once, when it is first imported, so it is set before anything imports it.
os.environ.setdefault("MUJOCO_GL", "egl")
