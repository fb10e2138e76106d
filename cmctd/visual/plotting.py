"""PNG pictures of a Visual PointMaze run: the executed path on the map with the plans' estimated
positions, and a strip of real frames beside the decoded plan frames of the same steps."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmctd.pointmaze.plotting import draw_maze, plt

STRIP = 8


def save_visual_episode(path: Path, episode, title: str, free=None, trace=None) -> None:
    """Map (explored plans grey, executed plans blue, a graph composer's nodes and edges purple: estimated
    positions; executed path red: true positions), then the frames at `STRIP` evenly spaced steps and the plan's decoded frames there."""
    geometry = episode.world.geometry
    rows, cols = geometry.shape
    fig = plt.figure(figsize=(max(cols * 0.45 + 1, 8), rows * 0.45 + 3.2), dpi=110)
    grid = fig.add_gridspec(3, STRIP, height_ratios=[rows * 0.45, 1, 1])
    ax = fig.add_subplot(grid[0, :])
    draw_maze(ax, geometry)
    if free is not None:
        pts = free.points[free.mask]
        ax.scatter(pts[:, 0], pts[:, 1], s=0.3, c="#8cbfe8", alpha=0.4, zorder=0.5, label="known free space")
    for p in (trace.plans if trace else ()):
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], color="#bbbbbb", lw=0.6, zorder=1)
    if trace is not None and trace.nodes is not None:        # a graph composer's nodes: waypoints, start, goal
        nodes = np.asarray(trace.nodes)
        ax.scatter(nodes[:, 0], nodes[:, 1], marker="D", s=28, c="tab:purple", edgecolors="k", zorder=3.5,
                   label="graph nodes (estimated)")
        for a, b in trace.edges:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="tab:purple", lw=0.6, ls=":", zorder=1.5)
    for k, p in enumerate(episode.plans):
        ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.2, zorder=2, label="plan (estimated positions)" if k == 0 else None)
    e = np.asarray(episode.path)
    ax.plot(e[:, 0], e[:, 1], color="tab:red", lw=1.0, ls="--", zorder=3, label="executed (true positions)")
    ax.scatter(*episode.start_xy, c="tab:green", s=50, zorder=4, label="start")
    ax.scatter(*episode.goal_xy, c="gold", marker="*", s=140, edgecolors="k", zorder=4, label="goal")
    ax.legend(loc="upper right", fontsize=6, framealpha=0.8)
    ax.set_title(title, fontsize=8)
    planned = np.concatenate([p[1:] for p in episode.plans]) if episode.plans else np.zeros((0, episode.vision.state_dim))
    steps = np.linspace(0, len(episode.frames) - 1, STRIP).astype(int)
    decoded = episode.vision.decode(planned[np.clip(steps - 1, 0, len(planned) - 1), 2:]) if len(planned) else None
    for k, t in enumerate(steps):
        for row, (img, label) in enumerate(((episode.frames[t], "frames"),
                                            (decoded[k] if decoded is not None else None, "decoded plan"))):
            a = fig.add_subplot(grid[1 + row, k])
            if img is not None:
                a.imshow(img, interpolation="nearest")
            a.set_xticks([])
            a.set_yticks([])
            if k == 0:
                a.set_ylabel(label, fontsize=7)
            if row == 0:
                a.set_title(f"step {t}", fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
