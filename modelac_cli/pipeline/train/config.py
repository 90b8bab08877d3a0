"""Settings of `modelac train`, written once: TrainConfig, one field per setting with a docstring
under it (its first paragraph is the option's help: `cli/train_command.py` makes `train`'s and
`lab train`'s options from these fields), the presets it starts from, and the checks every config
passes before a robot moves. The lab variants' fields come from their modules (modelac_cli/lab).

This module imports only the standard library and light modules, so `--help` loads no numpy; the
choice tuples below are the ones core and the pipeline use (tests/cli/test_conventions.py).
"""

from __future__ import annotations

import ast
import inspect
from dataclasses import dataclass, fields, replace
from functools import lru_cache

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.lab import pose_states, variants
from modelac_cli.tasks import DEFAULT_TASK, TASK_NAMES, check_task

METHODS = ("modelac", "ac", "rnd-dp")
ACTOR_CRITICS = ("modelac", "ac")
"""The methods with an actor (the previous-pose bias, draws and the actor's settings apply to them)."""
SB3_METHODS = ("ppo", "dqn", "a2c")
"""The Stable-Baselines3 baselines (interop/sb3_policy.py's)."""
TRAIN_METHODS = (*METHODS, *SB3_METHODS)
"""What --method accepts: the paper's methods, then the SB3 baselines (train/sb3.py)."""
UNTRIED_RULES = ("optimistic", "self-loop", "prior")
"""core's rules for pairs never tried."""
HELD_POSE_RULES = ("exclude", "allow")
"""controllers' rules for the pose the robot holds."""
DEFAULT_THRESHOLD = 2.0
"""The paper's new-state distance (fit_model's default)."""


@dataclass(frozen=True)
class Settings:
    """The product's settings of one `train` run."""

    preset: str = "default"
    """Settings the others start from: default (the project's measured best), modelac (modelac at
    its measured best) or paper (the paper's settings).

    default: ac, alpha 0.004, speed reward 0.05, resets every 1000 steps after 5 random poses,
    cooling to 0.3 over the last quarter, the previous-pose bias. paper: modelac, gamma 0.9, alpha
    0.02, lambda 1, temperature 1, one episode. Recorded in config.json and every snapshot."""
    robot: str = "crawler"
    """Robot: a name under robots/ or the path of a robot folder."""
    poses: str | None = None
    """Poses file (TOML) in place of the robot folder's poses.toml."""
    task: str | None = None
    """Task the rewards are paid for: forward, backward (mm per step), turn-left, turn-right (mrad of
    heading change per step minus a drift penalty); docs/guide/tasks.md [default: the task of
    --model or --init-policy, else robot.toml's [reward] task].

    A --model whose counts are for another task is refused (its rewards cannot be scored anew:
    fit-model LOGS --task T relabels logs), unless --fresh-model takes its representation only;
    an --init-policy learned for another task is refused. Recorded in config.json (the task the
    run resolved to), the log and every snapshot."""
    method: str = "ac"
    """Learner: ac (TD(0) critic), modelac (the paper's DP critic in the learned model), rnd-dp
    (random actions, then value iteration), or a Stable-Baselines3 baseline.

    ppo, dqn, a2c need the baselines extra. ac is the default because at the default settings it learns faster gaits than modelac
    (docs/lab/README.md)."""
    steps: int = 3000
    """Decision steps to run (with --minutes and no --steps: as many as the minutes take)."""
    minutes: float | None = None
    """Robot-time budget in minutes (the run stops at the first of steps and minutes)."""
    seed: int = 0
    """Seed of the action draws and the robot."""
    out: str = "runs/train"
    """Run folder (log.h5, snapshot.h5, checkpoints/, curves, config.json)."""
    model: str | None = None
    """Snapshot giving the initial states and transition counts (fit-model, split)."""
    init_policy: str | None = None
    """Snapshot whose policy starts the actor (from plan).

    A plan on plain states starts the actor's point preferences; a plan on previous-pose states
    (fit-model --prev-pose of the data of --model, the same points) starts the previous-pose bias
    actor from its two tables fitted to the plan by least squares weighted by the plan model's
    visits per state (core/bias_tables.py)."""
    init_scale: float = 1.0
    """Multiply the --init-policy's preferences by this: below 1 a less sure start (pi ~ plan^scale), 0 a uniform one."""
    freeze_states: bool = False
    """Keep the states of --model fixed (the paper's comparisons)."""
    fresh_model: bool = False
    """With --model: take its representation only; the transition counts start at zero."""
    threshold: float = DEFAULT_THRESHOLD
    """Distance above which a new state is created, when no --model is given."""
    init: str = "poses"
    """Initial points when no --model is given: poses, none or a TOML points file."""
    untried: str = "optimistic"
    """Rule for state-action pairs never tried.

    optimistic: a self-loop earning the best mean reward seen (draws exploration); self-loop:
    reward 0 (pessimistic); prior: a pseudo-count on staying put."""
    held_pose: str = "exclude"
    """exclude: the pose the robot already holds is not offered as an action (no standing still by
    commanding it); allow: every pose is always offered."""
    gamma: float = 0.9
    """Discount per decision step."""
    alpha: float = 0.004
    """Actor learning rate.

    The paper's 0.02 makes the policy nearly deterministic within a minute of robot time; 0.002 was the measured best in one episode, 0.004 with resets and late cooling (docs/lab)."""
    lam: float = 1.0
    """Actor trace decay lambda."""
    temperature: float = 1.0
    """Actor softmax temperature at the start of the run."""
    temperature_end: float = 0.3
    """Cool the temperature geometrically to this over the end of the budget, so the sampled policy
    commits to its gait (0: constant).

    The cooling starts at temperature_from of the budget (robot time with minutes, else steps)."""
    temperature_from: float = 0.75
    """With temperature_end: the fraction of the budget run at the starting temperature before it
    begins to fall (0: it falls from the start)."""
    beta: float = 0.4
    """TD(0) critic learning rate (method ac)."""
    prev_pose_bias: bool = True
    """The pose commanded last enters the actor as a bias shared by all points (the critic values
    the points alone), so a cycle of poses is learned once; on for ac, off where it does not apply.

    modelac takes it only when asked (its DP critic then values nine times the states from empty
    counts and learns slower); the lab variants it does not run with (Variant.with_prev_pose_bias),
    rnd-dp and the SB3 methods run on plain states."""
    speed_reward: float = 0.05
    """D seconds: a longer step earns what D seconds at its speed would (0: off).

    The learner is paid reward x D / max(duration, D), so a per-step learner does not prefer long
    slow steps; 0.05 is about the crawler's mean step."""
    checkpoint_every: int = 1000
    """Decision steps between checkpoints."""
    curve_every: int = 100
    """Decision steps per learning-curve row."""
    episode_steps: int = 1000
    """Reset the robot every N steps, so the learner practises starting a gait (0: one episode)."""
    reset_warmup: int = 5
    """Random poses commanded after each reset but the first, so episodes start from varied postures
    (as evaluate's warm-up); not logged, not learned from, not counted in minutes (0: none)."""
    gui: bool = False
    """Show the pybullet GUI (needs a screen)."""
    port: str | None = None
    """Serial link of a real robot: a device path or a pyserial URL."""


@dataclass(frozen=True)
class TrainConfig(*(variant.settings for variant in reversed(variants())), Settings):
    """Resolved settings of one `train` run: the product's (Settings) and every lab variant's, each
    at its default unless a preset, a config file or an option sets it; written to the run folder
    and every snapshot."""

    def __post_init__(self):
        if self.prev_pose_bias and bias_conflicts(self):  # the default where it applies only
            object.__setattr__(self, "prev_pose_bias", False)


PATH_FIELDS = ("out", "poses", "model", "init_policy")
"""The settings that name a file."""


def flag_of(name: str) -> str:
    """The option of a setting: --name-with-dashes (lam: --lambda, lambda being Python's)."""
    return "--lambda" if name == "lam" else "--" + name.replace("_", "-")


def field_choices() -> dict[str, tuple]:
    """Setting -> the values it takes, for the settings with fixed choices (the lab's included)."""
    own = {"preset": tuple(PRESETS), "method": TRAIN_METHODS, "untried": UNTRIED_RULES, "held_pose": HELD_POSE_RULES, "task": TASK_NAMES}
    return {**own, **{k: tuple(v) for variant in variants() for k, v in variant.choices.items()}}


@lru_cache(maxsize=None)
def field_docs() -> dict[str, str]:
    """Field name -> its docstring (the string under it in its class), from the source of Settings
    and of every lab variant's settings."""
    docs = {}
    for cls in TrainConfig.__mro__[1:]:
        if cls is object:
            continue
        tree = ast.parse(inspect.getsource(cls))
        body = tree.body[0].body
        for node, after in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def bias_conflicts(config: TrainConfig) -> list[str]:
    """The settings of `config` the previous-pose bias actor does not run with (as options)."""
    conflicts = [] if config.method in ACTOR_CRITICS else [f"--method {config.method}"]
    return conflicts + [flag_of(fields(v.settings)[0].name) for v in variants() if not v.with_prev_pose_bias and v.active(config)]


PAPER_SETTINGS = {"method": "modelac", "prev_pose_bias": False, "gamma": 0.9, "alpha": 0.02, "lam": 1.0, "temperature": 1.0, "temperature_end": 0.0, "beta": 0.4,
                  "speed_reward": 0.0, "temperature_from": 0.0, "episode_steps": 0, "reset_warmup": 0,
                  **{f.name: f.default for v in variants() for f in fields(v.settings)}}
"""The paper's method and learner settings (its experiments), every lab variant off: every field a preset sets."""
MODELAC_SETTINGS = {"method": "modelac", "prev_pose_bias": False, "alpha": 0.002, "speed_reward": 0.0, "episode_steps": 0, "reset_warmup": 0, "temperature_end": 0.0,
                    "temperature_from": 0.0}
"""modelac at its measured best, the project's defaults before late cooling was adopted (docs/lab):
the DP critic, gamma 0.9 per step, alpha 0.002, one episode, a constant temperature, no speed
reward. The notebook's rows from the warm-up resets to the speed reward ran at these."""
PRESETS = {"default": {}, "paper": PAPER_SETTINGS, "modelac": MODELAC_SETTINGS}
"""Preset name -> TrainConfig fields it sets; "default" keeps TrainConfig's own defaults."""


def train_config(preset: str = "default", **given) -> TrainConfig:
    """A TrainConfig from a preset, with the fields in `given` (explicit options) winning. The
    previous-pose bias, on by default for ac, is off for modelac unless `given` asks for it, off
    where it does not apply, and refused there when `given` asks for it."""
    if preset not in PRESETS:
        raise InputError(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    return with_options(TrainConfig(preset=preset), {**PRESETS[preset], **given}, asked=given)


def with_options(base: TrainConfig, options: dict, *, asked: dict) -> TrainConfig:
    """`base` with `options` applied; where they name a method, the previous-pose bias then at
    that method's default unless `asked` (the options a user gave) names it (default_bias), and
    refused where `asked` wants it and it does not apply (check_bias_asked). Every way a config is
    made from options (train_config, --config files, --replay) goes through here."""
    config = replace(base, **options)
    if "method" in options:
        config = default_bias(config, asked)
    check_bias_asked(config, asked)
    return config


BIAS_METHODS = ("ac",)
"""The methods the previous-pose bias is on for when not asked about: `ac` gains from it, modelac
loses (its DP critic values nine times the states, their counts starting empty; docs/lab), so modelac runs on plain states unless --prev-pose-bias is given."""


def default_bias(config: TrainConfig, asked: dict) -> TrainConfig:
    """`config` with the previous-pose bias at its default for the config's method (BIAS_METHODS),
    unless the options `asked` name it."""
    if "prev_pose_bias" in asked or not config.prev_pose_bias or config.method in BIAS_METHODS:
        return config
    return replace(config, prev_pose_bias=False)


def check_bias_asked(config: TrainConfig, given: dict) -> None:
    """Refuse a config whose options (`given`) ask for the previous-pose bias where it does not
    apply (left at its default there, it is off: TrainConfig.__post_init__)."""
    conflicts = bias_conflicts(config)
    if given.get("prev_pose_bias") and conflicts:
        raise InputError(f"--prev-pose-bias is for one actor-critic learning on points: not with {', '.join(conflicts)}")


def config_from_table(table: dict, **given) -> TrainConfig:
    """A TrainConfig from a table of train settings (a grid's [train], a TOML file), whose
    optional "preset" key names the preset the rest and `given` start from."""
    settings = dict(table)
    return train_config(settings.pop("preset", "default"), **given, **settings)


def given_beyond_preset(config: TrainConfig, names) -> list[str]:
    """The fields among `names` whose value differs from the config's preset: the settings a user
    asked for (a method that does not use one refuses it only then, not at its default)."""
    preset = train_config(config.preset, method=config.method)
    return [name for name in names if getattr(config, name) != getattr(preset, name)]


def temperature_at(config: TrainConfig, step: int, robot_time_s: float) -> float:
    """The actor's temperature at this point of the run: `temperature`, or with temperature_end
    the geometric mean of the two weighted by the share of the cooling stretch used: the budget
    (robot time over `minutes`, or steps over `steps` when no time budget is set) from its
    fraction `temperature_from` to its end."""
    if not config.temperature_end:
        return config.temperature
    used = robot_time_s / (config.minutes * 60.0) if config.minutes is not None else step / config.steps
    used = (used - config.temperature_from) / (1.0 - config.temperature_from)
    return config.temperature * (config.temperature_end / config.temperature) ** min(max(used, 0.0), 1.0)


LATER_FIELDS = {"task": DEFAULT_TASK, "prev_pose_bias": False, "temperature_end": 0.0, "reset_warmup": 0, "speed_reward": 0.0, "temperature_from": 0.0,
                **{k: v for variant in variants() for k, v in variant.later.items()}}
"""Settings added after runs were first stored, with the value every run that does not name them
ran with (whatever today's default is), so that resuming or replaying an old run repeats it."""


def config_from_dict(data: dict) -> TrainConfig:
    """The TrainConfig a run folder or log stored. Files from before presets existed name none
    and ran the paper's actor: the settings they lack are the paper's; a setting added later
    (LATER_FIELDS) takes the value those runs had."""
    known = {f.name for f in fields(TrainConfig)}
    stored = {k: v for k, v in data.items() if k in known}
    if "preset" not in stored:
        stored = {**PAPER_SETTINGS, **stored, "preset": "paper"}
    return TrainConfig(**{**LATER_FIELDS, **stored})


def uses_prev_pose(config: TrainConfig) -> bool:
    """Whether the learner's states carry the pose commanded last (--prev-pose-bias, or a lab
    variant's states: lab train --prev-pose)."""
    return config.prev_pose_bias or pose_states(config)


def check_config(config: TrainConfig) -> None:
    """Every setting's value and the settings that do not go together, each refused with one line;
    the lab variants check their own (Variant.check)."""
    checks.choice("--method", config.method, TRAIN_METHODS)
    checks.choice("--preset", config.preset, PRESETS)
    if config.task is not None:
        check_task(config.task)
    checks.integer("--steps", config.steps, low=1)
    checks.seed(config.seed)
    checks.integer("--episode-steps", config.episode_steps, low=0)
    checks.integer("--reset-warmup", config.reset_warmup, low=0)
    if config.minutes is not None:
        checks.number("--minutes", config.minutes, above=0)
    checks.choice("--untried", config.untried, UNTRIED_RULES)
    checks.choice("--held-pose", config.held_pose, HELD_POSE_RULES)
    checks.number("--gamma", config.gamma, low=0, below=1)
    checks.number("--lambda", config.lam, low=0, high=1)
    for name in ("alpha", "temperature", "threshold", "beta"):
        checks.number(f"--{name}", getattr(config, name), above=0)
    checks.number("--temperature-end", config.temperature_end, low=0)
    checks.number("--temperature-from", config.temperature_from, low=0, below=1)
    if config.method == "rnd-dp" and given_beyond_preset(config, ("temperature_end",)):
        raise InputError("--temperature-end is for the actor-critic methods; rnd-dp has no actor")
    if not config.temperature_end and given_beyond_preset(config, ("temperature_from",)):
        raise InputError("--temperature-from does nothing without --temperature-end above 0")
    checks.number("--speed-reward", config.speed_reward, low=0)
    if config.method == "rnd-dp" and given_beyond_preset(config, ("speed_reward",)):
        raise InputError("--speed-reward is for the actor-critic methods; rnd-dp plans in the model's raw rewards")
    for variant in variants():
        variant.check(config)
    if config.checkpoint_every <= 0 or config.curve_every <= 0:
        raise InputError("--checkpoint-every and --curve-every must be positive")
    checks.number("--init-scale", config.init_scale, low=0)
    if config.init_scale != 1.0 and not config.init_policy:
        raise InputError("--init-scale scales the preferences of an --init-policy; give --init-policy")
    if config.init_policy and config.method == "rnd-dp":
        raise InputError("--init-policy is for the actor-critic methods; rnd-dp acts at random")
    if config.freeze_states and not config.model:
        raise InputError("--freeze-states needs --model (the representation to keep)")
