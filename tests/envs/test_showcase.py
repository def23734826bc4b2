"""``python -m peril_envs.showcase``: the scripted expert's episode of a family as a GIF, and the overview PNG."""

from __future__ import annotations

import pathlib

import imageio.v3 as iio
import numpy as np

from peril_envs.showcase import main, roll_expert


def test_showcase_writes_a_gif_of_a_successful_expert_episode_and_the_overview(tmp_path: pathlib.Path) -> None:
    assert main(["--env", "Reach2D-v0", "--output", str(tmp_path)]) == 0
    gif = iio.imread(tmp_path / "Reach2D-v0.gif")
    frames, success, _ = roll_expert("Reach2D-v0")
    assert success
    assert 1 < gif.shape[0] <= len(frames) and gif.shape[1:3] == frames[0].shape[:2]  # GIF writers merge still frames
    assert not np.array_equal(gif[0], gif[-1])  # the arm moved
    overview = iio.imread(tmp_path / "overview.png")
    assert overview.shape[0] == frames[0].shape[0] and overview.shape[1] == 4 * frames[0].shape[1]
