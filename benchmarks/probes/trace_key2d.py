"""Why Key2D's handle is not turned: the zero-shot rollouts of a saved model, step by step, sorted by where they fail.

Each rollout acts on the posterior of the task's demonstrations (as the first rollout of the protocol: stochastic
actions, ``predict`` with the demonstrations' state, nothing observed) and is put in the first phase it never
completes:

- ``not inserted``: the key's tip never came within the success radius of the hinge;
- ``not turned``: inserted, but the handle never left 0 by the angle tolerance;
- ``wrong way``: the handle turned most away from ``alpha``'s side;
- ``short``: turned the right way, never as far as ``alpha`` (by the angle tolerance);
- ``jumped``: turned past ``alpha`` without a step within the tolerance of it;
- ``passed``: within the tolerance of ``alpha`` at some step but not at the last (turned on past it, or pulled out);
- ``solved``: at ``alpha`` with the key in at the last step, as success holds.

    python benchmarks/probes/trace_key2d.py MODEL.zip [--split validation|test] [--n-trials 2] [--out traces.json]
    python benchmarks/probes/trace_key2d.py MODEL.zip --turn-actions  # what the policy does with the handle near alpha

``--turn-actions`` rolls the model on the posterior mean of each task's demonstrations, sampling its actions as the
protocol does, and at every step with the key inserted compares the turn the actor commands (its squashed mean and
its pre-squash std, towards alpha's side) with the scripted expert's on the same observation, by how far the handle
still has to turn to alpha.

Prints the count of each phase and, for the rollouts that were inserted, the step of insertion and the angle reached
against ``alpha``; ``--out`` writes every rollout's trace (distance and handle angle per step) as JSON.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/, where bench_learning (the protocol) is

import gymnasium as gym
import numpy as np
import torch as th
from bench_learning import budget_config, meta_test_tasks
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

from peril_envs.experts import expert_action, expert_for
from peril_envs.key2d import ANGLE_TOLERANCE
from peril_envs.planar_family import SUCCESS_RADIUS
from sb3_peril import PERIL

PHASES = ("not inserted", "not turned", "wrong way", "short", "jumped", "passed", "solved")


def phase_of(distances: np.ndarray, angles: np.ndarray, alpha: float) -> str:
    """The first phase the rollout of ``distances`` (px) and handle ``angles`` (rad) never completes (see above)."""
    if distances.min() >= SUCCESS_RADIUS:
        return "not inserted"
    if np.abs(angles).max() < ANGLE_TOLERANCE:
        return "not turned"
    if np.sign(angles[np.argmax(np.abs(angles))]) != np.sign(alpha):
        return "wrong way"
    if np.abs(angles - alpha).min() >= ANGLE_TOLERANCE:
        return "short" if np.abs(angles).max() < abs(alpha) else "jumped"
    if abs(angles[-1] - alpha) >= ANGLE_TOLERANCE or distances[-1] >= SUCCESS_RADIUS:
        return "passed"
    return "solved"


def trace(env: gym.Env, task: Any, act: Callable[[np.ndarray], np.ndarray], seed: int) -> dict[str, Any]:
    """One rollout of ``act`` (observation to action) in ``task``: distance and handle angle per step."""
    env.unwrapped.set_task(task)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=seed)
    distances, angles = [], []
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(act(obs))
        distances.append(float(info["distance"]))
        angles.append(float(env.unwrapped.handle_angle))  # type: ignore[attr-defined]
        done = terminated or truncated
    d, a = np.asarray(distances), np.asarray(angles)
    inserted = np.flatnonzero(d < SUCCESS_RADIUS)
    return {
        "alpha": float(task.alpha),
        "phase": phase_of(d, a, float(task.alpha)),
        "solved_at_some_step": bool(((d < SUCCESS_RADIUS) & (np.abs(a - task.alpha) < ANGLE_TOLERANCE)).any()),
        "largest_turn_step": float(np.abs(np.diff(a)).max()) if len(a) > 1 else 0.0,
        "insertion_step": int(inserted[0]) if len(inserted) else None,
        "steps": len(d),
        "max_turn": float(a[np.argmax(np.abs(a))]),
        "final_angle": float(a[-1]),
        "final_key_angle": float(math.atan2(obs[3], obs[2])),
        "distance": distances,
        "angle": angles,
    }


#: the bins of the remaining turn to alpha, towards alpha's side (rad; negative: past alpha)
TURN_BINS = ((-math.inf, -0.15), (-0.15, -0.05), (-0.05, 0.05), (0.05, 0.15), (0.15, 0.3), (0.3, math.inf))


def turn_actions(model: PERIL, env: gym.Env, tasks: list[Any], demos: list[Any], n_trials: int) -> np.ndarray:
    """Per inserted step of ``n_trials`` rollouts per task (sampled actions on the posterior mean of the task's
    demonstrations), towards alpha's side: the remaining turn to alpha, the actor's squashed mean turn, its pre-squash
    std, the sampled turn and the expert's turn on the same observation (``[steps, 5]``)."""
    policy, rows = model.policy, []
    for i, (task, demo) in enumerate(zip(tasks, demos)):
        with th.no_grad():
            z, _ = policy.posterior(policy.as_context(demo))
        side = float(np.sign(task.alpha))
        for j in range(n_trials):
            env.unwrapped.set_task(task)  # type: ignore[attr-defined]
            obs, _ = env.reset(seed=1000 * i + j)
            done = False
            while not done:
                handle = float(env.unwrapped.handle_angle)  # type: ignore[attr-defined]
                with th.no_grad():
                    inputs = policy.actor_input(th.as_tensor(obs)[None], z[None])
                    mean, log_std, _ = policy.actor.get_action_dist_params(inputs)
                    action, _ = cast(SquashedDiagGaussianDistribution, policy.actor.action_dist).log_prob_from_params(
                        mean, log_std
                    )
                sampled = action[0].numpy()
                x, y, _ = env.unwrapped.tip_pose  # type: ignore[attr-defined]
                if math.dist(task.goal, (x, y)) < SUCCESS_RADIUS:
                    expert = expert_action(task, obs, handle)
                    turn = (float(np.tanh(mean[0, 2])), float(th.exp(log_std[0, 2])), float(sampled[2]), float(expert[2]))
                    rows.append(((task.alpha - handle) * side, turn[0] * side, turn[1], turn[2] * side, turn[3] * side))
                obs, _, terminated, truncated, _ = env.step(policy.unscale_action(sampled))
                done = terminated or truncated
    return np.asarray(rows, dtype=np.float64).reshape(-1, 5)


def turn_table(rows: np.ndarray) -> list[str]:
    """The rows of :func:`turn_actions` by :data:`TURN_BINS`: count, and the means (sampled: with its std)."""
    lines = [
        "remaining turn to alpha (rad) | steps | actor's mean turn | actor's std (pre-squash) | sampled turn | expert's turn",
        "--- | --- | --- | --- | --- | ---",
    ]
    for low, high in TURN_BINS:
        held = rows[(rows[:, 0] >= low) & (rows[:, 0] < high)]
        if len(held):
            lines.append(
                f"[{low:+.2f}, {high:+.2f}) | {len(held)} | {held[:, 1].mean():+.2f} | {held[:, 2].mean():.2f} | "
                f"{held[:, 3].mean():+.2f} +- {held[:, 3].std():.2f} | {held[:, 4].mean():+.2f}"
            )
    return lines


def _model_action(model: PERIL, state: list[np.ndarray], deterministic: bool, obs: np.ndarray) -> np.ndarray:
    """``model``'s action on the posterior of its ``predict`` state (``state[0]``, the demonstrations', kept)."""
    action, state[0] = model.predict(obs[None], state[0], deterministic=deterministic)
    return action[0]


def _expert_action(expert: Any, obs: np.ndarray) -> np.ndarray:
    action, _ = expert.predict(obs, state=None, episode_start=None, deterministic=True)
    return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--split", default="validation", choices=("validation", "test"))
    parser.add_argument("--n-trials", type=int, default=2, help="rollouts per task")
    parser.add_argument("--deterministic", action="store_true", help="act on the actor's mean (default: stochastic)")
    parser.add_argument("--expert", action="store_true", help="trace the scripted expert instead of the model")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--turn-actions", action="store_true", help="the actor's turn near alpha against the expert's")
    args = parser.parse_args()
    th.set_num_threads(1)
    model = PERIL.load(args.model, env=gym.make("Key2D-v0"), device="cpu")
    config = budget_config("Key2D-v0", "peril", "cpu")
    tasks, demos = meta_test_tasks(
        model.make_single_env(), "Key2D-v0", config["n_train_tasks"], config["n_test_tasks"], model.n_demos, args.split
    )
    th.manual_seed(0)
    if args.turn_actions:
        rows = turn_actions(model, model.make_single_env(), tasks, demos, args.n_trials)
        who = f"{len(tasks)} {args.split} tasks x {args.n_trials} rollouts of {args.model.name}"
        print(f"{len(rows)} inserted steps of {who}:")
        print("\n".join(turn_table(rows)))
        return
    env, traces = model.make_single_env(), []
    for i, (task, demo) in enumerate(zip(tasks, demos)):
        for j in range(args.n_trials):
            if args.expert:
                expert = expert_for(env)
                getattr(expert, "reset", lambda: None)()
                act = functools.partial(_expert_action, expert)
            else:
                act = functools.partial(_model_action, model, [model.policy.initial_state(1, demo)], args.deterministic)
            traces.append(trace(env, task, act, 1000 * i + j))
    counts = Counter(t["phase"] for t in traces)
    who = "the scripted expert" if args.expert else args.model.name
    print(f"{len(traces)} rollouts ({len(tasks)} {args.split} tasks x {args.n_trials}) of {who}:")
    for phase in PHASES:
        print(f"  {phase:13s} {counts.get(phase, 0):3d}")
    solved = sum(t["solved_at_some_step"] for t in traces)
    print(f"solved at some step (the exact protocol's success): {solved} of {len(traces)}")
    steps = [t["largest_turn_step"] for t in traces if t["insertion_step"] is not None]
    if steps:
        print(f"largest turn of the handle in one step, median over inserted rollouts: {np.median(steps):.3f} rad")
    key_lead = [t["final_key_angle"] - t["final_angle"] for t in traces if t["insertion_step"] is not None]
    if key_lead:
        lead = np.asarray(key_lead) * np.sign([t["alpha"] for t in traces if t["insertion_step"] is not None])
        print(
            f"final key angle - handle angle, towards alpha's side (inserted): mean {lead.mean():+.3f}, "
            f"std {lead.std():.3f} rad"
        )
    print("inserted rollouts: phase, insertion step / steps, alpha, largest turn, final handle angle, final key angle (rad)")
    for t in sorted((t for t in traces if t["insertion_step"] is not None), key=lambda t: PHASES.index(t["phase"])):
        print(
            f"  {t['phase']:13s} {t['insertion_step']:3d}/{t['steps']}  alpha {t['alpha']:+.2f}  turn {t['max_turn']:+.2f}"
            f"  final {t['final_angle']:+.2f}  key {t['final_key_angle']:+.2f}  "
            + ("  solved at a step" if t["solved_at_some_step"] else "")
        )
    if args.out is not None:
        args.out.write_text(json.dumps({"model": str(args.model), "split": args.split, "traces": traces}))


if __name__ == "__main__":
    main()
