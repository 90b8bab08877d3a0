"""Importing this module registers modelac's Gymnasium ids, one per robot folder (modelac/<Robot>-v0).

    import gymnasium
    env = gymnasium.make("modelac_cli.envs:modelac/Crawler-v0")   # imports this module first

or `import modelac_cli.envs` once, then `gymnasium.make("modelac/Crawler-v0")`.
"""

from modelac_cli.pipeline.interop.gym_registration import register_envs

IDS = register_envs()
"""The ids registered."""
