"""``benchmarks/probes/probe_alteration.py``: the ``altered`` rows of a saved model at several sizes of the move."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from point_tasks import TINY_CONFIG
from probes.probe_alteration import ROWS, probe, rates

from sb3_peril import PERIL


def test_the_probe_measures_every_row_at_each_move_and_the_oracle_does_not_see_it(tmp_path: Path) -> None:
    config = {k: v for k, v in TINY_CONFIG.items() if k != "expert"}  # Reach3D's own expert
    model = PERIL("Reach3D-v0", **config)
    model.learn(60)
    model.save(tmp_path / "m.zip")
    near, far = (probe("Reach3D-v0", tmp_path / "m.zip", d, None, n_trials=1, n_rollouts=2) for d in (0.02, 0.05))
    for rows in (near, far):
        assert set(ROWS) <= set(rows)
        for name in ROWS:
            zero, within_3, within_all = (int(x) for x in rates(rows[name]).split("/"))
            assert 0 <= zero <= within_3 <= within_all <= 100
    # the oracle is shown the true task's demonstrations: the move changes nothing of it
    assert near["oracle"]["per_task_success_per_rollout"] == far["oracle"]["per_task_success_per_rollout"]
    assert near["oracle"]["mean_return_per_rollout"] == far["oracle"]["mean_return_per_rollout"]
    # the shown demonstrations do move: the frozen row's returns differ between the two sizes
    assert near["frozen"]["mean_return_per_rollout"] != far["frozen"]["mean_return_per_rollout"]


def test_an_env_without_the_move_s_size_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="alteration_distance"):
        probe("Reach2D-v0", tmp_path / "absent.zip", 0.05, None, n_trials=1, n_rollouts=2)
