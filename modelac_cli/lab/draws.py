"""Independent starts: the first minutes go to several fresh learners in turn, the best continues."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.lab import Variant, refuse_idle, register

ACTOR_CRITICS = ("modelac", "ac")
DRAW_KEEP = 1.0 / 3.0
"""The share of the budget automatic draws (draws 0) leave at least to the chosen learner."""


@dataclass(frozen=True)
class Draws:
    draws: int = 1
    """Independent starts: the first draws x draw_minutes of robot time go to this many fresh
    learners in turn (one shared model), each scored by the reward per second of the last fifth of
    its draw; the best continues alone (1: one learner; 0: as many as leave a third of minutes)."""
    draw_minutes: float = 5.0
    """Robot-minutes of each draw."""
    draw_floor: float | None = None
    """With draws: a further draw starts only if a draw so far scored above this reward per second,
    else the best so far goes on alone (None: every draw is made)."""
    draw_resets: bool = False
    """With draws: each draw runs on to the end of its episode, so the next starts from a reset."""


def draw_count(config) -> int:
    """How many draws the run makes: `draws`, or for 0 (automatic) the most draws of draw_minutes
    that leave DRAW_KEEP of the `minutes` budget, at least 1; 1 for the methods and settings draws
    do not apply to (rnd-dp, SB3's, policies above 1, flip trials) and runs without a time budget."""
    if config.draws:
        return config.draws
    if config.method not in ACTOR_CRITICS or config.policies > 1 or config.flip_trials or config.minutes is None:
        return 1
    return max(1, int((1.0 - DRAW_KEEP) * config.minutes / config.draw_minutes + 1e-9))


def _check(config) -> None:
    checks.integer("--draws", config.draws, low=0)
    checks.number("--draw-minutes", config.draw_minutes, above=0)
    if config.draw_floor is not None:
        checks.number("--draw-floor", config.draw_floor)
    if config.draw_resets and not config.episode_steps:
        raise InputError("--draw-resets ends each draw with its episode: it needs --episode-steps above 0")
    if config.draws > 1:
        if config.method == "rnd-dp":
            raise InputError("--draws restarts an actor-critic; rnd-dp has no actor")
        if config.policies > 1 or config.flip_trials:
            raise InputError("--draws restarts one actor: not with --policies or --flip-trials (give --draws 1)")
        if config.method in ACTOR_CRITICS and (config.minutes is None or config.draws * config.draw_minutes >= config.minutes):
            raise InputError(f"--draws {config.draws} x --draw-minutes {config.draw_minutes:g} needs a --minutes budget beyond them, "
                             "for the chosen draw to go on (--draws 0 picks as many as fit, --draws 1 none)")
    if config.draws == 1:
        refuse_idle(config, Draws, ("draw_minutes", "draw_floor", "draw_resets"), "--draws (other than 1)")


def _composite(config):
    n = draw_count(config)
    if n <= 1:
        return None
    from functools import partial

    from modelac_cli.lab.learners.draws import Draws as DrawsLearner

    return partial(DrawsLearner.build, draws=n, draw_s=60.0 * config.draw_minutes, at_episode_end=config.draw_resets,
                   floor=config.draw_floor)


def _stored(d):
    if int(d.get("draws", 1)) <= 1:
        return None
    from modelac_cli.lab.learners.draws import Draws as DrawsLearner

    return DrawsLearner.from_state_dict


VARIANT = register(Variant(
    name="draws", settings=Draws, active=lambda c: draw_count(c) > 1, check=_check,
    summary="several fresh learners in the first minutes, the best continues; level at 13 states, worse at 46",
    notebook="Two draws per run",
    composite=_composite, stored_composite=_stored, demo={"draws": 2, "draw_minutes": 0.02, "minutes": 0.1}))
