"""Make the saved-model fixture of ``tests/peril/test_saved_model_compat.py``: ``peril_point_0.1.0.zip``, a tiny
``peril_a`` model on ``PointTasks-v0`` (``TINY_CONFIG``, seed 0, trained by ``learn()``: the initial collection and
one epoch), and ``peril_point_0.1.0.npz``, what it predicts: the deterministic actions and the new ``predict`` state
for five observations from the context of its first training task's demonstrations, and the posterior means and
standard deviations of three training tasks' demonstrations.

Run it from the repository's root (``python tests/data/make_saved_model_fixture.py``) when what a saved model holds
changes (an option removed or added): the fixture must hold exactly the attributes this version saves, since a model
is loaded by the version that saved it only (:mod:`sb3_peril.peril.saved_models`). One torch thread, fixed seeds:
the same code makes the same weights and predictions.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import torch as th

DATA = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(DATA.parent))  # tests/, for point_tasks

from point_tasks import tiny_peril  # noqa: E402

from sb3_peril import PERIL  # noqa: E402


def make_fixture(data: pathlib.Path = DATA) -> None:
    """Train, save and record the fixture's model in ``data``.

    :param data: the folder that receives ``peril_point_0.1.0.zip`` and ``peril_point_0.1.0.npz``.
    """
    th.set_num_threads(1)
    model = tiny_peril(variant="peril_a").learn()
    model.save(data / "peril_point_0.1.0.zip")
    model = PERIL.load(data / "peril_point_0.1.0.zip", device="cpu")  # record what the saved file predicts
    assert model.demonstrations is not None
    observations = np.random.default_rng(0).uniform(-1, 1, size=(5, 2)).astype(np.float32)
    state = model.policy.initial_state(5, context=model.demonstrations[0])
    actions, new_state = model.predict(observations, state=state, episode_start=np.ones(5, dtype=bool), deterministic=True)
    means, stds = model.policy.demonstration_posteriors(model.demonstrations[:3])
    np.savez(
        data / "peril_point_0.1.0.npz",
        observations=observations,
        state=state,
        actions=actions,
        new_state=new_state,
        posterior_means=means,
        posterior_stds=stds,
    )


if __name__ == "__main__":
    make_fixture()
