"""save/load round trip: identical deterministic predictions, adaptation latents and task buffers."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import torch as th
from point_tasks import assert_same_predictions, tiny_peril

from sb3_peril import PERIL


@pytest.fixture(scope="module")
def trained() -> PERIL:
    model = tiny_peril(variant="peril_a")
    model.learn()
    return model


def test_save_load_predictions_and_latents(trained: PERIL, tmp_path: pathlib.Path) -> None:
    path = tmp_path / "peril.zip"
    trained.save(path)
    loaded = PERIL.load(path, device="cpu")
    assert loaded.variant == "peril_a" and loaded.w_aux == trained.w_aux
    assert loaded.train_tasks == trained.train_tasks and loaded.test_tasks == trained.test_tasks
    for name, tensor in trained.policy.state_dict().items():
        assert th.equal(tensor, loaded.policy.state_dict()[name]), name
    assert_same_predictions(trained, loaded)
    # adaptation: same latents and returns (seeded latent draws and resets)
    task = trained.test_tasks[0]
    r1 = trained.adapt(task, n_rollouts=2, seed=3)
    r2 = PERIL.load(path, env=trained.make_single_env(), device="cpu").adapt(task, n_rollouts=2, seed=3)
    np.testing.assert_array_equal(r1.latents, r2.latents)
    np.testing.assert_array_equal(r1.returns, r2.returns)
    # optimiser states are kept (encoder optimiser included)
    assert (
        loaded.policy.encoder_optimizer.state_dict()["state"].keys()
        == trained.policy.encoder_optimizer.state_dict()["state"].keys()
    )


def test_load_then_continue_learning(trained: PERIL, tmp_path: pathlib.Path) -> None:
    trained.save(tmp_path / "m.zip")
    trained.save_replay_buffer(tmp_path / "buffers.pkl")
    loaded = PERIL.load(tmp_path / "m.zip", env=trained.env, device="cpu")
    loaded.load_replay_buffer(tmp_path / "buffers.pkl")
    assert loaded.task_buffers is not None and trained.task_buffers is not None
    np.testing.assert_array_equal(loaded.task_buffers.observations, trained.task_buffers.observations)
    np.testing.assert_array_equal(loaded.task_buffers.demo_context, trained.task_buffers.demo_context)
    steps = loaded.num_timesteps
    loaded.learn(total_timesteps=40, reset_num_timesteps=False)
    assert loaded.num_timesteps == steps + 40


def test_load_replay_buffer_rejects_other_objects(trained: PERIL, tmp_path: pathlib.Path) -> None:
    from stable_baselines3.common.save_util import save_to_pkl

    save_to_pkl(tmp_path / "x.pkl", {"not": "buffers"})
    with pytest.raises(TypeError, match="TaskBuffers"):
        trained.load_replay_buffer(tmp_path / "x.pkl")
