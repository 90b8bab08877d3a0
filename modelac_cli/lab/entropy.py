"""An entropy bonus: each step pulls the visited state's policy toward uniform."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register, scalar_extension


@dataclass(frozen=True)
class Entropy:
    entropy: float = 0.0
    """Entropy bonus: each step pulls the visited state's policy toward uniform by alpha times this
    times the entropy gradient (0: none)."""


class EntropyPull:
    """A learner extension (core/learners.py): after the trace step, theta[s_t] += alpha c
    dH/dtheta[s_t], H the entropy of pi(.|s_t) over the offered actions, dH/dtheta_a = -pi_a (log
    pi_a + H) / tau (core/actor.py's entropy_gradient): a pull toward uniform that keeps every
    action tried. Not for the previous-pose bias actor (no free rows)."""

    def __init__(self, c: float):
        if not c > 0.0:
            raise ValueError(f"entropy must be > 0, got {c}")
        self.c = float(c)

    def fresh(self) -> "EntropyPull":
        return EntropyPull(self.c)

    def bind(self, learner) -> None:
        if learner.prev_pose_bias:
            raise ValueError("prev_pose_bias has no entropy pull")

    def after_actor_step(self, learner, s: int, allowed) -> None:
        learner.actor.add_to_rows(s, learner.alpha * self.c * learner.actor.entropy_gradient(s, allowed))

    def state_dict(self) -> dict:
        return {"entropy": self.c}


def _check(config) -> None:
    checks.number("--entropy", config.entropy, low=0)


VARIANT = register(Variant(
    name="entropy", settings=Entropy, active=lambda c: bool(c.entropy), check=_check,
    summary="an entropy pull toward uniform; narrower spread, no run reached the fast gait",
    notebook="Where the runs stop: one decision in one state",
    **scalar_extension("entropy", EntropyPull),
    with_prev_pose_bias=False, demo={"entropy": 3.0}))
