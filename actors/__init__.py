"""All Ray code below the CLI (`cmctd.actors`): thin actor shells around the plain classes of `cmctd` and
`cmctd.runtime`, and the Ray back end that owns them. Ray stays out of the layers below: what runs in an actor
is their logic, unchanged.

- `ray_backend` — `RayBackend`, the seam's Ray back end: connects, places, starts and removes its actors.
- `ray_trees` — the Ray tree pool (`RayTrees`) and `RemoteSampler`, a tree actor's way to the model server.
- `tree_actor` — one search tree (`TreeWorker`) in its own process; a stop reaches it while it grows.
- `model_server` — the model-server actor: one denoiser shared by every tree, batching their calls.
- `coordinator` — the coordinator actor: runs the graph search over the tree actors and stops the trees.
"""
