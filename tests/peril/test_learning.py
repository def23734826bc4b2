"""Learning smoke test: meta-training lifts zero-shot success on held-out tasks well above an untrained model's.

On ``PointTasks-v0`` (a point must reach a hidden goal on a half circle; 20 training and 10 held-out tasks), with
the ``peril`` preset, 64-unit networks and 5000 gradient steps: about 100 s on one CPU thread.
"""

from __future__ import annotations

import time

import pytest
from point_tasks import ENV_ID, point_expert

from sb3_peril import PERIL

SMOKE_CONFIG = {
    "n_train_tasks": 20,
    "n_test_tasks": 10,
    "expert": point_expert,
    "n_epochs": 20,
    "tasks_per_epoch": 8,
    "meta_batch_size": 8,
    "steps_prior": 40,
    "steps_posterior": 40,
    "initial_steps": 40,
    "pretraining_steps": 200,
    "gradient_steps": 250,
    "batch_size": 64,
    "reward_scale": 5.0,
    "seed": 0,
    "device": "cpu",
    "policy_kwargs": {"net_arch": [64, 64], "encoder_arch": [64, 64], "encoder_feature_dim": 32, "factor_arch": [32]},
}


def test_meta_training_beats_untrained_zero_shot() -> None:
    model = PERIL(ENV_ID, variant="peril", **SMOKE_CONFIG)  # type: ignore[arg-type]
    before = model.evaluate_tasks(n_rollouts=3)
    start = time.perf_counter()
    model.learn()
    elapsed = time.perf_counter() - start
    after = model.evaluate_tasks(n_rollouts=3)
    print(
        f"\nsmoke: {model.num_timesteps} steps, {elapsed:.0f} s; zero-shot {before['zero_shot_rate']:.2f} -> "
        f"{after['zero_shot_rate']:.2f}, within 3 rollouts {before['success_after_3']:.2f} -> {after['success_after_3']:.2f}"
    )
    assert after["zero_shot_rate"] >= before["zero_shot_rate"] + 0.3
    assert after["success_after_3"] >= 0.5


def cpu_budget(env_id: str) -> dict:
    """The family's CPU budget, read from ``hyperparams/cpu/peril.yml`` (the one place it is set)."""
    import yaml

    from sb3_peril.zoo import default_config

    with open(default_config("peril", "cpu")) as f:
        config = dict(yaml.safe_load(f)[env_id])
    config.pop("policy", None)
    return config


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["Reach2D-v0", "Peg2D-v0"])
def test_cpu_budget_zero_shot_and_success_within_3_rollouts(env_id: str) -> None:
    config = cpu_budget(env_id)
    total = config.pop("n_timesteps")
    model = PERIL(env_id, variant="peril", seed=0, device="cpu", **config)
    start = time.perf_counter()
    model.learn(total_timesteps=total)
    metrics = model.evaluate_tasks(n_rollouts=3, n_trials=2)
    print(
        f"\n{env_id} peril: {time.perf_counter() - start:.0f} s, zero-shot {metrics['zero_shot_rate']:.2f}, "
        f"within 3 rollouts {metrics['success_after_3']:.2f}"
    )
    assert metrics["zero_shot_rate"] >= 0.5 and metrics["success_after_3"] >= 0.8
