"""Bad files and task lists get a clear ValueError/TypeError/FileNotFoundError naming the argument or the file, and
leave the model and the env as they were (issue 9)."""

from __future__ import annotations

import io
import pathlib
import pickle
import re
import shutil
from collections.abc import Callable

import numpy as np
import pytest
from point_tasks import tiny_peril
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import peril_envs
from peril_envs import Task
from sb3_peril import PERIL, Demonstrations
from sb3_peril.minari_demos import load_demonstrations, write_demonstrations


@pytest.fixture(scope="module")
def trained() -> PERIL:
    model = tiny_peril()
    model.learn()
    return model


@pytest.fixture(scope="module")
def saved(trained: PERIL, tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    path = tmp_path_factory.mktemp("saved") / "peril.zip"
    trained.save(path)
    return path


def named(path: pathlib.Path | str) -> str:
    """A pattern matching ``path`` in a message."""
    return re.escape(str(path))


# ------------------------------------------------------------------------------- task lists
@pytest.mark.timeout(120)
def test_subproc_env_rejecting_train_tasks_raises_and_keeps_the_workers() -> None:
    venv = make_vec_env("peril_envs:Peg2D-v0", n_envs=2, vec_env_cls=SubprocVecEnv)
    try:
        train, test = peril_envs.task_split("Key2D-v0", 4, 1)
        peg_task = peril_envs.task_split("Peg2D-v0", 1, 1)[0][0]
        venv.env_method("set_task", peg_task)
        with pytest.raises(ValueError, match="train_tasks: the env rejects the task"):
            PERIL(venv, train_tasks=train, test_tasks=test, meta_batch_size=2, tasks_per_epoch=2, device="cpu")
        # the workers are alive and their task is the one they had
        assert venv.env_method("get_task") == [peg_task, peg_task]
        assert venv.reset().shape == (2, *venv.observation_space.shape)  # type: ignore[misc]
    finally:
        venv.close()


# ------------------------------------------------------------------------------- saved models
def test_load_of_a_truncated_model(saved: pathlib.Path, tmp_path: pathlib.Path) -> None:
    raw = saved.read_bytes()
    for size in (len(raw) // 2, len(raw) - 30, 100):
        path = tmp_path / f"truncated_{size}.zip"
        path.write_bytes(raw[:size])
        with pytest.raises(ValueError, match=f"{named(path)}.* is not a complete saved PERIL model"):
            PERIL.load(path, device="cpu")
    with pytest.raises(ValueError, match="the stream is not a complete saved PERIL model"):
        PERIL.load(io.BytesIO(raw[: len(raw) // 2]), device="cpu")


def test_load_of_a_file_that_is_not_a_zip(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "garbage.zip"
    path.write_bytes(b"not a zip archive" * 10)
    with pytest.raises(ValueError, match=f"{named(path)}.* is not a complete saved PERIL model"):
        PERIL.load(path, device="cpu")


def test_load_of_a_sac_model(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "sac.zip"
    SAC("MlpPolicy", "Pendulum-v1", buffer_size=10, device="cpu").save(path)
    with pytest.raises(TypeError, match=f"{named(path)}.* holds a SAC model .*not a PERIL model: load it with SAC.load"):
        PERIL.load(path, device="cpu")


def test_load_of_a_missing_file_names_the_path_as_given(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "nothing.zip"
    with pytest.raises(FileNotFoundError, match=f"no such file '{named(path)}'$") as error:
        PERIL.load(path)
    assert "nothing.zip.zip" not in str(error.value)
    with pytest.raises(FileNotFoundError, match=f"no such file '{named(tmp_path / 'nothing')}' \\(nor '.*nothing.zip'\\)"):
        PERIL.load(str(tmp_path / "nothing"))
    with pytest.raises(ValueError, match=f"{named(tmp_path)}' is a folder"):
        PERIL.load(tmp_path)


def test_saved_models_load_as_before(trained: PERIL, saved: pathlib.Path) -> None:
    """By path, by the path without ``.zip`` and from a stream (the checks rewind it)."""
    stream = io.BytesIO(saved.read_bytes())
    for source in (saved, str(saved)[: -len(".zip")], stream):
        loaded = PERIL.load(source, device="cpu")
        assert loaded.train_tasks == trained.train_tasks
        for name, tensor in trained.policy.state_dict().items():
            assert np.array_equal(tensor.numpy(), loaded.policy.state_dict()[name].numpy()), name


# ------------------------------------------------------------------------------- task buffers
def test_load_replay_buffer_of_a_corrupt_file_keeps_the_buffers(trained: PERIL, tmp_path: pathlib.Path) -> None:
    good = tmp_path / "buffers.pkl"
    trained.save_replay_buffer(good)
    buffers, collected = trained.task_buffers, trained._initial_collection_done
    observations = buffers.observations.copy()  # type: ignore[union-attr]
    truncated, garbage, other = tmp_path / "truncated.pkl", tmp_path / "garbage.pkl", tmp_path / "other.pkl"
    truncated.write_bytes(good.read_bytes()[:1000])
    garbage.write_bytes(b"\x00garbage" * 20)
    other.write_bytes(pickle.dumps({"not": "buffers"}))
    for path in (truncated, garbage):
        with pytest.raises(ValueError, match=f"load_replay_buffer: '{named(path)}' is not a complete task buffers file"):
            trained.load_replay_buffer(path)
    with pytest.raises(TypeError, match=f"{named(other)}' does not hold PERIL TaskBuffers but a dict"):
        trained.load_replay_buffer(other)
    with pytest.raises(FileNotFoundError, match=f"no such file '{named(tmp_path / 'none.pkl')}'$"):
        trained.load_replay_buffer(tmp_path / "none.pkl")
    assert trained.task_buffers is buffers and trained._initial_collection_done == collected
    np.testing.assert_array_equal(buffers.observations, observations)  # type: ignore[union-attr]


# ------------------------------------------------------------------------------- Minari datasets
@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    rng = np.random.default_rng(0)
    demos = [
        Demonstrations(
            observations=rng.normal(size=(2, 5, 2)).astype(np.float32),
            actions=rng.uniform(-1, 1, size=(2, 5, 2)).astype(np.float32),
            sparse_rewards=np.zeros((2, 5), dtype=np.float32),
            next_observations=rng.normal(size=(2, 5, 2)).astype(np.float32),
            task=Task("Point", (0.1 * i, -0.3)),
        )
        for i in range(2)
    ]
    return write_demonstrations(demos, "Reach2D-v0", dataset_id="tests/point-v0", root=tmp_path_factory.mktemp("minari"))


def _truncate(file: pathlib.Path) -> None:
    file.write_bytes(file.read_bytes()[: file.stat().st_size // 2])


def _garbage(file: pathlib.Path) -> None:
    file.write_bytes(b"\xff\xfe garbage" * 50)


@pytest.mark.parametrize("file_name", ["metadata.json", "main_data.hdf5"])
@pytest.mark.parametrize("damage", [_truncate, _garbage])
def test_damaged_minari_dataset_names_the_file(
    dataset: pathlib.Path, tmp_path: pathlib.Path, file_name: str, damage: Callable[[pathlib.Path], None]
) -> None:
    copy = tmp_path / "dataset"
    shutil.copytree(dataset, copy)
    damage(copy / "data" / file_name)
    with pytest.raises(ValueError, match=f"{named(copy / 'data' / file_name)}: not a readable Minari"):
        load_demonstrations(copy)
    assert len(load_demonstrations(dataset)) == 2  # the intact dataset still loads


def test_minari_module_keeps_its_public_api() -> None:
    from sb3_peril import minari_demos

    for name in (
        "FORMAT_VERSION",
        "METADATA_KEY",
        "build_parser",
        "dataset_metadata",
        "default_dataset_id",
        "demonstrations_by_task",
        "generate_and_write",
        "load_dataset",
        "load_demonstrations",
        "main",
        "write_demonstrations",
    ):
        assert hasattr(minari_demos, name), name
