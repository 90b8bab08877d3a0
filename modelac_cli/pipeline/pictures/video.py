"""Gait videos (`evaluate --video`, `collect --video`): camera frames of a simulated robot taken
every k-th physics substep, the commanded pose and the running speed written in a corner, written
to a GIF (Pillow, on a fixed palette) or streamed to an MP4 (imageio and ffmpeg).

Cost: pybullet's tiny renderer takes ~10 ms for a 240 x 180 frame, 150 physics substeps of the
crawler. The default 10 frames per second of robot time (every 24th substep at 240 Hz) plays back
in real time; `bench/video.py` measures what it adds to an evaluation.

A GIF holds its frames in memory until the end (Pillow writes a GIF at once: ~43 kB a 240 x 180
frame, ~26 MB a minute of robot time at 10 fps); an MP4 streams to ffmpeg. Use .mp4 for long runs.

The file appears only when the recording ends normally: frames go to a hidden temporary file in the
same folder, renamed at the end; a failed or killed run leaves no half-written video under the name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.store.atomic import AtomicFile

VIDEO_SUFFIXES = (".gif", ".mp4")
CAPTION_BOX_RGB = (0, 0, 0)
CAPTION_TEXT_RGB = (255, 255, 255)


@dataclass(frozen=True)
class VideoSettings:
    """What `--video` records."""

    path: str
    """Output file: .gif or .mp4."""
    width: int = 240
    """Frame width in pixels."""
    height: int = 180
    """Frame height in pixels."""
    fps: float = 10.0
    """Frames per second of robot time; the file plays back at the same rate (real time)."""
    every: int | None = None
    """Physics substeps between frames; None: from fps and the robot's substep length."""


def parse_size(text: str) -> tuple[int, int]:
    """`240x180` -> (240, 180)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--video-size must be WIDTHxHEIGHT in pixels (e.g. 240x180), got {text!r}") from None
    return w, h


VIDEO_SIZE_MIN = (16, 16)
VIDEO_SIZE_MAX = (1920, 1080)
"""Frame sizes a video may have, WIDTH x HEIGHT in pixels (an .mp4 also needs both even)."""
VIDEO_FPS_MIN = 1.0
VIDEO_FPS_MAX = {".gif": 50.0, ".mp4": 60.0}
"""Frames per second a viewer plays as asked: a GIF counts its frame delay in hundredths of a
second and browsers slow anything under 2 of them (50 fps) to 10; players of H.264 take up to 60."""
VIDEO_EVERY_MAX = 10_000
"""Most physics substeps between two frames (at 240 Hz: one frame in 42 s of robot time)."""


def check_settings(settings: VideoSettings) -> None:
    """Refuse a bad video request before the robot moves: its suffix, frame size, rate and
    spacing. Where it is written is checked with every other output (store/outputs.py)."""
    path = Path(settings.path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError(f"{path}: --video needs a file ending in {' or '.join(VIDEO_SUFFIXES)}")
    (w_min, h_min), (w_max, h_max) = VIDEO_SIZE_MIN, VIDEO_SIZE_MAX
    if not (w_min <= settings.width <= w_max and h_min <= settings.height <= h_max):
        raise InputError(f"--video-size must be between {w_min}x{h_min} and {w_max}x{h_max}, got {settings.width}x{settings.height}")
    if suffix == ".mp4" and (settings.width % 2 or settings.height % 2):
        raise InputError("--video-size of an .mp4 must have an even width and height")
    fps_max = VIDEO_FPS_MAX[suffix]
    checks.number(f"--video-fps of a {suffix} video", settings.fps, low=VIDEO_FPS_MIN, high=fps_max)
    if settings.every is not None:
        checks.integer("--video-every", settings.every, low=1, high=VIDEO_EVERY_MAX)
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise InputError("an .mp4 video needs imageio-ffmpeg (pip install 'modelac[mp4]'); a .gif needs nothing more") from None


class GifWriter:
    """GIF frames on one fixed palette: the first frame's colours (median cut) plus the ground's
    and the caption's, every later frame mapped onto it without dithering (~0.1 ms a frame where
    a fresh palette per frame, imageio's default, costs ~5 ms). Pillow writes the file at close."""

    def __init__(self, path: Path, fps: float):
        self.path, self.duration_ms = path, 1000.0 / fps
        self.frames = []
        self.palette = None

    def _make_palette(self, frame: np.ndarray):
        from PIL import Image

        from modelac_cli.backends.camera import PALETTE

        fixed = np.concatenate([PALETTE, [CAPTION_BOX_RGB, CAPTION_TEXT_RGB]]).astype(np.uint8)
        first = Image.fromarray(frame).quantize(256 - len(fixed), method=Image.Quantize.MEDIANCUT)
        colours = np.asarray(first.getpalette()[: 3 * (256 - len(fixed))], dtype=np.uint8).reshape(-1, 3)
        image = Image.new("P", (1, 1))
        image.putpalette(np.concatenate([fixed, colours]).ravel().tolist())
        return image

    def append_data(self, frame: np.ndarray) -> None:
        from PIL import Image

        if self.palette is None:
            self.palette = self._make_palette(frame)
        self.frames.append(Image.fromarray(frame).quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        if self.frames:
            self.frames[0].save(self.path, format="GIF", save_all=True, append_images=self.frames[1:],
                                duration=self.duration_ms, loop=0, optimize=False)
        self.frames = []


def check_robot(settings: VideoSettings | None, spec) -> None:
    """Refuse --video for a robot without a camera before it moves or a file is made."""
    if settings is not None and spec.backend != "pybullet":
        raise InputError(f"--video needs a simulated robot with a camera; {spec.name!r} is driven over a {spec.backend} link")


def _open_writer(path: Path, suffix: str, fps: float):
    if suffix == ".gif":
        return GifWriter(path, fps)
    import imageio

    return imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264", macro_block_size=2)


class Glyphs:
    """Text stamped into frames from glyphs drawn once with Pillow's default font: a caption of
    ~40 characters costs ~50 us where drawing it with ImageDraw costs ~1 ms a frame."""

    def __init__(self):
        from PIL import Image, ImageDraw, ImageFont

        self._font = ImageFont.load_default()
        self._Image, self._Draw = Image, ImageDraw
        self._cache: dict[str, np.ndarray] = {}
        box = self._Draw.Draw(self._Image.new("L", (1, 1))).textbbox((0, 0), "Mg|", font=self._font)
        self.line_px = box[3] + 2

    def glyph(self, char: str) -> np.ndarray:
        """(line_px, width, 3) uint8: one character in the caption colour on the box colour."""
        found = self._cache.get(char)
        if found is None:
            width = max(1, int(round(self._font.getlength(char))))
            image = self._Image.new("L", (width, self.line_px), 0)
            self._Draw.Draw(image).text((0, 0), char, fill=255, font=self._font)
            cover = np.asarray(image, dtype=np.float64)[..., None] / 255.0
            mixed = cover * np.asarray(CAPTION_TEXT_RGB) + (1.0 - cover) * np.asarray(CAPTION_BOX_RGB)
            found = self._cache[char] = np.round(mixed).astype(np.uint8)
        return found

    def stamp(self, frame: np.ndarray, text: str, margin: int = 3) -> None:
        """Write `text` (lines split at newlines) in the top-left corner of frame (H, W, 3) uint8, in
        place, on a box of the caption's background colour."""
        rows = [np.concatenate([self.glyph(c) for c in line], axis=1) if line else np.zeros((self.line_px, 0, 3), np.uint8)
                for line in text.split("\n")]
        height, width = frame.shape[:2]
        box_w = min(width, 2 * margin + max(r.shape[1] for r in rows))
        box_h = min(height, 2 * margin + self.line_px * len(rows))
        frame[:box_h, :box_w] = CAPTION_BOX_RGB
        for k, row in enumerate(rows):
            y = margin + k * self.line_px
            h, w = min(row.shape[0], height - y), min(row.shape[1], width - margin)
            if h > 0 and w > 0:
                frame[y:y + h, margin:margin + w] = row[:h, :w]


class VideoRecorder:
    """Frames of one robot, every `every` substeps, each captioned with `caption` (set by
    `CaptionedController`). Use as a context manager around the rollout it records."""

    def __init__(self, settings: VideoSettings, robot):
        check_settings(settings)
        if not (hasattr(robot, "frame") and hasattr(robot, "on_substep")):
            raise InputError(f"--video needs a simulated robot with a camera; {robot.spec.name!r} has none")
        self.settings = settings
        self.robot = robot
        self.every = settings.every or max(1, round(1.0 / (settings.fps * robot.substep_s)))
        self.caption = ""
        self.n_frames = 0
        self._substeps = 0
        self._path = Path(settings.path)
        self._file = AtomicFile(self._path, suffix=self._path.suffix)
        self._writer = _open_writer(self._file.tmp, self._path.suffix.lower(), settings.fps)
        self._glyphs = Glyphs()
        robot.on_substep = self._on_substep

    def _on_substep(self) -> None:
        self._substeps += 1
        if self._substeps % self.every == 0:
            self.grab()

    def grab(self) -> None:
        """Take one frame now and append it to the file."""
        frame = self.robot.frame(self.settings.width, self.settings.height)
        self._writer.append_data(self._captioned(frame))
        self.n_frames += 1

    def _captioned(self, frame: np.ndarray) -> np.ndarray:
        if self.caption:
            self._glyphs.stamp(frame, self.caption)
        return frame

    def close(self, keep: bool = True) -> None:
        """Finish the file: renamed to its name when `keep`, else removed."""
        self.robot.on_substep = None
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.close()
        finally:
            if keep and self.n_frames:
                self._file.commit()
            else:
                self._file.discard()

    def __enter__(self) -> "VideoRecorder":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(keep=exc_type is None)

    def summary(self) -> dict:
        return {"video": str(self._path), "video_frames": self.n_frames, "video_every_substeps": self.every,
                "video_size": f"{self.settings.width}x{self.settings.height}", "video_fps": self.settings.fps}


class CaptionedController:
    """Wraps a controller so that the recorder's caption shows the pose being commanded and the
    running speed of the robot's task since recording started, named and in the unit every
    summary gives it (forward: "fwd ... mm/s"; turn-left: "left ... deg/s"; tasks.TaskInfo)."""

    def __init__(self, inner, recorder: VideoRecorder, patterns: list[str], task: str = "forward"):
        from modelac_cli.tasks import task_info

        self.inner, self.recorder, self.patterns = inner, recorder, patterns
        self.info = task_info(task)
        self.travel = 0.0
        self.robot_time_s = 0.0

    def act(self, obs: np.ndarray, step: int) -> int:
        action = int(self.inner.act(obs, step))
        speed = self.info.speed_per_progress * self.travel / self.robot_time_s if self.robot_time_s > 0 else 0.0
        self.recorder.caption = (f"t {self.robot_time_s:6.1f} s  step {step}\n"
                                 f"pose {action} {self.patterns[action]}\n{self.info.short} {speed:+7.1f} {self.info.speed_unit}")
        return action

    def observe(self, obs: np.ndarray, action: int, result) -> None:
        self.travel += result.progress  # the task's progress (forward: travel along the reset heading), as every reported speed
        self.robot_time_s += result.duration_s
        self.inner.observe(obs, action, result)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def recorded_rollout(settings: VideoSettings, robot, controller, n_steps: int, **rollout_kwargs):
    """`rollout` with a video of it: returns (stats, the recorder's summary)."""
    from modelac_cli.pipeline.rollout import rollout

    with VideoRecorder(settings, robot) as recorder:
        recorder.grab()  # the posture the recording starts from
        captioned = CaptionedController(controller, recorder, robot.spec.poses.patterns(), robot.spec.task)
        stats = rollout(robot, captioned, n_steps, **rollout_kwargs)
    return stats, recorder.summary()
