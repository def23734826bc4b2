"""Device handling: every tensor on the model's device (runs on CUDA when available, skipped otherwise)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril


@pytest.mark.skipif(not th.cuda.is_available(), reason="needs a CUDA device")
def test_learn_adapt_predict_on_cuda() -> None:
    model = tiny_peril(device="cuda", variant="peril_a")
    model.learn()
    assert all(p.device.type == "cuda" for p in model.policy.parameters())
    assert model.task_buffers is not None and model.task_buffers.device.type == "cuda"
    result = model.adapt(model.test_tasks[0], n_rollouts=2)
    assert result.latents.shape == (2, model.latent_dim)
    actions, state = model.predict(np.zeros((2, 2), dtype=np.float32))
    assert actions.shape == (2, 2) and state.shape[0] == 2


def test_cpu_runs_are_deterministic_with_a_seed() -> None:
    def run() -> np.ndarray:
        model = tiny_peril(seed=3)
        model.learn()
        return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])

    np.testing.assert_array_equal(run(), run())
