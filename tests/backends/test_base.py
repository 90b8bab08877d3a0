"""The touch debounce both backends share (crawler substeps, real4leg polls)."""

from modelac_cli.backends.base import debounce_touch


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
