"""Waypoints: k-means centroids of the dataset's positions (paper appendix C), the origins of the
Distributed Composer's trees and the nodes of the Preplan graph.

A centroid of positions around a corner can fall inside a wall, so each centroid is snapped to the
dataset position nearest to it. The centroids of the shipped datasets (seed 0) ship beside the
checkpoints, so the composers need no dataset; `cmctd-cluster waypoints` recomputes them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cmctd.errors import UserError
from cmctd.artifacts import SHIPPED_CHECKPOINTS

#: Waypoints per maze (paper appendix C: 10 / 30 / 70 cluster centres) and per visual world (3 / 5
#: centres of the positions the planner's estimator reads off the dataset's frames).
WAYPOINT_COUNTS = {"medium": 10, "large": 30, "giant": 70,
                   "visual-pointmaze-medium": 3, "visual-pointmaze-large": 5}
SHIPPED_DIR = SHIPPED_CHECKPOINTS
KMEANS_POINTS = 200_000


def waypoint_indices(positions: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """Indices into `positions` [N, 2] of the k positions nearest the k-means (scikit-learn) centroids,
    ordered by y, then x."""
    from sklearn.cluster import KMeans

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    pick = np.arange(len(positions))
    if len(positions) > KMEANS_POINTS:
        pick = np.random.default_rng(seed).choice(len(positions), KMEANS_POINTS, replace=False)
    sample = positions[pick]
    centres = KMeans(n_clusters=k, n_init=4, random_state=seed).fit(sample).cluster_centers_
    nearest = np.argmin(((sample[None] - centres[:, None]) ** 2).sum(-1), axis=1)
    order = np.lexsort((sample[nearest, 0], sample[nearest, 1]))
    return pick[nearest][order]


def compute_waypoints(positions: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """k-means centroids of `positions` [N, 2], each snapped to its nearest position."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    return positions[waypoint_indices(positions, k, seed)]


def waypoint_states(states: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """The k states [k, D] of `states` [..., D] whose positions (first two numbers) are nearest the
    k-means centroids of all their positions: a visual world's waypoints are whole states (a frame's
    estimated position and latent), so a tree can grow from one."""
    states = np.asarray(states, dtype=np.float64)
    states = states.reshape(-1, states.shape[-1])
    return states[waypoint_indices(states[:, :2], k, seed)]


def waypoints_path(maze: str) -> Path:
    return SHIPPED_DIR / f"{maze}-waypoints.json"


def save_waypoints(path: Path, maze: str, waypoints: np.ndarray, source: str, vision: str | None = None) -> None:
    """Write waypoints [K, D]; `vision`: the content hash of the vision checkpoint whose states they are."""
    record = {"maze": maze, "source": source, **({"vision": vision} if vision else {}),
              "waypoints": np.round(waypoints, 4).tolist()}
    path.write_text(json.dumps(record, indent=1) + "\n")


def load_waypoints(maze: str, path: Path | None = None, *, dim: int = 2, vision: str | None = None,
                   remedy: str | None = None) -> np.ndarray:
    """The waypoints [K, dim] of `maze` (the shipped file unless `path`); with `vision`, refused unless
    they are that vision checkpoint's states. `remedy`: the command that writes the file."""
    path = waypoints_path(maze) if path is None else Path(path)
    remedy = remedy or f"cmctd-cluster waypoints --maze {maze}"
    try:
        record = json.loads(path.read_text())
        points = np.asarray(record["waypoints"], dtype=np.float64)
        points = points.reshape(len(points), dim)
        recorded = record["maze"]
    except FileNotFoundError:
        raise UserError(f"no waypoints file {path}; create it with `{remedy}`") from None
    except (ValueError, KeyError, TypeError):
        raise UserError(f"waypoints file {path} is unreadable; recreate it with `{remedy}`") from None
    if recorded != maze:
        raise UserError(f"waypoints file {path} is for maze {recorded!r}, not {maze!r}")
    if vision is not None and record.get("vision") != vision:
        raise UserError(f"waypoints file {path} holds the states of vision checkpoint "
                        f"{str(record.get('vision'))[:12]}, not of {vision[:12]}; recreate it with `{remedy}`")
    return points
