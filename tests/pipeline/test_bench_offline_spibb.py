"""bench/offline_spibb.py's rule (SPIBB on top of plan --follow) on the trap world of
tests/core/test_conservative_plan.py, worked out by hand."""

import numpy as np

from modelac_cli.core.conservative import conservative_value_iteration
from tests.conftest import load_bench
from tests.core.test_conservative_plan import GAMMA, trap_world


def test_the_plan_overrules_the_followed_action_only_on_a_pair_with_enough_visits_and_a_higher_q():
    """Plan: state 0 takes the safe action 0 (4 visits, Q 20) over the trap (1 visit, Q 10); state
    1 halts. The log followed took the trap 3 times in state 0 and action 0 twice in state 1. With
    min_visits 4 the safe pair is thick enough and worth more: state 0 goes back to it (one state
    changed); with 5 it is not, and the follow plan stands. State 1 has no planned action: followed."""
    spibb = load_bench("offline_spibb").spibb_follow
    plan = conservative_value_iteration(trap_world(), GAMMA)
    counts = np.array([[1, 3], [2, 0]])
    four, changed = spibb(plan, counts, 4)
    assert four.greedy.tolist() == [0, 0] and changed == 1
    five, changed = spibb(plan, counts, 5)
    assert five.greedy.tolist() == [1, 0] and changed == 0
    # a followed action the plan values higher is kept whatever the visits
    kept, changed = spibb(plan, np.array([[3, 1], [0, 0]]), 1)
    assert kept.greedy.tolist() == [0, -1] and changed == 0
