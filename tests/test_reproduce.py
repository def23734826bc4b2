"""``benchmarks/reproduce.py``: the sweep runs its runs on a local Ray, and a sweep killed after its first run, then
started again, runs only the missing one; the resources a trial asks for reach Ray Tune (the cluster's own test:
``test_ray_cluster.py``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray.tune")

REPO = Path(__file__).resolve().parent.parent
TINY = ["n_train_tasks=6", "n_test_tasks=2", "meta_batch_size=2", "tasks_per_epoch=2", "pretraining_steps=2"]
TINY += ["gradient_steps=2", "steps_prior=20", "steps_posterior=20", "initial_steps=20"]


def _sweep(out_dir: Path) -> list[str]:
    return [
        sys.executable,
        str(REPO / "benchmarks" / "reproduce.py"),
        "--families",
        "Reach2D-v0",
        "--methods",
        "peril",
        "--seeds",
        "0",
        "1",
        "--n-timesteps",
        "200",
        "--eval-freq",
        "100",
        "--n-trials",
        "1",
        "--n-rollouts",
        "1",
        "--max-concurrent",
        "1",
        "--out-dir",
        str(out_dir),
        "--set",
        *TINY,
    ]


def _tiny_run(**extra: Any) -> dict[str, Any]:
    """The config of one tiny Reach2D PERIL run of the sweep (``sweep_run.measure_run``), with ``extra``."""
    return {
        "env_id": "Reach2D-v0",
        "method": "peril",
        "seed": 0,
        "budget": "cpu",
        "eval_freq": 10_000,
        "n_trials": 1,
        "n_rollouts": 2,
        "n_timesteps": 200,
        "overrides": {k: int(v) for k, v in (pair.split("=") for pair in TINY)},
        "held_out": None,
        "condition": "exact",
        "command": "test",
        **extra,
    }


@pytest.mark.timeout(300)
def test_a_killed_sweep_resumes_with_only_the_missing_run(tmp_path: Path) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_DISABLE_DOCKER_CPU_WARNING": "1"}
    first = subprocess.Popen(
        _sweep(tmp_path), env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 240
    while not list(tmp_path.glob("*.json")) and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.2)
    os.killpg(first.pid, signal.SIGKILL)  # the driver, its local Ray and the trial: all of it
    first.wait()
    done = sorted(tmp_path.glob("*.json"))
    assert len(done) == 1, [p.name for p in done]
    written = done[0].read_bytes()
    again = subprocess.run(_sweep(tmp_path), env=env, capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    assert "2 runs, 1 done, 1 to run" in again.stdout
    assert sorted(p.name for p in tmp_path.glob("*.json")) == sorted(
        [
            done[0].name,
            done[0].name.replace("_s0_", "_s1_") if "_s0_" in done[0].name else done[0].name.replace("_s1_", "_s0_"),
        ]
    )
    assert done[0].read_bytes() == written  # the finished run was not run again
    finished = subprocess.run(_sweep(tmp_path), env=env, capture_output=True, text=True, timeout=240)
    assert "2 runs, 2 done, 0 to run" in finished.stdout


def test_dry_run_names_the_out_of_family_and_k_study_runs(tmp_path: Path) -> None:
    """``--held-out`` and ``--set`` tag the run names (so that they never overwrite the in-family runs), and
    ``--held-out`` is refused without Multi2D."""
    base = [sys.executable, str(REPO / "benchmarks" / "reproduce.py"), "--methods", "peril", "--seeds", "0", "--dry-run"]
    base += ["--out-dir", str(tmp_path)]
    listed = subprocess.run([*base, "--families", "Multi2D-v0", "--held-out", "Stick2D"], capture_output=True, text=True)
    assert listed.returncode == 0, listed.stderr
    assert "Multi2D-v0_peril+held_out=Stick2D_s0_cpu" in listed.stdout
    k_study = subprocess.run([*base, "--families", "Peg2D-v0", "--set", "n_demos=1"], capture_output=True, text=True)
    assert "Peg2D-v0_peril+n_demos=1_s0_cpu" in k_study.stdout
    refused = subprocess.run([*base, "--families", "Peg2D-v0", "--held-out", "Stick2D"], capture_output=True, text=True)
    assert refused.returncode != 0 and "--held-out needs --families Multi2D-v0" in refused.stderr


def test_one_run_evaluates_its_final_model_under_every_condition_asked() -> None:
    sys.path.insert(0, str(REPO / "benchmarks"))
    from sweep_run import measure_run

    config = _tiny_run(extra_conditions=["altered", "truncated"])
    record = measure_run(config)
    assert record["condition"] == "exact" and record["adaptive"]["condition"] == "exact"
    assert set(record["conditions"]) == {"altered", "truncated"}
    for condition, rows in record["conditions"].items():
        assert set(rows) == {"adaptive", "frozen", "frozen_wide", "oracle"}
        assert rows["adaptive"]["condition"] == condition and rows["oracle"]["condition"] == "oracle"
        assert len(rows["adaptive"]["per_task_success_per_rollout"]) == 2  # n_test_tasks


def test_a_run_s_saved_model_measures_again_to_its_own_rows(tmp_path: Path) -> None:
    """The sweep keeps each PERIL run's model (``<out-dir>/models/<run>.zip``), and ``bench_learning.py
    --reevaluate`` on it gives the run's rows again (the protocol is seeded)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_learning import write_json
    from sweep_run import measure_run

    name = "Reach2D-v0_peril_s0_cpu"
    config = _tiny_run(model_path=str(tmp_path / "models" / f"{name}.zip"))
    record = measure_run(config)
    assert (tmp_path / "models" / f"{name}.zip").is_file()
    write_json(tmp_path / f"{name}.json", record)
    bench = [sys.executable, str(REPO / "benchmarks" / "bench_learning.py"), "--reevaluate", "--out-dir", str(tmp_path)]
    again = subprocess.run(
        bench,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    assert f"{name}.json: evaluated again" in again.stdout
    measured = json.loads((tmp_path / f"{name}.json").read_text())
    for row in ("adaptive", "frozen"):
        assert measured[row]["per_task_success_per_rollout"] == record[row]["per_task_success_per_rollout"]
        assert measured[row]["mean_return_per_rollout"] == pytest.approx(record[row]["mean_return_per_rollout"])
    # on validation tasks, acting otherwise: a JSON of its own, the run's kept
    other = subprocess.run(
        [*bench, "--split", "validation", "--actions", "sample"],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert other.returncode == 0, other.stdout[-2000:] + other.stderr[-2000:]
    validation = json.loads((tmp_path / f"{name}_sample_validation.json").read_text())
    assert validation["split"] == "validation" and validation["adaptive"]["actions"] == "sample"
    assert validation["adaptive"]["mean_return_per_rollout"] != measured["adaptive"]["mean_return_per_rollout"]
    assert json.loads((tmp_path / f"{name}.json").read_text()) == measured
    # with another number of rollouts a trial: a JSON of its own, whose trials begin with the run's rollouts
    more = subprocess.run([*bench, "--n-rollouts", "3"], capture_output=True, text=True, timeout=240)
    assert more.returncode == 0, more.stdout[-2000:] + more.stderr[-2000:]
    longer = json.loads((tmp_path / f"{name}_3_rollouts.json").read_text())
    assert measured["n_rollouts"] == 2 and longer["n_rollouts"] == 3
    assert len(longer["adaptive"]["success_rate_per_rollout"]) == 3
    assert longer["frozen"]["mean_return_per_rollout"][:2] == pytest.approx(measured["frozen"]["mean_return_per_rollout"])
    assert json.loads((tmp_path / f"{name}.json").read_text()) == measured


def test_the_resources_asked_per_trial_reach_ray_tune_and_pick_the_trial_s_device(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--cpus-per-trial 2 --gpus-per-trial 0.5`` reach ``tune.with_resources`` (and ``--max-failures`` Ray Tune's
    ``FailureConfig``); a trial given any GPU trains on cuda, with torch at its whole CPUs; a local Ray without the
    GPUs asked for refuses the sweep rather than leave its trials waiting."""
    import ray
    from ray import tune

    sys.path.insert(0, str(REPO / "benchmarks"))
    import reproduce
    from ray_trials import torch_threads, trial_device

    asked: dict[str, Any] = {}

    class Tuner:
        def __init__(self, trainable: Any, **kwargs: Any) -> None:
            asked["trainable"], asked["run_config"] = trainable, kwargs["run_config"]

        def fit(self) -> list[Any]:
            return []

    available = {"CPU": 2.0, "GPU": 1.0}
    monkeypatch.setattr(ray, "init", lambda **kwargs: None)
    monkeypatch.setattr(ray, "shutdown", lambda: None)
    monkeypatch.setattr(ray, "cluster_resources", lambda: available)
    monkeypatch.setattr(tune, "with_resources", lambda trainable, resources: asked.setdefault("resources", resources))
    monkeypatch.setattr(tune, "Tuner", Tuner)
    argv = ["reproduce.py", "--families", "Reach2D-v0", "--methods", "peril", "--seeds", "0", "--n-timesteps", "200"]
    argv += ["--out-dir", str(tmp_path), "--cpus-per-trial", "2", "--gpus-per-trial", "0.5", "--max-failures", "3"]
    monkeypatch.setattr(sys, "argv", argv)
    reproduce.main()
    assert asked["resources"] == {"cpu": 2.0, "gpu": 0.5}
    assert asked["run_config"].failure_config.max_failures == 3
    assert trial_device([]) == "cpu" and trial_device([0]) == "cuda"
    assert torch_threads({"CPU": 2.0}) == 2 and torch_threads({"CPU": 0.5}) == 1 and torch_threads({}) == 1
    del available["GPU"]
    with pytest.raises(SystemExit, match=r"a trial asks for 0\.5 gpu"):
        reproduce.main()
