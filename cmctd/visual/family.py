"""The Visual PointMaze family record: PointMaze's medium and large mazes seen as 64x64 frames (navigate
data), planned over the vision checkpoint's states (estimated position + latent); its planners' defaults
and the hooks shared code calls (`cmctd.planning.family.Family`)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cmctd.artifacts import output_file, val_path
from cmctd.diffusion.model import shipped_checkpoint
from cmctd.diffusion.network import NetConfig, grid_extent
from cmctd.errors import UserError
from cmctd.planning.data_parts import part_sizes
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.run import Run
from cmctd.planning.family import (DatasetRequest, ItemSpec, PlannerDefaults, Progress, Setup, TrainingSet, WorldOption,
                                   world_named)
from cmctd.pointmaze import knowledge_file
from cmctd.visual import data as visual_data
from cmctd.planning.planner import Planner
from cmctd.planning.settings import PlannerSettings
from cmctd.pointmaze.family import EDGE_LIMITS
from cmctd.pointmaze.world import Query, queries_of
from cmctd.visual.episode import VisualEpisode
from cmctd.visual.files import (frames_fingerprint, load_visual_server, load_visual_setup, load_visual_waypoints,
                                load_world_vision, plan_states, write_visual_knowledge)
from cmctd.visual.plotting import save_visual_episode
from cmctd.visual.world import VISUAL_ENVS, load_visual_world

#: The paper's guidance set for the visual maze (appendix C), for every planner.
VISUAL_GUIDANCE = (0.0, 0.1, 0.5, 1.0, 2.0)
#: Candidates per round of the `replan` baseline (two per level of the guidance set).
REPLAN_SAMPLES = 10
#: Env steps per plan (the paper's).
HORIZON = 100


class VisualFamily:
    name = "visual"
    reference = "physical minimum"
    planners = ("online", "distributed", "preplan", "replan")
    plan_default = "online"
    eval_default = "online"
    options = (
        WorldOption("--vision", "vision", "visual worlds: vision checkpoint (default: the one train-vision wrote, "
                    "else the shipped one)", path=True, commands=("plan", "eval", "build-graph", "train", "knowledge")),
        WorldOption("--learned-speed", "learned_speed", "visual worlds, ablation: execute the inverse dynamics' "
                    "actions as they come (default: their direction at top speed while the plan's target is a "
                    "full reach ahead)"),
    )
    dataset_on_demand = False           # rendering 220 000 frames takes about 9 min on 2 cores

    def worlds(self) -> tuple[str, ...]:
        return VISUAL_ENVS

    def resolve(self, name: str) -> str | None:
        return world_named(name, VISUAL_ENVS, ("-navigate-v0", "-v0"))

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        if settings.knowledge != "data":
            raise UserError(f"--knowledge {settings.knowledge} is for PointMaze; a visual env's planner knows what "
                            f"its estimator read off the dataset's frames (data)")
        v = load_visual_setup(world, settings.checkpoint, options.get("vision"), settings.knowledge_file)
        defaults = PlannerDefaults(guidance=VISUAL_GUIDANCE, shortcut=False, retry=True, replan_samples=REPLAN_SAMPLES,
                                   edge_limits=EDGE_LIMITS[v.world.maze])
        about = {"planner_checkpoint": v.model.content_hash, "vision_checkpoint": v.vision.content_hash,
                 "knowledge_detail": v.knowledge.describe()}
        return Setup(self, world, v.world, v.model, v.knowledge, defaults,
                     server=partial(load_visual_server, world, v.files), about=about,
                     extras={"vision": v.vision, "files": v.files, "full_speed": not options.get("learned_speed")})

    def items(self, setup: Setup, spec: ItemSpec) -> list[Query]:
        if spec.noisy:
            raise UserError("--noisy is not supported for visual envs (the paper's protocol: no start/goal noise)")
        return queries_of(setup.world.world, spec)

    def label(self, item: Query) -> str:
        return item.label

    def episode(self, setup: Setup, item: Query, seed: int, *, max_steps: int | None, noisy: bool) -> VisualEpisode:
        return VisualEpisode(setup.world, item, setup.extras["vision"], max_steps=max_steps or MAX_EPISODE_STEPS,
                             seed=seed, full_speed=setup.extras["full_speed"])

    def physical_min(self, setup: Setup, episode: VisualEpisode) -> int:
        maze = setup.world.world
        return maze.geometry.physical_min_steps(episode.start_xy, episode.goal_xy, maze.goal_tolerance)

    def plan_checks(self, setup: Setup, episode: VisualEpisode) -> dict:
        return {}                       # the evaluator checks the executed plans of PointMaze only

    def endpoints(self, episode: VisualEpisode):
        return episode.start_xy, episode.goal_xy

    def waypoints(self, setup: Setup) -> np.ndarray:
        return load_visual_waypoints(setup.world, setup.extras["vision"], setup.extras["files"].knowledge)

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        return None

    def record(self, setup: Setup, episode: VisualEpisode) -> dict:
        return {"plan": [p.tolist() for p in episode.plans], "executed": np.asarray(episode.path).tolist(),
                "executed_estimated": np.asarray(episode.states)[:, :2].tolist()}

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        save_visual_episode(path, run.episode, title, free=setup.knowledge.positions.free, trace=run.trace)


    # ---- offline files --------------------------------------------------------------------------------
    def files_name(self, world: str) -> str:
        return world

    def dataset_path(self, world: str) -> Path:
        return visual_data.default_path(load_visual_world(world))

    def make_dataset(self, world: str, train: Path, request: DatasetRequest, progress: Progress) -> str:
        w = load_visual_world(world)
        episodes, val_episodes, workers = part_sizes(request, visual_data.TRAIN_EPISODES)
        w.make_env().close()                       # no renderer: one error line before any process starts
        visual_data.generate_visual(w, train, episodes, val_episodes, request.seed, workers,
                                    progress=progress(f"{w.name} frames", episodes + val_episodes))
        return f"{episodes} + {val_episodes} episodes of {visual_data.EPISODE_STEPS} frames, {workers} processes"

    def dataset_stats(self, world: str, path: Path) -> dict:
        w = load_visual_world(world)
        return visual_data.visual_stats(w, visual_data.load_visual(path, w))

    def training_set(self, world: str, dataset: Path | None, out: Path | None, d_model: int, layers: int,
                     options: Mapping[str, Any], note: Callable[[str], None]) -> TrainingSet:
        """Plans of the vision checkpoint's states of the frames (estimated position, latent); the knowledge
        file estimated from those positions is written first (beside `out` when it is named), and the
        planner records the vision checkpoint it plans for."""
        w = load_visual_world(world)
        horizon = options.get("horizon") or HORIZON
        if horizon % 10:
            raise UserError(f"--horizon must be a multiple of 10 (the frames per token), got {horizon}")
        vision = load_world_vision(w, options.get("vision"))
        path = dataset or visual_data.default_path(w)
        data, fingerprint = {}, ""
        for split, p in (("train", path), ("val", val_path(path))):
            note(f"encoding the {split} frames of {p.name}")
            d = visual_data.load_visual(p, w)
            if split == "train":
                fingerprint = frames_fingerprint(d["observations"])
            data[split] = plan_states(vision, d["observations"], visual_data.EPISODE_STEPS)
        kpath = knowledge_file.default_path(w.name) if out is None else Path(out).with_name(f"{w.name}-knowledge.npz")
        write_visual_knowledge(w, vision, data["train"], kpath, fingerprint)
        net_config = NetConfig(d_model=d_model, layers=layers, state_dim=vision.state_dim, plan_tokens=horizon // 10,
                               extent=grid_extent(data["train"][..., :2]))
        return TrainingSet(w.name, data, net_config, f"--env {w.name} --horizon {horizon}", shipped_checkpoint(w.name),
                           {"vision": vision.states_key})

    def make_knowledge(self, world: str, dataset: Path | None, out: Path | None, options: Mapping[str, Any]) -> dict:
        """The estimate from the vision checkpoint's positions of the frames, and the graph composers'
        waypoints beside the knowledge file."""
        w = load_visual_world(world)
        vision = load_world_vision(w, options.get("vision"))
        out = output_file(out or knowledge_file.default_path(w.name))
        data = visual_data.load_visual(dataset or visual_data.default_path(w), w)
        states = plan_states(vision, data["observations"], visual_data.EPISODE_STEPS)
        summary = write_visual_knowledge(w, vision, states, out, frames_fingerprint(data["observations"]))
        return {"env": w.name, **summary}

    def make_waypoints(self, world: str, dataset: Path | None, out: Path | None, count: int | None, seed: int) -> str:
        raise UserError(f"{world}'s waypoints are states of its vision checkpoint, written with its knowledge file: "
                        f"`cmctd-cluster knowledge --env {world}` (or `train --env {world}`)")

    def controller_task(self, world: str, dataset: Path | None, options: Mapping[str, Any]):
        raise UserError(f"{world} has no learned controller: the point mass follows its plan directly")


FAMILY = VisualFamily()
