"""Gymnasium ids for every robot folder: `modelac/<Robot>-v0` (crawler -> modelac/Crawler-v0).

Gymnasium 1.x has no plugin entry points: a package registers its ids when a module of it is
imported. `modelac_cli.envs` calls `register_envs`, so `gymnasium.make("modelac_cli.envs:ID")`
registers and makes in one call; importing modelac_cli alone loads neither gymnasium nor numpy.
"""

from __future__ import annotations

import re

ENTRY_POINT = "modelac_cli.pipeline.interop.gym_env:ModelacEnv"
MAX_EPISODE_STEPS = 1000
"""Decision steps per episode before `truncated` (about a minute of crawler robot time)."""


def env_id(robot: str) -> str:
    """crawler -> modelac/Crawler-v0; my_robot -> modelac/MyRobot-v0."""
    return "modelac/" + "".join(part[:1].upper() + part[1:] for part in re.split(r"[-_]", robot) if part) + "-v0"


def register_envs() -> list[str]:
    """Register one id per robot folder (idempotent); returns the ids."""
    from gymnasium.envs.registration import register, registry

    from modelac_cli.backends.spec import available_robots

    ids = []
    for robot in available_robots():
        name = env_id(robot)
        if name not in registry:
            register(id=name, entry_point=ENTRY_POINT, kwargs={"robot": robot}, max_episode_steps=MAX_EPISODE_STEPS)
        ids.append(name)
    return ids
