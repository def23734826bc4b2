"""What a saved model's reward decoder reads: the task's latent and the place reached, or a shortcut.

The particle belief of meta-test adaptation (``sb3_peril/peril/particle_belief.py``) can only rule out a candidate
latent where the decoder ``p_psi(r | o, a, o', z)`` predicts the sparse reward from ``z`` and the place reached. For
``--n-tasks`` validation tasks (drawn as ``bench_learning.py --split validation`` draws them, never the test split),
each with ``k`` demonstrations, and the posterior mean ``z`` of each task's demonstrations, it prints the decoder's
mean probability of the sparse reward on the demonstrations' rewarded rows

- under the task's own ``z`` (a decoder that has learnt the reward: near 1),
- under the other tasks' ``z`` (a decoder that reads the task: near 0; one that does not: as under the own),
- under the own ``z`` with each row's action replaced by a uniform random one (a decoder that reads the place
  reached: as with the row's action; one that reads the action's size: lower),

and on the unrewarded rows under the own ``z``; and the share of (task, other task) pairs whose rewarded rows the
decoder gives a higher probability under the own ``z`` than under the other's (0.5: it does not tell tasks apart).

    python benchmarks/probes/probe_reward_decoder.py <model.zip> [<model.zip> ...] --env Reach3D-v0 [--n-tasks 30]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/, where bench_learning (the protocol) is

import gymnasium as gym
import numpy as np
import torch as th
from bench_learning import VALIDATION_DEMO_SEED, VALIDATION_SEED

import peril_envs  # noqa: F401  (registers the ids)
from sb3_peril import PERIL, generate_demonstrations


def probe(model: PERIL, env: gym.Env, n_tasks: int, seed: int = 0, expert: Any = None) -> dict[str, float]:
    """The decoder's probabilities on ``n_tasks`` validation tasks' demonstrations (see the module's docstring), made
    by ``expert`` (``None``: the family's registered expert)."""
    decoder = model.policy.reward_decoder
    if decoder is None:
        raise ValueError("the model has no reward decoder (it was trained with w_reward 0)")
    tasks = env.unwrapped.sample_tasks(n_tasks, rng=np.random.default_rng(VALIDATION_SEED))  # type: ignore[attr-defined]
    demos = generate_demonstrations(env, tasks, model.n_demos, seed=VALIDATION_DEMO_SEED, expert=expert)
    means, _ = model.policy.demonstration_posteriors(demos)
    latents = th.as_tensor(means, dtype=th.float32, device=model.policy.device)
    od, ad = decoder.obs_dim, decoder.action_dim
    rng = th.Generator(device=model.policy.device).manual_seed(seed)
    own, other, random_action, unrewarded, pairs = [], [], [], [], []
    with th.no_grad():
        for i, context in enumerate(demos):
            rows = model.policy.as_context(context)
            rewarded = rows[rows[:, od + ad] > 0]
            if len(rewarded) == 0:
                continue
            # [n_tasks, rows] probabilities of the rewarded rows under every task's latent
            p = th.sigmoid(decoder.rows_logits(rewarded, latents))
            own.append(float(p[i].mean()))
            others = th.cat([p[:i], p[i + 1 :]]).mean(dim=1)
            other.append(float(others.mean()))
            pairs.append(float((p[i].mean() > others).float().mean()))
            shuffled = rewarded.clone()
            shuffled[:, od : od + ad] = th.rand(len(rewarded), ad, generator=rng, device=rows.device) * 2 - 1
            random_action.append(float(th.sigmoid(decoder.rows_logits(shuffled, latents[i : i + 1])).mean()))
            quiet = rows[rows[:, od + ad] <= 0]
            unrewarded.append(float(th.sigmoid(decoder.rows_logits(quiet, latents[i : i + 1])).mean()))
    return {
        "own": float(np.mean(own)),
        "other": float(np.mean(other)),
        "random_action": float(np.mean(random_action)),
        "unrewarded": float(np.mean(unrewarded)),
        "own_above_other": float(np.mean(pairs)),
        "tasks": float(len(own)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--env", required=True)
    parser.add_argument("--n-tasks", type=int, default=30)
    args = parser.parse_args()
    th.set_num_threads(1)
    env = gym.make(args.env)
    print(
        f"{args.env}, {args.n_tasks} validation tasks: p(sparse reward) of the demonstrations' rewarded rows under the own z"
        " / the other tasks' z / the own z with random actions; of the unrewarded rows under the own z; share of task "
        "pairs where the own z is above the other's"
    )
    for path in args.models:
        model = PERIL.load(path, env=env, device="cpu")
        r = probe(model, env, args.n_tasks)
        print(
            f"{path.name} (reward_decoder_input {getattr(model, 'reward_decoder_input', 'transition')}): rewarded "
            f"{r['own']:.3f} / {r['other']:.3f} / {r['random_action']:.3f}, unrewarded {r['unrewarded']:.3f}, own above "
            f"other {r['own_above_other']:.2f} ({r['tasks']:.0f} tasks)",
            flush=True,
        )


if __name__ == "__main__":
    main()
