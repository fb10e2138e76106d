"""One module per `cmctd-cluster` sub-command: `add_parser(subparsers)` and the `run(args)` it registers (listed
in `cmctd.cluster.cli`), and what several of them share: argument types and the one world dispatch.

- `plan` — plan one query or task of any world with a composer, execute it in MuJoCo; JSON and a PNG.
- `evaluate` — `eval`: planners on tasks × seeds of one or more worlds; a table, results.json, a PNG per run.
- `build_graph` — `build-graph`: the Preplan Composer's offline plan graph, one tree per waypoint pair.
- `dataset` — an offline dataset in the real env: PointMaze stitch, cube play or visual navigate.
- `knowledge` — a maze's free space and speed limit from its dataset alone (a visual world's: from the vision).
- `waypoints` — k-means waypoints of a maze's dataset, the composers' origins.
- `train` — train one world's diffusion planner: a maze, a cube env or (`train_visual`) a visual maze.
- `train_visual` — `train --env visual-*`: the planner over the vision's states, and its knowledge file.
- `controller` — `train-controller`: a cube world's low-level controller, judged in MuJoCo.
- `vision` — `train-vision`: a visual world's VAE, position estimator and inverse dynamics.
- `options` — argument types and flag groups shared by several sub-commands.
- `worlds` — the one world dispatch: `--env` to families and worlds, and the flags only one family takes.
"""
