"""Interoperation: the Gymnasium env over any robot, Minari datasets, Stable-Baselines3 policies."""
