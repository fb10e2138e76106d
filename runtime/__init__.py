"""The execution seam (`cmctd.runtime`): the graph composers' logic written once, run in this process or on Ray
actors behind one back-end interface. It imports `cmctd` and never Ray, so every back end runs the same code and
the same seed gives the same plan on each.

- `backend` — the `Backend` interface (searches, job lists, prepare / close, statistics) and `LocalBackend`.
- `trees` — tree pools (`Trees`, `LocalTrees`) and the one loop that hands their reports back in canonical order.
- `tree_worker` — one search tree behind a call boundary (`TreeWorker` of a `TreeJob`): what a tree actor wraps.
- `graph_search` — the graph composers' search loop (`run_search`): reports → plan graph → synthesis → stop.
- `distributed` — the Distributed Composer (trees from the start and the waypoints) and `GraphComposer`.
- `preplan` — the Preplan Composer: the offline plan graph over waypoint pairs, resumable, and its queries.
- `batching` — the model-server actor's queue (`RequestBatcher`): concurrent calls merged into forward passes.
"""
