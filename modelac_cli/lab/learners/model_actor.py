"""The model actor's step (lab/model_actor.py): the model improves the actor in every state."""

from __future__ import annotations

import numpy as np

from modelac_cli.core.critic import Backup


class ModelStep:
    """A learner extension (core/learners.py) for modelac: after the actor's update, theta[s, a] +=
    eta (Q_pi(s, a) - V_pi(s)) / sigma for every tried pair, Q_pi = R + gamma P V_pi from this
    step's V (a step of soft policy iteration in the learned model; sigma the TD scale, 1 without
    one), so the model improves the actor everywhere, not only along the path."""

    def __init__(self, eta: float):
        if not eta > 0.0:
            raise ValueError(f"model_actor must be > 0, got {eta}")
        self.eta = float(eta)

    def fresh(self) -> "ModelStep":
        return ModelStep(self.eta)

    def bind(self, learner) -> None:
        if learner.method != "modelac":
            raise ValueError("model_actor is for modelac (the model's Q under the policy)")

    def after_learn(self, learner, sigma: float, gamma) -> None:
        tried = learner.model.visits() > 0
        rows = np.flatnonzero(tried.any(axis=1))
        if not rows.size:
            return
        Q = Backup(learner.model, reward_offset=learner.reward_offset()).q_values(learner.V, gamma)
        adv = np.where(tried, Q - learner.V[:, None], 0.0)
        learner.actor.add_to_rows(rows, (self.eta / sigma) * adv[rows])

    def state_dict(self) -> dict:
        return {"model_actor": self.eta}
