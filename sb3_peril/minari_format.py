"""The layout of sb3-peril's Minari demonstration datasets (written and read by :mod:`sb3_peril.minari_demos`).

The ``k`` demonstrations of each task are Minari episodes (episode ``n`` is demo ``n % k`` of task ``n // k``), so
any Minari tool reads them. Per episode:

- ``observations`` ``[T + 1, |o|]`` (Minari's convention: the last one is the final next observation),
  ``actions`` ``[T, |a|]``, ``rewards`` ``[T]`` (the dense reward), ``terminations`` / ``truncations`` ``[T]``;
- ``infos["sparse_reward"]`` ``[T]`` and ``infos["is_success"]`` ``[T]``; ``infos["next_observations"]`` ``[T, |o|]``
  only when the demonstration's next observations are not its observations shifted by one;
- episode attributes ``task_index``, ``demo_index``, ``task_family`` (string), ``task_goal`` (float array),
  ``task_alpha`` (float) and ``seed`` (the reset seed, when known).

The dataset's metadata (plain JSON, ``data/metadata.json``) holds ``"peril"``: the format version, the env id, ``k``,
the padded horizon, the split and the task list (``family``, ``goal``, ``alpha`` of each task). Tasks are rebuilt as
:class:`peril_envs.Task` from those numbers and strings: loading reads JSON and HDF5 datasets only and never
unpickles anything. A truncated or garbage metadata or HDF5 file gives a ``ValueError`` naming the file.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from sb3_peril.demonstrations import Demonstrations
from sb3_peril.task_interface import task_to_dict

#: version of the layout described in the module docstring
FORMAT_VERSION = 1
#: key of the project's entry in the dataset metadata
METADATA_KEY = "peril"
#: the file of a dataset's metadata, in its ``data`` folder (Minari's name)
METADATA_FILE = "metadata.json"
#: the file of a dataset's episodes, in its ``data`` folder (the name of Minari's HDF5 storage)
HDF5_FILE = "main_data.hdf5"


@contextlib.contextmanager
def minari_root(root: str | os.PathLike[str] | None) -> Iterator[None]:
    """Temporarily point ``MINARI_DATASETS_PATH`` at ``root`` (no change if ``None``).

    :param root: a Minari datasets root, or ``None``.
    """
    if root is None:
        yield
        return
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(pathlib.Path(root).resolve())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


# ---------------------------------------------------------------------------------- writing
def check_writable(demos: Sequence[Demonstrations], seeds: Sequence[Sequence[int]] | None) -> None:
    """Check that ``demos`` can be written as one dataset, with ``seeds`` one reset seed per demonstration.

    :param demos: the demonstrations of each task.
    :param seeds: reset seed of each demo (``seeds[i][j]`` for demo ``j`` of task ``i``), or ``None``.
    :raises ValueError: if ``demos`` is empty, demonstrations have different widths, or ``seeds`` does not match.
    """
    if not demos:
        raise ValueError("demos: nothing to write (an empty list)")
    widths = {(d.obs_dim, d.action_dim) for d in demos}
    if len(widths) != 1:
        raise ValueError(f"demos: all demonstrations must have the same observation/action widths, got {sorted(widths)}")
    if seeds is not None and (len(seeds) != len(demos) or any(len(s) != d.n_demos for s, d in zip(seeds, demos))):
        raise ValueError("seeds: expected one seed per demonstration of each task")


def peril_metadata(
    demos: Sequence[Demonstrations], env_id: str, split: str, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The ``"peril"`` entry of the dataset metadata.

    :param demos: the demonstrations of each task, each with its ``task``.
    :param env_id: the environment they come from.
    :param split: name of the task split.
    :param extra: more JSON-compatible entries.
    :raises TypeError: if an entry is not JSON-compatible.
    """
    metadata = {
        "format": FORMAT_VERSION,
        "env_id": env_id,
        "n_demos": [int(d.n_demos) for d in demos],
        "horizon": int(max(d.horizon for d in demos)),
        "split": split,
        "has_dense_rewards": all(d.rewards is not None for d in demos),
        "tasks": [task_to_dict(d.task) for d in demos],
        **(extra or {}),
    }
    json.dumps(metadata)  # fail early on non-JSON metadata
    return metadata


def episode_buffers(demos: Sequence[Demonstrations], seeds: Sequence[Sequence[int]] | None) -> list[Any]:
    """Minari's ``EpisodeBuffer`` of every demonstration, task by task.

    :param demos: the demonstrations of each task.
    :param seeds: reset seed of each demo, or ``None``.
    """
    from minari.data_collector import EpisodeBuffer

    buffers: list[Any] = []
    for i, d in enumerate(demos):
        assert d.lengths is not None
        rewards = d.sparse_rewards if d.rewards is None else d.rewards
        for j, n in enumerate(d.lengths):
            n = int(n)
            obs, next_obs = d.observations[j, :n], d.next_observations[j, :n]
            sparse = d.sparse_rewards[j, :n]
            infos: dict[str, Any] = {"sparse_reward": sparse.astype(np.float32), "is_success": sparse > 0}
            if n > 1 and not np.array_equal(obs[1:], next_obs[:-1]):
                infos["next_observations"] = next_obs
            truncated = np.zeros(n, dtype=bool)
            truncated[-1] = True
            buffers.append(
                EpisodeBuffer(
                    id=len(buffers),
                    seed=None if seeds is None else int(seeds[i][j]),
                    observations=np.concatenate([obs, next_obs[-1:]], axis=0),
                    actions=d.actions[j, :n],
                    rewards=list(rewards[j, :n].astype(np.float64)),
                    terminations=list(np.zeros(n, dtype=bool)),
                    truncations=list(truncated),
                    infos=infos,
                )
            )
    return buffers


def episode_metadata(demos: Sequence[Demonstrations]) -> list[dict[str, Any]]:
    """The attributes of every episode (task and demo indices, the task's fields), task by task.

    :param demos: the demonstrations of each task, each with its ``task``.
    """
    attributes = []
    for i, d in enumerate(demos):
        task = task_to_dict(d.task)
        for j in range(d.n_demos):
            attributes.append(
                {
                    "task_index": i,
                    "demo_index": j,
                    "task_family": str(task.get("family", "")),
                    "task_goal": np.asarray(task.get("goal", []), dtype=np.float64),
                    "task_alpha": float(task.get("alpha", 0.0)),
                }
            )
    return attributes


# ---------------------------------------------------------------------------------- reading
def resolve_data_path(name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None) -> pathlib.Path:
    """The ``data`` folder of a dataset given by folder (the dataset's or its ``data``) or by id under ``root``.

    :param name_or_path: dataset id or folder.
    :param root: Minari datasets root for ids (default Minari's).
    :raises FileNotFoundError: when there is no such dataset.
    """
    candidate = pathlib.Path(name_or_path)
    for folder in (candidate, candidate / "data"):
        if (folder / METADATA_FILE).is_file():
            return folder
    with minari_root(root):
        from minari.storage.datasets_root_dir import get_dataset_path

        data_path = pathlib.Path(get_dataset_path(str(name_or_path))) / "data"
    if (data_path / METADATA_FILE).is_file():
        return data_path
    raise FileNotFoundError(
        f"no Minari dataset {str(name_or_path)!r}: neither a dataset folder nor a dataset id under the local Minari root "
        f"{data_path.parent.parent} (write one with `sb3-peril demos --env ENV --k K`)"
    )


def read_metadata(data_path: pathlib.Path) -> dict[str, Any]:
    """The whole metadata of a dataset, as plain JSON.

    :param data_path: the dataset's ``data`` folder.
    :raises ValueError: naming the file when it is not a JSON object (truncated, garbage).
    """
    file = data_path / METADATA_FILE
    try:
        metadata = json.loads(file.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{file}: not a readable Minari metadata file (truncated or corrupt JSON: {error})") from error
    if not isinstance(metadata, dict):
        raise ValueError(f"{file}: not a Minari metadata file (a JSON {type(metadata).__name__}, not an object)")
    return metadata


@contextlib.contextmanager
def reading_episodes(data_path: pathlib.Path) -> Iterator[None]:
    """Turn the errors of h5py on a truncated or garbage HDF5 file into a ``ValueError`` naming the file.

    :param data_path: the dataset's ``data`` folder.
    """
    try:
        yield
    except (OSError, KeyError) as error:
        file = data_path / HDF5_FILE if (data_path / HDF5_FILE).exists() else data_path
        raise ValueError(f"{file}: not a readable Minari HDF5 data file (truncated or corrupt: {error})") from error


def task_demonstrations(
    task: Any, episodes: Sequence[Any], horizon: int, dense_rewards: bool, env_id: str | None = None
) -> Demonstrations:
    """The :class:`Demonstrations` of one task from its Minari episodes, padded to ``horizon``.

    :param task: the task.
    :param episodes: its episodes (Minari's ``EpisodeData``), in demo order.
    :param horizon: the padded horizon.
    :param dense_rewards: whether the episodes' rewards are the dense reward (else the demonstrations have none).
    :param env_id: the env they were recorded on.
    """
    obs_dim, action_dim, k = episodes[0].observations.shape[-1], episodes[0].actions.shape[-1], len(episodes)
    arrays = {
        "observations": np.zeros((k, horizon, obs_dim), dtype=np.float32),
        "actions": np.zeros((k, horizon, action_dim), dtype=np.float32),
        "sparse_rewards": np.zeros((k, horizon), dtype=np.float32),
        "next_observations": np.zeros((k, horizon, obs_dim), dtype=np.float32),
        "rewards": np.zeros((k, horizon), dtype=np.float32),
    }
    lengths = np.zeros(k, dtype=np.int64)
    for j, ep in enumerate(episodes):
        n = len(ep.actions)
        lengths[j] = n
        infos = ep.infos or {}
        arrays["observations"][j, :n] = ep.observations[:n]
        arrays["actions"][j, :n] = ep.actions
        arrays["sparse_rewards"][j, :n] = np.asarray(infos["sparse_reward"], dtype=np.float32)
        arrays["next_observations"][j, :n] = infos.get("next_observations", ep.observations[1 : n + 1])
        arrays["rewards"][j, :n] = ep.rewards
    dense = arrays.pop("rewards")
    return Demonstrations(
        observations=arrays["observations"],
        actions=arrays["actions"],
        sparse_rewards=arrays["sparse_rewards"],
        next_observations=arrays["next_observations"],
        task=task,
        rewards=dense if dense_rewards else None,
        lengths=lengths,
        env_id=env_id,
    )
