"""Demonstrations as local Minari datasets: exact round trips (arrays and tasks), no unpickling, the CLI, PERIL use."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import minari
import numpy as np
import pytest

import peril_envs
from peril_envs import Task
from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
from sb3_peril.minari_demos import (
    dataset_metadata,
    default_dataset_id,
    demonstrations_by_task,
    generate_and_write,
    load_demonstrations,
    write_demonstrations,
)

REPO = Path(__file__).resolve().parent.parent
FIELDS = ("observations", "actions", "sparse_rewards", "next_observations", "rewards", "lengths")


def assert_same(loaded: list[Demonstrations], expected: list[Demonstrations]) -> None:
    assert len(loaded) == len(expected)
    for a, b in zip(loaded, expected):
        assert a.task == b.task and type(a.task) is type(b.task)
        for name in FIELDS:
            x, y = getattr(a, name), getattr(b, name)
            if y is None:
                assert x is None, name
                continue
            assert x.dtype == y.dtype and x.shape == y.shape, name
            np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.fixture
def no_unpickling(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any unpickling during the test raises."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("unpickling is not allowed when loading a dataset")

    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "Unpickler", refuse)


def test_expert_demonstrations_round_trip_exactly(tmp_path: Path, no_unpickling: None) -> None:
    train, _ = peril_envs.task_split("Key2D-v0")
    env = gym.make("Key2D-v0")
    demos = generate_demonstrations(env, train[:3], n_demos=2, seed=5)
    seeds = [[5 + 1000 * i + j for j in range(2)] for i in range(3)]
    path = write_demonstrations(demos, "Key2D-v0", root=tmp_path, seeds=seeds)
    assert path == tmp_path / default_dataset_id("Key2D-v0", 2)
    by_id = load_demonstrations(default_dataset_id("Key2D-v0", 2), root=tmp_path)
    by_path = load_demonstrations(path)
    by_data_path = load_demonstrations(path / "data")
    for loaded in (by_id, by_path, by_data_path):
        assert_same(loaded, demos)
    assert all(d.task.alpha != 0.0 for d in by_id)  # Key2D's handle angle survives
    metadata = dataset_metadata(path)
    assert metadata["env_id"] == "Key2D-v0" and metadata["n_demos"] == [2, 2, 2] and metadata["horizon"] == 60


def test_any_demonstrations_round_trip_exactly(tmp_path: Path, no_unpickling: None) -> None:
    """Padded, non-contiguous next observations, no dense rewards, a task of another family."""
    rng = np.random.default_rng(0)
    k, horizon = 3, 7
    demos = [
        Demonstrations(
            observations=rng.normal(size=(k, horizon, 2)).astype(np.float32),
            actions=rng.uniform(-1, 1, size=(k, horizon, 3)).astype(np.float32),
            sparse_rewards=(rng.uniform(size=(k, horizon)) > 0.5).astype(np.float32),
            next_observations=rng.normal(size=(k, horizon, 2)).astype(np.float32),
            task=Task("Point", (0.1 * i, -0.3)),
            lengths=np.array([horizon, 4, 1]),
        )
        for i in range(2)
    ]
    for d in demos:  # padding is not data: zero it as the loader does
        assert d.lengths is not None
        for j, n in enumerate(d.lengths):
            for name in ("observations", "actions", "sparse_rewards", "next_observations"):
                getattr(d, name)[j, n:] = 0.0
    path = write_demonstrations(demos, "Reach2D-v0", dataset_id="tests/point-v0", root=tmp_path)
    loaded = load_demonstrations(path)
    assert_same(loaded, demos)
    assert loaded[0].rewards is None


def test_the_dataset_is_an_ordinary_minari_dataset(tmp_path: Path) -> None:
    path = generate_and_write("Peg2D-v0", k=2, n_tasks=2, root=tmp_path, demo_seed=3)
    dataset = minari.MinariDataset(path / "data")
    assert dataset.total_episodes == 4 and dataset.total_steps == 4 * 60
    episode = dataset[3]
    assert episode.observations.shape == (61, 4) and episode.actions.shape == (60, 3)
    assert set(episode.infos) == {"sparse_reward", "is_success"}  # contiguous: next observations not duplicated
    attrs = next(iter(dataset.storage.get_episode_metadata([3])))
    train, _ = peril_envs.task_split("Peg2D-v0")
    assert (int(attrs["task_index"]), int(attrs["demo_index"]), int(attrs["seed"])) == (1, 1, 3 + 1000 + 1)
    assert str(attrs["task_family"]) == "Peg2D" and tuple(attrs["task_goal"]) == train[1].goal
    # the expert succeeds: the sparse reward of a demonstration is 1 at its end
    assert episode.infos["sparse_reward"][-1] == 1.0 and episode.infos["is_success"][-1]


def test_writing_an_existing_dataset_or_loading_a_missing_one_fails_clearly(tmp_path: Path) -> None:
    path = generate_and_write("Reach2D-v0", k=1, n_tasks=1, root=tmp_path)
    with pytest.raises(ValueError, match="already exists"):
        generate_and_write("Reach2D-v0", k=1, n_tasks=1, root=tmp_path)
    with pytest.raises(FileNotFoundError, match="sb3-peril demos"):
        load_demonstrations("peril/Nothing/here-v0", root=tmp_path)
    with pytest.raises(ValueError, match="empty"):
        write_demonstrations([], "Reach2D-v0", root=tmp_path)
    assert path.is_dir()


def test_demos_cli_writes_what_peril_generates(tmp_path: Path) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["MINARI_DATASETS_PATH"] = str(tmp_path / "root")
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_peril.cli", "demos", "--env", "Peg2D-v0", "--k", "3", "--n-tasks", "2"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    dataset_id = "peril/Peg2D/expert-k3-train-v0"
    assert dataset_id in proc.stdout
    loaded = load_demonstrations(dataset_id, root=tmp_path / "root")
    train, _ = peril_envs.task_split("Peg2D-v0")
    # exactly the demonstrations PERIL generates for its first two training tasks (same expert, seeds)
    assert_same(loaded, generate_demonstrations(gym.make("Peg2D-v0"), train[:2], n_demos=3, seed=0))
    assert set(demonstrations_by_task(loaded)) == set(train[:2])


def test_demos_says_where_it_writes_refuses_a_clash_and_overwrites_on_request(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from sb3_peril import minari_demos

    base = ["--env", "Reach2D-v0", "--k", "1", "--n-tasks", "2", "--root", str(tmp_path), "--dataset-id", "tests/reach-v0"]
    assert minari_demos.main(base) == 0
    out = capsys.readouterr().out
    assert f"Writing tests/reach-v0 to {tmp_path.resolve() / 'tests' / 'reach-v0'}" in out  # said before writing
    first = load_demonstrations("tests/reach-v0", root=tmp_path)
    with pytest.raises(ValueError, match=r"dataset 'tests/reach-v0' already exists at .*reach-v0: pass --overwrite"):
        minari_demos.main([*base, "--demo-seed", "4"])
    assert_same(load_demonstrations("tests/reach-v0", root=tmp_path), first)  # untouched
    assert minari_demos.main([*base, "--demo-seed", "4", "--overwrite"]) == 0
    second = load_demonstrations("tests/reach-v0", root=tmp_path)
    assert not np.array_equal(second[0].observations, first[0].observations)
    assert [d.env_id for d in second] == ["Reach2D-v0"] * 2

    def fail(*args: object) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr(minari_demos, "_create_dataset", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        write_demonstrations(first, "Reach2D-v0", dataset_id="tests/reach-v0", root=tmp_path, overwrite=True)
    assert_same(load_demonstrations("tests/reach-v0", root=tmp_path), second)  # a failed overwrite keeps the dataset
    assert not [p.name for p in (tmp_path / "tests").iterdir() if "replaced" in p.name]  # nothing left over
    with pytest.raises(ValueError, match="Malformed dataset ID"):  # before anything is generated
        minari_demos.main([*base[:-1], "no version"])
