"""What `evaluate --video` costs: wall time of a 500-step evaluation with and without a video, in
the same process, interleaved, median of the repeats. Prints both times and their ratio
(target: at most 2).

Two cases: `evaluate`'s default of 5 trials (the video records the first), and a single trial
(every measured step is recorded: the worst case). The video has the default settings (240x180,
10 frames per second of robot time) unless --size / --fps say otherwise.

    .venv/bin/python bench/video.py [--snapshot random|FILE.h5] [--steps 500] [--repeats 3] [--format gif|mp4]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate
from modelac_cli.pipeline.pictures.video import VideoSettings, parse_size


def timed(config: EvaluateConfig) -> tuple[float, dict]:
    started = time.perf_counter()
    summary = evaluate(config)
    return time.perf_counter() - started, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--snapshot", default="random")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--size", default="240x180")
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--format", choices=("gif", "mp4"), default="gif")
    args = parser.parse_args()
    width, height = parse_size(args.size)
    print(f"evaluate {args.snapshot} --steps {args.steps}, video {width}x{height} at {args.fps:g} fps ({args.format}), "
          f"median of {args.repeats} interleaved repeats")
    with tempfile.TemporaryDirectory() as tmp:
        for trials in (5, 1):
            plain_s, video_s = [], []
            for k in range(args.repeats):
                base = EvaluateConfig(snapshot=args.snapshot, steps=args.steps, trials=trials)
                plain_s.append(timed(base)[0])
                video = VideoSettings(str(Path(tmp) / f"t{trials}-{k}.{args.format}"), width, height, args.fps)
                seconds, summary = timed(EvaluateConfig(**{**base.__dict__, "video": video}))
                video_s.append(seconds)
            plain, filmed = statistics.median(plain_s), statistics.median(video_s)
            print(f"  {trials} trial(s): without video {plain:6.2f} s, with video {filmed:6.2f} s "
                  f"({summary['video_frames']} frames, {summary['results'][0]['robot_time_s']:.1f} s of robot time): "
                  f"ratio {filmed / plain:.2f}")


if __name__ == "__main__":
    main()
