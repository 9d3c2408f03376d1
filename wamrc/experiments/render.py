"""`python -m wamrc render`: render a Case 2 rollout of the WAM offscreen, as PNG frames (and
an MP4 when ffmpeg is on PATH).

Every option is checked before the rollout starts (frame size 16-4096 pixels, at most
MAX_FPS frames per simulated second and MAX_FRAMES frames, a camera at a positive distance,
--out a folder or a new path); the run's folder `--out/NAME` (frames/ and the MP4) is staged
beside it and swapped in whole (gen.emit.folder.replace_folder), so a failure writes nothing.

The rollout runs first (wamrc.experiments.case2, the same plant and controller as `case2`); its sampled
joint angles are then replayed at the frame rate on the MJCF with its visual geoms (capsules
between joint origins, no collision) and drawn by MuJoCo's offscreen Renderer. OpenGL comes
from MUJOCO_GL: "egl" (the default here; Mesa's software EGL works without a GPU) or
"osmesa" (Debian's libosmesa6). It must be chosen before MuJoCo is imported, so this module
sets the default before its imports.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from gen.robot import load  # noqa: E402
from gen.emit.folder import replace_folder  # noqa: E402
from wamrc.cli import check_output_folder, comma_separated, input_error, number  # noqa: E402
from wamrc.experiments.case2 import (  # noqa: E402
    add_experiment_arguments,
    experiment_from_arguments,
    load_generated,
    run,
)
from wamrc.plant.simulator import Plant, PlantOptions  # noqa: E402


MAX_FPS = 240.0
MAX_FRAMES = 20_000


def frame_indices(sample_count: int, sample_time: float, fps: float) -> np.ndarray:
    """Controller samples nearest to the frame times 0, 1/fps, 2/fps, ... within the run."""
    duration = sample_count * sample_time
    times = np.arange(0.0, duration, 1.0 / fps)
    return np.minimum(np.round(times / sample_time).astype(int), sample_count - 1)


def render_frames(q: np.ndarray, robot_name: str, out_dir: Path, indices: np.ndarray, width: int, height: int,
                  camera: tuple[float, float, float]) -> list[Path]:
    """One PNG per frame index: the arm at q[index], seen by a free camera (azimuth,
    elevation [deg], distance [m]) looking at the arm's middle."""
    plant = Plant(load(robot_name), PlantOptions(visual=True))
    view = mujoco.MjvCamera()
    view.type = mujoco.mjtCamera.mjCAMERA_FREE
    view.azimuth, view.elevation, view.distance = camera
    view.lookat[:] = (0.1, 0.0, 0.35)
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        renderer = mujoco.Renderer(plant.model, height=height, width=width)
    except Exception as error:  # the GL back-ends raise assorted types
        raise input_error("render", f"no OpenGL context with MUJOCO_GL={os.environ['MUJOCO_GL']!r} ({error}); "
                          "try MUJOCO_GL=egl, or MUJOCO_GL=osmesa with libosmesa6 installed") from None
    paths = []
    with renderer:
        for frame, index in enumerate(indices):
            plant.data.qpos[:] = q[index]
            mujoco.mj_kinematics(plant.model, plant.data)
            renderer.update_scene(plant.data, camera=view)
            path = out_dir / f"frame{frame:05d}.png"
            Image.fromarray(renderer.render()).save(path)
            paths.append(path)
    return paths


def encode_video(frames_dir: Path, fps: float, path: Path) -> Path | None:
    """frames_dir/frame%05d.png -> H.264 MP4 with ffmpeg, or None if ffmpeg is not installed."""
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        return None
    command = [ffmpeg, "-y", "-loglevel", "error", "-framerate", f"{fps:g}", "-i", str(frames_dir / "frame%05d.png"),
               "-c:v", "libx264", "-pix_fmt", "yuv420p", str(path)]
    subprocess.run(command, check=True)
    return path


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of `python -m wamrc render` to `parser`."""
    add_experiment_arguments(parser, trajectory="B", duration=20.0)
    parser.add_argument("--fps", type=number(positive=True), default=30.0,
                        help=f"frames per simulated second, at most {MAX_FPS:g} (default 30)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--camera", type=comma_separated(3, "azimuth,elevation,distance"),
                        default=(150.0, -12.0, 1.6), metavar="AZ,EL,DIST",
                        help="free camera azimuth, elevation [deg] and distance [m] (default 150,-12,1.6)")
    parser.add_argument("--out", type=Path, default=Path("results/render"), help="output folder")


def main(args: argparse.Namespace) -> int:
    """Run `python -m wamrc render` with the parsed `args`; returns the exit code."""
    for name in ("width", "height"):
        if not 16 <= getattr(args, name) <= 4096:
            raise input_error("render", f"--{name} must be within 16-4096, got {getattr(args, name)}")
    if not args.fps <= MAX_FPS:
        raise input_error("render", f"--fps must be at most {MAX_FPS:g}, got {args.fps:g}")
    if not args.camera[2] > 0.0:
        raise input_error("render", f"--camera: the distance must be positive, got {args.camera[2]:g}")
    check_output_folder("render", args.out)
    experiment = experiment_from_arguments(args, "render")
    if experiment.duration * args.fps > MAX_FRAMES:
        raise input_error("render", f"--duration {experiment.duration:g} s at --fps {args.fps:g} makes "
                          f"{experiment.duration * args.fps:.0f} frames, more than {MAX_FRAMES}")
    robot = load("wam7")
    rollout = run(experiment, robot, generated=load_generated(robot, None, "render"))
    indices = frame_indices(len(rollout.time), rollout.sample_time, args.fps)

    def fill(staging: Path) -> None:
        render_frames(rollout.q, "wam7", staging / "frames", indices, args.width, args.height, args.camera)
        encode_video(staging / "frames", args.fps, staging / f"{experiment.name}.mp4")

    out_dir = args.out / experiment.name
    try:
        replace_folder(out_dir, fill, lambda path: (path / "frames").is_dir())
    except subprocess.CalledProcessError as error:
        raise input_error("render", f"ffmpeg failed (exit status {error.returncode}); nothing written") from None
    except OSError as error:
        raise input_error("render", f"{out_dir}: --out: {error.strerror or error}") from None
    video = out_dir / f"{experiment.name}.mp4"
    print(f"wrote {len(indices)} frames to {out_dir / 'frames'}/"
          + (f" and {video}" if video.is_file() else " (no ffmpeg on PATH: no MP4)"))
    return 0
