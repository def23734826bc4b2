"""Pre-training's early stopping: held-out training tasks, a validation loss that follows the model alone, and a stop
after ``patience`` checks without improvement."""

from __future__ import annotations

import numpy as np
import pytest
from point_tasks import tiny_peril

from sb3_peril.peril import updates
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.losses import pretraining_validation_loss
from sb3_peril.peril.updates import PRETRAINING_CHECK_INTERVAL, pretraining_split, run_pretraining


def collected_model(**overrides: object):  # type: ignore[no-untyped-def]
    model = tiny_peril(n_train_tasks=20, pretraining_steps=0, **overrides)
    model.learn(total_timesteps=model.initial_steps * len(model.train_tasks))  # the initial collection only
    return model


def test_split_holds_out_a_tenth_and_none_without_patience() -> None:
    rng = np.random.default_rng(0)
    train, validation = pretraining_split(20, 2, 4, rng)
    assert len(validation) == 2 and len(train) == 18 and not set(train) & set(validation)
    assert sorted([*train, *validation]) == list(range(20))
    train, validation = pretraining_split(20, 2, 0, rng)
    assert len(validation) == 0 and len(train) == 20
    train, validation = pretraining_split(6, 6, 4, rng)  # too few tasks would be left for a meta-batch
    assert len(validation) == 0 and len(train) == 6


def test_stops_after_patience_checks_without_improvement(monkeypatch: pytest.MonkeyPatch) -> None:
    model = collected_model()
    settings, buffers = model._loss_settings(), model.task_buffers
    assert buffers is not None
    sampler = ContextSampler(buffers)
    trained_on: list[int] = []
    real_step = updates.pretraining_step

    def recording_step(policy, sampler, tasks, *args):  # type: ignore[no-untyped-def]
        trained_on.extend(np.asarray(tasks).tolist())
        return real_step(policy, sampler, tasks, *args)

    monkeypatch.setattr(updates, "pretraining_step", recording_step)
    for optimizer in (model.actor.optimizer, model.policy.encoder_optimizer):
        for group in optimizer.param_groups:
            group["lr"] = 0.0  # the model never changes: its validation loss never improves after the first check
    steps = 20 * PRETRAINING_CHECK_INTERVAL
    result = run_pretraining(model.policy, sampler, steps, 2, settings, np.random.default_rng(1), 0, patience=3)
    assert result.steps == 4 * PRETRAINING_CHECK_INTERVAL  # the first check, then 3 without a new best
    assert [step for step, _ in result.validation] == [PRETRAINING_CHECK_INTERVAL * i for i in range(1, 5)]
    assert len({loss for _, loss in result.validation}) == 1  # the same contexts at each check
    _, validation = pretraining_split(20, 2, 3, np.random.default_rng(1))
    assert set(validation) and not set(trained_on) & set(validation)  # never trained on the held-out tasks
    without = run_pretraining(model.policy, sampler, 300, 2, settings, np.random.default_rng(1), 0, patience=0)
    assert without.steps == 300 and without.validation == []


def test_validation_loss_falls_as_pretraining_learns() -> None:
    model = collected_model(pretraining_learning_rate=3e-3)
    settings, buffers = model._loss_settings(), model.task_buffers
    assert buffers is not None
    sampler, tasks = ContextSampler(buffers), np.arange(16, 20)
    before = pretraining_validation_loss(model.policy, sampler, tasks, settings, seed=3)
    assert pretraining_validation_loss(model.policy, sampler, tasks, settings, seed=3) == before
    model.pretrain(600)
    assert 0 < model.pretraining_steps_done <= 600
    after = pretraining_validation_loss(model.policy, sampler, tasks, settings, seed=3)
    assert after < 0.7 * before
