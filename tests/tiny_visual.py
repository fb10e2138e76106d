"""The tiny Visual PointMaze files the visual tests (tests/visual, tests/cli) plan with: a tiny dataset
(2 + 1 episodes of 60 steps instead of 1000) and the vision, planner and knowledge files and the Preplan
graph trained on it through the CLI, built once a session (`tests/conftest.py`, fixture `tiny`)."""

import dataclasses

import pytest
import torch

from cmctd.artifacts import val_path

from cmctd.planning import dataset_file
from cmctd.pointmaze import occupancy
from cmctd.visual import data as visual_data
from cmctd.visual import knowledge as visual_knowledge
from cmctd.cluster.cli import main
from cmctd.visual.world import load_visual_world

STEPS = 60
NAME = "visual-pointmaze-medium"


def small_data() -> pytest.MonkeyPatch:
    """The limits for data this small, set until the returned patch is undone: 60-step episodes, knowledge
    from a single episode."""
    mp = pytest.MonkeyPatch()
    mp.setattr(visual_data, "EPISODE_STEPS", STEPS)
    mp.setattr(occupancy, "MIN_EPISODES", 1)
    mp.setattr(visual_knowledge, "MIN_CONNECTED", 0.0)
    return mp


def make_files(root):
    """Make the tiny files under `root` (with `small_data()` in force): (world, files); every path is
    explicit (each test has its own CMCTD_HOME)."""
    torch.set_num_threads(1)
    world = load_visual_world(NAME)
    data = root / f"{world.dataset_name}.npz"
    dataset_file.save_dataset(data, visual_data.navigate_episodes(world, 0, "train", 0, 2), world.name)
    dataset_file.save_dataset(val_path(data), visual_data.navigate_episodes(world, 0, "val", 0, 1), world.name)
    vision, planner = root / "vision.pt", root / "planner.pt"
    assert main(["train-vision", "--env", NAME, "--dataset", str(data), "--vae-steps", "3", "--head-steps", "3",
                 "--reach", "4", "--threads", "1", "--out", str(vision)]) == 0
    assert main(["train", "--env", NAME, "--dataset", str(data), "--vision", str(vision), "--steps", "2",
                 "--batch", "8", "--d-model", "32", "--layers", "1", "--horizon", "20", "--threads", "1",
                 "--out", str(planner)]) == 0
    files = {"data": data, "vision": vision, "planner": planner, "knowledge": root / f"{NAME}-knowledge.npz",
             "root": root, "graph": root / "graph.msgpack"}
    assert main(["build-graph", "--env", NAME, "--vision", str(vision), "--checkpoint", str(planner),
                 "--knowledge-file", str(files["knowledge"]), "--backend", "inprocess", "--edge-iterations", "2",
                 "--samples", "4", "--pairs", "all", "--out", str(files["graph"])]) == 0
    return world, files


def _flags(files):
    return ["--env", NAME, "--vision", str(files["vision"]), "--checkpoint", str(files["planner"]),
            "--knowledge-file", str(files["knowledge"])]


def family_setup(files: dict, settings=None):
    """The tiny files loaded as `eval` and `plan` load a visual world's (`cmctd.visual.family`)."""
    from cmctd.planning.settings import PlannerSettings
    from cmctd.visual.family import FAMILY

    settings = settings or PlannerSettings()
    settings = dataclasses.replace(settings, checkpoint=files["planner"], knowledge_file=files["knowledge"])
    return FAMILY.load(NAME, settings, {"vision": files["vision"]})
