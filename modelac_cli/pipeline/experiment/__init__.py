"""`modelac experiment`: grids of independent trials, run locally or on a cluster, and their report."""
