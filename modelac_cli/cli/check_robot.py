"""`modelac check-robot`."""

from __future__ import annotations

from typing import Annotated

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import ROBOT_HELP, JsonOpt, PosesOpt, SeedOpt, complete_robot

BUDGET = "Budgets (how long the check takes)"
VERDICT_STYLE = {"skip": "dim", "ok": "green", "warn": "yellow", "fail": "bold red"}


@app.command("check-robot")
def check_robot(
    robot: Annotated[str, typer.Argument(help=ROBOT_HELP, autocompletion=complete_robot)],
    poses: PosesOpt = None,
    seed: SeedOpt = 0,
    write: Annotated[bool, typer.Option("--write", help="Store the best cycle as best_gait.json in the robot folder (the reference speed of learning results).")] = False,
    json_out: JsonOpt = False,
    random_steps: Annotated[int, typer.Option("--random-steps", help="Uniform random poses for the falls, touch and step-end checks.", rich_help_panel=BUDGET)] = 1000,
    hold: Annotated[float, typer.Option("--hold", help="Robot seconds the start pose is held.", rich_help_panel=BUDGET)] = 2.0,
    max_length: Annotated[int, typer.Option("--max-length", help="Longest cycle of the gait screen, in poses (2..4).", rich_help_panel=BUDGET)] = 3,
    screen_steps: Annotated[int, typer.Option("--screen-steps", help="Decision steps every cycle is screened over.", rich_help_panel=BUDGET)] = 40,
    finalists: Annotated[int, typer.Option("--finalists", help="Fastest screened cycles measured again over --final-steps.", rich_help_panel=BUDGET)] = 5,
    final_steps: Annotated[int, typer.Option("--final-steps", help="Decision steps a finalist is measured over.", rich_help_panel=BUDGET)] = 200,
    jobs: Annotated[int, typer.Option("--jobs", help="Processes of the gait screen (the numbers do not depend on it).", rich_help_panel=BUDGET)] = 1,
) -> int:
    """Check that a robot folder describes a robot that can learn, and say what to change.

    Measures the robot in the simulator: joint directions (from the foot links), the start pose,
    falls of random poses, touch force and flicker, how steps end, a quick screen of 2- and 3-pose
    cycles and how much they turn. Each check gets ok, warn or fail, a one-line cause and the
    setting to change. Exit code 0 when nothing fails, 1 when something does; nothing is written
    into the folder unless --write.

    Example: modelac check-robot ./robots/mybot
    """
    from rich.table import Table

    from modelac_cli.cli.render import out_console, print_json, step_progress
    from modelac_cli.pipeline.robot_check.check import CheckConfig, check_robot as run, exit_code

    config = CheckConfig(robot=robot, poses=str(poses) if poses else None, seed=seed, random_steps=random_steps, hold_s=hold,
                         max_length=max_length, screen_steps=screen_steps, finalists=finalists, final_steps=final_steps, jobs=jobs, write=write)
    with step_progress("check-robot", 1) as progress:
        result = run(config, command_line=command_line(), on_progress=progress)
    if json_out:
        print_json(result)
        return exit_code(result)
    table = Table(title=f"check-robot {result['robot']} ({result['folder']}): {result['verdict']}", title_justify="left")
    for column in ("check", "verdict", "cause", "setting to change"):
        table.add_column(column, overflow="fold")
    for f in result["checks"]:
        style = VERDICT_STYLE[f["verdict"]]
        table.add_row(f["check"], f"[{style}]{f['verdict']}[/{style}]", f["cause"], f["setting"])
    out_console.print(table)
    gait = next(f for f in result["checks"] if f["check"] == "gait screen")["details"]
    if "best" not in gait:
        return exit_code(result)
    cycles = Table(title=f"best cycles ({gait['cycles_screened']} of 2..{gait['max_length']} poses screened over {gait['screen_steps']} steps)",
                   title_justify="left")
    for column in ("cycle", "poses", f"mm/s over {gait['final_steps']} steps", "body lengths/s", "turn deg/m", "falls"):
        cycles.add_column(column)
    for r in gait["best"]:
        cycles.add_row(f"cycle:{r['cycle']}", r["poses"], f"{r['speed_mm_s']:.1f}", f"{r['body_lengths_s']:.2f}", f"{r['turn_deg_per_m']:+.0f}", str(r["falls"]))
    out_console.print(cycles)
    if "wrote" in result:
        out_console.print(f"wrote {result['wrote']}")
    return exit_code(result)
