"""Task inference: after a short pre-training, the posterior of a task's demonstrations tells it from other tasks.

On ``PointTasks-v0`` (goals on a half circle), new demonstrations of held-out tasks must give posterior means that
are several posterior standard deviations apart for tasks whose goals differ. This fails when the encoder collapses
to the prior (``L_bc`` not reaching it, or ``L_KL`` dominating) or encodes the demonstrations rather than the task.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
from point_tasks import ENV_ID, point_expert

from sb3_peril import PERIL
from sb3_peril.demonstrations import generate_demonstrations

CONFIG = {
    "n_train_tasks": 16,
    "n_test_tasks": 6,
    "expert": point_expert,
    "initial_steps": 20,
    "meta_batch_size": 8,
    "tasks_per_epoch": 8,
    "pretraining_steps": 400,
    "seed": 0,
    "device": "cpu",
    "policy_kwargs": {"net_arch": [64, 64], "encoder_arch": [64, 64], "encoder_feature_dim": 32, "factor_arch": [32]},
}


def posteriors(model: PERIL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Posterior means and stds of new demonstrations of each test task, and the tasks' goals."""
    env = model.make_single_env()
    demos = generate_demonstrations(env, model.test_tasks, model.n_demos, expert=point_expert, seed=12345)
    means, stds = model.policy.demonstration_posteriors(demos)
    goals = np.array([t.goal for t in model.test_tasks])
    return means, stds, goals


def test_pretraining_makes_posteriors_of_different_tasks_stds_apart() -> None:
    model = PERIL(ENV_ID, variant="peril", **CONFIG)  # type: ignore[arg-type]
    start = time.perf_counter()
    model.learn(total_timesteps=CONFIG["n_train_tasks"] * CONFIG["initial_steps"])  # initial collection + pre-training
    means, stds, goals = posteriors(model)
    separations = []
    for i, j in itertools.combinations(range(len(goals)), 2):
        if np.linalg.norm(goals[i] - goals[j]) > 0.2:  # goals farther apart than the success radius allows to share
            separations.append(np.linalg.norm(means[i] - means[j]) / max(stds[i].max(), stds[j].max()))
    print(
        f"\n{time.perf_counter() - start:.0f} s; separations in posterior stds: min {min(separations):.1f}, "
        f"median {np.median(separations):.1f}"
    )
    assert separations and min(separations) >= 3.0


def test_paper_recipe_collapses_to_the_prior() -> None:
    # the paper's pre-training as written (L_bc with z detached, L_KL at 0.1): the failure the fixed preset removes
    model = PERIL(ENV_ID, variant="peril_paper", **CONFIG)  # type: ignore[arg-type]
    model.learn(total_timesteps=CONFIG["n_train_tasks"] * CONFIG["initial_steps"])
    means, stds, _ = posteriors(model)
    spread = np.linalg.norm(means - means.mean(0), axis=1).max()
    assert spread < stds.min()
