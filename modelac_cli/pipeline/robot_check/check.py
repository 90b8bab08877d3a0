"""`modelac check-robot`: does a robot folder describe a robot that can learn, and if not, what to change.

Like Gymnasium's `check_env` for an env author, for the author of a robot folder (docs/guide/robots.md).
The robot is loaded and measured in the simulator, and each check gives a verdict (ok, warn, fail),
a one-line cause and the setting of robot.toml (or poses.toml) to change:

    directions     per leg, u = 1 of the swing joint moves the foot backward and u = 1 of the lift
                   joint lifts it, measured from the foot link in the body's frame;
    start pose     the start pose stands: base height, tilt, every foot touching, still standing
                   after `hold_s` of holding it;
    falls          falls per 1000 uniform random poses, and the pose that falls most;
    touch force    a standing foot's normal force against touch_force_threshold_n;
    touch flicker  raw touch bits that flip back within the debounce window, and how short the
                   steps that end by touch are;
    step ends      the share of end reasons over the random poses (timeouts or stalls: the joints
                   do not reach their targets);
    gait screen    every cycle of 2..max_length poses over `screen_steps`, the best `finalists`
                   over `final_steps`: a first reference speed (bench/best_gait.py is the full one);
    turning        how far the best cycles turn per metre, and which setting addresses it.

Deterministic for a seed: the physics is, and the random poses come from a generator of the seed.
Nothing is written unless `write` (then the best cycle goes to the folder's best_gait.json).
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import N_TOUCH, RobotSpec, load_robot
from modelac_cli.tasks import FORWARD
from modelac_cli.errors import InputError
from modelac_cli.pipeline.robot_check import probes
from modelac_cli.pipeline.robot_check.gait_search import CycleRun, cycles, run_cycle
from modelac_cli.pipeline.rollout import ProgressFn
from modelac_cli.store.atomic import write_text_atomic

VERDICTS = ("skip", "ok", "warn", "fail")
"""In rising order of severity; "skip": not measured (the start pose falls, so nothing that moves from it can be)."""
CHECKS = ("directions", "start pose", "falls", "touch force", "touch flicker", "step ends", "gait screen", "turning")
LEGS = ("FL", "FR", "BL", "BR")

MIN_FOOT_TRAVEL_MM = 5.0
"""A joint whose full range moves its foot less than this (mm) in the wanted direction moves it too little to tell."""
TILT_WARN_DEG = 20.0
"""A start pose tilted more than this stands, but leans."""
FALLS_WARN, FALLS_FAIL = 5.0, 50.0
"""Falls per 1000 random poses above which the check warns, fails."""
TOUCH_HIGH_SHARE, TOUCH_LOW_SHARE = 0.7, 0.01
"""touch_force_threshold_n above this share of the lightest standing foot's force (it reads lifted
when the weight shifts), or below this share of the mean standing force (contact noise reads as touch): warn."""
ESCAPED_SHARE_WARN = 0.3
"""Share of raw touch changes that pass the debounce window and flip back within a second one, above which it warns."""
SHORT_STEPS_WARN, SHORT_STEPS_FAIL = 0.2, 0.5
"""Share of random steps ending by timeout or stall above which the check warns, fails."""
GAIT_WARN_BODY_LENGTHS_S = 0.25
"""Best screened cycle slower than this many body lengths per second: warn."""
TURN_WARN_DEG_PER_M = 30.0
"""Best cycles turning more than this (degrees per metre walked): warn."""


@dataclass(frozen=True)
class CheckConfig:
    """Settings of one `check-robot` run (its budgets decide how long it takes)."""

    robot: str = "crawler"
    """Robot: a name under robots/ or the path of a robot folder (docs/guide/robots.md)."""
    poses: str | None = None
    """Poses file in place of the robot folder's poses.toml; None: the folder's."""
    seed: int = 0
    """Seed of the random poses (the physics is deterministic)."""
    random_steps: int = 1000
    """Uniform random poses for the falls, touch and step-end checks."""
    hold_s: float = 2.0
    """Robot seconds the start pose is held (start pose and touch force checks)."""
    max_length: int = 3
    """Longest cycle of the gait screen (poses): 2 and 3 screen 140 cycles of 8 poses, 4 screens 728."""
    screen_steps: int = 40
    """Decision steps every cycle is screened over."""
    finalists: int = 5
    """Fastest screened cycles measured again over final_steps."""
    final_steps: int = 200
    """Decision steps a finalist is measured over (the speed best_gait.json records)."""
    jobs: int = 1
    """Processes of the gait screen (results do not depend on it)."""
    write: bool = False
    """Store the best cycle as best_gait.json in the robot folder (the reference speed of learning results)."""


def check_config(config: CheckConfig) -> None:
    checks.seed(config.seed)
    checks.integer("--random-steps", config.random_steps, low=1)
    checks.number("--hold", config.hold_s, above=0)
    checks.integer("--max-length", config.max_length, low=2, high=4)
    checks.integer("--screen-steps", config.screen_steps, low=1)
    checks.integer("--finalists", config.finalists, low=1)
    checks.integer("--final-steps", config.final_steps, low=1)
    checks.integer("--jobs", config.jobs, low=1)


def finding(check: str, verdict: str, cause: str, setting: str = "", **details) -> dict:
    """One check's result: its verdict, the cause in one line, the setting to change ("" when none)."""
    assert verdict in VERDICTS and check in CHECKS
    return {"check": check, "verdict": verdict, "cause": cause, "setting": setting, "details": details}


def worst(verdicts) -> str:
    return max(verdicts, key=VERDICTS.index, default="ok")


# ------------------------------------------------------------------ verdicts


def judge_directions(spec: RobotSpec, travel: np.ndarray) -> dict:
    """travel: (J, 3) mm of foot motion in the body frame per joint from u=low to u=high."""
    per_leg = spec.n_joints // N_TOUCH
    names = spec.joint_names
    lift = per_leg - 1
    others = [s for s in range(per_leg) if s != lift]
    swing = max(others, key=lambda s: float(np.mean(np.abs(travel[s::per_leg, 0])))) if others else None
    problems, weak = [], []
    for k, leg in enumerate(LEGS):
        j = k * per_leg + lift
        dz = travel[j, 2]
        if dz < -MIN_FOOT_TRAVEL_MM:
            problems.append((names[j], f"u=1 of {names[j]} ({leg}) lowers the foot ({dz:+.0f} mm)"))
        elif dz < MIN_FOOT_TRAVEL_MM:
            weak.append(f"{names[j]} ({leg}) lifts the foot {dz:+.0f} mm")
        if swing is not None:
            j = k * per_leg + swing
            dx = travel[j, 0]
            if dx > MIN_FOOT_TRAVEL_MM:
                problems.append((names[j], f"u=1 of {names[j]} ({leg}) swings the foot forward ({dx:+.0f} mm)"))
            elif dx > -MIN_FOOT_TRAVEL_MM:
                weak.append(f"{names[j]} ({leg}) swings the foot {dx:+.0f} mm")
    for s in others:  # e.g. abduction: the same meaning on every leg (outward or inward for u=1)
        if s == swing:
            continue
        side = np.array([1.0, -1.0, 1.0, -1.0])
        outward = travel[s::per_leg, 1] * side
        if np.any(outward > MIN_FOOT_TRAVEL_MM) and np.any(outward < -MIN_FOOT_TRAVEL_MM):
            # the odd legs are the minority; on a tie, those where u = 1 moves the foot inward (the A1's rule: u = 1 spreads the leg)
            majority = 1.0 if np.sum(outward > 0) >= np.sum(outward < 0) else -1.0
            odd = [names[k * per_leg + s] for k in range(N_TOUCH) if np.sign(outward[k]) != majority]
            problems.append((odd[0], f"u=1 of {', '.join(odd)} moves the foot {'inward' if majority > 0 else 'outward'}, unlike the other legs"))
    details = {"foot_travel_mm": {names[j]: [round(float(v), 1) for v in travel[j]] for j in range(spec.n_joints)},
               "swing_joints": [names[k * per_leg + swing] for k in range(N_TOUCH)] if swing is not None else [],
               "lift_joints": [names[k * per_leg + lift] for k in range(N_TOUCH)]}
    if problems:
        joints = ", ".join(dict.fromkeys(j for j, _ in problems))
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        return finding("directions", "fail", problems[0][1] + more, f"[joints] u0/u1 of {joints}: swap them (or negate both)", **details)
    if weak:
        return finding("directions", "warn", f"{weak[0]}: too little to tell the direction", "[joints] u0/u1 (a wider range)", **details)
    return finding("directions", "ok", "on every leg u=1 of the swing joint moves the foot backward and u=1 of the lift joint lifts it", **details)


def judge_stance(spec: RobotSpec, st: probes.Stance) -> dict:
    details = {"height_m": round(st.height_m, 4), "tilt_deg": round(st.tilt_deg, 2), "touching": st.touching.astype(int).tolist(),
               "held_s": round(st.held_s, 3), "end_height_m": round(st.end_height_m, 4), "end_tilt_deg": round(st.end_tilt_deg, 2),
               "end_touching": st.end_touching.astype(int).tolist()}
    setting = "[physics] start_u, start_height_m"
    if st.fallen:
        when = f"after {st.fallen_after_s:.2f} s of holding it" if st.fallen_after_s else "at reset"
        return finding("start pose", "fail", f"the start pose counts as fallen {when} (base at {st.end_height_m:.3f} m, tilted {st.end_tilt_deg:.0f} deg; "
                       f"fallen below {spec.step.fallen_below_m} m or beyond {spec.step.fallen_tilt_deg:g} deg)", setting, **details)
    lifted = [LEGS[k] for k in range(N_TOUCH) if not st.end_touching[k]]
    if lifted:
        return finding("start pose", "warn", f"{', '.join(lifted)} {'does' if len(lifted) == 1 else 'do'} not touch the ground in the start pose",
                       "[physics] start_u (or touch_force_threshold_n)", **details)
    if st.end_tilt_deg > TILT_WARN_DEG:
        return finding("start pose", "warn", f"the start pose leans {st.end_tilt_deg:.0f} deg", setting, **details)
    return finding("start pose", "ok", f"stands at {st.end_height_m:.3f} m, tilted {st.end_tilt_deg:.1f} deg, every foot touching, for {st.held_s:.1f} s", **details)


def judge_falls(spec: RobotSpec, run: probes.RandomRun) -> dict:
    n_falls = sum(run.falls.values())
    per_1000 = 1000.0 * n_falls / run.steps
    rate = {spec.poses.names[a]: round(run.falls.get(a, 0) / c, 3) for a, c in sorted(run.commanded.items()) if c}
    details = {"falls": n_falls, "steps": run.steps, "falls_per_1000": round(per_1000, 2), "fall_share_per_pose": rate}
    text = f"{n_falls} falls in {run.steps} random poses ({per_1000:.1f} per 1000)"
    if n_falls:
        pose = max(rate, key=rate.get)
        text += f", most after pose {pose!r} ({rate[pose]:.0%} of its steps)"
    if per_1000 >= FALLS_WARN:
        verdict = "fail" if per_1000 >= FALLS_FAIL else "warn"
        return finding("falls", verdict, text, "poses.toml (the pose that falls), [physics] max_velocity, [joints] u0/u1 (narrower ranges)", **details)
    return finding("falls", "ok", text, **details)


def judge_touch_force(spec: RobotSpec, st: probes.Stance) -> dict:
    th = spec.physics.touch_force_threshold_n
    forces = st.forces_n
    details = {"standing_force_n": [round(float(f), 3) for f in forces], "touch_force_threshold_n": th}
    setting = "[physics] touch_force_threshold_n"
    loaded = np.flatnonzero(forces > 0.0)
    if not len(loaded):
        return finding("touch force", "fail", "no foot carries weight in the start pose", "[physics] start_u, foot_links", **details)
    k = int(loaded[np.argmin(forces[loaded])])
    f_min, f_mean = float(forces[k]), float(np.mean(forces[loaded]))
    suggest = f"about {f_min / 3:.3g} N"
    if th >= f_min:
        return finding("touch force", "fail", f"touch_force_threshold_n = {th:g} N is above the {f_min:.3g} N a standing {LEGS[k]} foot carries: "
                       "it never reads as touching", f"{setting} ({suggest})", **details)
    if th > TOUCH_HIGH_SHARE * f_min:
        return finding("touch force", "warn", f"touch_force_threshold_n = {th:g} N is close to the {f_min:.3g} N a standing {LEGS[k]} foot carries: "
                       "it reads lifted when the weight shifts", f"{setting} ({suggest})", **details)
    if th < TOUCH_LOW_SHARE * f_mean:
        return finding("touch force", "warn", f"touch_force_threshold_n = {th:g} N is under {TOUCH_LOW_SHARE:.0%} of the {f_mean:.3g} N a standing foot carries: "
                       "contact noise reads as touch", f"{setting} ({suggest})", **details)
    return finding("touch force", "ok", f"threshold {th:g} N against {f_min:.3g}..{float(np.max(forces)):.3g} N on a standing foot", **details)


def judge_flicker(spec: RobotSpec, run: probes.RandomRun) -> dict:
    debounce = spec.step.debounce_substeps
    foot_s = N_TOUCH * run.robot_time_s
    changes = int(run.raw_changes.sum())
    filtered, escaped = int(run.flicker_filtered.sum()), int(run.flicker_escaped.sum())
    escaped_share = escaped / changes if changes else 0.0
    median = float(np.median(run.touch_substeps)) if run.touch_substeps else float("nan")
    details = {"raw_changes": changes, "flickers_within_debounce": filtered, "flickers_past_debounce": escaped,
               "flickers_per_foot_s": round(filtered / foot_s, 2) if foot_s else 0.0, "escaped_share": round(escaped_share, 3),
               "touch_step_median_substeps": median, "debounce_substeps": debounce}
    text = (f"raw touch flips back within the {debounce}-substep debounce window {filtered / foot_s if foot_s else 0:.1f} times per foot-second; "
            f"{escaped_share:.0%} of changes pass it and flip back within a second window; touch steps last {median:g} substeps (median)")
    setting = "[step] debounce_substeps (or [physics] touch_force_threshold_n)"
    if escaped_share > ESCAPED_SHARE_WARN or (run.touch_substeps and median <= debounce):
        return finding("touch flicker", "warn", "contact chatters past the debounce: " + text, setting, **details)
    return finding("touch flicker", "ok", text, **details)


def judge_step_ends(spec: RobotSpec, run: probes.RandomRun) -> dict:
    ends = run.end_reasons
    n = max(1, sum(ends.values()))
    shares = {k: round(v / n, 3) for k, v in ends.items()}
    short = (ends.get("timeout", 0) + ends.get("stall", 0)) / n
    details = {"end_reasons": ends, "shares": shares, "mean_step_s": round(run.robot_time_s / n, 4)}
    text = ", ".join(f"{k} {v:.0%}" for k, v in shares.items() if v)
    if short >= SHORT_STEPS_WARN:
        err = run.short_error_rad
        j = int(np.nanargmax(err))
        details["mean_error_rad_at_timeout_or_stall"] = {spec.joint_names[i]: round(float(e), 4) for i, e in enumerate(err)}
        tol = spec.step.tolerance_rad
        if err[j] <= 2.0 * tol:
            why, setting = (f"the joints end within {err[j]:.3f} rad of their targets, tolerance_rad = {tol:g} is too tight",
                            "[step] tolerance_rad")
        elif ends.get("timeout", 0) >= ends.get("stall", 0):
            why, setting = (f"the joints are still on their way when timeout_s = {spec.step.timeout_s:g} s ends the step "
                            f"({spec.joint_names[j]} {err[j]:.2f} rad short)", "[physics] position_gain, max_velocity, motor_force_n (or [step] timeout_s)")
        else:
            why, setting = (f"the joints stop short of their targets ({spec.joint_names[j]} {err[j]:.2f} rad): blocked or too weak",
                            "[physics] motor_force_n, position_gain (or [joints] u0/u1 within reach)")
        verdict = "fail" if short >= SHORT_STEPS_FAIL else "warn"
        return finding("step ends", verdict, f"{short:.0%} of random steps time out or stall ({text}): {why}", setting, **details)
    return finding("step ends", "ok", text, **details)


def judge_gait(spec: RobotSpec, finals: list[CycleRun], random_speed: float, n_cycles: int, config: CheckConfig) -> dict:
    best = finals[0]
    bl = spec.physics.body_length_m
    names = spec.poses.names
    details = {"cycles_screened": n_cycles, "max_length": config.max_length, "screen_steps": config.screen_steps,
               "final_steps": config.final_steps, "random_speed_mm_s": round(random_speed, 2),
               "best": [dict(r.as_dict(), poses=" > ".join(names[i] for i in r.cycle), body_lengths_s=round(r.speed_mm_s / 1000.0 / bl, 3)) for r in finals]}
    reference = spec.folder / "best_gait.json" if spec.folder else None
    if reference is not None and reference.is_file():
        try:
            details["best_gait_json"] = json.loads(reference.read_text())
        except (OSError, ValueError):
            pass
    cycle = ",".join(map(str, best.cycle))
    text = f"best cycle:{cycle} ({' > '.join(names[i] for i in best.cycle)}) {best.speed_mm_s:.0f} mm/s = {best.speed_mm_s / 1000.0 / bl:.2f} body lengths/s over {best.steps} steps (random poses {random_speed:+.0f} mm/s)"
    setting = "poses.toml (a swing/stance pair per leg group), [physics] motor_force_n, max_velocity"
    if best.speed_mm_s <= max(0.0, abs(random_speed)):
        return finding("gait screen", "fail", f"no cycle of 2..{config.max_length} poses walks forward faster than random poses: {text}", setting, **details)
    if best.speed_mm_s < GAIT_WARN_BODY_LENGTHS_S * 1000.0 * bl:
        return finding("gait screen", "warn", f"slow: {text}", setting, **details)
    if 1000.0 * best.falls / best.steps >= FALLS_FAIL:
        steady = next((r for r in finals if 1000.0 * r.falls / r.steps < FALLS_WARN), None)
        other = (f"; the fastest that does not: cycle:{','.join(map(str, steady.cycle))} {steady.speed_mm_s:.0f} mm/s" if steady
                 else "; every finalist falls")
        return finding("gait screen", "warn", f"the best cycle walks by falling, {best.falls} falls in its {best.steps} steps (a reset each): {text}{other}",
                       "poses.toml (the pose the cycle hops or tips in), [joints] u0/u1 (narrower ranges)", **details)
    return finding("gait screen", "ok", text, **details)


def judge_turning(spec: RobotSpec, finals: list[CycleRun]) -> dict:
    top = finals[: min(3, len(finals))]
    turns = [r.turn_deg_per_m for r in top]
    details = {"turn_deg_per_m": {",".join(map(str, r.cycle)): round(r.turn_deg_per_m, 1) for r in top},
               "frame": spec.reward.frame, "turn_penalty_mm_per_rad": spec.reward.turn_penalty_mm_per_rad,
               "net_turn_penalty_mm_per_rad": spec.reward.net_turn_penalty_mm_per_rad, "start_yaw_deg": spec.physics.start_yaw_deg}
    worst_turn = max(turns, key=abs)
    text = f"the best cycles turn {', '.join(f'{t:+.0f}' for t in turns)} deg per metre walked (left positive)"
    if abs(worst_turn) <= TURN_WARN_DEG_PER_M:
        return finding("turning", "ok", text, **details)
    reward = spec.reward
    if reward.frame == "reset" and not (reward.turn_penalty_mm_per_rad or reward.net_turn_penalty_mm_per_rad):
        setting = '[reward] net_turn_penalty_mm_per_rad (turns cost reward), or frame = "step"'
    elif not reward.net_turn_penalty_mm_per_rad:
        setting = "[reward] net_turn_penalty_mm_per_rad (a lasting turn pays, a gait's wobble does not)"
    else:
        setting = "[physics] start_yaw_deg = 45 (the floor's preferred headings are the world's diagonals)"
    return finding("turning", "warn", f"{text}: a gait drifts off its heading", setting, **details)


# ------------------------------------------------------------------ the run


_worker = None
"""The gait screen's robot in a worker process."""


def _worker_open(spec: RobotSpec, seed: int) -> None:
    global _worker
    _worker = open_robot(spec, seed=seed)


def _worker_cycle(job: tuple[tuple[int, ...], int, int]) -> CycleRun:
    cycle, steps, seed = job
    return run_cycle(_worker, cycle, steps, seed=seed)


def _run_cycles(robot, spec: RobotSpec, jobs: list, n_jobs: int, on_cycle) -> list[CycleRun]:
    """run_cycle of every (cycle, steps, seed) job, in order; on_cycle(run) after each."""
    out = []
    if n_jobs <= 1 or len(jobs) < 2:
        for cycle, steps, seed in jobs:
            out.append(run_cycle(robot, cycle, steps, seed=seed))
            on_cycle(out[-1])
        return out
    with ProcessPoolExecutor(n_jobs, initializer=_worker_open, initargs=(spec, jobs[0][2])) as pool:
        for run in pool.map(_worker_cycle, jobs, chunksize=2):
            out.append(run)
            on_cycle(run)
    return out


def _motion_checks(robot, spec: RobotSpec, st: probes.Stance, config: CheckConfig, candidates: list, n_final: int, done: dict,
                   report, findings: dict) -> list[CycleRun]:
    """The checks that move the robot away from its start pose (random poses, then the gait
    screen), into `findings`; returns the finalists, fastest first."""

    def on_random(info: dict) -> None:
        done["robot_time_s"] = info["robot_time_s"]
        report("random poses", extra=f"{info['speed_mm_s']:+.0f} mm/s")

    run = probes.random_run(robot, spec, steps=config.random_steps, seed=config.seed, on_step=on_random)
    findings.update({"falls": judge_falls(spec, run), "touch force": judge_touch_force(spec, st), "touch flicker": judge_flicker(spec, run),
                     "step ends": judge_step_ends(spec, run)})

    def on_cycle(stage: str):
        def tick(r: CycleRun) -> None:
            done["robot_time_s"] += r.robot_time_s
            done["best"] = r.speed_mm_s if done["best"] is None else max(done["best"], r.speed_mm_s)
            report(stage, r.steps, f"cycle:{','.join(map(str, r.cycle))} {r.speed_mm_s:+.0f} mm/s")
        return tick

    screened = _run_cycles(robot, spec, [(c, config.screen_steps, config.seed) for c in candidates], config.jobs, on_cycle("gait screen"))
    order = sorted(range(len(screened)), key=lambda i: -screened[i].speed_mm_s)
    done["best"] = None
    finals = _run_cycles(robot, spec, [(screened[i].cycle, config.final_steps, config.seed) for i in order[:n_final]], config.jobs,
                         on_cycle("finalists"))
    finals.sort(key=lambda r: -r.speed_mm_s)
    findings["gait screen"] = judge_gait(spec, finals, run.speed_mm_s, len(candidates), config)
    findings["turning"] = judge_turning(spec, finals)
    return finals


def check_robot(config: CheckConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    """Measure the robot and judge it. Returns {robot, folder, seed, verdict, checks: [finding...],
    wall_time_s} and, with `write`, the path of the best_gait.json written."""
    check_config(config)
    # its measures are of forward walking (speeds, turning, best_gait.json), whatever task robot.toml pays for
    spec = load_robot(config.robot, Path(config.poses) if config.poses else None).with_task(FORWARD)
    if spec.backend != "pybullet":
        sim = spec.serial.emulator.sim_robot if spec.serial is not None else "a simulated robot"
        raise InputError(f"check-robot measures a robot in the simulator; robot {spec.name!r} is a {spec.backend} robot "
                         f"(check the robot its emulator simulates: modelac check-robot {sim})")
    started = time.perf_counter()
    candidates = cycles(spec.poses.n_actions, config.max_length)
    n_final = min(config.finalists, len(candidates))
    total = (spec.n_joints * 2 * probes.DIRECTION_STEPS + config.random_steps + len(candidates) * config.screen_steps
             + n_final * config.final_steps)
    done = {"steps": 0, "robot_time_s": 0.0, "best": None}

    def report(stage: str, steps: int = 1, extra: str = "") -> None:
        done["steps"] += steps
        if on_progress is not None:
            on_progress({"done": min(done["steps"], total), "total": total, "robot_time_s": done["robot_time_s"],
                         "speed_mm_s": done["best"] or 0.0, "description": stage, "extra": extra})

    findings = {}
    robot = open_robot(spec, seed=config.seed)
    try:
        st = probes.stance(robot, spec, hold_s=config.hold_s, seed=config.seed, tick=lambda: report("start pose", 0))
        findings["start pose"] = judge_stance(spec, st)
        margin = spec.poses.margin
        travel = probes.foot_travel(robot, spec, low=margin, high=1.0 - margin, seed=config.seed, tick=lambda: report("joint directions"))
        findings["directions"] = judge_directions(spec, travel)
        finals = []
        if st.fallen:  # every random pose and every cycle would start from a fall
            for name in CHECKS:
                findings.setdefault(name, finding(name, "skip", "not measured: the start pose falls", "[physics] start_u, start_height_m"))
        else:
            finals = _motion_checks(robot, spec, st, config, candidates, n_final, done, report, findings)
    finally:
        robot.close()
    findings = [findings[name] for name in CHECKS]
    result = {"robot": spec.name, "folder": str(spec.folder), "seed": config.seed, "verdict": worst(f["verdict"] for f in findings),
              "checks": findings, "config": asdict(config), "wall_time_s": round(time.perf_counter() - started, 3)}
    if config.write and finals:
        result["wrote"] = str(write_reference(spec, finals[0], len(candidates), config, command_line))
    return result


def write_reference(spec: RobotSpec, best: CycleRun, n_cycles: int, config: CheckConfig, command_line: str) -> Path:
    """The best cycle as the folder's best_gait.json (bench/best_gait.py's record), written whole."""
    path = spec.folder / "best_gait.json"
    record = {"robot": spec.name, "cycle": ",".join(map(str, best.cycle)), "speed_mm_s": round(best.speed_mm_s, 2), "steps": best.steps,
              "robot_time_s": round(best.robot_time_s, 3), "seed": config.seed, "cycles_searched": n_cycles, "max_length": config.max_length,
              "screen_steps": config.screen_steps, "command": command_line,
              "note": "forward speed of the open-loop cycle from the reset posture, from modelac check-robot's quick screen "
                      "(bench/best_gait.py searches cycles of up to 4 poses); modelac experiment divides speeds by it"}
    write_text_atomic(path, json.dumps(record, indent=1) + "\n")
    return path


def exit_code(result: dict) -> int:
    """0 when no check failed, 1 when one did."""
    return 1 if result["verdict"] == "fail" else 0


__all__ = ["CHECKS", "VERDICTS", "CheckConfig", "check_robot", "exit_code"]
