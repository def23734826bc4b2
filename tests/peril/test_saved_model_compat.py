"""A model saved by sb3-peril 0.1.0 still loads and predicts identically.

``data/peril_point_0.1.0.zip`` is a tiny ``peril_a`` model on ``PointTasks-v0`` (seed 0, ``TINY_CONFIG``), kept with
every option it has and the version that saved it (:mod:`sb3_peril.peril.saved_models`); ``data/peril_point_0.1.0.npz``
holds what it predicted when it was trained: deterministic actions and the new ``predict`` state for five
observations from the context of its first training task's demonstrations, and the posterior means and standard
deviations of three training tasks' demonstrations. ``data/make_saved_model_fixture.py`` makes both, again whenever
what a saved model holds changes. Another version of sb3-peril refuses the file: that version keeps
a model it saved instead.

"Identically" is to within float32 rounding (``ULP_TOLERANCE``): the same arithmetic on another CPU's kernels can
round a last bit differently (one action of ten differed by 6e-8 on a Xeon with AMX), while a model that loads
wrongly differs in the first digits.
"""

from __future__ import annotations

import pathlib

import numpy as np

from sb3_peril import PERIL

DATA = pathlib.Path(__file__).resolve().parents[1] / "data"
#: relative and absolute tolerance: a few float32 roundings
ULP_TOLERANCE = {"rtol": 1e-5, "atol": 1e-6}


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
    np.testing.assert_allclose(actions, expected["actions"], **ULP_TOLERANCE)
    np.testing.assert_allclose(new_state, expected["new_state"], **ULP_TOLERANCE)
    means, stds = model.policy.demonstration_posteriors(model.demonstrations[:3])
    np.testing.assert_allclose(means, expected["posterior_means"], **ULP_TOLERANCE)
    np.testing.assert_allclose(stds, expected["posterior_stds"], **ULP_TOLERANCE)
    # the three tasks' posteriors differ: the check above is not comparing three copies of the prior
    assert np.abs(means[0] - means[1]).max() > 1e-4
