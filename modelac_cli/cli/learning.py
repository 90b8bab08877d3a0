"""`modelac fit-model`, `plan`, `train` and `evaluate`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import ROBOT_HELP, GuiOpt, PosesOpt, complete_robot, HeldPose, JsonOpt, Method, PortOpt, RobotName, SeedOpt, Share, FlipTrialMode, TdScale, TrainPreset, Untried, VideoEveryOpt, VideoFpsOpt, VideoOpt, VideoSizeOpt, video_settings
from modelac_cli.cli.render import key_value_table, out_console, print_json, step_progress
from modelac_cli.pipeline.plan import CONSERVATIVE_PENALTY

UntriedOpt = Annotated[
    Untried,
    typer.Option(
        "--untried",
        help="Rule for state-action pairs never tried: optimistic (a self-loop earning the best mean reward seen: draws exploration), self-loop (reward 0: pessimistic) or prior (a pseudo-count on staying put).",
    ),
]


def _show(summary: dict, json_out: bool, title: str) -> None:
    if json_out:
        print_json(summary)
    else:
        shown = {k: v for k, v in summary.items() if not isinstance(v, (list, dict)) or len(str(v)) < 200}
        out_console.print(key_value_table(title, shown))


@app.command("fit-model")
def fit_model(
    logs: Annotated[list[Path], typer.Argument(help="Experience logs of one robot and pose set.")],
    out: Annotated[Path, typer.Option("--out", help="Snapshot to write (HDF5): representation and model.")],
    threshold: Annotated[Optional[float], typer.Option("--threshold", help="Distance above which a new state is created (default 2.0, the paper's).")] = None,
    states: Annotated[Optional[int], typer.Option("--states", help="Wanted number of states: the threshold is searched to give exactly N (the paper compares 13, 24, 46).")] = None,
    init: Annotated[str, typer.Option("--init", help="Initial points: poses (the action poses), none, or a TOML file of [[point]] u=[...] touch=[...].")] = "poses",
    untried: UntriedOpt = "optimistic",
    adjust: Annotated[int, typer.Option("--adjust", help="Rounds of moving every point to the centre of gravity of its observations (Adj).")] = 0,
    prev_pose: Annotated[bool, typer.Option("--prev-pose", help="States are the points times the pose commanded last, as train --prev-pose(-bias) counts them (A + 1 states per point), so a plan can follow a cycle of poses (docs/guide/offline.md).")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Quantise stored experience into states and count a transition model.

    Observations are mapped to the scaled space (joints to [-1, 1], touch bits 0/1) and assigned
    in recorded order to the nearest representative point; a point is created where the nearest
    is farther than the threshold. Counts n(s,a,s'), reward and duration sums make the model.

    Example: modelac fit-model data/random-s0.h5 --states 13 --out runs/m13/model.h5
    """
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model as run

    config = FitConfig(logs=tuple(str(p) for p in logs), out=str(out), threshold=threshold, states=states, init=init, untried=untried, adjust=adjust,
                       prev_pose=prev_pose)
    _show(run(config, command_line=command_line()), json_out, f"model -> {out}")


@app.command()
def plan(
    model: Annotated[Path, typer.Argument(help="Snapshot with a model (from fit-model, split or train).")],
    out: Annotated[Path, typer.Option("--out", help="Snapshot to write: the model plus V*, Q* and actor parameters.")],
    gamma: Annotated[float, typer.Option("--gamma", help="Discount per decision step.")] = 0.9,
    temperature: Annotated[float, typer.Option("--temperature", help="Softmax temperature of the written actor.")] = 1.0,
    greedy_prob: Annotated[float, typer.Option("--greedy-prob", help="Probability the written actor gives each state's planned action.")] = 0.7,
    untried: Annotated[Optional[Untried], typer.Option("--untried", help="Override the model's rule for untried pairs.")] = None,
    conservative: Annotated[bool, typer.Option("--conservative", help="Plan only on what the logged data support: untried pairs are never chosen, each pair's reward is lowered by --penalty / sqrt(its visits), states without a supported action are halts of value 0; prints per state the visits and supported actions it stands on (docs/guide/offline.md).", rich_help_panel="Conservative planning")] = False,
    penalty: Annotated[float, typer.Option("--penalty", help="With --conservative: uncertainty penalty K in reward units per step (mm): a pair seen N times loses K / sqrt(N).", rich_help_panel="Conservative planning")] = CONSERVATIVE_PENALTY,
    min_visits: Annotated[int, typer.Option("--min-visits", help="With --conservative: a pair needs this many logged visits to be chosen.", rich_help_panel="Conservative planning")] = 1,
    min_share: Annotated[float, typer.Option("--min-share", help="With --conservative: ... and the logged behaviour must have taken it in at least this share of its state's visits (0 = any).", rich_help_panel="Conservative planning")] = 0.0,
    speed_reward: Annotated[float, typer.Option("--speed-reward", help="With --conservative: plan on each step's reward times D / max(its duration, D) (D in s), the reward train --speed-reward pays its learner, so slow steps stop paying (0 = the reward as logged).", rich_help_panel="Conservative planning")] = 0.0,
    json_out: JsonOpt = False,
) -> None:
    """Value iteration in a model: V*, Q*, the greedy policy, and actor parameters so that
    `train --init-policy` starts from the plan and revises only what the model got wrong.
    With --conservative, a policy from stored experience that trusts only what the counts support.

    Example: modelac plan runs/m13/model.h5 --out runs/m13/plan.h5
    """
    from modelac_cli.pipeline.plan import PlanConfig, plan as run

    config = PlanConfig(model=str(model), out=str(out), gamma=gamma, temperature=temperature, greedy_prob=greedy_prob, untried=untried,
                        conservative=conservative, penalty=penalty, min_visits=min_visits, min_share=min_share,
                        speed_reward=speed_reward)
    summary = run(config, command_line=command_line())
    if conservative and not json_out:
        _show_support(summary)
    _show(summary, json_out, f"plan -> {out}")


def _show_support(summary: dict) -> None:
    """plan --conservative: per state the data it stands on and what the plan does there."""
    from rich.table import Table

    table = Table(title="data per state (halt: no supported action, the plan makes no promise there)", title_justify="left")
    for column in ("state", "visits", "supported actions (visits)", "action", "V", "penalty"):
        table.add_column(column, justify="left" if column.startswith("supported") else "right")
    for row in summary["states"]:
        supported = " ".join(f"{a}({n})" for a, n in zip(row["supported"], row["supported_visits"])) or "-"
        action = "halt" if row["action"] is None else str(row["action"])
        table.add_row(str(row["state"]), str(row["visits"]), supported, action, f"{row['V']:.1f}", f"{row['penalty']:.2f}")
    out_console.print(table)


@app.command()
def train(
    out: Annotated[Path, typer.Option("--out", help="Run folder: log.h5, snapshot.h5, checkpoints/, curve.csv/png, config.json.")],
    robot: Annotated[Optional[RobotName], typer.Option("--robot", help=ROBOT_HELP + " [default: crawler]", autocompletion=complete_robot)] = None,
    poses: PosesOpt = None,
    config_file: Annotated[
        Optional[Path],
        typer.Option("--config", help="Start from the settings of a run's config.json or a TOML file of train settings; options given here override them."),
    ] = None,
    method: Annotated[Optional[Method], typer.Option("--method", help="ac (TD(0) critic; the default: with the default settings it learns the fastest gaits, docs/learning.md section 24), modelac (DP critic in the learned model, the paper's method), rnd-dp (random actions, then value iteration); ppo, dqn, a2c: Stable-Baselines3 (make baselines) [default: ac; modelac with --preset modelac or paper].")] = None,
    preset: Annotated[Optional[TrainPreset], typer.Option("--preset", help="Settings the options below start from: default (the project's measured best, docs/learning.md sections 24-28: ac, alpha 0.004, speed reward 0.05, resets every 1000 steps after 5 random poses, cooling to 0.3 over the last quarter, the previous-pose bias), modelac (modelac at its measured best, the defaults before section 24: alpha 0.002, one episode, constant temperature) or paper (method modelac, gamma 0.9, alpha 0.02, lambda 1, temperature 1, one episode, none of the actor options) [default: default].")] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="Decision steps to run [default: 3000].")] = None,
    minutes: Annotated[Optional[float], typer.Option("--minutes", help="Robot-time budget in minutes (stops at whichever of --steps and --minutes comes first).")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the action draws and the robot [default: 0].")] = None,
    model: Annotated[Optional[Path], typer.Option("--model", help="Snapshot giving the initial representation and transition counts.")] = None,
    init_policy: Annotated[Optional[Path], typer.Option("--init-policy", help="Snapshot whose policy starts the actor (e.g. from plan).")] = None,
    freeze_states: Annotated[bool, typer.Option("--freeze-states", help="Keep the representation of --model fixed (the paper's comparisons).")] = False,
    fresh_model: Annotated[bool, typer.Option("--fresh-model", help="Take only the representation of --model; counts start at zero.")] = False,
    threshold: Annotated[Optional[float], typer.Option("--threshold", help="New-state distance when no --model is given [default: 2.0].")] = None,
    untried: Annotated[Optional[Untried], typer.Option("--untried", help="Rule for untried pairs: optimistic, self-loop or prior [default: optimistic].")] = None,
    held_pose: Annotated[Optional[HeldPose], typer.Option("--held-pose", help="exclude: never offer the pose the robot already holds as an action (standing still by re-commanding it); allow: offer every pose [default: exclude].")] = None,
    alpha: Annotated[Optional[float], typer.Option("--alpha", help="Actor learning rate [default: 0.004; 0.002 with --preset modelac, the paper's 0.02 with --preset paper].")] = None,
    gamma: Annotated[Optional[float], typer.Option("--gamma", help="Discount per decision step, used when --gamma-per-s is 0 [default: 0.9].")] = None,
    gamma_per_s: Annotated[Optional[float], typer.Option("--gamma-per-s", help="Discount per second of robot time instead of per step (a step of d s counts gamma_per_s ** d), so the learner values speed, not travel per step; 0.3 is the best measured on a frozen 13-state model (docs/learning.md) [default: 0 = per step with --gamma, the paper's].")] = None,
    lam: Annotated[Optional[float], typer.Option("--lambda", help="Actor trace decay [default: 1.0].")] = None,
    temperature: Annotated[Optional[float], typer.Option("--temperature", help="Actor softmax temperature (at the start, with --temperature-end) [default: 1.0].")] = None,
    temperature_end: Annotated[Optional[float], typer.Option("--temperature-end", help="Anneal the temperature geometrically from --temperature to this over the budget (--minutes, else --steps) from --temperature-from of it on: explore, then commit, so the sampled policy keeps the gait its greedy one has (docs/learning.md sections 14, 24) (0 = constant, the paper's) [default: 0.3].")] = None,
    temperature_from: Annotated[Optional[float], typer.Option("--temperature-from", help="With --temperature-end: the fraction of the budget run at --temperature before the temperature begins to fall, so the run explores as without cooling and commits over the rest (0 = falls from the start) [default: 0.75].")] = None,
    beta: Annotated[Optional[float], typer.Option("--beta", help="TD(0) critic rate for --method ac [default: 0.4].")] = None,
    td_scale: Annotated[Optional[TdScale], typer.Option("--td-scale", help="none: the actor steps on the TD error as it is; rms: on the TD error divided by its running RMS, so --alpha counts typical errors and the reward's unit does not matter.")] = None,
    entropy: Annotated[Optional[float], typer.Option("--entropy", help="Entropy bonus: pulls each visited state's policy toward uniform (0 = none).")] = None,
    prob_floor: Annotated[Optional[float], typer.Option("--prob-floor", help="Exploration floor f in [0, 1): act with (1 - f) softmax + f uniform over the offered poses, so no pose is ever dropped in any state (0 = none).")] = None,
    policies: Annotated[Optional[int], typer.Option("--policies", help="modelac: improve this many policies at once from the shared model, taking turns on the robot (--segment-steps each), and keep the best [default: 1].")] = None,
    segment_steps: Annotated[Optional[int], typer.Option("--segment-steps", help="Decision steps per turn of each policy with --policies [default: 300].")] = None,
    share: Annotated[Optional[Share], typer.Option("--share", help="With --policies: is = every policy learns from every step, importance-weighted; own = each only from its own turns (independent searches sharing the model) [default: is].")] = None,
    cull_after: Annotated[Optional[float], typer.Option("--cull-after", help="With --policies: after this many robot-minutes (at the end of the turn under way) keep the best-scored policy for good; it alone acts and learns for the rest of the run (0 = the policies take turns to the end).")] = None,
    draws: Annotated[Optional[int], typer.Option("--draws", help="Independent starts: spend the first draws x --draw-minutes of robot time on this many fresh learners in turn (each its own actor and critic, one shared model), score each by the reward per second of the last fifth of its draw, and continue the best one for the rest of the run: a run's gait is largely a coin toss, this gives it several; level with one learner over 110 runs on 13 states, far worse at 46 states, where 5 minutes show no gait (docs/learning.md section 26). 0 = as many as leave a third of --minutes to the chosen one (2 in 15 minutes, none below 15) [default: 1: one learner, the paper's].")] = None,
    draw_minutes: Annotated[Optional[float], typer.Option("--draw-minutes", help="Robot-minutes of each draw with --draws [default: 5].")] = None,
    draw_floor: Annotated[Optional[float], typer.Option("--draw-floor", help="With --draws: start a further draw only if a draw so far scored above this reward per second (0 = once one walks forward), else the best so far goes on alone [default: none, every draw is made].")] = None,
    draw_resets: Annotated[bool, typer.Option("--draw-resets", help="With --draws: each draw runs on to the end of its episode, so the next starts from a reset (default: a draw ends mid-episode at the step that uses its minutes).")] = False,
    prev_pose: Annotated[bool, typer.Option("--prev-pose", help="The state also holds the pose commanded last (A + 1 states per point: that pose, or none at an episode's start), so the policy can follow a cycle of poses and tell apart postures passed mid-motion in different directions; with a plain --model the counts start empty (docs/learning.md section 27).")] = False,
    prev_pose_bias: Annotated[Optional[bool], typer.Option("--prev-pose-bias/--no-prev-pose-bias", help="The pose commanded last enters the actor as a bias: each point's preferences plus a table of preferences per previous pose shared by all points, and the critic values the points alone, so points learn as fast as without it and a cycle of poses is learned once (the learner's states carry the previous pose, as with --prev-pose); on by default for ac (the fastest learner measured); for modelac only when given (its DP critic then values nine times the states from empty counts, and learns slower); off for the runs it does not apply to (rnd-dp, the SB3 methods, --prev-pose, --entropy, --model-actor, --flip-trials, --policies above 1); --no-prev-pose-bias gives the defaults before it (docs/learning.md sections 27, 28) [default: on for ac].")] = None,
    count_bonus: Annotated[Optional[float], typer.Option("--count-bonus", help="Exploration bonus c (reward unit): the actor steps on the TD error plus c / sqrt(N(s, a)), so rarely tried poses keep being tried (0 = none).")] = None,
    rate_baseline: Annotated[Optional[float], typer.Option("--rate-baseline", help="Time costs reward: the learner sees each reward minus rho x the step's duration, rho the reward per second so far (a running average forgetting this fraction per step, never below 0), so a per-step learner maximises speed; level with the defaults on fresh data (docs/learning.md sections 15, 17) (0 = off).")] = None,
    speed_reward: Annotated[Optional[float], typer.Option("--speed-reward", help="Time beyond D seconds costs reward: the learner is paid reward x D / max(duration, D), so a step up to D long earns its reward and a longer one what D seconds at its speed would earn, and a per-step learner no longer prefers long slow steps; 0.05 is about the crawler's mean step (docs/learning.md sections 23, 24) (0 = off, the paper's) [default: 0.05].")] = None,
    flip_trials: Annotated[Optional[int], typer.Option("--flip-trials", help="Flip trials of N steps, after --flip-trials-after: one normal segment, then two trials, over and over; a trial always gives one state (drawn by its visits) one other pose, and the actor keeps the change if the trial earns over 10% more reward per second than the normal segment (or the last winning trial); only the model learns from trials; far below the defaults on the crawler (docs/learning.md section 21) (0 = none).")] = None,
    flip_trials_after: Annotated[Optional[float], typer.Option("--flip-trials-after", help="Robot-minutes the actor learns alone, settling in a gait, before the first flip trial [default: 5].")] = None,
    flip_trials_mode: Annotated[Optional[FlipTrialMode], typer.Option("--flip-trials-mode", help="Once flip trials begin, the actor goes on learning in the normal segments (learn) or stops and acts greedily, so baseline and trials compare deterministic tables (polish) [default: learn].")] = None,
    model_actor: Annotated[Optional[float], typer.Option("--model-actor", help="modelac: each step moves the actor in every state by this times the model's advantage Q - V (0 = only along the path, the paper's).")] = None,
    checkpoint_every: Annotated[Optional[int], typer.Option("--checkpoint-every", help="Steps between checkpoints [default: 1000].")] = None,
    episode_steps: Annotated[Optional[int], typer.Option("--episode-steps", help="Reset the robot every N steps, so the learner practises starting a gait; 0 = one episode (the paper's) [default: 1000].")] = None,
    reset_warmup: Annotated[Optional[int], typer.Option("--reset-warmup", help="Random poses commanded after each reset (from the second episode on, as evaluate's warm-up), so episodes start from varied postures; not logged or learned from (0 = none, the paper's) [default: 5].")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out from its last checkpoint and log, with its stored settings; with --steps N, extend it to N steps (a --temperature-end schedule then spans the new budget, so the extension is not the straight N-step run a constant temperature gives).")] = False,
    replay: Annotated[Optional[Path], typer.Option("--replay", help="Offline: feed this log's steps through the learner instead of a robot.")] = None,
    gui: GuiOpt = False,
    port: PortOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Learn a gait with a model-based actor-critic (or a baseline) on a robot, or offline.

    Per step: observe the state, sample a pose from the softmax actor, execute it, observe the
    reward (mm of forward travel) and next state, update the model, compute the TD error, update
    V by dynamic programming in the model, and move the actor along its eligibility trace.

    Examples:

        modelac train --robot crawler --method modelac --model runs/m13/model.h5 --steps 3000 --seed 0 --out runs/train-s0
        modelac train --resume --out runs/train-s0
        modelac train --replay runs/train-s0/log.h5 --method ac --out runs/replay-ac
    """
    from modelac_cli.pipeline.replay import replay as run_replay, replay_config
    from modelac_cli.pipeline.train import train as run_train, train_config

    given = {
        "method": method, "steps": steps, "minutes": minutes, "seed": seed,
        "model": str(model) if model else None, "init_policy": str(init_policy) if init_policy else None,
        "threshold": threshold, "untried": untried, "held_pose": held_pose, "alpha": alpha, "gamma": gamma, "lam": lam,
        "temperature": temperature, "beta": beta, "checkpoint_every": checkpoint_every, "episode_steps": episode_steps,
        "td_scale": td_scale, "entropy": entropy, "model_actor": model_actor, "gamma_per_s": gamma_per_s,
        "policies": policies, "segment_steps": segment_steps, "prob_floor": prob_floor, "share": share,
        "cull_after": cull_after, "draws": draws, "draw_minutes": draw_minutes, "draw_floor": draw_floor,
        "poses": str(poses) if poses else None, "count_bonus": count_bonus,
        "temperature_end": temperature_end, "temperature_from": temperature_from, "reset_warmup": reset_warmup, "rate_baseline": rate_baseline, "speed_reward": speed_reward,
        "flip_trials": flip_trials, "flip_trials_after": flip_trials_after, "flip_trials_mode": flip_trials_mode,
    }
    given = {k: v for k, v in given.items() if v is not None}
    flags = {"robot": robot, "freeze_states": freeze_states, "fresh_model": fresh_model, "draw_resets": draw_resets, "prev_pose": prev_pose}
    given.update({k: v for k, v in flags.items() if v})
    if prev_pose_bias is not None:
        given["prev_pose_bias"] = prev_pose_bias
    if resume or replay is not None:
        from modelac_cli.cli.train_options import check_resume_replay

        check_resume_replay(resume, replay is not None, config_file is not None, {**given, **({"preset": preset} if preset else {})})
    if replay is not None:
        config = replay_config(str(replay), {**given, "out": str(out)})
        with step_progress(f"replay {config.train.method}", 1) as progress:
            summary = run_replay(config, command_line=command_line(), on_progress=progress)
        _show(summary, json_out, f"replayed {replay} -> {out}")
        return
    if config_file is not None:
        from modelac_cli.pipeline.run_config import load_train_config

        config = load_train_config(config_file, preset=preset, out=str(out), gui=gui, port=port, **given)
    else:
        config = train_config(preset or "default", out=str(out), gui=gui, port=port, **given)
    with step_progress(f"train {config.method}", config.steps) as progress:
        summary = run_train(config, command_line=command_line(), on_progress=progress, resume=resume, extend_to=given.get("steps") if resume else None)
    _show(summary, json_out, f"trained {summary['method']} -> {out}")


@app.command()
def evaluate(
    snapshot: Annotated[str, typer.Argument(help="Snapshot with a policy (from plan or train), or the word random.")],
    robot: Annotated[Optional[RobotName], typer.Option("--robot", help=ROBOT_HELP + " [default: the snapshot's]", autocompletion=complete_robot)] = None,
    steps: Annotated[int, typer.Option("--steps", help="Decision steps per trial.")] = 500,
    trials: Annotated[int, typer.Option("--trials", help="Trials, each on a fresh robot with seed + k.")] = 5,
    seed: SeedOpt = 0,
    greedy: Annotated[Optional[bool], typer.Option("--greedy/--stochastic", help="Most probable action, or sample the softmax [default: greedy for plan and rnd-dp snapshots, stochastic for actor-critic ones].")] = None,
    warmup_steps: Annotated[int, typer.Option("--warmup-steps", help="Random poses before each trial, so trials start from different postures.")] = 5,
    held_pose: Annotated[HeldPose, typer.Option("--held-pose", help="exclude: never command the pose the robot already holds; allow: the policy as stored.")] = "exclude",
    port: PortOpt = None,
    video: VideoOpt = None,
    video_size: VideoSizeOpt = "240x180",
    video_fps: VideoFpsOpt = 10.0,
    video_every: VideoEveryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Forward speed of a stored policy: per trial and mean/min/max (mm/s of robot time).

    With --video, the first trial's measured steps (after the warm-up) are recorded.

    Example: modelac evaluate runs/train-s0/snapshot.h5 --robot crawler --steps 500 --json
    """
    from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate as run

    config = EvaluateConfig(snapshot=snapshot, robot=robot, steps=steps, trials=trials, seed=seed, greedy=greedy, warmup_steps=warmup_steps, held_pose=held_pose, port=port,
                            video=video_settings(video, video_size, video_fps, video_every))
    with step_progress("evaluate", steps * trials) as progress:
        summary = run(config, command_line=command_line(), on_progress=progress)
    if json_out:
        print_json(summary)
    else:
        out_console.print(key_value_table(f"evaluate {snapshot}", {k: v for k, v in summary.items() if k != "results"}))
