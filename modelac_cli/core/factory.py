"""Learners by name: every learner of `learners` built from a method name and its
hyper-parameters, or rebuilt from a state_dict; a `composite` (a learner made of several, which
the lab provides) is built here too, from the plain learners it is given a way to make."""

from .learners import LEARNERS, state_text


def make_learner(method: str, n_states: int, n_actions: int, composite=None, **kwargs):
    """Learner by name ('modelac', 'ac', 'rnd-dp'); kwargs are its hyper-parameters (and its
    `extensions`, learners.py). With `composite`, the learner `composite(member)` returns, where
    `member(**overrides)` makes one learner of `method` from kwargs with `overrides` winning (a
    shared `model=`, another `theta=`): several learners behind the one step interface."""
    try:
        cls = LEARNERS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; choose from {sorted(LEARNERS)}") from None

    def member(**overrides):
        return cls(n_states, n_actions, **{**kwargs, **overrides})

    return member() if composite is None else composite(member)


def learner_from_state_dict(d, extensions=None, composite=None):
    """Rebuild any learner from its `state_dict()`. `extensions(d)` gives the extensions a stored
    learner ran with, from its own entries; `composite(d)`, None for a plain learner's state dict,
    else the function `rebuild(d, member)` that rebuilds a learner of several, `member(d_k)`
    rebuilding one of them from its entries. Both are the lab's, passed by the pipeline."""
    method = state_text(d["method"])
    if method not in LEARNERS:
        raise ValueError(f"unknown method {method!r} in state dict")

    def member(dk):
        return LEARNERS[state_text(dk["method"])].from_state_dict(dk, extensions)

    rebuild = composite(d) if composite is not None else None
    return member(d) if rebuild is None else rebuild(d, member)
