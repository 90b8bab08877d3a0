"""Pictures: learning curves, state graphs, run plots and gait videos."""
