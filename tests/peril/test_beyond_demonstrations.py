"""Inference from the agent's own rollouts on a toy family, after a short training with the training conditions
(``encoder_type="pooled"``, ``condition_share``): demonstrations of a moved goal, then a failed rollout, then one
rewarded row of the true task.

The toy's ``altered`` move is deterministic (the goal turned 0.9 rad along its half circle, 0.61 away, 4 success
radii), so the test knows where the demonstrations point. Each posterior is read through the policy: where a
deterministic rollout acting on its mean ends. Medians over 24 test tasks, from five trainings that differ only in
floating-point rounding (the encoder in bfloat16 or float32, two other seeds): the demonstrations' posterior ends
0.018-0.026 from the demonstrated goal, the failed rollout's 0.105-0.283 from it, and one rewarded row's 0.19-0.31
from the true goal. The thresholds sit outside that spread: a training this short is chaotic, and a change that
only reorders a sum moves these figures as much (an earlier calibration on one training read 0.31 and 0.12). With
the agent's rows ignored (``PERILPolicy.posterior`` patched to drop them, checked once) the failure leaves the
belief at the demonstrated goal and the test fails. The encoder runs in float32, the same arithmetic on every
machine: bfloat16's kernels differ between CPUs (on an AMD EPYC with AVX512-BF16 and no AMX, the agreeing rollout's
median read 0.115 in bfloat16 and 0.094 in float32; 0.029 and 0.028 before it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch as th
from point_tasks import MAX_STEPS, point_expert, tiny_peril

from sb3_peril import PERIL
from sb3_peril.demonstrations import generate_demonstrations

#: where the posteriors must lead (distances in the toy's units; success radius 0.15, demonstrated to true goal 0.61)
AT_DEMONSTRATED_GOAL, AWAY_AFTER_FAILURE, AT_TRUE_GOAL = 0.1, 0.05, 0.35


@pytest.fixture(scope="module")
def model() -> PERIL:
    trained = tiny_peril(
        encoder_precision="float32",
        encoder_type="pooled",
        condition_share=0.5,
        w_mi=0.0,
        w_infer=4.0,
        n_train_tasks=30,
        n_test_tasks=24,
        n_epochs=16,
        tasks_per_epoch=10,
        meta_batch_size=8,
        pretraining_steps=500,
        gradient_steps=100,
        batch_size=64,
        context_batch_size=32,
        bc_batch_size=32,
        policy_kwargs={"net_arch": [64, 64], "encoder_arch": [64, 64], "encoder_feature_dim": 32, "factor_arch": [32]},
    )
    trained.learn()
    return trained


def _rollout(model: PERIL, task: Any, z: th.Tensor, seed: int) -> tuple[np.ndarray, th.Tensor]:
    """A deterministic rollout acting on ``z`` in ``task``: where it ends, and its rows with their true rewards."""
    env, policy = model.make_single_env(), model.policy
    env.unwrapped.set_task(task)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(MAX_STEPS):
        with th.no_grad():
            action = policy.actor(policy.actor_input(th.as_tensor(obs)[None], z[None]), deterministic=True)[0].numpy()
        next_obs, _, _, _, info = env.step(policy.unscale_action(action))
        rows.append(np.concatenate([obs, action, [info["sparse_reward"]], next_obs]))
        obs = next_obs
    return np.asarray(obs), th.as_tensor(np.stack(rows), dtype=th.float32)


def test_a_failure_moves_the_belief_away_and_one_rewarded_row_to_the_true_goal(model: PERIL) -> None:
    env, policy = model.make_single_env(), model.policy
    at_demonstrated, after_failure, after_reward = [], [], []
    for i, task in enumerate(model.test_tasks):
        moved = env.unwrapped.altered_task(task, np.random.default_rng(i))  # type: ignore[attr-defined]
        demo_rows = policy.as_context(generate_demonstrations(env, [moved], model.n_demos, expert=point_expert, seed=i)[0])
        true_rows = policy.as_context(generate_demonstrations(env, [task], 1, expert=point_expert, seed=50 + i)[0])
        rewarded_row = true_rows[true_rows[:, policy.obs_dim + policy.action_dim] > 0][:1]
        with th.no_grad():
            z_demos, _ = policy.posterior(demo_rows)
            end, failed = _rollout(model, task, z_demos, seed=i)
            z_failed, _ = policy.posterior(demo_rows, failed)
            z_rewarded, _ = policy.posterior(demo_rows, th.cat([failed, rewarded_row]))
        assert not bool((failed[:, policy.obs_dim + policy.action_dim] > 0).any())  # the rollout did fail
        at_demonstrated.append(np.linalg.norm(end - np.asarray(moved.goal)))
        after_failure.append(np.linalg.norm(_rollout(model, task, z_failed, seed=i)[0] - np.asarray(moved.goal)))
        after_reward.append(np.linalg.norm(_rollout(model, task, z_rewarded, seed=i)[0] - np.asarray(task.goal)))
    assert np.median(at_demonstrated) < AT_DEMONSTRATED_GOAL  # the demonstrations are read
    assert np.median(after_failure) > np.median(at_demonstrated) + AWAY_AFTER_FAILURE
    assert np.median(after_reward) < AT_TRUE_GOAL


def test_own_rows_that_agree_with_the_demonstrations_leave_the_belief_there(model: PERIL) -> None:
    env, policy = model.make_single_env(), model.policy
    before, after = [], []
    for i, task in enumerate(model.test_tasks):
        demo_rows = policy.as_context(generate_demonstrations(env, [task], model.n_demos, expert=point_expert, seed=i)[0])
        with th.no_grad():
            z_demos, _ = policy.posterior(demo_rows)
            end, rows = _rollout(model, task, z_demos, seed=i)
            z_own, _ = policy.posterior(demo_rows, rows)
        before.append(np.linalg.norm(end - np.asarray(task.goal)))
        after.append(np.linalg.norm(_rollout(model, task, z_own, seed=i)[0] - np.asarray(task.goal)))
    print(f"exact, medians: {np.median(before):.3f} from the goal, after the own rollout {np.median(after):.3f}")
    assert np.median(before) < AT_DEMONSTRATED_GOAL
    assert np.median(after) < AT_DEMONSTRATED_GOAL  # a rollout that did what the demonstrations said changes nothing
