"""The search, the same for every world family: the Monte Carlo tree over plans and the graph composers' plan graph.
It knows no world: what a tree searches toward and what a planner knows come through two seams (`objective`,
`knowledge`) that each family's knowledge answers.

- `tree` — the Online Composer's search tree: UCT, stitched best-of-N expansion, fast replanning, max backup.
- `objective` — `Objective`, what a tree searches toward: candidate requests, scores, progress, arrival, recall.
- `knowledge` — `WorldKnowledge`, the protocol every family's knowledge answers; the knowledge modes; the tolerance.
- `reward` — `PlanScores`, what every world's objective scores plans with, and best-of-N ranking.
- `connectivity` — the graph composers' plan graph: an edge where a plan passes within ε of a node, Dijkstra synthesis.
- `graph_file` — the Preplan Composer's plan graph on disk: msgpack records appended pair by pair, resumable.
- `waypoints` — k-means waypoints of the dataset's positions: the composers' tree origins and graph nodes.
"""
