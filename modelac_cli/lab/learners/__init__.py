"""The lab's heavy half: the learners and extensions its variants make (numpy, modelac_cli.core),
imported only when a learner is made, never by `--help`.

    trials       flip trials (lab/flip_trials.py)
    population   several modelac policies improved at once from one model (lab/population.py)
    draws        several fresh learners in turn, the best continued (lab/draws.py)
    members      what population and draws share
    model_actor  the model actor's step (lab/model_actor.py)

`make_learner` and `learner_from_state_dict` below are core's with the lab's variants given as
keywords, as the core learners took them before the lab (for tests and benchmarks):
gamma_per_s, td_scale, td_scale_rate, prob_floor, count_bonus, entropy, model_actor, time_cost
(an extension object), flip_trials, flip_trials_after_s, flip_trials_polish, policies,
segment_steps, init_noise, share, cull_after_s, draws, draw_s, draw_steps, score_share,
at_episode_end, floor.
"""

from __future__ import annotations

from functools import partial

from modelac_cli import lab
from modelac_cli.core import factory

POPULATION = ("segment_steps", "init_noise", "share", "cull_after_s")
DRAWS = ("draw_s", "draw_steps", "score_share", "at_episode_end", "floor")


def _extensions(kw: dict) -> list:
    from modelac_cli.lab.count_bonus import RarityBonus
    from modelac_cli.lab.entropy import EntropyPull
    from modelac_cli.lab.gamma_per_s import PerSecondDiscount
    from modelac_cli.lab.learners.model_actor import ModelStep
    from modelac_cli.lab.learners.trials import TrialsExtension
    from modelac_cli.lab.prob_floor import UniformFloor
    from modelac_cli.lab.td_scale import TD_SCALES, RmsScale

    found = []
    gamma_s = kw.pop("gamma_per_s", 0.0)
    if gamma_s:
        found.append(PerSecondDiscount(gamma_s))
    td_scale = kw.pop("td_scale", "none")
    if td_scale not in TD_SCALES:
        raise ValueError(f"td_scale must be one of {TD_SCALES}, got {td_scale!r}")
    scale = RmsScale(kw.pop("td_scale_rate", 0.01))  # its rate checked either way
    if td_scale == "rms":
        found.append(scale)
    for name, cls in (("prob_floor", UniformFloor), ("count_bonus", RarityBonus)):
        value = kw.pop(name, 0.0)
        if value:
            found.append(cls(value))
    time_cost = kw.pop("time_cost", None)
    if time_cost is not None:
        found.append(time_cost)
    for name, cls in (("entropy", EntropyPull), ("model_actor", ModelStep)):
        value = kw.pop(name, 0.0)
        if value:
            found.append(cls(value))
    length = kw.pop("flip_trials", 0)
    after_s, polish = kw.pop("flip_trials_after_s", 0.0), kw.pop("flip_trials_polish", False)
    if length:
        found.append(TrialsExtension(length, after_s=after_s, polish=polish))
    return found


def make_learner(method: str, n_states: int, n_actions: int, **kwargs):
    """core's make_learner with the lab's keywords (the module docstring), the extensions in the
    pipeline's order (lab.ORDER)."""
    from modelac_cli.lab.learners.draws import Draws
    from modelac_cli.lab.learners.population import ModelACPopulation

    kw = dict(kwargs)
    found = _extensions(kw)
    policies, draws = int(kw.pop("policies", 1)), int(kw.pop("draws", 1))
    population = {k: kw.pop(k) for k in POPULATION if k in kw}
    spans = {k: kw.pop(k) for k in DRAWS if k in kw}
    composite = None
    if draws > 1:
        if method not in lab.METHODS or policies > 1:
            raise ValueError("draws (draws > 1) are for one actor-critic: method 'modelac' or 'ac', one policy")
        composite = partial(Draws.build, draws=draws, **spans)
    elif policies > 1:
        if method != "modelac":
            raise ValueError("several policies (policies > 1) are for method 'modelac'")
        composite = partial(ModelACPopulation.build, policies=policies, **population)
    if found:
        kw["extensions"] = [*kw.get("extensions", ()), *found]
    return factory.make_learner(method, n_states, n_actions, composite=composite, **kw)


def learner_from_state_dict(d):
    """core's learner_from_state_dict with the lab's stored extensions and composites."""
    return factory.learner_from_state_dict(d, lab.stored_extensions, lab.stored_composite)
