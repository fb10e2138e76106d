"""PNG pictures of a cube episode: the effector's and every cube's paths, planned against executed, seen
from above (x, y) and from the side (x, z), with each cube's start and goal."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

CUBE_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange")


def save_cube_episode(path: Path, episode, title: str) -> None:
    """`episode`: a `cmctd.cube.episode.CubeEpisode` (its plans, executed states, start and goal)."""
    world = episode.world
    executed = np.asarray(episode.states)
    plans = [np.asarray(p) for p in episode.plans]
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, (a, b), label in ((axes[0], (0, 1), "top view (x, y)"), (axes[1], (0, 2), "side view (x, z)")):
        for k, plan in enumerate(plans):
            ax.plot(plan[:, a], plan[:, b], ":", color="0.5", lw=1, label="effector, planned" if k == 0 else None)
        ax.plot(executed[:, a], executed[:, b], "-", color="0.2", lw=0.8, alpha=0.7, label="effector, executed")
        for i in range(world.cubes):
            dims = np.arange(world.state_dim)[world.cube_dims(i)]
            colour = CUBE_COLOURS[i % len(CUBE_COLOURS)]
            for k, plan in enumerate(plans):
                ax.plot(plan[:, dims[a]], plan[:, dims[b]], "--", color=colour, lw=1.5,
                        label=f"cube {i}, planned" if k == 0 else None)
            ax.plot(executed[:, dims[a]], executed[:, dims[b]], "-", color=colour, lw=2.5, alpha=0.6,
                    label=f"cube {i}, executed")
            ax.plot(*episode.start_state[[dims[a], dims[b]]], "o", color=colour, ms=8, mec="k")
            ax.plot(*episode.goal_cubes[i, [a, b]], "*", color=colour, ms=16, mec="k")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)" if b == 1 else "z (m)")
        ax.set_title(label)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="upper right")
    fig.suptitle(title + "\n(o start, * goal)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
