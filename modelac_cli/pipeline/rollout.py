"""The decision loop shared by `collect`, `train` and `evaluate`: act, execute, log, report."""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from modelac_cli.backends.base import FALLEN, Robot, StepResult
from modelac_cli.backends.spec import END_REASONS, N_TOUCH, RobotSpec
from modelac_cli.store.episode_log import DEFAULT_FLUSH_INTERVAL_S, LogWriter
from modelac_cli.tasks import DEFAULT_TASK, task_info

ProgressFn = Callable[[dict], None]
"""Progress callback: receives {done, total, robot_time_s, ...} after every step, with the rate
named by what it measures: speed_mm_s (forward speed), task_speed (another task's speed: name,
short name, value, unit) or reward_per_s (the reward's rate), and
robot_time_budget_s when a robot-time budget may end the work (cli.render.step_progress)."""


def open_log(path, spec: RobotSpec, run: dict, *, append: bool = False, flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S) -> LogWriter:
    """An experience-log writer for this robot's steps; run: seed, policy, command_line, config."""
    return LogWriter(
        path,
        robot_attrs=spec.to_attrs(),
        n_joints=spec.n_joints,
        obs_dim=spec.obs_dim,
        n_actions=spec.poses.n_actions,
        end_reasons=END_REASONS,
        run=run,
        append=append,
        flush_interval_s=flush_interval_s,
    )


def log_step(writer: LogWriter, obs: np.ndarray, action: int, target_u: np.ndarray, result: StepResult, episode: int) -> None:
    """One decision step as a log row: obs (J + 4,) before it, the commanded pose, what came back."""
    writer.add(
        obs=obs,
        next_obs=result.obs,
        action=action,
        target_u=target_u,
        reward=result.reward,
        duration_s=result.duration_s,
        end_reason=result.end_reason,
        touch=result.obs[-N_TOUCH:],
        body_pose=result.body_pose,
        wall_time=time.time(),
        robot_time_s=result.robot_time_s,
        episode=episode,
        substeps=result.substeps,
        start_pose=UNKNOWN_POSE if result.start_pose is None else result.start_pose,
        heading=UNKNOWN_HEADING if result.heading is None else result.heading,
    )


UNKNOWN_POSE = np.full(7, np.nan)
UNKNOWN_HEADING = np.full(2, np.nan)


class Controller(Protocol):
    def act(self, obs: np.ndarray, step: int) -> int:
        """The pose index to command next, given the current raw observation."""

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        """Learn from the step just taken (no-op for fixed policies)."""


@dataclass
class RolloutStats:
    """Running totals over a rollout. Speed is total forward progress (travel along the reset
    heading) over total robot time; reward_rate the learning signal's total over the same time."""

    task: str = DEFAULT_TASK
    """The task whose speed `speed` and `summary` report (tasks.TaskInfo: its key, unit and scale)."""
    steps: int = 0
    reward: float = 0.0
    progress: float = 0.0
    robot_time_s: float = 0.0
    end_reasons: Counter = field(default_factory=Counter)

    def add(self, result: StepResult) -> None:
        self.steps += 1
        self.reward += result.reward
        self.progress += result.progress
        self.robot_time_s += result.duration_s
        self.end_reasons[END_REASONS[result.end_reason]] += 1

    @property
    def speed(self) -> float:
        """The task's speed over robot time: its progress per second in its speed unit (forward:
        mm/s along the heading at reset; tasks.TASKS)."""
        scale = task_info(self.task).speed_per_progress
        return scale * self.progress / self.robot_time_s if self.robot_time_s > 0 else 0.0

    @property
    def reward_rate(self) -> float:
        """Reward per second of robot time (reward units/s)."""
        return self.reward / self.robot_time_s if self.robot_time_s > 0 else 0.0

    def summary(self) -> dict:
        return {
            "n_steps": self.steps,
            "robot_time_s": round(self.robot_time_s, 6),
            task_info(self.task).speed_key: self.speed,
            "reward_per_s": self.reward_rate,
            "end_reasons": {name: int(self.end_reasons.get(name, 0)) for name in END_REASONS},
        }


def rate_report(stats: RolloutStats) -> dict:
    """The rate a progress report gives: forward speed as speed_mm_s, another task's speed as
    task_speed (name, short name, value, unit; cli.render.rate_text)."""
    if stats.task == DEFAULT_TASK:
        return {"speed_mm_s": stats.speed}
    info = task_info(stats.task)
    return {"task_speed": (info.speed_name, info.short, stats.speed, info.speed_unit)}


def start_episode(robot: Robot, seed: int, warmup: int = 0) -> np.ndarray:
    """Reset the robot (seeded `seed`), then command `warmup` uniform random poses drawn from a
    generator of that seed, so the episode starts from a varied posture (as `evaluate`'s trials
    do). Warm-up steps are part of the reset: nobody logs or learns from them. A fall during the
    warm-up resets the robot again, without one. Returns the observation the episode starts from."""
    obs = robot.reset(seed)
    if warmup:
        rng, targets = np.random.default_rng(seed), robot.spec.poses.targets_u
        for _ in range(warmup):
            result = robot.execute(targets[int(rng.integers(len(targets)))])
            if result.end_reason == FALLEN:
                return robot.reset(seed)
            obs = result.obs
    return obs


def next_episode(robot: Robot, controller: Controller, seed: int, episode: int, warmup: int = 0) -> tuple[int, np.ndarray]:
    """End `episode` (the controller's `end_episode` when it has one) and reset the robot for the
    next, seeded seed + its id, with `warmup` random poses (start_episode). Returns (new episode
    id, the observation it starts from)."""
    if hasattr(controller, "end_episode"):
        controller.end_episode()
    return episode + 1, start_episode(robot, seed + episode + 1, warmup)


def rollout(
    robot: Robot,
    controller: Controller,
    n_steps: int,
    *,
    writer: LogWriter | None = None,
    first_episode: int = 0,
    episode_steps: int = 0,
    seed: int = 0,
    on_progress: ProgressFn | None = None,
    obs: np.ndarray | None = None,
) -> RolloutStats:
    """Run `n_steps` decision steps from `obs` (default: a reset seeded `seed`); log each to
    `writer` when given, numbering episodes from `first_episode`.

    episode_steps > 0 resets the robot every that many steps, and a FALLEN step resets it at once
    (each a new episode id; the controller's `end_episode` is called when it has one). Returns totals.
    """
    stats = RolloutStats(task=robot.spec.task)
    episode = first_episode
    if obs is None:
        obs = robot.reset(seed)
    targets = robot.spec.poses.targets_u
    for i in range(n_steps):
        if episode_steps and i > 0 and i % episode_steps == 0:
            episode, obs = next_episode(robot, controller, seed, episode)
        action = int(controller.act(obs, i))
        result = robot.execute(targets[action])
        stats.add(result)
        if writer is not None:
            log_step(writer, obs, action, targets[action], result, episode)
        controller.observe(obs, action, result)
        obs = result.obs
        if result.end_reason == FALLEN:  # the episode ends here; the next step starts from a reset
            episode, obs = next_episode(robot, controller, seed, episode)
        if on_progress is not None:
            on_progress({"done": stats.steps, "total": n_steps, "robot_time_s": stats.robot_time_s, **rate_report(stats)})
    return stats
