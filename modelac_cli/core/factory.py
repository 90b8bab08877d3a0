"""Learners by name: every learner of `learners`, `population` and `draws` built from a method
name and its hyper-parameters, or rebuilt from a state_dict. Apart from them, so that none imports
another back (population and draws build on learners)."""

from .draws import Draws
from .learners import LEARNERS, _text
from .population import ModelACPopulation


def make_learner(method: str, n_states: int, n_actions: int, **kwargs):
    """Learner by name ('modelac', 'ac', 'rnd-dp'); kwargs are its hyper-parameters.  'modelac'
    with policies > 1 (and segment_steps, init_noise, share, cull_after_s) is a `population.ModelACPopulation`;
    'modelac' or 'ac' with draws > 1 (and draw_s or draw_steps, score_share, at_episode_end, floor) a `draws.Draws`."""
    try:
        cls = LEARNERS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; choose from {sorted(LEARNERS)}") from None
    policies = int(kwargs.pop("policies", 1))
    population = {k: kwargs.pop(k) for k in ("segment_steps", "init_noise", "share", "cull_after_s") if k in kwargs}
    draws = int(kwargs.pop("draws", 1))
    spans = {k: kwargs.pop(k) for k in ("draw_s", "draw_steps", "score_share", "at_episode_end", "floor") if k in kwargs}
    if draws > 1:
        if method not in ("modelac", "ac") or policies > 1:
            raise ValueError("draws (draws > 1) are for one actor-critic: method 'modelac' or 'ac', one policy")
        return Draws.build(method, n_states, n_actions, draws, **spans, **kwargs)
    if policies > 1:
        if method != "modelac":
            raise ValueError("several policies (policies > 1) are for method 'modelac'")
        return ModelACPopulation(n_states, n_actions, policies=policies, **population, **kwargs)
    return cls(n_states, n_actions, **kwargs)


def learner_from_state_dict(d, extensions=None):
    """Rebuild any learner from its `state_dict()`; `extensions(d)` gives the extension keywords a
    stored learner ran with (the lab's, passed by the pipeline), from each learner's own entries."""
    method = _text(d["method"])
    if method not in LEARNERS:
        raise ValueError(f"unknown method {method!r} in state dict")
    if int(d.get("draws", 1)) > 1:
        return Draws.from_state_dict(d, extensions)
    if int(d.get("policies", 1)) > 1:
        return ModelACPopulation.from_state_dict(d, extensions)
    return LEARNERS[method].from_state_dict(d, extensions)
