"""The Visual PointMaze family: PointMaze medium and large observed as 64×64 frames on navigate data, behind
`family.FAMILY`. Its planner sees frames only: it plans over the states a learned vision reads off them
(estimated position + latent) and acts through learned inverse dynamics.

- `family` — its `FAMILY` record: world names, the `Setup` loader, planner defaults, the hooks shared code calls.
- `world` — the two worlds: OGBench's pixel observations, rendered without shadows, reflections, multisampling.
- `data` — navigate datasets: 1000-step episodes of the noisy expert as frames, the true positions beside them.
- `vae` — the frame VAE: 64×64×3 frames ↔ 8 latents, its loss weighting the pixels off the median frame.
- `vision` — VAE + position estimator + inverse dynamics in one checkpoint; the planned state (`plan_state`).
- `knowledge` — free space and speed from its own smoothed position estimates, never the recorded positions.
- `files` — its learned files, found and loaded; the planner and the waypoints checked against the vision.
- `episode` — one episode in MuJoCo: frames in, inverse-dynamics actions out.
- `plotting` — PNGs: the path and the plans' estimated positions on the map, real frames beside decoded ones.
"""
