"""PNG pictures of a maze with plans and executed paths (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cmctd.pointmaze.maze import MazeGeometry  # noqa: E402


def draw_maze(ax, geometry: MazeGeometry) -> None:
    """Walls as grey blocks, in world coordinates."""
    half = geometry.unit / 2
    for i, j in np.argwhere(geometry.grid == 1):
        x, y = geometry.ij_to_xy((i, j))
        ax.add_patch(plt.Rectangle((x - half, y - half), geometry.unit, geometry.unit,
                                   color="#555555", lw=0))
    lo, hi = geometry.bounds
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def save_episode_png(path: Path, geometry: MazeGeometry, *, start_xy, goal_xy, plans=(),
                     executed=None, background_plans=(), origins=None, graph_edges=(), title: str = "",
                     free=None) -> None:
    """Maze, grey `background_plans` (e.g. a search tree), blue `plans`, red executed path; for graph
    composers also the tree origins / waypoints (purple dots) and the graph's edges (thin dark grey);
    `free` (a `FreeSpace`: what the planner knew) tints the free space it estimated, so its gaps show."""
    rows, cols = geometry.shape
    fig, ax = plt.subplots(figsize=(cols * 0.45 + 1, rows * 0.45 + 0.8), dpi=110)
    draw_maze(ax, geometry)
    if free is not None:
        half = free.step / 2
        lo = free.origin - half
        hi = free.origin + free.step * np.array(free.shape[::-1]) - half
        tint = np.zeros(free.shape + (4,))
        tint[free.mask] = (0.55, 0.75, 0.95, 0.35)
        ax.imshow(tint, origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]), zorder=0.5, interpolation="nearest")
        ax.add_patch(plt.Rectangle((lo[0], lo[1]), 0, 0, color=tint[free.mask][0] if free.mask.any() else "w",
                                   label="known free space"))
    for p in background_plans:
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], color="#bbbbbb", lw=0.6, zorder=1)
    for k, (a, b) in enumerate(graph_edges):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="#666666", lw=0.4, alpha=0.6, zorder=1.5,
                label="graph edge" if k == 0 else None)
    if origins is not None and len(origins):
        o = np.asarray(origins)
        ax.scatter(o[:, 0], o[:, 1], c="tab:purple", s=12, zorder=3.5, label="origins")
    for k, p in enumerate(plans):
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.4, zorder=2, label="plan" if k == 0 else None)
    if executed is not None and len(executed):
        e = np.asarray(executed)
        ax.plot(e[:, 0], e[:, 1], color="tab:red", lw=1.0, ls="--", zorder=3, label="executed")
    ax.scatter(*np.asarray(start_xy), c="tab:green", s=50, zorder=4, label="start")
    ax.scatter(*np.asarray(goal_xy), c="gold", marker="*", s=140, edgecolors="k", zorder=4, label="goal")
    ax.legend(loc="upper right", fontsize=6, framealpha=0.8)
    if title:
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def save_episode(path: Path, episode, title: str, free=None, trace=None) -> None:
    """The picture of a finished `cmctd.planning.episode.Episode`: plans, execution, what the search explored,
    and (`free`) the free space the planner knew."""
    save_episode_png(path, episode.world.geometry, start_xy=episode.start_xy, goal_xy=episode.goal_xy,
                     plans=episode.plans, executed=episode.path,
                     background_plans=trace.plans if trace else (), origins=trace.nodes if trace else None,
                     graph_edges=trace.edges if trace else (), title=title, free=free)
