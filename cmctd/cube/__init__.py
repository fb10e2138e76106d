"""The cube family: OGBench's cube-single ... cube-quadruple manipulation worlds on play data, behind
`family.FAMILY`. A plan here moves several 3-d objects with an arm, so the family brings its own plausibility
rules, an object-wise objective for the shared tree, a plan cache and a learned controller to execute plans.

- `family` — its `FAMILY` record: world names, the `Setup` loader, planner defaults, the hooks shared code calls.
- `world` — the four worlds: the observation's layout and the planned state (effector, gripper, cubes).
- `data` — play datasets made in the real env with OGBench's scripted plan oracle, parallel and resumable.
- `files` — a cube world's learned files, loaded: planner, `CubeKnowledge`, controller (`CubeSetup`).
- `reward` — the cube plan reward: several cubes moving, mid-air, collision, obstructed grasp, no effector ⇒ 0.
- `knowledge` — what a cube planner knows (the data's top speed) and its object-wise `Objective`.
- `plan_cache` — successful one-cube moves, reused for the same cube, start and goal.
- `controller` — the learned controller (behaviour cloning on hindsight subgoals), its tracking rule, its judge.
- `episode` — one cube task in MuJoCo: the goal from the goal observation, plans tracked by the controller.
- `plotting` — PNGs of the effector's and the cubes' paths, planned against executed, from above and the side.
"""
