"""Training under the meta-test conditions: ``act_under_conditions`` (the actor and the critics of a task collected
under a condition see what it was shown) and ``terminate_on_success`` (training episodes end at their first success).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril
from test_buffers import with_distinct_demos

from sb3_peril.peril.context_sampler import ContextSampler


def _shown(buffers: Any, task: int, value: float) -> None:
    """Show ``task`` two demonstrations of a training condition (``altered``, code 1) whose rows all hold ``value``."""
    buffers.set_shown(task, [np.full((10, buffers.width), value, dtype=np.float32)] * 2, 1)


def test_a_task_under_a_condition_acts_on_the_demonstrations_it_was_shown() -> None:
    buffers = with_distinct_demos()
    _shown(buffers, 1, -5.0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        ctx = ContextSampler(buffers).sample_mixed_context(
            np.array([0, 1, 2]), 2, 2, rng, n_heldout=1, act_under_conditions=True
        )
        assert ctx.bc_tasks is not None and ctx.bc_tasks.tolist() == [True, False, True]
        demos = [set(ctx.context[i][ctx.demo_mask[i]][:, 0].tolist()) for i in range(3)]
        assert demos[1] <= {-5.0} and ctx.demo_mask[1].any()  # task 1: the shown rows only, and always some
        assert all(0 < v <= 3 for v in demos[0]) and all(20 < v <= 23 for v in demos[2])
        cloned = set(ctx.clone_rows[1][ctx.clone_mask[1]][:, 0].tolist())
        assert cloned and all(10 < v <= 13 for v in cloned)  # L_infer still clones the true task's demonstrations
        inference = ctx.inference
        assert inference is not None
        shared = inference.shared & inference.mask
        th.testing.assert_close(inference.context[shared], ctx.context[shared])  # "shared" rows are the very rows
        assert bool(inference.mask[1, :20].any() & inference.shared[1, :20].all())  # the shown rows serve both, in place
    ctx = ContextSampler(buffers).sample_mixed_context(np.array([0, 1, 2]), 2, 2, rng, n_heldout=1)
    assert ctx.bc_tasks is None  # without the option: every context holds the task's own demonstrations
    assert all(10 < v <= 13 for v in ctx.context[1][ctx.demo_mask[1]][:, 0].tolist())


def test_l_bc_leaves_out_the_tasks_acting_under_a_condition() -> None:
    model = tiny_peril(condition_share=1.0, w_infer=1.0, gradient_steps=1, act_under_conditions=True).learn()
    buffers = model.task_buffers
    assert buffers is not None
    shown = np.flatnonzero(buffers.shown_condition > 0)
    exact = np.flatnonzero(buffers.shown_condition == 0)
    assert len(shown) >= 2 and len(exact) >= 2
    settings = model._loss_settings()

    def bc(tasks: np.ndarray) -> float:
        return model.compute_losses(tasks, 8, settings)["bc"].item()

    assert bc(shown[:2]) == 0.0
    assert bc(exact[:2]) > 0.0
    settings = dataclasses.replace(settings, act_under_conditions=False)  # the same tasks, their own demonstrations
    assert bc(shown[:2]) > 0.0


def test_act_under_conditions_needs_training_conditions() -> None:
    with pytest.raises(ValueError, match="act_under_conditions=True needs condition_share > 0"):
        tiny_peril(act_under_conditions=True)


def test_training_episodes_end_at_their_first_success_and_meta_test_ones_do_not() -> None:
    from sb3_peril.demonstrations import default_expert_factory

    model = tiny_peril("Reach2D-v0", expert=None, terminate_on_success=True)
    model.learn(total_timesteps=0)
    env = model.get_env()
    assert env is not None and env.get_attr("terminate_on_success") == [True]
    assert model.make_single_env().unwrapped.terminate_on_success is False  # type: ignore[attr-defined]
    env.env_method("set_task", model.train_tasks[0], indices=0)
    expert = default_expert_factory(env.envs[0])  # type: ignore[attr-defined]
    obs, dones, n_steps = env.reset(), np.zeros(1, dtype=bool), 0
    while not dones[0]:
        obs, _, dones, infos = env.step(expert.predict(obs[0], deterministic=True)[0][None])
        n_steps += 1
    assert infos[0]["is_success"] and not infos[0].get("TimeLimit.truncated", False) and n_steps < 60


def test_terminate_on_success_needs_an_env_that_can() -> None:
    with pytest.raises(ValueError, match="terminate_on_success=True needs an env with a terminate_on_success attribute"):
        tiny_peril(terminate_on_success=True).learn(total_timesteps=0)
