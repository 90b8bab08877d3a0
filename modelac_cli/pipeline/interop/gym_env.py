"""A Gymnasium environment over any modelac robot: one `step` is one decision step of `collect`.

    import gymnasium
    env = gymnasium.make("modelac_cli.envs:modelac/Crawler-v0", render_mode="rgb_array")

Spaces: `Discrete(A)`, the robot's pose set in its file order; `Box` (J + 4,) float64, joint
angles in radians in [-pi, pi] then the debounced touch bits in {0, 1}, exactly the
observation a log stores. Reward: the step's learning signal in the robot's unit, as `collect`
logs it (mm of forward travel by default; see the backend for turning penalties).

Episodes: the one terminal state is a fall (end reason FALLEN: the crawler tilted over, reward
and progress 0), after which `terminated` is True and the next `reset()` starts a new episode, as
the decision loop of `collect` resets a fallen robot; a `step()` after it without `reset()`
raises. Otherwise the robot can always command another pose, and `truncated` comes from the
registered step limit (TimeLimit wrapper). A real robot's fault raises `RobotFault`, as in `collect`.

Actions are what `Discrete(A).contains` accepts, as Gymnasium's own envs require: a Python or
NumPy integer (0-d) in 0..A-1. Anything else (2.7, "3", a 1-element array) raises `InputError`
instead of being rounded into a pose. A serial robot needs `port=` (a device path or a pyserial
URL): `gymnasium.make("modelac/Real4leg-v0", port="/dev/ttyUSB0")`.

Seeding: `reset(seed=s)` resets the robot with seed s and starts counting episodes at 0; each
later `reset()` resets it with s + k for episode k, which is what `collect --seed s
--episode-steps N` does at every N steps. The same seed and actions give the same observations
as `collect` (the test compares with the log collect writes).

Info after a step (numbers only, so recorders such as Minari's keep them): `duration_s` and
`robot_time_s` (robot time of the step and since reset, s), `progress` (mm of travel along the
heading at reset, what reported speeds are made of; the reward may also charge turning), `end_reason` (code into END_REASONS:
0 reached, 1 touch, 2 stall, 3 timeout, 4 fallen), `substeps`, `body_pose` (7,), `action_mask` (A,).

Held pose (DESIGN 7): like `collect`, the env executes every pose it is given, the pose the robot
already holds included (on the crawler that step still takes `min_substeps` of robot time).
`info["action_mask"]` and `action_masks()` say which poses the held-pose rule offers next
("exclude": not the held one; "allow": all), for agents that can mask.

`log`: an experience-log path (or an open LogWriter) receives every step, in the same format as
`collect` writes, so whatever an agent does through the env can be inspected, fitted and replayed.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from modelac_cli.backends.base import FALLEN
from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import N_TOUCH, load_robot
from modelac_cli.errors import InputError
from modelac_cli.pipeline.controllers import HELD_POSE_RULES, HeldPose
from modelac_cli.pipeline.interop.gym_registration import env_id
from modelac_cli.pipeline.rollout import log_step, open_log
from modelac_cli.store.episode_log import LogWriter

RENDER_WIDTH_PX = 320
RENDER_HEIGHT_PX = 240


def observation_space(spec) -> spaces.Box:
    """(J + 4,) float64: joints in [-pi, pi] rad (every revolute joint's range lies inside), touch in [0, 1]."""
    low = np.concatenate([np.full(spec.n_joints, -math.pi), np.zeros(N_TOUCH)])
    high = np.concatenate([np.full(spec.n_joints, math.pi), np.ones(N_TOUCH)])
    return spaces.Box(low=low, high=high, dtype=np.float64)


class ModelacEnv(gym.Env):
    """One modelac robot as a Gymnasium env (see the module docstring for every rule)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        robot: str = "crawler",
        *,
        port: str | None = None,
        gui: bool = False,
        held_pose: str = "exclude",
        render_mode: str | None = None,
        log: str | Path | LogWriter | None = None,
        command_line: str = "",
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"render_mode must be None or rgb_array, got {render_mode!r}")
        if held_pose not in HELD_POSE_RULES:
            raise InputError(f"held_pose must be one of {', '.join(HELD_POSE_RULES)}, got {held_pose!r}")
        self.robot_spec = load_robot(robot)
        serial = self.robot_spec.serial is not None
        if serial and not port:
            raise InputError(f"robot {robot!r} is driven over a serial link: give port= a device path or a pyserial URL, e.g. gymnasium.make({env_id(robot)!r}, port='/dev/ttyUSB0')")
        if port and not serial:
            raise InputError(f"port= is for serial robots; robot {robot!r} is simulated")
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(self.robot_spec.poses.n_actions)
        self.observation_space = observation_space(self.robot_spec)
        self._held = HeldPose.of(self.robot_spec, held_pose)
        self._targets = self.robot_spec.poses.targets_u
        self._robot = open_robot(self.robot_spec, seed=0, gui=gui, port=port)
        if render_mode == "rgb_array" and not hasattr(self._robot, "frame"):
            self._robot.close()
            raise InputError(f"robot {robot!r} cannot render frames (no simulator camera)")
        self._log_arg, self._writer, self._owns_writer = log, None, False
        self._command_line = command_line
        self._obs: np.ndarray | None = None
        self._terminated = False
        self._base_seed = 0
        self.episode = -1
        """Episode counter since the last seeded reset (the log's episode id adds the log's first)."""

    # ------------------------------------------------------------------ helpers

    @property
    def robot(self):
        """The backend (a `Robot`), for tools that need more than the env offers."""
        return self._robot

    def action_masks(self) -> np.ndarray:
        """(A,) bool: the poses the held-pose rule offers from the current observation."""
        allowed = None if self._obs is None else self._held.allowed(self._obs)
        return np.ones(self.action_space.n, dtype=bool) if allowed is None else allowed

    def _open_writer(self, seed: int) -> None:
        if self._writer is not None or self._log_arg is None:
            return
        if isinstance(self._log_arg, LogWriter):
            self._writer = self._log_arg
        else:
            self._writer = open_log(Path(self._log_arg), self.robot_spec, {"seed": seed, "policy": "gymnasium", "command_line": self._command_line, "config": {"robot": self.robot_spec.name}})
            self._owns_writer = True

    # ------------------------------------------------------------------ Gymnasium API

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._base_seed, self.episode = int(seed), 0
        else:
            self.episode += 1
        self._open_writer(self._base_seed)
        self._obs = np.array(self._robot.reset(self._base_seed + self.episode), dtype=np.float64)
        self._terminated = False
        return self._obs.copy(), {"robot_time_s": 0.0, "episode": self.episode, "action_mask": self.action_masks()}

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        if self._terminated:
            raise RuntimeError("the episode has terminated (the robot fell): call reset() before step()")
        if not self.action_space.contains(action):  # no int() first: 2.7 and "3" are not poses
            raise InputError(f"action {action!r} ({type(action).__name__}) is not a pose index: an integer in 0..{self.action_space.n - 1}")
        a = int(action)
        result = self._robot.execute(self._targets[a])
        if self._writer is not None:
            episode = self.episode + (self._writer.first_episode if self._owns_writer else 0)
            log_step(self._writer, self._obs, a, self._targets[a], result, episode)
        self._obs = np.array(result.obs, dtype=np.float64)
        info = {
            "duration_s": float(result.duration_s),
            "progress": float(result.progress),
            "end_reason": int(result.end_reason),
            "robot_time_s": float(result.robot_time_s),
            "substeps": int(result.substeps),
            "body_pose": np.array(result.body_pose, dtype=np.float64),
            "action_mask": self.action_masks(),
        }
        self._terminated = result.end_reason == FALLEN
        return self._obs.copy(), float(result.reward), self._terminated, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._robot.frame(RENDER_WIDTH_PX, RENDER_HEIGHT_PX)

    def close(self):
        try:
            if self._writer is not None and self._owns_writer:
                self._writer.close()
            self._writer = None
        finally:
            robot = getattr(self, "_robot", None)
            if robot is not None:
                robot.close()
