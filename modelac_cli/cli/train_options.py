"""Which `train` options go together: --resume and --replay take a run's stored settings, so an
option that would change them is refused with one line instead of being ignored."""

from __future__ import annotations

from modelac_cli.errors import InputError
from modelac_cli.pipeline.train.config import flag_of

RESUME_TAKES = ("steps", "minutes")
"""The settings --resume accepts: new step and robot-time budgets (extending a run)."""


def check_resume_replay(resume: bool, replay: bool, config_file: bool, given: dict) -> None:
    """Refuse --resume with --replay or --config, and --resume with settings other than --steps and --minutes."""
    if resume and replay:
        raise InputError("--replay and --resume do not go together")
    if config_file:
        raise InputError(f"--config starts a new run; it does not go with {'--resume' if resume else '--replay'}")
    if resume:
        extra = [flag_of(k) for k in given if k not in RESUME_TAKES]
        if extra:
            raise InputError(f"--resume continues with the run's stored settings; it takes --steps N and --minutes M (to raise its budgets) but not {', '.join(extra)}")
