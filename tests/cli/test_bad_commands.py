"""Bad command lines across every subcommand (issue 14): each gives exit 2 with one stderr line
"modelac: error: ...", no traceback, no new file, and leaves its inputs as they were.

The commands run in-process through `modelac_cli.cli.main.main`, the console entry point, so the
exit-code mapping is the one users get. Placeholders in the command lines name fixture files:
{log} a 300-step log, {model} a fit-model snapshot, {plan} a plan of it, {dir} the fixture folder,
{hard_log} / {hard_model} hard links to the log and the model, {empty_log} a 0-step log, and edited
or damaged copies (see `files`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from tests.conftest import assert_one_line_error, run_modelac
from tests.h5data import write_random_log

CASE_TIMEOUT_S = 60

BAD = [
    # collect
    ("collect --seed -1 --out {dir}/n.h5", "--seed"),
    ("collect --seed 18446744073709551616 --out {dir}/n.h5", "--seed"),
    ("collect --seed 99999999999999999999999 --out {dir}/n.h5", "--seed"),
    ("collect --steps 0 --out {dir}/n.h5", "--steps"),
    ("collect --steps -5 --out {dir}/n.h5", "--steps"),
    ("collect --steps abc --out {dir}/n.h5", "--steps"),
    ("collect --episode-steps -1 --out {dir}/n.h5", "--episode-steps"),
    ("collect --out /proc/o.h5 --steps 3", "not writable"),
    ("collect --out {dir}/missing/o.h5 --steps 3", "does not exist"),
    ("collect --out {log} --steps 3", "already exists"),
    ("collect --out {dir} --steps 3", "folder"),
    ("collect --robot nosuch --out {dir}/n.h5", "nosuch"),
    ("collect --policy bogus --out {dir}/n.h5 --steps 3", "policy"),
    ("collect --policy cycle:99 --out {dir}/n.h5 --steps 3", "99"),
    ("collect --policy cycle: --out {dir}/n.h5 --steps 3", "cycle"),
    ("collect --append --out {dir}/n.h5 --steps 3", "--append"),
    ("collect --append --out {model} --steps 3", "snapshot"),
    ("collect --port /dev/null --out {dir}/n.h5 --steps 3", "--port"),
    ("collect --gui --out {dir}/n.h5 --steps 3", "--gui"),
    ("collect --robot real4leg --out {dir}/n.h5 --steps 3", "--port"),
    ("collect --bogus --out {dir}/n.h5", "--bogus"),
    # fit-model
    ("fit-model {log} --out {log}", "also an input"),
    ("fit-model {log} --out {hard_log}", "also an input"),
    ("fit-model {log} --out {dir}/./log.h5", "also an input"),
    ("fit-model {log} {empty_log} --out {log}", "also an input"),
    ("fit-model {log} --init {points} --out {points}", "also an input"),
    ("fit-model {log} --states 0 --out {dir}/n.h5", "--states"),
    ("fit-model {log} --threshold -1 --out {dir}/n.h5", "--threshold"),
    ("fit-model {log} --threshold nan --out {dir}/n.h5", "--threshold"),
    ("fit-model {log} --threshold inf --out {dir}/n.h5", "--threshold"),
    ("fit-model {log} --threshold 1 --states 5 --out {dir}/n.h5", "--states"),
    ("fit-model {log} --untried bogus --out {dir}/n.h5", "--untried"),
    ("fit-model {log} --adjust -1 --out {dir}/n.h5", "--adjust"),
    ("fit-model {log} --init {dir}/nosuch.toml --out {dir}/n.h5", "--init"),
    ("fit-model {model} --out {dir}/n.h5", "snapshot"),
    ("fit-model {dir}/nosuch.h5 --out {dir}/n.h5", "no such file"),
    ("fit-model {dir} --out {dir}/n.h5", "folder"),
    ("fit-model {empty_file} --out {dir}/n.h5", "empty"),
    ("fit-model {text_file} --out {dir}/n.h5", "not an HDF5"),
    ("fit-model {log} --out /proc/o.h5", "not writable"),
    ("fit-model {log} --out {dir}/missing/n.h5", "does not exist"),
    ("fit-model {log} --states 100000 --out {dir}/n.h5", "100000"),
    ("fit-model {truncated_log} --out {dir}/n.h5", "truncated_log"),
    ("fit-model {log_no_joint_names} --out {dir}/n.h5", "joint_names"),
    ("fit-model {log_obs_dim_text} --out {dir}/n.h5", "obs_dim"),
    ("fit-model {empty_log} --out {dir}/n.h5", "no steps"),
    ("fit-model --out {dir}/n.h5", "logs"),
    # split
    ("split {model} {log} --out {model}", "also an input"),
    ("split {model} {log} --out {log}", "also an input"),
    ("split {model} {log} --out {hard_model}", "also an input"),
    ("split {model} {log} --splits -1 --out {dir}/n.h5", "--splits"),
    ("split {model} {log} --folds 1 --out {dir}/n.h5", "--folds"),
    ("split {model} {log} --folds 100000 --out {dir}/n.h5", "--folds"),
    ("split {model} {log} --min-visits 0 --out {dir}/n.h5", "--min-visits"),
    ("split {model} {log} --score bogus --out {dir}/n.h5", "--score"),
    ("split {model} {log} --restarts 0 --out {dir}/n.h5", "--restarts"),
    ("split {model} {log} --smoothing 0 --out {dir}/n.h5", "--smoothing"),
    ("split {model} {log} --smoothing nan --out {dir}/n.h5", "--smoothing"),
    ("split {model} {log} --min-gain -1 --out {dir}/n.h5", "--min-gain"),
    ("split {model} {log} --min-gain inf --out {dir}/n.h5", "--min-gain"),
    ("split {model} {log} --seed -1 --out {dir}/n.h5", "--seed"),
    ("split {log} {log} --out {dir}/n.h5", "experience-log"),
    ("split {model} {model} --out {dir}/n.h5", "snapshot"),
    ("split {model_n_states_text} {log} --out {dir}/n.h5", "n_states"),
    # plan
    ("plan {model} --out {model}", "also an input"),
    ("plan {model} --out {hard_model}", "also an input"),
    ("plan {model} --greedy-prob 2 --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --greedy-prob nan --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --greedy-prob 0 --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --greedy-prob 0.01 --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --untried bogus --out {dir}/n.h5", "--untried"),
    ("plan {model} --gamma 1 --out {dir}/n.h5", "--gamma"),
    ("plan {model} --gamma -0.1 --out {dir}/n.h5", "--gamma"),
    ("plan {model} --temperature inf --out {dir}/n.h5", "--temperature"),
    ("plan {model} --temperature 0 --out {dir}/n.h5", "--temperature"),
    ("plan {log} --out {dir}/n.h5", "experience-log"),
    ("plan {model_n_states_text} --out {dir}/n.h5", "n_states"),
    ("plan {model_bad_json} --out {dir}/n.h5", "inputs"),
    # plan --conservative
    ("plan {model} --penalty 1 --out {dir}/n.h5", "add --conservative"),
    ("plan {model} --min-visits 3 --out {dir}/n.h5", "add --conservative"),
    ("plan {model} --conservative --untried self-loop --out {dir}/n.h5", "--untried"),
    ("plan {model} --conservative --penalty -1 --out {dir}/n.h5", "--penalty"),
    ("plan {model} --conservative --penalty nan --out {dir}/n.h5", "--penalty"),
    ("plan {model} --conservative --min-visits 0 --out {dir}/n.h5", "--min-visits"),
    ("plan {model} --conservative --min-share 1.5 --out {dir}/n.h5", "--min-share"),
    ("plan {model} --conservative --min-visits 100000 --out {dir}/n.h5", "support no policy"),
    ("plan {model_no_counts} --conservative --out {dir}/n.h5", "no transitions"),
    # train
    ("train --seed -1 --out {dir}/t", "--seed"),
    ("train --out {log}/t", "is not a folder"),
    ("train --temperature-end -1 --out {dir}/t", "--temperature-end"),
    ("train --temperature-end nan --out {dir}/t", "--temperature-end"),
    ("train --method rnd-dp --temperature-end 0.5 --out {dir}/t", "--temperature-end"),
    ("lab train --reset-warmup -2 --out {dir}/t", "--reset-warmup"),
    ("lab train --rate-baseline 1 --out {dir}/t", "--rate-baseline"),
    ("lab train --rate-baseline nan --out {dir}/t", "--rate-baseline"),
    ("lab train --method ppo --rate-baseline 0.01 --out {dir}/t", "--rate-baseline"),
    ("train --speed-reward -0.05 --out {dir}/t", "--speed-reward"),
    ("train --speed-reward inf --out {dir}/t", "--speed-reward"),
    ("train --method rnd-dp --speed-reward 0.1 --out {dir}/t", "--speed-reward"),
    ("train --method ppo --speed-reward 0.1 --out {dir}/t", "--speed-reward"),
    ("lab train --method dqn --reset-warmup 3 --out {dir}/t", "--reset-warmup"),
    ("lab train --flip-trials 3 --out {dir}/t", "--flip-trials"),
    ("lab train --flip-trials -1 --out {dir}/t", "--flip-trials"),
    ("lab train --flip-trials 100 --policies 2 --out {dir}/t", "--flip-trials"),
    ("lab train --cull-after 5 --out {dir}/t", "--cull-after"),
    ("lab train --draws -1 --out {dir}/t", "--draws"),
    ("lab train --draws 2 --minutes 15 --draw-floor nan --out {dir}/t", "--draw-floor"),
    ("lab train --draws 2 --minutes 15 --draw-resets --episode-steps 0 --out {dir}/t", "--draw-resets"),
    ("lab train --draws 3 --minutes 15 --out {dir}/t", "--draws"),
    ("lab train --draws 2 --out {dir}/t", "--draws"),
    ("lab train --draws 2 --minutes 15 --draw-minutes 0 --out {dir}/t", "--draw-minutes"),
    ("lab train --draws 2 --minutes 15 --method rnd-dp --out {dir}/t", "--draws"),
    ("lab train --draws 2 --minutes 15 --method ppo --out {dir}/t", "--draws"),
    ("lab train --temperature-from 1 --temperature-end 0.3 --out {dir}/t", "--temperature-from"),
    ("lab train --cull-after -1 --method modelac --policies 2 --out {dir}/t", "--cull-after"),
    ("lab train --method rnd-dp --flip-trials 100 --out {dir}/t", "--flip-trials"),
    ("lab train --method ppo --flip-trials 100 --out {dir}/t", "--flip-trials"),
    ("train --method a2c --temperature-end 0.5 --out {dir}/t", "--temperature-end"),
    ("train --seed 1180591620717411303424 --out {dir}/t", "--seed"),
    ("train --alpha inf --out {dir}/t", "--alpha"),
    ("train --alpha nan --out {dir}/t", "--alpha"),
    ("train --alpha 0 --out {dir}/t", "--alpha"),
    ("train --temperature inf --out {dir}/t", "--temperature"),
    ("train --gamma 1.5 --out {dir}/t", "--gamma"),
    ("lab train --lambda 5 --out {dir}/t", "--lambda"),
    ("lab train --beta -1 --out {dir}/t", "--beta"),
    ("lab train --threshold nan --out {dir}/t", "--threshold"),
    ("train --episode-steps -1 --out {dir}/t", "--episode-steps"),
    ("train --steps 0 --out {dir}/t", "--steps"),
    ("train --minutes 0 --out {dir}/t", "--minutes"),
    ("train --minutes nan --out {dir}/t", "--minutes"),
    ("train --method bogus --out {dir}/t", "--method"),
    ("lab train --untried bogus --out {dir}/t", "--untried"),
    ("lab train --held-pose bogus --out {dir}/t", "--held-pose"),
    ("train --port socket://127.0.0.1:1 --out {dir}/t", "--port"),
    ("train --robot real4leg --port socket://127.0.0.1:1 --steps 5 --out {dir}/t", "serial port"),
    ("train --out /proc/t", "not writable"),
    ("train --out {log}", "already exists"),
    ("train --replay {empty_log} --out {dir}/t", "no steps"),
    ("train --replay {log} --resume --out {dir}/t", "--resume"),
    ("train --resume --out {dir}/nosuch", "config.json"),
    ("train --freeze-states --out {dir}/t", "--freeze-states"),
    ("train --model {log} --out {dir}/t", "experience-log"),
    ("train --init-policy {model} --model {model} --out {dir}/t", "no policy"),
    ("train --checkpoint-every 0 --out {dir}/t", "--checkpoint-every"),
    ("train --gui --steps 3 --out {dir}/t", "--gui"),
    # evaluate
    ("evaluate random --seed -1", "--seed"),
    ("evaluate random --steps 0", "--steps"),
    ("evaluate random --trials 0", "--trials"),
    ("evaluate random --warmup-steps -1", "--warmup-steps"),
    ("evaluate random --held-pose bogus", "--held-pose"),
    ("evaluate random --seed 4294967295 --trials 2", "--seed"),
    ("evaluate random --port /dev/null --steps 2 --trials 1", "--port"),
    ("evaluate {model}", "no policy"),
    ("evaluate {log}", "experience-log"),
    ("evaluate {dir}/nosuch.h5", "no such file"),
    # inspect
    ("inspect {dir}/nosuch.h5", "no such file"),
    ("inspect {dir}", "folder"),
    ("inspect {empty_file}", "empty"),
    ("inspect {text_file}", "not an HDF5"),
    ("inspect {truncated_log}", "truncated_log"),
    ("inspect {log_no_joint_names}", "joint_names"),
    ("inspect {log_obs_dim_text}", "obs_dim"),
    ("inspect {model_n_states_text}", "n_states"),
    ("inspect {model_bad_json}", "inputs"),
    ("inspect {grid_lam}", "not an HDF5"),
    # experiment
    ("experiment --out {dir}/e", "preset"),
    ("experiment paper --grid {grid_lam} --out {dir}/e", "not both"),
    ("experiment bogus --out {dir}/e", "bogus"),
    ("experiment --grid {grid_trials_text} --out {dir}/e", "trials"),
    ("experiment --grid {grid_train_number} --out {dir}/e", "[train]"),
    ("experiment --grid {grid_not_utf8} --out {dir}/e", "UTF-8"),
    ("experiment --grid {dir} --out {dir}/e", "folder"),
    ("experiment --grid {grid_lam} --out {dir}/e", "lam must be in [0, 1]"),
    ("experiment --grid {grid_methods_text} --out {dir}/e", "methods"),
    ("experiment --grid {grid_preset_bogus} --out {dir}/e", "preset"),
    ("experiment --grid {grid_model_actor_ac} --out {dir}/e", "model_actor"),
    ("experiment --grid {grid_unknown_key} --out {dir}/e", "unknown key"),
    ("experiment --grid {dir}/nosuch.toml --out {dir}/e", "no such file"),
    ("experiment paper --jobs 0 --out {dir}/e", "--jobs"),
    ("experiment paper --scheduler tcp://127.0.0.1:1 --out {dir}/e", "--scheduler"),
    ("experiment paper --scheduler tcp://nohost --out {dir}/e", "--scheduler"),
    ("experiment paper --trials 0 --out {dir}/e", "--trials"),
    ("experiment paper --minutes nan --out {dir}/e", "--minutes"),
    ("experiment paper --out {log}", "not a folder"),
    ("experiment fig7 --trials 1 --out /proc/e", "cannot create"),
    # emulate
    ("emulate --speed nan", "--speed"),
    ("emulate --speed inf", "--speed"),
    ("emulate --speed 0", "--speed"),
    ("emulate --port socket://127.0.0.1:99999", "--port"),
    ("emulate --port bogus", "--port"),
    ("emulate --record {dir}/missing/r.jsonl", "--record"),
    ("emulate --record {dir}", "--record"),
    ("emulate --die-after nan", "--die-after"),
    ("emulate --die-after -1", "--die-after"),
    ("emulate --corrupt-rate 2", "--corrupt-rate"),
    ("emulate --drop-rate nan", "--drop-rate"),
    ("emulate --die-after-frames -1", "--die-after-frames"),
    ("emulate --seed -1", "--seed"),
    ("emulate --robot crawler", "serial"),
    # check-robot
    ("check-robot nosuch", "nosuch"),
    ("check-robot {dir}", "robot.toml"),
    ("check-robot real4leg", "serial"),
    ("check-robot crawler --random-steps 0", "--random-steps"),
    ("check-robot crawler --max-length 5", "--max-length"),
    ("check-robot crawler --screen-steps 0", "--screen-steps"),
    ("check-robot crawler --jobs 0", "--jobs"),
    ("check-robot crawler --hold nan", "--hold"),
    ("check-robot crawler --seed -1", "--seed"),
    ("check-robot crawler --poses {dir}/nosuch.toml", "nosuch.toml"),
    ("bogus-command", "bogus-command"),
]

# Issue 29: robot folders with a bad value, poses files, video options, settings files, outputs.
# {robot_KEY}: the crawler's (or real4leg's) folder with one value of robot.toml out of range or of
# the wrong kind (ROBOT_EDITS); {poses_NAME}: a poses file of POSES; {cfg_NAME}: a train settings
# file of CONFIGS; {points_NAME}: a fit-model points file of POINTS.
COLLECT = "--steps 3 --out {dir}/n.h5"
ROBOT_EDITS = {
    # crawler: (robot, old text, new text, what the error names)
    "solver_huge": ("crawler", "solver_iterations = 50 ", "solver_iterations = 1000000000000 ", "[physics] solver_iterations must be in [1, 10000]"),
    "start_u_5": ("crawler", "start_u = [0.5, ", "start_u = [5.0, ", "[physics] start_u must be in [0, 1]"),
    "unit_furlong": ("crawler", 'unit = "mm"', 'unit = "furlong"', "[reward] unit must be one of mm"),
    "time_step_10": ("crawler", "time_step_s = 0.004166666666666667 ", "time_step_s = 10.0 ", "[physics] time_step_s"),
    "body_length_huge": ("crawler", "body_length_m = 0.30 ", "body_length_m = 1e9 ", "[physics] body_length_m"),
    "gravity_huge": ("crawler", "gravity_mps2 = 9.81 ", "gravity_mps2 = 1e9 ", "[physics] gravity_mps2"),
    "motor_force_huge": ("crawler", "motor_force_n = 3.0 ", "motor_force_n = 1e12 ", "[physics] motor_force_n"),
    "position_gain_huge": ("crawler", "position_gain = 0.3 ", "position_gain = 1e9 ", "[physics] position_gain"),
    "max_velocity_huge": ("crawler", "max_velocity = [8.0, 4.0, 8.0, 4.0, 8.0, 4.0, 8.0, 4.0]", "max_velocity = 1e9", "[physics] max_velocity"),
    "foot_friction_huge": ("crawler", "foot_friction = 1.0 ", "foot_friction = 1e9 ", "[physics] foot_friction"),
    "touch_force_huge": ("crawler", "touch_force_threshold_n = 0.2 ", "touch_force_threshold_n = 1e9 ", "[physics] touch_force_threshold_n"),
    "settle_huge": ("crawler", "settle_s = 0.5 ", "settle_s = 1e9 ", "[physics] settle_s"),
    "start_height_negative": ("crawler", "start_height_m = 0.09 ", "start_height_m = -1.0 ", "[physics] start_height_m"),
    "start_yaw_huge": ("crawler", "start_height_m = 0.09 ", "start_height_m = 0.09\nstart_yaw_deg = 1e6\n#", "[physics] start_yaw_deg"),
    "plane_friction_huge": ("crawler", "start_height_m = 0.09 ", "start_height_m = 0.09\nplane_friction = 1e9\n#", "[physics] plane_friction"),
    "tolerance_huge": ("crawler", "tolerance_rad = 0.03 ", "tolerance_rad = 100.0 ", "[step] tolerance_rad"),
    "timeout_huge": ("crawler", "timeout_s = 1.0 ", "timeout_s = 1e9 ", "[step] timeout_s"),
    "debounce_huge": ("crawler", "debounce_substeps = 3 ", "debounce_substeps = 1000000000000 ", "[step] debounce_substeps"),
    "min_substeps_huge": ("crawler", "min_substeps = 24 ", "min_substeps = 1000000000000 ", "[step] min_substeps"),
    "stall_velocity_huge": ("crawler", "stall_velocity = 0.05 ", "stall_velocity = 1e9 ", "[step] stall_velocity"),
    "tilt_500": ("crawler", "fallen_tilt_deg = 70.0 ", "fallen_tilt_deg = 500.0 ", "[step] fallen_tilt_deg must be in [0, 180]"),
    "fallen_below_huge": ("crawler", "fallen_below_m = -0.02 ", "fallen_below_m = 1e9 ", "[step] fallen_below_m"),
    "u0_huge": ("crawler", "u0 = [-0.7, ", "u0 = [-100.0, ", "[joints] u0"),
    "turn_penalty_huge": ("crawler", "turn_penalty_mm_per_rad = 160.0", "turn_penalty_mm_per_rad = 1e12", "[reward] turn_penalty_mm_per_rad"),
    "task_bogus": ("crawler", 'frame = "step"', 'frame = "step"\ntask = "sideways"', "[reward] task must be one of"),
    "drift_negative": ("crawler", 'frame = "step"', 'frame = "step"\ndrift_penalty_mrad_per_mm = -1.0', "[reward] drift_penalty_mrad_per_mm"),
    "net_turn_window_huge": ("crawler", "turn_penalty_mm_per_rad = 160.0", "turn_penalty_mm_per_rad = 160.0\nnet_turn_window_s = 1e9", "[reward] net_turn_window_s"),
    "joint_twice": ("crawler", 'names = ["fl_hip", "fl_knee", "fr_hip"', 'names = ["fl_hip", "fl_hip", "fr_hip"', "[joints] names names 'fl_hip' more than once"),
    "foot_twice": ("crawler", 'foot_links = ["fl_foot", "fr_foot"', 'foot_links = ["fl_foot", "fl_foot"', "[physics] foot_links names 'fl_foot' more than once"),
    # real4leg: the robot loads before --port is asked for
    "baud_huge": ("real4leg", "baud = 115200 ", "baud = 1000000000000 ", "[link] baud"),
    "counts_per_rad_zero": ("real4leg", "counts_per_rad = [651.899, 651.899, -651.899, -651.899, 651.899, 651.899, -651.899, -651.899]",
                            "counts_per_rad = 0.0", "[calibration] counts_per_rad must not be 0"),
    "zero_counts_huge": ("real4leg", "zero_counts = [2048, 1990, 2100, 2010, 2040, 1985, 2060, 2105]", "zero_counts = 1e9", "[calibration] zero_counts"),
    "retries_huge": ("real4leg", "max_retries = 4 ", "max_retries = 1000000000000 ", "[link] max_retries"),
    "deadline_huge": ("real4leg", "state_deadline_s = 0.3 ", "state_deadline_s = 1e9 ", "[safety] state_deadline_s"),
    "serial_start_u": ("real4leg", "start_u = [0.5, ", "start_u = [2.0, ", "[step] start_u must be in [0, 1]"),
    "stall_s_huge": ("real4leg", "stall_s = 0.1 ", "stall_s = 1e9 ", "[step] stall_s"),
    "wheel_counts_huge": ("real4leg", "wheel_counts_per_rev = 1024 ", "wheel_counts_per_rev = 1000000000000000 ", "[calibration] wheel_counts_per_rev"),
    "watchdog_huge": ("real4leg", "firmware_watchdog_s = 0.5 ", "firmware_watchdog_s = 1e9 ", "[safety] firmware_watchdog_s"),
}
POSE = '[[pose]]\nname = "{name}"\nbits = "{bits}"\n'
POSES = {
    "strings": 'pose = ["10101010", "01010101"]\n',
    "one": POSE.format(name="back", bits="10101010"),
    "same_bits": POSE.format(name="a", bits="10101010") + POSE.format(name="b", bits="10101010"),
    "same_names": POSE.format(name="a", bits="10101010") + POSE.format(name="a", bits="01010101"),
    "pose_key": POSE.format(name="a", bits="10101010") + POSE.format(name="b", bits="01010101") + 'speed = 3\n',
    "top_key": 'margins = 0.2\n' + POSE.format(name="a", bits="10101010") + POSE.format(name="b", bits="01010101"),
    "margin_text": 'margin = "x"\n' + POSE.format(name="a", bits="10101010") + POSE.format(name="b", bits="01010101"),
    "bits_number": '[[pose]]\nbits = 10101010\n[[pose]]\nbits = 1010101\n',
    "name_number": '[[pose]]\nname = 5\nbits = "10101010"\n[[pose]]\nbits = "01010101"\n',
    "pose_number": 'pose = 5\n',
}
CONFIGS = {
    "alpha_text": 'alpha = "x"\n',
    "train_number": 'train = 5\n',
    "alpha_negative": 'alpha = -1.0\n',
    "steps_fraction": 'steps = 2.5\n',
    "prev_pose_number": 'prev_pose = 1\n',
    "model_number": 'model = 5\n',
    "both": 'steps = 10\n[train]\nalpha = 0.01\n',
}
POINTS = {
    "strings": 'point = ["a"]\n',
    "u_5": '[[point]]\nu = [5.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\ntouch = [1, 1, 1, 1]\n',
    "touch_2": '[[point]]\nu = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\ntouch = [2, 1, 1, 1]\n',
    "u_text": '[[point]]\nu = ["a", "b", "c", "d", "e", "f", "g", "h"]\ntouch = [1, 1, 1, 1]\n',
    "extra_key": '[[point]]\nu = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\ntouch = [1, 1, 1, 1]\nspeed = 3\n',
}
BAD += [(f"collect --robot {{robot_{key}}} {COLLECT}", words) for key, (_, _, _, words) in ROBOT_EDITS.items()]
BAD += [
    # poses files: one check for every command that takes --poses
    (f"collect --poses {{poses_strings}} {COLLECT}", "pose must be [[pose]] tables"),
    (f"collect --poses {{dir}} {COLLECT}", "is a folder"),
    (f"collect --poses {{poses_one}} {COLLECT}", "at least 2"),
    ("train --poses {poses_one} --steps 3 --out {dir}/t", "at least 2"),
    ("train --poses {poses_strings} --steps 3 --out {dir}/t", "pose must be [[pose]] tables"),
    (f"collect --poses {{poses_same_bits}} {COLLECT}", "bits '10101010' of pose 0"),
    (f"collect --poses {{poses_same_names}} {COLLECT}", "name 'a' of pose 0"),
    (f"collect --poses {{poses_pose_key}} {COLLECT}", "unknown key 'speed'"),
    (f"collect --poses {{poses_top_key}} {COLLECT}", "unknown key 'margins'"),
    (f"collect --poses {{poses_margin_text}} {COLLECT}", "margin must be a number"),
    (f"collect --poses {{poses_bits_number}} {COLLECT}", "pose 0 bits 10101010 must be 8 digits"),
    (f"collect --poses {{poses_name_number}} {COLLECT}", "pose 0 name must be"),
    (f"collect --poses {{poses_pose_number}} {COLLECT}", "pose must be [[pose]] tables"),
    # video options: bounds a viewer plays, and no video option without --video
    ("evaluate random --steps 2 --trials 1 --video {dir}/v.mp4 --video-fps 1e12", "--video-fps of a .mp4 video must be in [1, 60]"),
    ("evaluate random --steps 2 --trials 1 --video {dir}/v.gif --video-fps 1e12", "--video-fps of a .gif video must be in [1, 50]"),
    ("evaluate random --steps 2 --trials 1 --video {dir}/v.gif --video-fps 0.001", "--video-fps"),
    ("evaluate random --steps 2 --trials 1 --video {dir}/v.gif --video-fps 60", "--video-fps"),
    ("evaluate random --steps 2 --trials 1 --video {dir}/v.gif --video-every 1000000000000", "--video-every must be in [1, 10000]"),
    ("evaluate random --steps 2 --trials 1 --video-size 10x10", "--video-size does nothing without --video"),
    ("evaluate random --steps 2 --trials 1 --video-fps 5", "--video-fps does nothing without --video"),
    ("evaluate random --steps 2 --trials 1 --video-every 3", "--video-every does nothing without --video"),
    (f"collect --video-size 64x48 {COLLECT}", "--video-size does nothing without --video"),
    ("evaluate random --steps 2 --trials 1 --force", "--force does nothing without --video"),
    ("evaluate random --steps 2 --trials 1 --greedy", "the random policy has none"),
    # outputs: all checked before work starts, never two of them one file, an existing one only with --force
    ("collect --video {dir}/o.gif --out {dir}/o.gif --steps 3", "are the same file"),
    ("collect --video {dir}/./o.gif --out {dir}/o.gif --steps 3", "are the same file"),
    ("fit-model {log} --out {model}", "already exists"),
    ("plan {model} --out {plan}", "already exists"),
    ("split {model} {log} --out {plan}", "already exists"),
    ("show {model} --out {graph_dot}", "already exists"),
    ("plot {dir} --out {figure_png}", "already exists"),
    ("emulate --record {log}", "already exists"),
    ("collect --append --force --out {log} --steps 3", "--append and --force do not go together"),
    ("collect --poses {poses_two} --out {poses_two} --steps 3", "also an input"),
    ("experiment paper --jobs 3 --scheduler tcp://127.0.0.1:1 --out {dir}/e", "--jobs and --scheduler do not go together"),
    ("train --replay {log} --gui --out {dir}/t", "--replay and --gui do not go together"),
    ("train --replay {log} --port /dev/null --out {dir}/t", "--replay and --port do not go together"),
    ("lab train --segment-steps 20 --steps 3 --out {dir}/t", "--segment-steps does nothing without --policies above 1"),
    ("lab train --share own --steps 3 --out {dir}/t", "--share does nothing without --policies above 1"),
    ("lab train --draw-minutes 2 --steps 3 --out {dir}/t", "--draw-minutes does nothing without --draws"),
    ("lab train --flip-trials-mode polish --steps 3 --out {dir}/t", "--flip-trials-mode does nothing without --flip-trials"),
    ("lab train --temperature-end 0 --temperature-from 0.5 --steps 3 --out {dir}/t", "--temperature-from does nothing without --temperature-end"),
    # settings files in the user's words: the file, the key, what was expected
    ("train --config {cfg_alpha_text} --out {dir}/t", "alpha_text.toml: alpha must be a number, got 'x'"),
    ("train --config {cfg_train_number} --out {dir}/t", "[train] must be a table"),
    ("train --config {cfg_alpha_negative} --out {dir}/t", "toml: alpha must be positive"),
    ("train --config {cfg_steps_fraction} --out {dir}/t", "steps must be a whole number"),
    ("train --config {cfg_prev_pose_number} --out {dir}/t", "prev_pose must be true or false"),
    ("train --config {cfg_model_number} --out {dir}/t", "model must be a text"),
    ("train --config {cfg_both} --out {dir}/t", "not both"),
    ("fit-model {log} --init {points_strings} --out {dir}/n.h5", "point must be [[point]] tables"),
    ("fit-model {log} --init {points_extra_key} --out {dir}/n.h5", "unknown key 'speed'"),
    ("fit-model {log} --init {points_u_5} --out {dir}/n.h5", "point 0 u must be in [0, 1]"),
    ("fit-model {log} --init {points_touch_2} --out {dir}/n.h5", "point 0 touch"),
    ("fit-model {log} --init {points_u_text} --out {dir}/n.h5", "point 0 u must be a number, got 'a'"),
    ("experiment --grid {grid_alpha_text} --out {dir}/e", "toml: grid [train]: alpha must be a number"),
]

BAD += [
    # tasks (docs/guide/tasks.md): an unknown task, a log that cannot be relabelled, a model or policy of another task
    ("collect --task sideways --out {dir}/n.h5 --steps 3", "--task must be one of forward, backward, turn-left, turn-right, got 'sideways'"),
    ("fit-model {log} --task sideways --out {dir}/n.h5", "--task must be one of"),
    ("plan {model} --task sideways --out {dir}/n.h5", "--task must be one of"),
    ("train --task sideways --steps 3 --out {dir}/t", "--task must be one of"),
    ("evaluate {plan} --task sideways --steps 3 --trials 1", "--task must be one of"),
    ("fit-model {log} --task backward --out {dir}/n.h5", "does not keep each step's start pose"),
    ("fit-model {log_no_poses} --task turn-left --out {dir}/n.h5", "holds no body poses"),
    ("train --replay {log} --task backward --out {dir}/t", "does not keep each step's start pose"),
    ("train --replay {log_no_poses} --task turn-right --out {dir}/t", "holds no body poses"),
    ("plan {model} --task backward --out {dir}/n.h5", "its model's rewards are for the task forward, not backward"),
    ("train --method modelac --model {model} --task backward --steps 3 --out {dir}/t", "give --fresh-model"),
    ("train --model {model} --init-policy {plan} --task turn-left --steps 3 --out {dir}/t", "its policy was learned for the task forward"),
    ("train --resume --task backward --out {dir}/t", "but not --task"),
    ("collect --append --task backward --out {log} --steps 3", "cannot append, the log's rewards are for the task forward"),
]

BAD += [
    # reuse (a new task from stored experience): every check before the first file
    ("reuse {log_no_poses} --task backward --out {dir}/r", "holds no body poses"),
    ("reuse {log} --task backward --out {dir}/r", "does not keep each step's start pose"),
    ("reuse {log} {log_a1} --task forward --out {dir}/r", "robot 'a1' differs"),
    ("reuse {log} --task sideways --out {dir}/r", "--task must be one of forward, backward, turn-left, turn-right, got 'sideways'"),
    ("reuse {log} --out {dir}/r", "--task"),
    ("reuse --task forward --out {dir}/r", "Missing argument 'logs'"),
    ("reuse {log} --task forward --out {dir}/robots", "already exists and is not empty (give --force to replace an earlier reuse run"),
    ("reuse {log} --task forward --force --out {dir}/robots", "is not a reuse run folder"),
    ("reuse {log} --task forward --force --out {dir}", "holds the log"),
    ("reuse {log} --task forward --out {log}", "is a file"),
    ("reuse {log} --task forward --out {dir}/missing/r", "does not exist"),
    ("reuse {dir}/nosuch.h5 --task forward --out {dir}/r", "no such file"),
    ("reuse {model} --task forward --out {dir}/r", "snapshot"),
    ("reuse {log} --task forward --minutes -1 --out {dir}/r", "--minutes"),
    ("reuse {log} --task forward --steps 0 --out {dir}/r", "--steps"),
    ("reuse {log} --task forward --states 0 --out {dir}/r", "--states"),
    ("reuse {log} --task forward --penalty -1 --out {dir}/r", "--penalty"),
    ("reuse {log} --task forward --greedy-prob 1 --out {dir}/r", "--greedy-prob"),
    ("reuse {log} --task forward --greedy-prob 0.1 --out {dir}/r", "--greedy-prob must be at least 1/8"),
    ("reuse {log} --task forward --init-scale -1 --out {dir}/r", "--init-scale"),
    ("reuse {log} --task forward --seed -1 --out {dir}/r", "--seed"),
    ("reuse {log} --task forward --states 100000 --out {dir}/r", "no threshold gives between 99997 and 100003 points"),
]

GRIDS = {
    "grid_lam": "trials = 1\n[train]\nlam = 5.0\n",
    "grid_trials_text": 'trials = "5"\n',
    "grid_train_number": "train = 5\n",
    "grid_methods_text": 'methods = "modelac"\n',
    "grid_unknown_key": "bogus = 1\n",
    "grid_preset_bogus": 'trials = 1\n[train]\npreset = "bogus"\n',
    "grid_model_actor_ac": 'trials = 1\nmethods = ["ac"]\n[train]\nmodel_actor = 0.5\n',
    "grid_alpha_text": 'trials = 1\n[train]\nalpha = "x"\n',
}


def _unknown_poses(f) -> None:
    """A log of a robot that does not know its body pose (real4leg): NaN poses."""
    f["steps/body_pose"][...] = np.nan


def _edit(src: Path, dst: Path, fn) -> str:
    dst.write_bytes(src.read_bytes())
    with h5py.File(dst, "r+") as f:
        fn(f)
    return str(dst)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model
    from modelac_cli.pipeline.plan import PlanConfig, plan

    d = tmp_path_factory.mktemp("bad-commands")
    log, model, planned = d / "log.h5", d / "model.h5", d / "plan.h5"
    write_random_log(log, 300)
    fit_model(FitConfig(logs=(str(log),), out=str(model), states=13))
    plan(PlanConfig(model=str(model), out=str(planned)))
    out = {"dir": str(d), "log": str(log), "model": str(model), "plan": str(planned)}
    os.link(log, d / "hard-log.h5")
    os.link(model, d / "hard-model.h5")
    out.update(hard_log=str(d / "hard-log.h5"), hard_model=str(d / "hard-model.h5"))
    out["empty_log"] = str(write_random_log(d / "empty-log.h5", 0))
    (d / "points.toml").write_text("[[point]]\nu = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\ntouch = [1, 1, 1, 1]\n")
    out["points"] = str(d / "points.toml")
    (d / "empty.h5").write_bytes(b"")
    (d / "text.h5").write_text("not hdf5\n")
    (d / "truncated_log.h5").write_bytes(log.read_bytes()[: log.stat().st_size // 3])
    out.update(empty_file=str(d / "empty.h5"), text_file=str(d / "text.h5"), truncated_log=str(d / "truncated_log.h5"))
    out["log_no_joint_names"] = _edit(log, d / "log-no-joints.h5", lambda f: f.attrs.__delitem__("joint_names"))
    out["log_obs_dim_text"] = _edit(log, d / "log-obs-text.h5", lambda f: f.attrs.__setitem__("obs_dim", "twelve"))
    out["log_no_poses"] = _edit(log, d / "log-no-poses.h5", _unknown_poses)
    out["log_a1"] = str(write_random_log(d / "log-a1.h5", 20, robot="a1"))
    out["model_n_states_text"] = _edit(model, d / "model-states-text.h5", lambda f: f["model"].attrs.__setitem__("n_states", "many"))
    out["model_bad_json"] = _edit(model, d / "model-bad-json.h5", lambda f: f.attrs.__setitem__("inputs", "[{"))

    def no_counts(f):
        for key in ("s", "a", "s2", "n", "reward_sum", "duration_sum"):
            dtype = f["model"][key].dtype
            del f["model"][key]
            f["model"].create_dataset(key, data=np.zeros(0, dtype=dtype))

    out["model_no_counts"] = _edit(model, d / "model-no-counts.h5", no_counts)
    for name, text in GRIDS.items():
        (d / f"{name}.toml").write_text(text)
        out[name] = str(d / f"{name}.toml")
    (d / "grid_not_utf8.toml").write_bytes(b"trials = 1\nname = \"\xff\xfe\"\n")
    out["grid_not_utf8"] = str(d / "grid_not_utf8.toml")
    from modelac_cli.backends.spec import robots_root

    for key, (robot, old, new, _) in ROBOT_EDITS.items():
        folder = d / "robots" / key
        shutil.copytree(robots_root() / robot, folder)
        text = (folder / "robot.toml").read_text()
        assert old in text, (key, old)
        (folder / "robot.toml").write_text(text.replace(old, new, 1))
        out[f"robot_{key}"] = str(folder)
    for kind, table in (("poses", {**POSES, "two": POSE.format(name="a", bits="10101010") + POSE.format(name="b", bits="01010101")}),
                        ("cfg", CONFIGS), ("points", POINTS)):
        for name, text in table.items():
            (d / f"{kind}_{name}.toml").write_text(text)
            out[f"{kind}_{name}"] = str(d / f"{kind}_{name}.toml")
    for name in ("graph.dot", "figure.png"):
        (d / name).write_text("an earlier output\n")
    out.update(graph_dot=str(d / "graph.dot"), figure_png=str(d / "figure.png"))
    return out


def tree(folder: Path) -> dict[str, str]:
    """Every file below the folder with a hash of its content."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_main(argv: list[str]) -> tuple[int, str, str]:
    """main(argv) in this process: (exit code, stdout, stderr)."""
    result = run_modelac(*argv, timeout=CASE_TIMEOUT_S)
    return result.returncode, result.stdout, result.stderr


def test_at_least_a_hundred_cases_over_every_subcommand():
    commands = {line.split()[0] for line, _ in BAD}
    assert len(BAD) >= 240
    assert {"collect", "fit-model", "split", "plan", "train", "evaluate", "inspect", "experiment", "emulate"} <= commands


@pytest.mark.parametrize("line,needle", BAD, ids=[line for line, _ in BAD])
def test_bad_command_line(line, needle, files, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("MODELAC_DEBUG", raising=False)
    monkeypatch.chdir(files["dir"])
    argv = [part.format(**files) for part in line.split()]
    before = tree(Path(files["dir"]))
    code, out, err = run_main(argv)
    lines = err.splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err  # no blank line either (experiment --grid printed one before its error)
    assert lines[0].startswith("modelac: error:"), lines[0]
    assert "Traceback" not in err
    assert needle in lines[0], lines[0]
    assert out == ""
    assert tree(Path(files["dir"])) == before, "a bad command line created or changed a file"


@pytest.mark.parametrize("args,needle", [
    (["emulate", "--speed", "nan"], "--speed"),  # pybullet's build banner used to come first
    (["emulate", "--port", "socket://127.0.0.1:99999"], "--port"),
    (["collect", "--gui", "--steps", "3", "--out", "g.h5"], "--gui"),  # used to hang without a display
])
def test_one_line_from_the_real_command(args, needle, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    result = subprocess.run([sys.executable, "-m", "modelac_cli", *args], capture_output=True, text=True, cwd=tmp_path,
                            timeout=CASE_TIMEOUT_S, env={**env, "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert_one_line_error(result, needle)
    assert list(tmp_path.iterdir()) == []
