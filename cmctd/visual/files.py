"""Where a visual world's learned files are found, and the states its planner is trained on.

Three files per world, each the one a user named, else the one built under `$CMCTD_HOME`, else the one
shipped with the package: the vision checkpoint (`cmctd-cluster train-vision`), the planner checkpoint
and the knowledge file (both `cmctd-cluster train --env`; the planner records the vision checkpoint's
hash, so a planner is never paired with latents it was not trained on). Beside the knowledge file, and
written with it (`write_visual_knowledge`), lie the waypoints of the graph composers (states of that
vision checkpoint, checked).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cmctd.pointmaze import knowledge_file
from cmctd.artifacts import cache_dir, find_artifact
from cmctd.errors import UserError
from cmctd.pointmaze.knowledge import Knowledge
from cmctd.diffusion.model import PlannerModel, load_checkpoint, shipped_checkpoint
from cmctd.diffusion.model_server import ModelServer
from cmctd.visual.vision import VisionModel, load_vision
from cmctd.visual.world import VisualWorld, load_visual_world
from cmctd.visual.knowledge import SMOOTH, VisualKnowledge, estimate_from_states, smoothed_positions
from cmctd.search.waypoints import WAYPOINT_COUNTS, load_waypoints, save_waypoints, waypoint_states


def vision_path(world: VisualWorld, named: Path | None = None) -> Path:
    return find_artifact(named, cache_dir() / "checkpoints" / f"{world.name}-vision.pt",
                         shipped_checkpoint(f"{world.name}-vision"),
                         f"no vision checkpoint for {world.name}: train one with `cmctd-cluster train-vision --env {world.name}`")


def load_world_vision(world: VisualWorld, named: Path | None = None) -> VisionModel:
    return load_vision(vision_path(world, named), world.name)


def planner_path(world: VisualWorld, named: Path | None = None) -> Path:
    return find_artifact(named, cache_dir() / "checkpoints" / f"{world.name}.pt", shipped_checkpoint(world.name),
                         f"no planner for {world.name}: train one with `cmctd-cluster train --env {world.name}`")


def load_visual_planner(world: VisualWorld, vision: VisionModel, named: Path | None = None) -> PlannerModel:
    """The planner of `world`, checked to plan `vision`'s states."""
    path = planner_path(world, named)
    model = load_checkpoint(path, world.name)
    if model.config.state_dim != vision.state_dim or model.info.get("vision") != vision.states_key:
        raise UserError(f"planner {path} was trained on the latents of vision checkpoint "
                        f"{str(model.info.get('vision'))[:12]}, not of {vision.states_key[:12]}; train it again "
                        f"with `cmctd-cluster train --env {world.name}` or name the matching --vision")
    return model


def knowledge_path(world: VisualWorld, named: Path | None = None) -> Path:
    return find_artifact(named, knowledge_file.default_path(world.name), knowledge_file.shipped_path(world.name),
                         f"no knowledge file for {world.name}: `cmctd-cluster train --env {world.name}` writes it")


def load_visual_knowledge(world: VisualWorld, named: Path | None = None) -> Knowledge:
    return knowledge_file.read(knowledge_path(world, named), world.name, world.dataset_name)


def waypoints_beside(knowledge: Path, world: VisualWorld) -> Path:
    """The waypoints file written with (and read beside) the knowledge file `knowledge`."""
    return Path(knowledge).with_name(f"{world.name}-waypoints.json")


def load_visual_waypoints(world: VisualWorld, vision: VisionModel, knowledge: Path) -> np.ndarray:
    """The graph composers' waypoints [K, 2 + latent] beside the knowledge file, states of `vision`."""
    return load_waypoints(world.name, waypoints_beside(knowledge, world), dim=vision.state_dim,
                          vision=vision.states_key, remedy=f"cmctd-cluster knowledge --env {world.name}")


def frames_fingerprint(frames: np.ndarray) -> str:
    """Which frames a knowledge file was estimated from (`knowledge_file.fingerprint` of every 97th)."""
    return knowledge_file.fingerprint(frames, stride=97)


def plan_states(vision: VisionModel, frames: np.ndarray, length: int) -> np.ndarray:
    """Planned states [E, length, D] of the frames of whole episodes, the estimated positions
    median-filtered along each episode (`smoothed_positions`: the planner and the knowledge learn the
    agent's path, not the estimator's occasional misreadings)."""
    states = vision.states(frames).reshape(-1, length, vision.state_dim)
    states[..., :2] = smoothed_positions(states)
    return states


def write_visual_knowledge(world: VisualWorld, vision: VisionModel, states: np.ndarray, path: Path,
                           fingerprint: str, seed: int = 0) -> dict:
    """What the planner knows of the maze: free space and speed of its own smoothed position estimates of
    the training episodes' states [E, L, D], written to `path`, and beside it the graph composers'
    waypoints (`waypoint_states`: the states nearest the k-means centres of those positions, as the
    paper's visual experiment); returns a summary."""
    est = estimate_from_states(states)
    key = knowledge_file.write(path, world.name, world.dataset_name, fingerprint, est,
                               {"positions": f"estimated by vision checkpoint {vision.states_key[:12]}",
                                "median_filter_frames": SMOOTH})
    k = WAYPOINT_COUNTS[world.name]
    waypoints = waypoint_states(states, k, seed)
    wpath = waypoints_beside(path, world)
    save_waypoints(wpath, world.name, waypoints, f"k-means (k={k}, seed {seed}) of the estimated positions "
                   f"(dataset {fingerprint})", vision=vision.states_key)
    print(f"wrote {path}: speed {est.speed:.3f}, {est.free_points} free lattice points; {wpath}: {k} waypoints")
    return {"file": str(path), "key": key, "speed": round(est.speed, 6), "free_points": est.free_points,
            "visited_points": est.visited_points, "episodes": est.episodes, "waypoints_file": str(wpath),
            "waypoints": np.round(waypoints[:, :2], 3).tolist()}


@dataclass(frozen=True)
class VisualSetup:
    """A visual env's learned files, loaded, and where they are (a model-server actor loads its own)."""

    world: VisualWorld
    vision: VisionModel
    model: PlannerModel
    knowledge: VisualKnowledge
    files: VisualFiles


@dataclass(frozen=True)
class VisualFiles:
    vision: Path
    planner: Path
    knowledge: Path


def load_visual_setup(env: str, checkpoint: Path | None = None, vision: Path | None = None,
                      knowledge: Path | None = None) -> VisualSetup:
    world = load_visual_world(env)
    files = VisualFiles(vision_path(world, vision), planner_path(world, checkpoint), knowledge_path(world, knowledge))
    v = load_world_vision(world, files.vision)
    model = load_visual_planner(world, v, files.planner)
    k = VisualKnowledge(world, load_visual_knowledge(world, files.knowledge), v.state_dim)
    return VisualSetup(world, v, model, k, files)


def load_visual_server(env: str, files: VisualFiles) -> ModelServer:
    """A model server over `env`'s planner (checked against its vision checkpoint): the factory a
    model-server actor is built from, so a restarted actor rebuilds it."""
    world = load_visual_world(env)
    return ModelServer(load_visual_planner(world, load_world_vision(world, files.vision), files.planner))
