"""What every family shares around the search: the planners, the one episode loop they drive, the runner that
evaluates them, offline dataset files. It reaches a world only through the family seam (`family.Family`), so
planners, runtime, harness and CLI never ask which family they serve.

- `family` — the family seam: the `Family` protocol and `Setup`, `PlannerDefaults`, `ItemSpec`, `WorldOption`.
- `planner` — the `Planner` base and what `solve` returns: `Solution` (statistics and `SearchTrace`).
- `online` — the Online Composer: one search tree from the start toward the goal, then its plan executed.
- `replan` — the Replan baseline (best-of-N, replanned every few steps) and Diffusion Forcing (one plan at a time).
- `registry` — the planner registry: the names `--planner` / `--composer` accept, the search spec per world.
- `settings` — `PlannerSettings`, the settings every family's learned planners share.
- `episode` — one episode in a real MuJoCo env: the one loop (`Episode.follow`) and its `Tracking` hook.
- `run` — one executed run: `RunResult` (what results.json holds) and `Run` (with its episode and search trace).
- `evaluation` — the evaluation runner: items × seeds in MuJoCo, the paper's summaries.
- `dataset_file` — an offline dataset on disk in OGBench's npz layout: atomic writes, checked reads.
- `data_parts` — offline datasets made by parallel processes in resumable part files, seeded per episode.
"""
