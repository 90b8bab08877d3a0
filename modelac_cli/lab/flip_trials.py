"""Flip trials: a hill climb on the robot, one state's pose changed per trial."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.lab import Variant, refuse_idle, register

FLIP_TRIAL_MODES = ("learn", "polish")


@dataclass(frozen=True)
class FlipTrials:
    flip_trials: int = 0
    """Flip trials of this many decision steps, from flip_trials_after on: a normal segment, then
    two trials, each giving one state one other pose; the actor keeps a change that earns over 10%
    more reward per second; only the model learns from trial steps (0: none)."""
    flip_trials_after: float = 5.0
    """Robot-minutes the actor learns alone, settling in a gait, before the first flip trial."""
    flip_trials_mode: str = "learn"
    """What the actor does once flip trials begin: learn (samples and learns in the normal
    segments) or polish (acts greedily, so baseline and trials compare deterministic tables)."""


def _check(config) -> None:
    checks.integer("--flip-trials", config.flip_trials, low=0)
    if 0 < config.flip_trials < 4:
        raise InputError(f"--flip-trials must be 0 (off) or at least 4 steps, got {config.flip_trials}")
    checks.number("--flip-trials-after", config.flip_trials_after, low=0)
    checks.choice("--flip-trials-mode", config.flip_trials_mode, FLIP_TRIAL_MODES)
    if config.flip_trials and (config.method == "rnd-dp" or config.policies > 1):
        raise InputError("--flip-trials is for one actor (--method modelac or ac, --policies 1)")
    if not config.flip_trials:
        refuse_idle(config, FlipTrials, ("flip_trials_after", "flip_trials_mode"), "--flip-trials")


def _extension(config):
    if not config.flip_trials:
        return None
    from modelac_cli.lab.learners.trials import TrialsExtension

    return TrialsExtension(config.flip_trials, after_s=60.0 * config.flip_trials_after, polish=config.flip_trials_mode == "polish")


def _stored(d):
    if int(d.get("trial_length", 0)) == 0:  # none, or a file from before them
        return None
    from modelac_cli.lab.learners.trials import TrialsExtension

    return TrialsExtension(int(d["trial_length"]))


VARIANT = register(Variant(
    choices={"flip_trials_mode": FLIP_TRIAL_MODES},
    name="flip-trials", settings=FlipTrials, active=lambda c: bool(c.flip_trials), check=_check,
    summary="a hill climb on the robot over the actor's table; far below the defaults",
    notebook="Flip trials: a hill climb on the robot, defeated by the tables' many limit cycles",
    extension=_extension, stored_extension=_stored,
    with_prev_pose_bias=False,
    later={"flip_trials": 0, "flip_trials_after": 5.0, "flip_trials_mode": "learn"},
    demo={"flip_trials": 4, "flip_trials_after": 0.0}))
