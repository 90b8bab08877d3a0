"""`modelac check-robot`: measuring a robot folder in the simulator, and the open-loop gait search."""
