"""`modelac train`: its settings, the learner it builds, the run loop, offline replay and the SB3 baselines."""
