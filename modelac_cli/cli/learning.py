"""`modelac fit-model`, `plan`, `train` and `evaluate`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import ROBOT_HELP, force_option, task_option, complete_robot, HeldPose, JsonOpt, PortOpt, RobotName, SeedOpt, Untried, VideoEveryOpt, VideoFpsOpt, VideoOpt, VideoSizeOpt, video_settings
from modelac_cli.cli.render import key_value_table, out_console, print_json, step_progress

CONSERVATIVE_PENALTY = 20.0
"""plan's default --penalty (pipeline/plan.py's), spelled here so that --help loads no numpy (test_conventions checks)."""
FOLLOW_LAST = 0.25
"""plan's default --follow-last (pipeline/plan.py's), spelled here for the same reason."""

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
    force: force_option("the snapshot (--out)") = False,
    prev_pose: Annotated[bool, typer.Option("--prev-pose", help="States are the points times the pose commanded last, as train --prev-pose(-bias) counts them (A + 1 states per point), so a plan can follow a cycle of poses (docs/guide/offline.md).")] = False,
    task: task_option("the task the logs were paid for; another is relabelled from their body poses") = None,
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
                       prev_pose=prev_pose, task=task, force=force)
    _show(run(config, command_line=command_line()), json_out, f"model -> {out}")


@app.command()
def plan(
    model: Annotated[Path, typer.Argument(help="Snapshot with a model (from fit-model, split or train).")],
    out: Annotated[Path, typer.Option("--out", help="Snapshot to write: the model plus V*, Q* and actor parameters.")],
    gamma: Annotated[float, typer.Option("--gamma", help="Discount per decision step.")] = 0.9,
    temperature: Annotated[float, typer.Option("--temperature", help="Softmax temperature of the written actor.")] = 1.0,
    greedy_prob: Annotated[float, typer.Option("--greedy-prob", help="Probability the written actor gives each state's planned action.")] = 0.7,
    untried: Annotated[Optional[Untried], typer.Option("--untried", help="Override the model's rule for untried pairs.")] = None,
    force: force_option("the snapshot (--out)") = False,
    conservative: Annotated[bool, typer.Option("--conservative", help="Plan only on what the logged data support: untried pairs are never chosen, each pair's reward is lowered by --penalty / sqrt(its visits), states without a supported action are halts of value 0; prints per state the visits and supported actions it stands on (docs/guide/offline.md).", rich_help_panel="Conservative planning")] = False,
    penalty: Annotated[float, typer.Option("--penalty", help="With --conservative: uncertainty penalty K in reward units per step (mm): a pair seen N times loses K / sqrt(N).", rich_help_panel="Conservative planning")] = CONSERVATIVE_PENALTY,
    min_visits: Annotated[int, typer.Option("--min-visits", help="With --conservative: a pair needs this many logged visits to be chosen.", rich_help_panel="Conservative planning")] = 1,
    min_share: Annotated[float, typer.Option("--min-share", help="With --conservative: ... and the logged behaviour must have taken it in at least this share of its state's visits (0 = any).", rich_help_panel="Conservative planning")] = 0.0,
    speed_reward: Annotated[float, typer.Option("--speed-reward", help="With --conservative: plan on each step's reward times D / max(its duration, D) (D in s), the reward train --speed-reward pays its learner, so slow steps stop paying (0 = the reward as logged).", rich_help_panel="Conservative planning")] = 0.0,
    follow: Annotated[Optional[Path], typer.Option("--follow", help="With --conservative: a log of the model's robot (the train run's log.h5) whose behaviour the plan keeps: in every state it visited, the action its last visits there took most often; the plan elsewhere. The way to a policy from a training run's log (docs/guide/offline.md).", rich_help_panel="Conservative planning")] = None,
    follow_last: Annotated[float, typer.Option("--follow-last", help="With --follow: the share of each state's visits, its last, that are followed.", rich_help_panel="Conservative planning")] = FOLLOW_LAST,
    task: task_option("the model's; another is refused: fit-model --task relabels logs") = None,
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
                        speed_reward=speed_reward, force=force, task=task, follow=None if follow is None else str(follow), follow_last=follow_last)
    summary = run(config, command_line=command_line())
    if conservative and not json_out:
        _show_support(summary)
    _show(summary, json_out, f"plan -> {out}")


def _show_support(summary: dict) -> None:
    """plan --conservative: per state the data it stands on and what the plan does there."""
    from rich.table import Table

    table = Table(title="data per state (halt: no supported action, the plan makes no promise there)", title_justify="left")
    follow = "follow" in summary
    for column in ("state", "visits", "supported actions (visits)") + (("followed steps",) if follow else ()) + ("action", "V", "penalty"):
        table.add_column(column, justify="left" if column.startswith("supported") else "right")
    for row in summary["states"]:
        supported = " ".join(f"{a}({n})" for a, n in zip(row["supported"], row["supported_visits"])) or "-"
        action = "halt" if row["action"] is None else str(row["action"])
        followed = (str(row["followed_steps"]),) if follow else ()
        table.add_row(str(row["state"]), str(row["visits"]), supported, *followed, action, f"{row['V']:.1f}", f"{row['penalty']:.2f}")
    out_console.print(table)


TRAIN_HELP = """Learn a gait with a model-based actor-critic (or a baseline) on a robot, or offline.

Per step: observe the state, sample a pose from the softmax actor, execute it, observe the reward
(mm of forward travel) and next state, update the model and the critic, and move the actor along
its eligibility trace. Every setting is also a key of a --config file; the research variants are
options of `modelac lab train`.

Examples:

    modelac train --robot crawler --minutes 15 --seed 0 --out runs/train-s0

    modelac train --resume --out runs/train-s0 --minutes 20

    modelac train --replay runs/train-s0/log.h5 --method modelac --out runs/replay
"""


STEPS_UNDER_MINUTES = 10**8
"""train's step budget when --minutes is given and --steps is not: the minutes end the run (the
default 3000 steps would end a 15-minute crawler run after about 3 minutes)."""


def run_train_command(*, out, config=None, resume=False, replay=None, json=False, **options) -> None:
    """The body of `train` and `lab train`: settings from the options given, then one pipeline call."""
    from modelac_cli.cli.train_command import given_settings
    from modelac_cli.pipeline.train.loop import train as run_train, train_config
    from modelac_cli.pipeline.train.replay import replay as run_replay, replay_config

    given = given_settings(options)
    preset, gui, port = given.pop("preset", None), given.pop("gui", False), given.pop("port", None)
    if "minutes" in given and "steps" not in given and not resume and replay is None and config is None:
        given["steps"] = STEPS_UNDER_MINUTES  # the robot-time budget alone ends the run
    if resume or replay is not None:
        from modelac_cli.cli.train_options import check_resume_replay

        check_resume_replay(resume, replay is not None, config is not None, {**given, **({"preset": preset} if preset else {})})
    if replay is not None:
        settings = replay_config(str(replay), {**given, "out": str(out)})
        with step_progress(f"replay {settings.train.method}", 1) as progress:
            summary = run_replay(settings, command_line=command_line(), on_progress=progress)
        _show(summary, json, f"replayed {replay} -> {out}")
        return
    if config is not None:
        from modelac_cli.pipeline.train.run_config import load_train_config

        settings = load_train_config(config, preset=preset, out=str(out), gui=gui, port=port, **given)
    else:
        settings = train_config(preset or "default", out=str(out), gui=gui, port=port, **given)
    with step_progress(f"train {settings.method}", settings.steps) as progress:
        summary = run_train(settings, command_line=command_line(), on_progress=progress, resume=resume,
                            budgets={k: given[k] for k in ("steps", "minutes") if k in given} if resume else None)
    _show(summary, json, f"trained {summary['method']} -> {out}")


def _register_train() -> None:
    from modelac_cli.cli.train_command import PRODUCT, make_command

    app.command("train", help=TRAIN_HELP)(make_command(run_train_command, PRODUCT))


_register_train()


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
    force: force_option("the video (--video)") = False,
    task: task_option("the snapshot's task; robot.toml's for random") = None,
    json_out: JsonOpt = False,
) -> None:
    """Speed of a stored policy at its task: per trial and mean/min/max (forward speed in mm/s of
    robot time; backward speed in mm/s, a turn rate in deg/s: docs/guide/tasks.md).

    With --video, the first trial's measured steps (after the warm-up) are recorded.

    Example: modelac evaluate runs/train-s0/snapshot.h5 --robot crawler --steps 500 --json
    """
    from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate as run

    if snapshot == "random" and greedy is not None:
        from modelac_cli.errors import InputError

        raise InputError("--greedy and --stochastic choose how a snapshot's policy acts; the random policy has none")
    config = EvaluateConfig(snapshot=snapshot, robot=robot, steps=steps, trials=trials, seed=seed, greedy=greedy, warmup_steps=warmup_steps, held_pose=held_pose, port=port,
                            video=video_settings(video, video_size, video_fps, video_every), force=force, task=task)
    with step_progress("evaluate", steps * trials) as progress:
        summary = run(config, command_line=command_line(), on_progress=progress)
    if json_out:
        print_json(summary)
    else:
        out_console.print(key_value_table(f"evaluate {snapshot}", {k: v for k, v in summary.items() if k != "results"}))
