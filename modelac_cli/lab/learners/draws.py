"""Several independent starts of one learner in turn, the best one continued (restarts).

A run of the actor-critic settles in whichever gait it meets first (docs/lab/notebook.md#5-where-the-runs-stop-one-decision-in-one-state),
and which one that is looks like a coin toss: about half the runs on the crawler end in a slow
gait, half in a fast one. `Draws` spends the first part of a run on K such tosses instead of one:

  * K members, each built like a single learner from the same start (same theta, same options),
    sharing one `TransitionModel`; they act in turn, member k for one draw of `draw_s` seconds
    of robot time (or `draw_steps` decision steps), learning only from its own draw;
  * with `at_episode_end`, a draw ends at the first episode boundary (`end_episode`) once its
    span is used, so every draw after the first starts from a reset, as the run's first did;
    else at the step that uses it;
  * a draw is scored by the reward per second from (1 - score_share) of its span to its end:
    where the run has settled, not the random drift it started with;
  * after the K-th draw the best-scored member is chosen for good and alone acts and learns for
    the rest of the run, resuming from where its draw ended (traces cleared); with a `floor`,
    already after a draw when no draw so far scored above it (a run still in its random drift
    goes on with its first learner instead of a blind toss);
  * each member starts its draw with clean traces; a model-based member (modelac) first gets
    its critic from the shared model as it stands, so the model learned in earlier draws is
    kept while actor and critic start over.

`act`, `greedy_action`, `policy`, `actor` and `V` are the current member's: the draw under way,
then the chosen one (what a snapshot stores). K = 1 is the plain learner (the lab does not wrap
it). Draws are a composite of core's factory: `Draws.build(member, draws, ...)` gets the function
that makes one learner.
"""

from __future__ import annotations

import numpy as np

from modelac_cli.lab.learners.members import Members, members_from_state, members_state

_OWN = ("draws", "draw_s", "draw_steps", "score_share", "at_episode_end", "floor", "has_floor", "current", "chosen", "draw_time",
        "score_r", "score_t")


class Draws(Members):
    """K starts of one learner in turn, the best-scored one continued (module docstring)."""

    def __init__(self, members: list, *, draw_s: float = 0.0, draw_steps: int = 0, score_share: float = 0.2,
                 at_episode_end: bool = False, floor: float | None = None):
        if len(members) < 2:
            raise ValueError(f"draws need at least 2 members, got {len(members)}")
        if (draw_s > 0.0) == (draw_steps > 0):
            raise ValueError("a draw is a span of robot time (draw_s > 0) or of decision steps (draw_steps > 0), one of them")
        if not 0.0 < score_share <= 1.0:
            raise ValueError(f"score_share must be in (0, 1], got {score_share}")
        model = members[0].model
        if any(m.model is not model for m in members):
            raise ValueError("the members of draws share one model")
        self.members = list(members)
        self.draws = len(members)
        self.draw_s, self.draw_steps, self.score_share = float(draw_s), int(draw_steps), float(score_share)
        self.at_episode_end = bool(at_episode_end)
        self.has_floor, self.floor = floor is not None, float(floor or 0.0)
        self.current = 0  # the member acting
        self.chosen = -1  # the member chosen for good, -1 while drawing
        self.draw_time = 0.0  # of the draw under way, seconds or steps
        self.score_r, self.score_t = 0.0, 0.0  # reward and seconds in the scored part of the draw
        self.scores = np.zeros(self.draws)  # reward per second of each finished draw (members < current while drawing)

    @classmethod
    def build(cls, member, draws: int, *, draw_s: float = 0.0, draw_steps: int = 0,
              score_share: float = 0.2, at_episode_end: bool = False, floor: float | None = None) -> "Draws":
        """`draws` learners `member()` makes (core's make_learner composite: one learner of the
        run's method and settings), the first one's model shared by all."""
        first = member()
        if not hasattr(first, "actor"):
            raise ValueError("draws (draws > 1) are for one actor-critic: method 'modelac' or 'ac', one policy")
        members = [first] + [member(model=first.model) for _ in range(int(draws) - 1)]
        return cls(members, draw_s=draw_s, draw_steps=draw_steps, score_share=score_share, at_episode_end=at_episode_end,
                   floor=floor)

    @property
    def method(self) -> str:
        return self.members[0].method

    @property
    def model(self):
        return self.members[0].model

    @property
    def acting(self):
        return self.members[self.current]

    @property
    def actor(self):
        return self.acting.actor

    @property
    def V(self):
        return self.acting.V

    def act(self, s: int, rng, allowed=None) -> int:
        return self.acting.act(s, rng, allowed)

    def greedy_action(self, s: int) -> int:
        return self.acting.greedy_action(s)

    def policy(self):
        return self.acting.policy()

    def set_temperature(self, tau: float) -> None:
        for member in self.members:
            member.set_temperature(tau)

    def end_episode(self) -> None:
        self.acting.end_episode()
        if self.at_episode_end and self._used():
            self._end_draw()

    @property
    def _span(self) -> float:
        """A draw's length in the unit `draw_time` counts: seconds, or steps."""
        return self.draw_s or self.draw_steps

    def _used(self) -> bool:
        """True while drawing once the draw under way has used its span."""
        return self.chosen < 0 and self.draw_time >= self._span

    def update(self, s, a, r, s2, duration, allowed=None) -> dict:
        info = self.acting.update(s, a, r, s2, duration, allowed)  # counts the step in the shared model
        for member in self.members:
            if member is not self.acting:
                member.record_speed(s, a, r, duration)  # their speed sums count every step the model counts
        if self.chosen < 0:
            self.draw_time += float(duration) if self.draw_s else 1.0
            if self.draw_time > (1.0 - self.score_share) * self._span:
                self.score_r += float(r)
                self.score_t += float(duration)
            if not self.at_episode_end and self._used():
                self._end_draw()
        return {**info, "draw": self.current}

    def _end_draw(self) -> None:
        self.scores[self.current] = self.score_r / self.score_t if self.score_t > 0 else 0.0
        self.draw_time, self.score_r, self.score_t = 0.0, 0.0, 0.0
        done = self.scores[: self.current + 1]
        if self.current + 1 < self.draws and not (self.has_floor and done.max() <= self.floor):
            self.current += 1
        else:
            self.chosen = self.current = int(np.argmax(done))
        member = self.acting
        member.end_episode()
        if hasattr(member, "evaluate"):  # a model-based critic: V of the model as it stands now
            member.V, _ = member.evaluate()

    def state_dict(self) -> dict:
        d = {"method": self.method, "n_states": self.n_states, "n_actions": self.n_actions}
        d.update({k: getattr(self, k) for k in _OWN})
        d["scores"] = self.scores.copy()
        d.update(members_state(self.model, self.members, "d"))
        return d

    @classmethod
    def from_state_dict(cls, d, member) -> "Draws":
        """The draws `state_dict` wrote; member(d_k) rebuilds one learner (core's
        learner_from_state_dict)."""
        _, members = members_from_state(d, member, int(d["draws"]), "d")
        self = cls(members, draw_s=float(d["draw_s"]), draw_steps=int(d["draw_steps"]), score_share=float(d["score_share"]),
                   at_episode_end=bool(d["at_episode_end"]), floor=float(d["floor"]) if bool(d.get("has_floor", False)) else None)
        self.current, self.chosen = int(d["current"]), int(d["chosen"])
        self.draw_time, self.score_r, self.score_t = float(d["draw_time"]), float(d["score_r"]), float(d["score_t"])
        self.scores = np.array(d["scores"], dtype=np.float64)
        return self
