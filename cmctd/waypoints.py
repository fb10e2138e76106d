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

#: Waypoints per maze (paper appendix C: 10 / 30 / 70 cluster centres).
WAYPOINT_COUNTS = {"medium": 10, "large": 30, "giant": 70}
SHIPPED_DIR = Path(__file__).parent / "checkpoints"
KMEANS_POINTS = 200_000


def compute_waypoints(positions: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """k-means (scikit-learn) centroids of `positions` [N, 2], each snapped to its nearest position."""
    from sklearn.cluster import KMeans

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if len(positions) > KMEANS_POINTS:
        positions = positions[np.random.default_rng(seed).choice(len(positions), KMEANS_POINTS, replace=False)]
    centres = KMeans(n_clusters=k, n_init=4, random_state=seed).fit(positions).cluster_centers_
    nearest = np.argmin(((positions[None] - centres[:, None]) ** 2).sum(-1), axis=1)
    order = np.lexsort((positions[nearest, 0], positions[nearest, 1]))
    return positions[nearest][order]


def waypoints_path(maze: str) -> Path:
    return SHIPPED_DIR / f"{maze}-waypoints.json"


def save_waypoints(path: Path, maze: str, waypoints: np.ndarray, source: str) -> None:
    path.write_text(json.dumps({"maze": maze, "source": source,
                                "waypoints": np.round(waypoints, 4).tolist()}, indent=1) + "\n")


def load_waypoints(maze: str, path: Path | None = None) -> np.ndarray:
    """The waypoints [K, 2] of `maze` (the shipped file unless `path`)."""
    path = waypoints_path(maze) if path is None else Path(path)
    try:
        record = json.loads(path.read_text())
        points = np.asarray(record["waypoints"], dtype=np.float64).reshape(-1, 2)
        recorded = record["maze"]
    except FileNotFoundError:
        raise UserError(f"no waypoints file {path}; create it with `cmctd-cluster waypoints --maze {maze}`") from None
    except (ValueError, KeyError, TypeError):
        raise UserError(f"waypoints file {path} is unreadable; recreate it with "
                        f"`cmctd-cluster waypoints --maze {maze}`") from None
    if recorded != maze:
        raise UserError(f"waypoints file {path} is for maze {recorded!r}, not {maze!r}")
    return points
