"""modelac: teach many-jointed legged robots to walk with a model-based actor-critic.

Importing the package loads nothing heavy. The Gymnasium envs register when `modelac_cli.envs` is
imported, which `gymnasium.make("modelac_cli.envs:modelac/Crawler-v0")` does by itself.
"""

__version__ = "0.1.0"
