"""Roll the scripted expert on a task of each family and write what it sees: one GIF per env and an overview PNG.

Usage: ``python -m peril_envs.showcase [--output showcase_output] [--seed 0] [--env Peg2D-v0 ...]``
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
from PIL import Image

from peril_envs import ENV_IDS, task_split
from peril_envs.experts import expert_for


def roll_expert(env_id: str, seed: int = 0) -> tuple[list[np.ndarray], bool, float]:
    """Frames of one expert episode on the first held-out test task of ``env_id``, its success and its return."""
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        _, test_tasks = task_split(env_id, seed=seed)
        obs, _ = env.reset(seed=seed, options={"task": test_tasks[0]})
        expert = expert_for(env)
        frames, success, total, done = [env.render()], False, 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(expert.predict(obs)[0])
            frames.append(env.render())
            success, total, done = success or bool(info["is_success"]), total + float(reward), terminated or truncated
        return [np.asarray(f) for f in frames if f is not None], success, total
    finally:
        env.close()


def _tile(frames: Sequence[np.ndarray], columns: int = 3) -> np.ndarray:
    height = max(f.shape[0] for f in frames)
    width = max(f.shape[1] for f in frames)
    rows = -(-len(frames) // columns)
    sheet = np.full((rows * height, columns * width, 3), 255, dtype=np.uint8)
    for i, frame in enumerate(frames):
        r, c = divmod(i, columns)
        sheet[r * height : r * height + frame.shape[0], c * width : c * width + frame.shape[1]] = frame
    return sheet


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m peril_envs.showcase", description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("showcase_output"), help="output folder (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the task split and of the reset (default: %(default)s)")
    parser.add_argument("--env", nargs="+", default=list(ENV_IDS), choices=ENV_IDS, help="env ids (default: all)")
    args = parser.parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    finals = []
    for env_id in args.env:
        start = time.perf_counter()
        frames, success, total = roll_expert(env_id, args.seed)
        path = args.output / f"{env_id}.gif"
        iio.imwrite(path, np.stack(frames), duration=100, loop=0)
        finals.append(frames[len(frames) // 3])
        finals.append(frames[-1])
        seconds = time.perf_counter() - start
        print(f"{env_id:12s} success={success!s:5s} return={total:8.2f} {len(frames)} frames -> {path} ({seconds:.1f} s)")
    overview = args.output / "overview.png"
    Image.fromarray(_tile(finals, columns=4)).save(overview)
    print(f"overview (a third of the way, and the end, of each episode) -> {overview}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
