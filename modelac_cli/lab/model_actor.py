"""The model actor: modelac moves the actor in every tried pair by the model's advantage."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class ModelActor:
    model_actor: float = 0.0
    """Method modelac: each step, theta += this x (Q_pi - V_pi) of the model on every tried pair
    (divided by the TD scale with td_scale rms), so the model improves the actor everywhere."""


def _check(config) -> None:
    checks.number("--model-actor", config.model_actor, low=0)
    if config.model_actor and config.method != "modelac":
        raise InputError("--model-actor needs --method modelac (the model's Q under the policy)")


def _extension(config):
    if not config.model_actor:
        return None
    from modelac_cli.lab.learners.model_actor import ModelStep

    return ModelStep(config.model_actor)


def _stored(d):
    eta = float(d.get("model_actor", 0.0))
    if not eta:
        return None
    from modelac_cli.lab.learners.model_actor import ModelStep

    return ModelStep(eta)


VARIANT = register(Variant(
    name="model-actor", settings=ModelActor, active=lambda c: bool(c.model_actor), check=_check,
    summary="the model's advantage added to the actor in every state each step (modelac)",
    notebook="Where the runs stop: one decision in one state",
    extension=_extension, stored_extension=_stored, methods=("modelac",), with_prev_pose_bias=False,
    demo={"method": "modelac", "model_actor": 0.01}))
