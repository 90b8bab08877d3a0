"""What a learner made of several `members` sharing one `model` has in common (a population,
draws): sizes from the model, growing the model once and every member's policy, and the state
dict that holds the model once and each member's own entries under a prefix."""

from __future__ import annotations

from modelac_cli.core.learners import model_from_state, model_state


class Members:
    """Sizes and growth of a learner of several members over one model (not a public base class)."""

    @property
    def n_states(self) -> int:
        return self.model.n_states

    @property
    def n_actions(self) -> int:
        return self.model.n_actions

    def grow(self, n_states: int) -> None:
        if int(n_states) < self.n_states:
            raise ValueError("cannot shrink a learner")
        self.model.grow(n_states)
        for member in self.members:
            member.grow_policy(n_states)


def members_state(model, members, prefix: str) -> dict:
    """State-dict entries of learners sharing `model`: the model once, then member k's own
    entries under `prefix`k_ (a population's, or draws')."""
    shared = model_state(model)
    d = dict(shared)
    for k, member in enumerate(members):
        d.update({f"{prefix}{k}_{key}": value for key, value in member.state_dict().items() if key not in shared})
    return d


def members_from_state(d, member, count: int, prefix: str):
    """(the shared model, the `count` members) that `members_state` wrote; `member(d_k)` rebuilds
    one learner from its entries (core's learner_from_state_dict passes it)."""
    model = model_from_state(d)
    shared = {key: d[key] for key in model_state(model)}
    members = []
    for k in range(count):
        own = f"{prefix}{k}_"
        one = member({**{key[len(own):]: v for key, v in d.items() if key.startswith(own)}, **shared})
        one.model = model
        members.append(one)
    return model, members
