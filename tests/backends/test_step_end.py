"""The end rules of a decision step both backends share (pybullet substeps, real4leg polls): the
touch debounce and `StepEnd`, against readings made by hand."""

from modelac_cli.backends.base import REACHED, STALL, TIMEOUT, TOUCH
from modelac_cli.backends.step_end import StepEnd, debounce_touch


def run(readings, touch=0b0011, length=3):
    """Feed raw readings; return the index at which the debounced vector changes, and to what."""
    candidate, held = touch, 0
    for i, raw in enumerate(readings):
        candidate, held = debounce_touch(raw, touch, candidate, held)
        if held >= length:
            return i, candidate
    return None


def test_a_new_vector_counts_once_it_holds_the_debounce_length():
    assert run([0b0011, 0b0111, 0b0111, 0b0111, 0b0001]) == (3, 0b0111)


def test_chatter_back_to_the_held_vector_restarts_the_count():
    assert run([0b0111, 0b0111, 0b0011, 0b0111, 0b0111]) is None
    assert run([0b0111, 0b0111, 0b0011, 0b0111, 0b0111, 0b0111]) == (5, 0b0111)


def test_a_different_new_vector_replaces_the_candidate():
    assert run([0b0111, 0b0111, 0b1111, 0b1111, 0b1111]) == (4, 0b1111)


def first_end(readings, *, touch=0b0011, use_touch=True):
    """Feed (at_target, moving, raw touch) readings one tick apart: (tick, reason, touch) of the end, or None."""
    end = StepEnd(touch, min_elapsed=3, debounce=2, stall_after=4, timeout_after=10, use_touch=use_touch)
    for tick, (at_target, moving, raw) in enumerate(readings, start=1):
        reason = end.update(tick, 1, at_target, moving, raw)
        if reason is not None:
            return tick, reason, end.touch
    return None


def test_reached_waits_for_the_minimum_step_time():
    assert first_end([(True, False, 0b0011)] * 5) == (3, REACHED, 0b0011)


def test_a_debounced_touch_change_ends_the_step_and_becomes_the_touch_vector():
    assert first_end([(False, True, 0b0001)] * 5) == (2, TOUCH, 0b0001)
    assert first_end([(False, True, 0b0001)] * 11, use_touch=False) == (10, TIMEOUT, 0b0011)


def test_reached_comes_before_touch_and_stall_before_timeout():
    assert first_end([(False, True, 0b0011), (False, True, 0b0001), (True, False, 0b0001)]) == (3, REACHED, 0b0011)
    assert first_end([(False, False, 0b0011)] * 10) == (4, STALL, 0b0011)


def test_motion_or_reaching_the_target_restarts_the_stall_count():
    still, moving, held = (False, False, 0b0011), (False, True, 0b0011), (True, False, 0b0011)
    assert first_end([still, still, still, moving, still, still, still, still]) == (8, STALL, 0b0011)
    end = StepEnd(0b0011, min_elapsed=100, debounce=2, stall_after=4, timeout_after=10)
    reasons = [end.update(t, 1, *r) for t, r in enumerate([still, still, still, held, still, still, still, still], 1)]
    assert reasons.index(STALL) == 7 and reasons.count(None) == 7
