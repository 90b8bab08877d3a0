"""The pose commanded last in the learner's state: A + 1 states per point."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class PrevPose:
    prev_pose: bool = False
    """The state also holds the pose commanded last (A + 1 states per point), so the policy can
    follow a cycle of poses; with a plain --model the counts start empty (the points are kept)."""


VARIANT = register(Variant(
    name="prev-pose", settings=PrevPose, active=lambda c: c.prev_pose,
    summary="the previous pose in the state; the bias form of it (the default) learns faster",
    notebook="The heading, the toss, and the pose before",
    pose_states=lambda c: c.prev_pose, with_prev_pose_bias=False, later={"prev_pose": False}, demo={"prev_pose": True}))
