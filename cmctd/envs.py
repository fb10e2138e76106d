"""OGBench's real envs, made by id: every family's worlds are these (MuJoCo, headless)."""

from __future__ import annotations

import warnings


def make_env(env_id: str, **kwargs):
    """`gymnasium.make` of an OGBench env id, with OGBench's registrations loaded."""
    import gymnasium
    import ogbench  # noqa: F401  (registers the env ids)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gymnasium.make(env_id, **kwargs)
