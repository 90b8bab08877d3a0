"""Settings of `modelac train`: TrainConfig (one field per option, a docstring under each), the
presets it starts from, and the checks every config passes before a robot moves."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from modelac_cli import checks
from modelac_cli.core import SHARES, TD_SCALES, UNTRIED_RULES
from modelac_cli.errors import InputError
from modelac_cli.pipeline.controllers import HELD_POSE_RULES
from modelac_cli.pipeline.fit_model import DEFAULT_THRESHOLD
from modelac_cli.pipeline.sb3_policy import SB3_METHODS

METHODS = ("modelac", "ac", "rnd-dp")
TRAIN_METHODS = (*METHODS, *SB3_METHODS)
ACTOR_CRITICS = ("modelac", "ac")
"""The methods with an actor that `--draws` can restart."""
"""What --method accepts: the paper's methods, then the SB3 baselines (train_sb3)."""


@dataclass(frozen=True)
class TrainConfig:
    """Resolved settings of one `train` run; written to the run folder and every snapshot."""

    preset: str = "default"
    """Which settings the fields not given explicitly came from: default (the project's measured
    best, docs/learning.md sections 24-28), modelac (modelac at its measured best, the defaults
    before section 24: MODELAC_SETTINGS) or paper (the paper's: method modelac, gamma 0.9, alpha
    0.02, lambda 1, temperature 1, one episode, no actor options). Recorded in config.json and
    every snapshot."""
    robot: str = "crawler"
    """Robot: a name under robots/ or the path of a robot folder (docs/robots.md)."""
    poses: str | None = None
    """Poses file in place of the robot folder's poses.toml; None: the folder's."""
    method: str = "ac"
    """Learner: ac (TD(0) critic), modelac (DP critic in the learned model, the paper's method),
    rnd-dp (random behaviour, then value iteration). ac is the default because with the default
    settings below it learns faster gaits than modelac (docs/learning.md section 24): once the
    learner values time, the DP critic costs on the crawler."""
    steps: int = 3000
    """Decision steps to run (the run also stops when `minutes` of robot time are used)."""
    minutes: float | None = None
    """Robot-time budget in minutes; None: only `steps` limits the run."""
    seed: int = 0
    """Seed of the action sampling and the robot."""
    out: str = "runs/train"
    """Run folder."""
    model: str | None = None
    """Snapshot giving the initial representation (and, unless fresh_model, the transition counts)."""
    init_policy: str | None = None
    """Snapshot whose policy (theta) starts the actor, e.g. from `plan`."""
    freeze_states: bool = False
    """Keep the representation fixed: no new states during training."""
    fresh_model: bool = False
    """With `model`: take its representation only, start the counts at zero."""
    threshold: float = DEFAULT_THRESHOLD
    """Distance for generating new states, when no `model` is given."""
    init: str = "poses"
    """Initial points when no `model` is given: poses, none or a TOML points file."""
    untried: str = "optimistic"
    """Rule for untried state-action pairs: optimistic, self-loop or prior."""
    held_pose: str = "exclude"
    """exclude: the pose the robot already holds is not offered as an action (no standing still
    by commanding it); allow: every pose is always offered."""
    gamma: float = 0.9
    """Discount per decision step (when gamma_per_s is 0)."""
    gamma_per_s: float = 0.0
    """Discount per second of robot time: a step of d seconds is discounted by gamma_per_s ** d
    (TD error, critic and traces), so the learner values travel per second, not per step; 0.3
    (a 0.83 s horizon, about one gait cycle) is the best measured on the learning benchmark's
    shared representation, not on fresh data (docs/learning.md section 10).
    0: discount per decision step with gamma (the paper's)."""
    alpha: float = 0.004
    """Actor learning rate (the paper's 0.02 makes the policy nearly deterministic within a
    minute of robot time; 0.002 was the measured best in one episode, docs/learning.md section 3;
    with resets and late cooling 0.004 is, section 25)."""
    lam: float = 1.0
    """Actor trace decay lambda."""
    temperature: float = 1.0
    """Softmax temperature of the actor (at the start of the run, with temperature_end)."""
    temperature_end: float = 0.3
    """Anneal the temperature geometrically from `temperature` to this over the run's budget
    (robot time with `minutes`, else steps), from `temperature_from` of it on: explore, then
    commit, so the sampled policy keeps the gait its greedy one has (docs/learning.md sections
    14, 24); 0: constant (the paper's)."""
    temperature_from: float = 0.75
    """With temperature_end: the fraction of the budget run at `temperature` before the
    temperature begins to fall, so a run explores as without cooling and commits only over the
    rest (0: it falls from the start). 0.75 with temperature_end 0.3 is the default: the
    schedule that keeps the exploration of a constant temperature (docs/learning.md section 24)."""
    beta: float = 0.4
    """TD(0) critic learning rate (method ac)."""
    td_scale: str = "none"
    """Actor step on the TD error as it is (none, the paper's) or divided by its running RMS (rms):
    alpha then counts typical TD errors and a run does not depend on the reward's unit."""
    td_scale_rate: float = 0.01
    """Rate of the running mean square of the TD errors (td_scale rms)."""
    entropy: float = 0.0
    """Entropy bonus: each step pulls the visited state's policy toward uniform by alpha times this
    times the entropy gradient (0: none, the paper's)."""
    policies: int = 1
    """Method modelac: this many policies improved at once from the shared model (importance-
    weighted actor updates), taking turns on the robot; the best-scored one is kept (1: one)."""
    segment_steps: int = 300
    """Decision steps each policy of a population acts before the next one takes over."""
    share: str = "is"
    """What the policies of a population learn from: every step, importance-weighted (is), or
    only their own segments (own: independent searches sharing the model)."""
    cull_after: float = 0.0
    """With policies: after this many robot-minutes (at the end of the turn under way) the
    best-scored policy is chosen for good and alone acts and learns for the rest of the run, so
    the population is a selection among starts and the winner gets the remaining budget (0:
    the policies take turns to the end)."""
    draws: int = 1
    """Independent starts: the run's first draws x draw_minutes of robot time go to this many
    fresh learners in turn (same start, each its own actor and critic, one shared model); each
    is scored by the reward per second of the last fifth of its draw, and the best one continues
    alone for the rest of the run, so a run whose first learner settled in a slow gait gets
    another toss. Level with one learner over 110 runs on 13 states, worse at 24 states and far
    worse at 46, where 5 minutes do not show a gait (docs/learning.md section 26). 1, the
    default: one learner (the paper's); 0: as many draws as leave at least a third of the
    `minutes` budget to the chosen one (2 in 15 minutes, 1 below 15 and without `minutes`)."""
    draw_minutes: float = 5.0
    """With draws: the robot-minutes of each draw, about what a learner at the default alpha
    needs on the crawler's 13 states to leave the random drift and show which gait it settles
    in (section 26)."""
    draw_floor: float | None = None
    """With draws: a further draw starts only if a draw so far scored above this reward per
    second (the robot's reward unit per second; 0: once one of them walks forward), else the
    best so far goes on alone, so a run still in its random drift is not cut short for a blind
    toss (section 26); None: every draw is made."""
    draw_resets: bool = False
    """With draws and episode_steps: a draw runs on to the end of the episode under way, so the
    next one starts from a reset as the run's first did (False: a draw ends at the step that
    uses its minutes, mid-episode; the two measured level, section 26)."""
    prev_pose: bool = False
    """The learner's state also holds the pose commanded last: A + 1 states per point (the last
    pose, or none at an episode's start), so a policy can follow a cycle of poses and tell apart
    postures passed mid-motion in different directions. With a plain --model the counts start
    empty (the points are kept). docs/learning.md section 27."""
    prev_pose_bias: bool = True
    """The previous pose (as prev_pose) enters the actor as a bias: a point's preferences plus
    one table of preferences per pose commanded last, shared by all points, and the critic
    values the points alone; so a point learns from every visit as without the previous pose,
    and a cycle of poses is learned once for all points (docs/learning.md sections 27, 28). On
    by default for ac (train_config: modelac only when asked, BIAS_METHODS); a run it does not
    apply to (bias_conflicts: rnd-dp, the SB3 methods, prev_pose, entropy, model_actor,
    flip_trials, policies above 1) runs on plain states. False: the defaults of section 25."""
    count_bonus: float = 0.0
    """Exploration bonus c (reward unit): the actor steps on the TD error plus c / sqrt(N(s, a)),
    N the pair's count so far (0: none, the paper's)."""
    rate_baseline: float = 0.0
    """Time costs reward: the learner sees each reward minus rho times the step's duration, rho
    the reward per second achieved so far (a running average forgetting this fraction per step,
    never below 0), so it maximises speed even when it discounts per step. Level with the
    defaults on fresh data, below them on the benchmark's (docs/learning.md sections 15, 17);
    0: off, the paper's."""
    speed_reward: float = 0.05
    """Time beyond this many seconds costs reward: the learner is paid reward x D / max(duration,
    D), so a step up to D long earns its reward and a longer one what D seconds at its speed would
    earn (0.05, the default, is about the crawler's mean step), in the TD error and the critic; a
    learner that discounts per step then no longer prefers long slow steps (docs/learning.md
    sections 23, 24); 0: off, the paper's."""
    flip_trials: int = 0
    """Flip trials of this many decision steps, from `flip_trials_after` on: one normal segment,
    then two trials, over and over; a trial always gives one state (drawn by its visits) one
    other pose, and the actor keeps the change if the trial earns over 10% more reward per second
    than the baseline (the normal segment, or the last winning trial); only the model learns
    from trial steps. Far below the defaults on the crawler (docs/learning.md section 21); 0:
    none, the paper's."""
    flip_trials_after: float = 5.0
    """Robot-minutes the actor learns alone, settling in a gait, before the first flip trial."""
    flip_trials_mode: str = "learn"
    """What the actor does once flip trials begin: learn (samples and learns in the normal
    segments) or polish (stops learning and acts greedily, so baseline and trials compare
    deterministic tables; the model still learns)."""
    prob_floor: float = 0.0
    """Exploration floor f: the actor acts with (1 - f) softmax + f uniform over the offered
    poses (its eligibility and the critic use that mixture), so no pose is ever dropped in any
    state; snapshots keep the softmax without it (0: none, the paper's)."""
    model_actor: float = 0.0
    """Method modelac: each step, theta += this x (Q_pi - V_pi) from the model on every tried pair
    (divided by the TD scale with td_scale rms): the model improves the actor in every state."""
    checkpoint_every: int = 1000
    """Decision steps between checkpoints."""
    curve_every: int = 100
    """Decision steps per learning-curve row."""
    episode_steps: int = 1000
    """Reset the robot every this many steps, so the learner practises starting a gait
    (docs/learning.md sections 11, 24); 0 keeps one episode (the paper's)."""
    reset_warmup: int = 5
    """Random poses commanded after each reset but the first (as evaluate's warm-up), so episodes
    start from varied postures; part of the reset: not logged, not learned from, its robot time
    not counted in `minutes` (0: none, the paper's). 5, the default, practises the starts
    `evaluate` tests (docs/learning.md sections 12, 24)."""
    gui: bool = False
    """pybullet GUI."""
    port: str | None = None
    """Serial link of a real robot."""

    def __post_init__(self):
        if self.prev_pose_bias and bias_conflicts(self):  # the default where it applies only
            object.__setattr__(self, "prev_pose_bias", False)


def bias_conflicts(config: TrainConfig) -> list[str]:
    """The settings of `config` the previous-pose bias actor does not run with (as options)."""
    conflicts = [] if config.method in ACTOR_CRITICS else [f"--method {config.method}"]
    conflicts += [option for option, on in (("--prev-pose", config.prev_pose), ("--entropy", config.entropy),
                                            ("--model-actor", config.model_actor), ("--flip-trials", config.flip_trials),
                                            ("--policies", config.policies > 1)) if on]
    return conflicts


FLIP_TRIAL_MODES = ("learn", "polish")

PAPER_SETTINGS = {"method": "modelac", "prev_pose_bias": False, "gamma": 0.9, "gamma_per_s": 0.0, "alpha": 0.02, "lam": 1.0, "temperature": 1.0, "temperature_end": 0.0, "beta": 0.4,
                  "td_scale": "none", "entropy": 0.0, "model_actor": 0.0, "policies": 1,
                  "prob_floor": 0.0, "count_bonus": 0.0, "rate_baseline": 0.0,
                  "speed_reward": 0.0, "flip_trials": 0, "temperature_from": 0.0, "episode_steps": 0, "reset_warmup": 0}
"""The paper's method and learner settings (section 4): every field a preset sets."""
MODELAC_SETTINGS = {"method": "modelac", "prev_pose_bias": False, "alpha": 0.002, "speed_reward": 0.0, "episode_steps": 0, "reset_warmup": 0, "temperature_end": 0.0,
                    "temperature_from": 0.0}
"""modelac at its measured best, the defaults before docs/learning.md section 24: the DP critic,
gamma 0.9 per step, alpha 0.002, one episode, a constant temperature, no speed reward. The rows
of docs/learning.md sections 12-23 ran at these (with the settings each row names)."""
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
loses (its DP critic values nine times the states, their counts starting empty; docs/learning.md
section 28), so modelac runs on plain states unless --prev-pose-bias is given."""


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


DRAW_KEEP = 1.0 / 3.0
"""The share of the budget automatic draws (draws 0) leave at least to the chosen learner."""


def draw_count(config: TrainConfig) -> int:
    """How many draws the run makes: `draws`, or for 0 (automatic) the most draws of
    draw_minutes that leave DRAW_KEEP of the `minutes` budget, at least 1; 1 for the methods
    and options draws do not apply to (rnd-dp, SB3's, --policies, --flip-trials) and runs
    without a time budget."""
    if config.draws:
        return config.draws
    if config.method not in ACTOR_CRITICS or config.policies > 1 or config.flip_trials or config.minutes is None:
        return 1
    return max(1, int((1.0 - DRAW_KEEP) * config.minutes / config.draw_minutes + 1e-9))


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


LATER_FIELDS = {"prev_pose": False, "prev_pose_bias": False, "gamma_per_s": 0.0, "temperature_end": 0.0, "reset_warmup": 0, "rate_baseline": 0.0, "flip_trials": 0,
               "flip_trials_after": 5.0, "flip_trials_mode": "learn", "speed_reward": 0.0,
               "cull_after": 0.0, "temperature_from": 0.0}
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
    """Whether the learner's states carry the pose commanded last (--prev-pose or --prev-pose-bias)."""
    return config.prev_pose or config.prev_pose_bias


IDLE_UNLESS = (
    (("segment_steps", "share"), lambda c: c.policies > 1, "--policies above 1"),
    (("draw_minutes", "draw_floor", "draw_resets"), lambda c: c.draws != 1, "--draws (other than 1)"),
    (("flip_trials_after", "flip_trials_mode"), lambda c: c.flip_trials > 0, "--flip-trials"),
    (("temperature_from",), lambda c: c.temperature_end > 0, "--temperature-end above 0"),
)
"""Settings that do nothing unless another one is set: asked for (not at their preset's value)
without it, they are refused instead of ignored (as the command line's OPTION_NEEDS)."""


def check_idle(config: TrainConfig) -> None:
    for names, applies, needed in IDLE_UNLESS:
        if not applies(config):
            idle = given_beyond_preset(config, names)
            if idle:
                raise InputError(f"--{idle[0].replace('_', '-')} does nothing without {needed}")


def check_config(config: TrainConfig) -> None:
    checks.choice("--method", config.method, TRAIN_METHODS)
    checks.choice("--preset", config.preset, PRESETS)
    checks.integer("--steps", config.steps, low=1)
    checks.seed(config.seed)
    checks.integer("--episode-steps", config.episode_steps, low=0)
    checks.integer("--reset-warmup", config.reset_warmup, low=0)
    if config.minutes is not None:
        checks.number("--minutes", config.minutes, above=0)
    checks.choice("--untried", config.untried, UNTRIED_RULES)
    checks.choice("--held-pose", config.held_pose, HELD_POSE_RULES)
    checks.number("--gamma", config.gamma, low=0, below=1)
    checks.number("--gamma-per-s", config.gamma_per_s, low=0, below=1)
    checks.number("--lambda", config.lam, low=0, high=1)
    for name in ("alpha", "temperature", "threshold", "beta"):
        checks.number(f"--{name}", getattr(config, name), above=0)
    checks.choice("--td-scale", config.td_scale, TD_SCALES)
    checks.number("--td-scale-rate", config.td_scale_rate, above=0, high=1)
    checks.choice("--share", config.share, SHARES)
    checks.number("--temperature-end", config.temperature_end, low=0)
    checks.number("--temperature-from", config.temperature_from, low=0, below=1)
    if config.method == "rnd-dp" and given_beyond_preset(config, ("temperature_end",)):
        raise InputError("--temperature-end is for the actor-critic methods; rnd-dp has no actor")
    for name in ("entropy", "model_actor", "count_bonus"):
        checks.number(f"--{name.replace('_', '-')}", getattr(config, name), low=0)
    checks.number("--prob-floor", config.prob_floor, low=0, below=1)
    checks.number("--rate-baseline", config.rate_baseline, low=0, below=1)
    checks.number("--speed-reward", config.speed_reward, low=0)
    if config.method == "rnd-dp" and given_beyond_preset(config, ("speed_reward",)):
        raise InputError("--speed-reward is for the actor-critic methods; rnd-dp plans in the model's raw rewards")
    checks.integer("--flip-trials", config.flip_trials, low=0)
    if 0 < config.flip_trials < 4:
        raise InputError(f"--flip-trials must be 0 (off) or at least 4 steps, got {config.flip_trials}")
    checks.number("--flip-trials-after", config.flip_trials_after, low=0)
    checks.choice("--flip-trials-mode", config.flip_trials_mode, FLIP_TRIAL_MODES)
    if config.flip_trials and (config.method == "rnd-dp" or config.policies > 1):
        raise InputError("--flip-trials is for one actor (--method modelac or ac, --policies 1)")
    if config.model_actor and config.method != "modelac":
        raise InputError("--model-actor needs --method modelac (the model's Q under the policy)")
    if config.policies < 1 or config.segment_steps < 1:
        raise InputError("--policies and --segment-steps must be at least 1")
    if config.policies > 1 and config.method != "modelac":
        raise InputError("--policies above 1 needs --method modelac (every policy's critic comes from the shared model)")
    checks.number("--cull-after", config.cull_after, low=0)
    if config.cull_after and config.policies < 2:
        raise InputError("--cull-after chooses among several policies: it needs --policies 2 or more")
    checks.integer("--draws", config.draws, low=0)
    checks.number("--draw-minutes", config.draw_minutes, above=0)
    if config.draw_floor is not None:
        checks.number("--draw-floor", config.draw_floor)
    if config.draw_resets and not config.episode_steps:
        raise InputError("--draw-resets ends each draw with its episode: it needs --episode-steps above 0")
    if config.draws > 1:
        if config.method == "rnd-dp":
            raise InputError("--draws restarts an actor-critic; rnd-dp has no actor")
        if config.policies > 1 or config.flip_trials:
            raise InputError("--draws restarts one actor: not with --policies or --flip-trials (give --draws 1)")
        if config.method in ACTOR_CRITICS and (config.minutes is None or config.draws * config.draw_minutes >= config.minutes):
            raise InputError(f"--draws {config.draws} x --draw-minutes {config.draw_minutes:g} needs a --minutes budget beyond them, "
                             "for the chosen draw to go on (--draws 0 picks as many as fit, --draws 1 none)")
    if config.checkpoint_every <= 0 or config.curve_every <= 0:
        raise InputError("--checkpoint-every and --curve-every must be positive")
    if config.init_policy and config.method == "rnd-dp":
        raise InputError("--init-policy is for the actor-critic methods; rnd-dp acts at random")
    if config.freeze_states and not config.model:
        raise InputError("--freeze-states needs --model (the representation to keep)")
    check_idle(config)
