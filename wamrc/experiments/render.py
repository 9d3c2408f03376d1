"""`python -m wamrc render`: render a Case 2 rollout of the WAM offscreen, as PNG frames (and
an MP4 when ffmpeg is on PATH).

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
from wamrc.cli import comma_separated, input_error  # noqa: E402
from wamrc.experiments.case2 import (  # noqa: E402
    add_experiment_arguments,
    experiment_from_arguments,
    load_generated,
    run,
)
from wamrc.plant.simulator import Plant, PlantOptions  # noqa: E402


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
        for number, index in enumerate(indices):
            plant.data.qpos[:] = q[index]
            mujoco.mj_kinematics(plant.model, plant.data)
            renderer.update_scene(plant.data, camera=view)
            path = out_dir / f"frame{number:05d}.png"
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
    parser.add_argument("--fps", type=float, default=30.0, help="frames per simulated second (default 30)")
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
    if not args.fps > 0.0:
        raise input_error("render", f"--fps must be positive, got {args.fps}")
    experiment = experiment_from_arguments(args, "render")
    robot = load("wam7")
    rollout = run(experiment, robot, generated=load_generated(robot, None, "render"))
    out_dir = args.out / experiment.name
    indices = frame_indices(len(rollout.time), rollout.sample_time, args.fps)
    frames = render_frames(rollout.q, "wam7", out_dir / "frames", indices, args.width, args.height, args.camera)
    video = encode_video(out_dir / "frames", args.fps, out_dir / f"{experiment.name}.mp4")
    print(f"wrote {len(frames)} frames to {out_dir / 'frames'}/"
          + (f" and {video}" if video else " (no ffmpeg on PATH: no MP4)"))
    return 0
