"""Bad files and task lists get a clear ValueError/TypeError/FileNotFoundError naming the argument or the file, and
leave the model and the env as they were (issue 9)."""

from __future__ import annotations

import copy
import dataclasses
import io
import json
import pathlib
import pickle
import re
import shutil
import warnings
import zipfile
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from point_tasks import ENV_ID, point_expert, tiny_peril
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import peril_envs
import sb3_peril
from peril_envs import Task
from sb3_peril import PERIL, Demonstrations, NoisyBC, generate_demonstrations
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


def with_data(saved: pathlib.Path, path: pathlib.Path, change: Callable[[dict[str, Any]], None]) -> pathlib.Path:
    """A copy of the saved model ``saved`` at ``path`` whose ``data`` entry (the attributes, JSON) ``change`` edits."""
    with zipfile.ZipFile(saved) as source, zipfile.ZipFile(path, "w") as target:
        for entry in source.namelist():
            content = source.read(entry)
            if entry == "data":
                data = json.loads(content)
                change(data)
                content = json.dumps(data).encode()
            target.writestr(entry, content)
    return path


def test_saved_models_record_the_version(saved: pathlib.Path) -> None:
    with zipfile.ZipFile(saved) as archive:
        assert json.loads(archive.read("data"))["sb3_peril_version"] == sb3_peril.__version__


def test_load_of_a_model_of_another_version(saved: pathlib.Path, tmp_path: pathlib.Path) -> None:
    path = with_data(saved, tmp_path / "other.zip", lambda data: data.update(sb3_peril_version="0.0.7"))
    with pytest.raises(ValueError) as error:
        PERIL.load(path, device="cpu")
    message = str(error.value)
    assert repr(str(path)) in message
    assert "records sb3-peril 0.0.7" in message and f"this is sb3-peril {sb3_peril.__version__}" in message
    assert "load it with sb3-peril 0.0.7, or train it again with this one" in message
    with pytest.raises(ValueError, match=r"the stream holds a PERIL model that records sb3-peril 0\.0\.7"):
        PERIL.load(io.BytesIO(path.read_bytes()), device="cpu")


def test_load_of_a_model_without_a_version(saved: pathlib.Path, tmp_path: pathlib.Path) -> None:
    path = with_data(saved, tmp_path / "unversioned.zip", lambda data: data.pop("sb3_peril_version"))
    with pytest.raises(
        ValueError,
        match=f"{named(path)}' holds a PERIL model that records no version \\(saved before sb3-peril recorded it\\); "
        f"this is sb3-peril {re.escape(sb3_peril.__version__)}.*: train it again with this one",
    ):
        PERIL.load(path, device="cpu")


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


def test_load_replay_buffer_of_another_version_keeps_the_buffers(trained: PERIL, tmp_path: pathlib.Path) -> None:
    buffers = trained.task_buffers
    assert buffers is not None and buffers.sb3_peril_version == sb3_peril.__version__
    other, unversioned = copy.copy(buffers), copy.copy(buffers)
    other.sb3_peril_version = "0.0.7"
    del unversioned.sb3_peril_version
    (tmp_path / "other.pkl").write_bytes(pickle.dumps(other))
    (tmp_path / "unversioned.pkl").write_bytes(pickle.dumps(unversioned))
    with pytest.raises(
        ValueError,
        match=f"load_replay_buffer: '{named(tmp_path / 'other.pkl')}' holds PERIL TaskBuffers that record sb3-peril "
        f"0.0.7; this is sb3-peril {re.escape(sb3_peril.__version__)}.*: load it with sb3-peril 0.0.7",
    ):
        trained.load_replay_buffer(tmp_path / "other.pkl")
    with pytest.raises(ValueError, match="TaskBuffers that record no version"):
        trained.load_replay_buffer(tmp_path / "unversioned.pkl")
    assert trained.task_buffers is buffers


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


# ------------------------------------------------------------------------------- demonstrations of another task (issue 18)
def _point_demos(tasks: list, k: int = 6) -> list[Demonstrations]:
    return generate_demonstrations(gym.make(ENV_ID), tasks, k, expert=point_expert, seed=11)


def _arrays(k: int = 6, horizon: int = 5, action: float = 0.0, **fields: object) -> Demonstrations:
    return Demonstrations(
        observations=np.zeros((k, horizon, 2)),
        actions=np.full((k, horizon, 2), action),
        sparse_rewards=np.zeros((k, horizon)),
        next_observations=np.zeros((k, horizon, 2)),
        **fields,  # type: ignore[arg-type]
    )


def test_demonstrations_record_their_task_and_env_id() -> None:
    tasks = tiny_peril().train_tasks[:2]
    demos = _point_demos(tasks)
    assert [d.task for d in demos] == tasks and {d.env_id for d in demos} == {ENV_ID}
    assert demos[0].select([0, 1]).env_id == ENV_ID


def test_peril_refuses_demonstrations_of_other_tasks() -> None:
    train = tiny_peril().train_tasks
    demos = _point_demos(train)
    with pytest.raises(ValueError, match=r"demonstrations\[0\]: demonstrations of the task .* given for the task") as error:
        tiny_peril(demonstrations=demos[::-1])  # a reversed list
    assert repr(train[-1]) in str(error.value) and repr(train[0]) in str(error.value)
    assert "allow_task_mismatch" not in str(error.value)  # PERIL has no such argument
    swapped = {train[0]: demos[1], train[1]: demos[0], **dict(zip(train[2:], demos[2:]))}
    with pytest.raises(ValueError, match=r"demonstrations\[Task\(family='Point'.*\]: demonstrations of the task"):
        tiny_peril(demonstrations=swapped)
    other_split = _point_demos(tiny_peril(task_seed=5).train_tasks)  # demonstrations of another task split
    with pytest.raises(ValueError, match="given for the task"):
        tiny_peril(demonstrations=other_split)
    model = tiny_peril(demonstrations=demos)  # the right ones, in order or by task
    assert model.demonstrations == demos
    assert tiny_peril(demonstrations={d.task: d for d in demos[::-1]}).demonstrations == demos


def test_peril_refuses_demonstrations_of_another_env() -> None:
    train, test = peril_envs.task_split("Reach2D-v0", 2, 1)
    peg = generate_demonstrations(gym.make("Peg2D-v0"), peril_envs.task_split("Peg2D-v0", 2, 1)[0], 1, seed=0, max_steps=5)
    with pytest.raises(
        ValueError, match=r"demonstrations\[0\]: demonstrations recorded on 'Peg2D-v0', used on .*'Reach2D-v0'"
    ):
        PERIL("Reach2D-v0", train_tasks=train, test_tasks=test, demonstrations=peg, n_demos=1, meta_batch_size=1,
              tasks_per_epoch=1, device="cpu")  # fmt: skip
    # demonstrations built from arrays (task None) pass the task check, but not another env
    model = tiny_peril()
    n = len(model.train_tasks)
    assert tiny_peril(demonstrations=[_arrays()] * n).demonstrations is not None
    with pytest.raises(ValueError, match="recorded on 'Peg2D-v0'"):
        tiny_peril(demonstrations=[_arrays(env_id="Peg2D-v0")] * n)


def test_values_outside_the_spaces_are_refused() -> None:
    n = len(tiny_peril().train_tasks)
    with pytest.raises(ValueError, match=r"demonstration actions must lie in the action space, from \[-1.0, -1.0\] to \[1.0"):
        tiny_peril(demonstrations=[_arrays(action=7.0)] * n)
    with pytest.raises(ValueError, match=r"Demonstrations.sparse_rewards must be 0 or 1 .*such as -1.7"):
        Demonstrations(np.zeros((1, 2, 2)), np.zeros((1, 2, 2)), np.full((1, 2), -1.7), np.zeros((1, 2, 2)))
    padded = _arrays(action=7.0, lengths=[1] * 6)
    padded.actions[:, 0] = 0.0
    assert tiny_peril(demonstrations=[padded] * n).demonstrations is not None  # padding is not data


def test_too_few_demonstrations_for_the_heldout_ones_warn_once() -> None:
    n = len(tiny_peril().train_tasks)
    with pytest.warns(UserWarning, match=r"fewer than n_demos \+ n_heldout_demos \(3 \+ 3 = 6\) .*the fewest: 4") as caught:
        tiny_peril(demonstrations=[_arrays(k=4)] * n)
    heldout = [str(w.message) for w in caught if "n_heldout_demos" in str(w.message)]
    assert len(heldout) == 1 and "task_inference='peril' holds out n_heldout_demos=3" in heldout[0]


def test_adapt_refuses_demonstrations_of_another_task(trained: PERIL) -> None:
    task0, task1 = trained.test_tasks[:2]
    demos0, demos1 = _point_demos([task0, task1], k=3)
    env = trained.make_single_env()
    env.unwrapped.set_task(task1)  # type: ignore[attr-defined]
    training = trained.policy.training
    with pytest.raises(ValueError, match=r"demos: demonstrations of the task .*\(allow_task_mismatch=True uses them") as error:
        trained.adapt(task0, demos1, n_rollouts=1)
    assert repr(task1) in str(error.value) and repr(task0) in str(error.value)
    assert env.unwrapped.get_task() == task1 and trained.policy.training == training  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="recorded on 'Peg2D-v0'"):
        trained.adapt(task0, dataclasses.replace(demos0, env_id="Peg2D-v0"), n_rollouts=1)
    assert trained.adapt(task0, demos1, n_rollouts=1, allow_task_mismatch=True).task == task0  # on purpose
    assert trained.adapt(task0, demos0, n_rollouts=1).task == task0


def test_evaluate_tasks_refuses_a_reversed_list_and_names_a_single_demonstrations(trained: PERIL) -> None:
    tasks = trained.test_tasks
    demos = _point_demos(tasks, k=3)
    with pytest.raises(ValueError, match=r"demos\[0\]: demonstrations of the task"):
        trained.evaluate_tasks(tasks, demos[::-1], n_rollouts=1)
    with pytest.raises(TypeError, match="a single Demonstrations: pass \\[demos\\]"):
        trained.evaluate_tasks(tasks[:1], demos[0], n_rollouts=1)
    with pytest.raises(ValueError, match=r"demos: no Demonstrations for 1 of the tasks"):
        trained.evaluate_tasks(tasks, {d.task: d for d in demos[1:]}, n_rollouts=1)
    assert trained.evaluate_tasks(tasks, demos[::-1], n_rollouts=1, allow_task_mismatch=True)["n_tasks"] == len(tasks)
    assert trained.evaluate_tasks(tasks, demos, n_rollouts=1)["n_tasks"] == len(tasks)  # the benchmarks' use
    assert trained.evaluate_tasks(tasks, {d.task: d for d in demos}, n_rollouts=1)["n_tasks"] == len(tasks)


def test_noisy_bc_refuses_demonstrations_of_another_task() -> None:
    env = gym.make(ENV_ID)
    tasks = env.unwrapped.sample_tasks(2, rng=np.random.default_rng(0))  # type: ignore[attr-defined]
    demos = _point_demos(tasks, k=2)
    bc = NoisyBC(env, n_demos=2, n_steps=2, expert=point_expert, n_spread_resets=2)
    with pytest.raises(ValueError, match=r"demos\[0\]: demonstrations of the task"):
        bc.evaluate_tasks(tasks, demos[::-1], n_rollouts=1)
    with pytest.raises(ValueError, match="demos: demonstrations of the task"):
        bc.adapt(tasks[0], demos[1], n_rollouts=1)
    with pytest.raises(ValueError, match="demonstration actions must lie in the action space"):
        bc.adapt(tasks[0], dataclasses.replace(demos[0], actions=demos[0].actions * 9), n_rollouts=1)
    assert bc.evaluate_tasks(tasks, demos[::-1], n_rollouts=1, allow_task_mismatch=True)["n_tasks"] == 2
    assert bc.evaluate_tasks(tasks, demos, n_rollouts=1)["n_tasks"] == 2


def test_minari_loading_refuses_another_env_and_records_the_env_id(dataset: pathlib.Path) -> None:
    with pytest.raises(ValueError, match=f"{named(dataset)}: demonstrations recorded on 'Reach2D-v0', used on .*'Peg2D-v0'"):
        load_demonstrations(dataset, env_id="Peg2D-v0")
    loaded = load_demonstrations(dataset, env_id="peril_envs:Reach2D-v0")
    assert {d.env_id for d in loaded} == {"Reach2D-v0"}
    with pytest.raises(ValueError, match=r"demos\[0\] were recorded on 'Peg2D-v0', not on env_id='Reach2D-v0'"):
        write_demonstrations([dataclasses.replace(loaded[0], env_id="Peg2D-v0")], "Reach2D-v0", root=dataset.parent)


def test_n_train_tasks_other_than_the_env_s_own_split_warns() -> None:
    train = len(tiny_peril().train_tasks)
    env = gym.make(ENV_ID)
    env.unwrapped.n_split_train_tasks = train  # type: ignore[attr-defined]  # as Meta-World's envs say theirs
    with pytest.warns(UserWarning, match=rf"n_train_tasks={train - 1}, but the env's own split has {train} training tasks"):
        tiny_peril(env, n_train_tasks=train - 1)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*own split.*")
        tiny_peril(env)  # the split's own number: no warning
