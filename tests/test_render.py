"""`python -m wamrc render` draws the arm offscreen (MUJOCO_GL=egl: Mesa's software EGL).

The command runs in a subprocess because MuJoCo picks its OpenGL back-end when it is first
imported, and the test process has imported it already."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from PIL import Image

from wamrc.experiments.render import frame_indices


def test_frame_indices_sample_the_run_at_the_frame_rate():
    np.testing.assert_array_equal(frame_indices(1000, 1e-3, 4.0), [0, 250, 500, 750])
    assert frame_indices(10, 1e-3, 1e4).max() == 9


def test_render_writes_frames_of_the_moving_arm(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    command = [sys.executable, "-m", "wamrc", "render", "--trajectory", "A", "--duration", "4", "--fps", "1",
               "--width", "96", "--height", "72", "--out", str(tmp_path)]
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert [path.name for path in tmp_path.iterdir()] == ["A_rc_D0_d0=0_d1=0"], "a staging folder left behind"
    frames = sorted((tmp_path / "A_rc_D0_d0=0_d1=0" / "frames").glob("frame*.png"))
    assert len(frames) == 4
    images = [np.asarray(Image.open(frame)) for frame in frames]
    assert all(image.shape == (72, 96, 3) for image in images)
    assert images[0].std() > 5.0, "a blank frame"
    assert np.abs(images[0].astype(int) - images[-1].astype(int)).max() > 50, "the arm did not move (0 s vs 3 s)"
