"""A model saved by sb3-peril 0.1.0 (before the package was split into ``peril/`` and ``zoo/``) still loads and
predicts identically.

``data/peril_point_0.1.0.zip`` is a tiny ``peril_a`` model on ``PointTasks-v0`` (seed 0, ``TINY_CONFIG``), saved once
and kept; ``data/peril_point_0.1.0.npz`` holds what it predicted when it was saved: deterministic actions and the new
``predict`` state for five observations from the context of its first training task's demonstrations, and the
posterior means and standard deviations of three training tasks' demonstrations.
"""

from __future__ import annotations

import pathlib

import numpy as np

from sb3_peril import PERIL

DATA = pathlib.Path(__file__).resolve().parents[1] / "data"


def test_model_saved_by_0_1_0_loads_and_predicts_identically() -> None:
    model = PERIL.load(DATA / "peril_point_0.1.0.zip", device="cpu")
    expected = np.load(DATA / "peril_point_0.1.0.npz")
    assert model.variant == "peril_a" and model.w_aux > 0 and len(model.train_tasks) == 6
    assert model.demonstrations is not None
    state = model.policy.initial_state(5, context=model.demonstrations[0])
    np.testing.assert_array_equal(state, expected["state"])
    actions, new_state = model.predict(
        expected["observations"], state=state, episode_start=np.ones(5, dtype=bool), deterministic=True
    )
    np.testing.assert_array_equal(actions, expected["actions"])
    np.testing.assert_array_equal(new_state, expected["new_state"])
    means, stds = model.policy.demonstration_posteriors(model.demonstrations[:3])
    np.testing.assert_array_equal(means, expected["posterior_means"])
    np.testing.assert_array_equal(stds, expected["posterior_stds"])
    # the three tasks' posteriors differ: the check above is not comparing three copies of the prior
    assert np.abs(means[0] - means[1]).max() > 1e-4
