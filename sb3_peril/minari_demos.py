"""Demonstrations as local Minari datasets (``minari[hdf5]``; no hub).

Writing: :func:`write_demonstrations` stores the ``k`` demonstrations of each task as Minari episodes (episode ``n`` is
demo ``n % k`` of task ``n // k``), so any Minari tool reads them. Per episode:

- ``observations`` ``[T + 1, |o|]`` (Minari's convention: the last one is the final next observation),
  ``actions`` ``[T, |a|]``, ``rewards`` ``[T]`` (the dense reward), ``terminations`` / ``truncations`` ``[T]``;
- ``infos["sparse_reward"]`` ``[T]`` and ``infos["is_success"]`` ``[T]``; ``infos["next_observations"]`` ``[T, |o|]``
  only when the demonstration's next observations are not its observations shifted by one;
- episode attributes ``task_index``, ``demo_index``, ``task_family`` (string), ``task_goal`` (float array),
  ``task_alpha`` (float) and ``seed`` (the reset seed, when known).

The dataset's metadata (plain JSON) holds ``"peril"``: the format version, the env id, ``k``, the padded horizon,
the split and the task list (``family``, ``goal``, ``alpha`` of each task). Tasks are rebuilt as
:class:`peril_envs.Task` from those numbers and strings: loading reads JSON and HDF5 datasets only and never
unpickles anything.

Loading: :func:`load_demonstrations` takes a dataset id (looked up in Minari's local root,
``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``) or a path to a dataset folder, and gives back one
:class:`~sb3_peril.demonstrations.Demonstrations` per task in the dataset's task order, each with its ``task``.

Command line: ``sb3-peril demos --env Peg2D-v0 --k 3`` (see ``sb3-peril demos --help``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import pathlib
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from sb3_peril.demonstrations import Demonstrations
from sb3_peril.task_interface import task_from_dict, task_to_dict

#: version of the layout described in the module docstring
FORMAT_VERSION = 1
#: key of the project's entry in the dataset metadata
METADATA_KEY = "peril"


def default_dataset_id(env_id: str, k: int, split: str = "train") -> str:
    """The dataset id ``sb3-peril demos`` uses by default, e.g. ``peril/Peg2D/expert-k3-train-v0``.

    :param env_id: environment id (``Peg2D-v0`` or ``peril_envs:Peg2D-v0``).
    :param k: demonstrations per task.
    :param split: ``train`` or ``test``.
    """
    name = env_id.split(":")[-1].rsplit("-v", 1)[0]
    return f"peril/{name}/expert-k{int(k)}-{split}-v0"


@contextlib.contextmanager
def _minari_root(root: str | os.PathLike[str] | None) -> Iterator[None]:
    """Temporarily point ``MINARI_DATASETS_PATH`` at ``root`` (no change if ``None``)."""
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
def _episode_buffers(demos: Sequence[Demonstrations], seeds: Sequence[Sequence[int]] | None) -> list[Any]:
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


def write_demonstrations(
    demos: Sequence[Demonstrations],
    env_id: str,
    dataset_id: str | None = None,
    root: str | os.PathLike[str] | None = None,
    split: str = "train",
    seeds: Sequence[Sequence[int]] | None = None,
    extra_metadata: dict[str, Any] | None = None,
    description: str | None = None,
    algorithm_name: str = "peril_envs scripted expert",
) -> pathlib.Path:
    """Write demonstrations (one :class:`Demonstrations` per task, each with its ``task``) as a Minari dataset.

    :param demos: the demonstrations of each task.
    :param env_id: the environment they come from (stored as the dataset's env spec).
    :param dataset_id: Minari dataset id (default :func:`default_dataset_id`).
    :param root: Minari datasets root to write under (default: Minari's, ``$MINARI_DATASETS_PATH`` or
        ``~/.minari/datasets``).
    :param split: name of the task split (``train``/``test``), recorded in the metadata.
    :param seeds: reset seed of each demo (``seeds[i][j]`` for demo ``j`` of task ``i``), recorded per episode.
    :param extra_metadata: more JSON-compatible entries for the ``"peril"`` metadata.
    :param description: dataset description.
    :param algorithm_name: what produced the demonstrations (Minari's ``algorithm_name``).
    :return: the dataset folder (``<root>/<dataset_id>``).
    :raises ValueError: if ``demos`` is empty, the dataset exists, or demonstrations have different shapes.
    """
    import minari

    if not demos:
        raise ValueError("demos: nothing to write (an empty list)")
    horizon = max(d.horizon for d in demos)
    widths = {(d.obs_dim, d.action_dim) for d in demos}
    if len(widths) != 1:
        raise ValueError(f"demos: all demonstrations must have the same observation/action widths, got {sorted(widths)}")
    k = demos[0].n_demos
    if seeds is not None and (len(seeds) != len(demos) or any(len(s) != d.n_demos for s, d in zip(seeds, demos))):
        raise ValueError("seeds: expected one seed per demonstration of each task")
    dataset_id = dataset_id or default_dataset_id(env_id, k, split)
    peril_metadata = {
        "format": FORMAT_VERSION,
        "env_id": env_id,
        "n_demos": [int(d.n_demos) for d in demos],
        "horizon": int(horizon),
        "split": split,
        "has_dense_rewards": all(d.rewards is not None for d in demos),
        "tasks": [task_to_dict(d.task) for d in demos],
        **(extra_metadata or {}),
    }
    json.dumps(peril_metadata)  # fail early on non-JSON metadata
    with _minari_root(root):
        from minari.storage.datasets_root_dir import get_dataset_path

        path = pathlib.Path(get_dataset_path(dataset_id))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # Minari warns about unset authorship fields
            dataset = minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=_episode_buffers(demos, seeds),
                env=env_id.split(":")[-1],
                algorithm_name=algorithm_name,
                author="sb3-peril",
                description=description or f"{k} demonstrations per task of {len(demos)} {split} tasks of {env_id}",
                data_format="hdf5",
            )
        dataset.storage.update_metadata({METADATA_KEY: peril_metadata})
        dataset.storage.update_episode_metadata(
            [
                {
                    "task_index": i,
                    "demo_index": j,
                    "task_family": str(task_to_dict(d.task).get("family", "")),
                    "task_goal": np.asarray(task_to_dict(d.task).get("goal", []), dtype=np.float64),
                    "task_alpha": float(task_to_dict(d.task).get("alpha", 0.0)),
                }
                for i, d in enumerate(demos)
                for j in range(d.n_demos)
            ]
        )
    return path


def generate_and_write(
    env_id: str,
    k: int = 3,
    split: str = "train",
    n_train: int = 40,
    n_test: int = 10,
    task_seed: int = 0,
    demo_seed: int = 0,
    n_tasks: int | None = None,
    dataset_id: str | None = None,
    root: str | os.PathLike[str] | None = None,
) -> pathlib.Path:
    """Roll the scripted expert ``k`` times on each task of a split of ``peril_envs.task_split`` and write a dataset.

    The demonstrations are exactly those :class:`~sb3_peril.PERIL` generates for itself with the same seeds
    (:func:`sb3_peril.demonstrations.generate_demonstrations`, demo ``j`` of task ``i`` reset with
    ``demo_seed + 1000 * i + j``).

    :param env_id: a ``peril_envs`` id.
    :param k: demonstrations per task.
    :param split: ``train``, ``test`` or ``all`` (train then test tasks).
    :param n_train: training tasks of the split.
    :param n_test: test tasks of the split.
    :param task_seed: seed of the split.
    :param demo_seed: seed of the demonstrations.
    :param n_tasks: keep only the first ``n_tasks`` tasks (for quick datasets).
    :param dataset_id: Minari dataset id (default :func:`default_dataset_id`).
    :param root: Minari datasets root.
    :return: the dataset folder.
    """
    import gymnasium as gym

    import peril_envs
    from sb3_peril.demonstrations import generate_demonstrations

    if split not in ("train", "test", "all"):
        raise ValueError(f"split must be one of train, test, all, got {split!r}")
    train, test = peril_envs.task_split(env_id, n_train, n_test, seed=task_seed)
    tasks = {"train": train, "test": test, "all": train + test}[split]
    if n_tasks is not None:
        tasks = tasks[: int(n_tasks)]
    env = gym.make(env_id.split(":")[-1])
    try:
        demos = generate_demonstrations(env, tasks, n_demos=k, seed=demo_seed)
    finally:
        env.close()
    seeds = [[demo_seed + 1000 * i + j for j in range(k)] for i in range(len(tasks))]
    extra = {
        "expert": "peril_envs.experts.expert_for",
        "task_seed": int(task_seed),
        "demo_seed": int(demo_seed),
        "n_train": int(n_train),
        "n_test": int(n_test),
    }
    return write_demonstrations(
        demos, env_id, dataset_id=dataset_id, root=root, split=split, seeds=seeds, extra_metadata=extra
    )


# ---------------------------------------------------------------------------------- loading
def _resolve_data_path(name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None) -> pathlib.Path:
    candidate = pathlib.Path(name_or_path)
    for folder in (candidate, candidate / "data"):
        if (folder / "metadata.json").is_file():
            return folder
    with _minari_root(root):
        from minari.storage.datasets_root_dir import get_dataset_path

        data_path = pathlib.Path(get_dataset_path(str(name_or_path))) / "data"
    if (data_path / "metadata.json").is_file():
        return data_path
    raise FileNotFoundError(
        f"no Minari dataset {str(name_or_path)!r}: neither a dataset folder nor a dataset id under the local Minari root "
        f"{data_path.parent.parent} (write one with `sb3-peril demos --env ENV --k K`)"
    )


def load_dataset(name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None) -> Any:
    """The :class:`minari.MinariDataset` of a dataset id or folder (local only, never downloads).

    :param name_or_path: a dataset id (e.g. ``peril/Peg2D/expert-k3-train-v0``) or a dataset folder.
    :param root: Minari datasets root for ids (default Minari's).
    """
    from minari import MinariDataset

    return MinariDataset(_resolve_data_path(name_or_path, root))


def dataset_metadata(name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The project's ``"peril"`` metadata of a dataset (plain JSON).

    :param name_or_path: dataset id or folder.
    :param root: Minari datasets root for ids.
    :raises ValueError: if the dataset was not written by :func:`write_demonstrations`.
    """
    path = _resolve_data_path(name_or_path, root)
    metadata = json.loads((path / "metadata.json").read_text())
    if METADATA_KEY not in metadata:
        raise ValueError(f"{name_or_path}: not a sb3-peril demonstrations dataset (no {METADATA_KEY!r} metadata)")
    peril = metadata[METADATA_KEY]
    if int(peril.get("format", -1)) != FORMAT_VERSION:
        raise ValueError(f"{name_or_path}: demonstrations format {peril.get('format')} is not supported ({FORMAT_VERSION})")
    return dict(peril)


def load_demonstrations(
    name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None
) -> list[Demonstrations]:
    """Load a dataset written by :func:`write_demonstrations`: one :class:`Demonstrations` per task, in order.

    :param name_or_path: dataset id or folder.
    :param root: Minari datasets root for ids (default Minari's).
    :raises ValueError: if the dataset is not a sb3-peril demonstrations dataset or is inconsistent.
    """
    peril = dataset_metadata(name_or_path, root)
    dataset = load_dataset(name_or_path, root)
    tasks = [task_from_dict(fields) for fields in peril["tasks"]]
    counts = [int(n) for n in peril["n_demos"]]
    horizon = int(peril["horizon"])
    episode_ids = list(range(dataset.total_episodes))
    if sum(counts) != len(episode_ids):
        raise ValueError(f"{name_or_path}: {len(episode_ids)} episodes, the metadata announces {sum(counts)}")
    per_task: list[list[Any]] = [[] for _ in tasks]
    for episode, attrs in zip(dataset.iterate_episodes(episode_ids), dataset.storage.get_episode_metadata(episode_ids)):
        i, j = int(attrs["task_index"]), int(attrs["demo_index"])
        if not 0 <= i < len(tasks) or j != len(per_task[i]):
            raise ValueError(f"{name_or_path}: episode {episode.id} has task_index {i} / demo_index {j} out of order")
        per_task[i].append(episode)
    result = []
    for i, (task, episodes) in enumerate(zip(tasks, per_task)):
        if len(episodes) != counts[i]:
            raise ValueError(f"{name_or_path}: task {i} has {len(episodes)} episodes, the metadata announces {counts[i]}")
        obs_dim = episodes[0].observations.shape[-1]
        action_dim = episodes[0].actions.shape[-1]
        k = len(episodes)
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
        dense: np.ndarray | None = arrays.pop("rewards")
        if not peril.get("has_dense_rewards", True):
            dense = None
        result.append(Demonstrations(task=task, rewards=dense, lengths=lengths, **arrays))
    return result


def demonstrations_by_task(demos: Sequence[Demonstrations]) -> dict[Any, Demonstrations]:
    """``{task: demonstrations}``, the dict form :class:`~sb3_peril.PERIL` accepts as ``demonstrations``.

    :param demos: demonstrations, each with its ``task``.
    """
    return {d.task: d for d in demos}


# --------------------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    """The parser of ``sb3-peril demos``."""
    parser = argparse.ArgumentParser(
        prog="sb3-peril demos",
        description="Roll the scripted expert on the tasks of a peril_envs task split and write a local Minari dataset.",
    )
    parser.add_argument("--env", required=True, help="environment id, e.g. Peg2D-v0")
    parser.add_argument("--k", type=int, default=3, help="demonstrations per task (default 3)")
    parser.add_argument("--split", choices=["train", "test", "all"], default="train", help="which tasks (default train)")
    parser.add_argument("--n-train", type=int, default=40, help="training tasks of the split (default 40)")
    parser.add_argument("--n-test", type=int, default=10, help="test tasks of the split (default 10)")
    parser.add_argument("--task-seed", type=int, default=0, help="seed of the task split (default 0)")
    parser.add_argument("--demo-seed", type=int, default=0, help="seed of the demonstrations (default 0)")
    parser.add_argument("--n-tasks", type=int, default=None, help="keep only the first N tasks of the split")
    parser.add_argument("--dataset-id", default=None, help="Minari dataset id (default peril/<Family>/expert-k<k>-<split>-v0)")
    parser.add_argument(
        "--root", default=None, help="Minari datasets root (default $MINARI_DATASETS_PATH or ~/.minari/datasets)"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sb3-peril demos``.

    :param argv: arguments (default ``sys.argv[1:]``).
    :return: exit status.
    """
    import peril_envs  # noqa: F401  (registers the ids)

    args = build_parser().parse_args(argv)
    if args.k < 1:
        raise SystemExit("--k must be >= 1")
    path = generate_and_write(
        args.env,
        k=args.k,
        split=args.split,
        n_train=args.n_train,
        n_test=args.n_test,
        task_seed=args.task_seed,
        demo_seed=args.demo_seed,
        n_tasks=args.n_tasks,
        dataset_id=args.dataset_id,
        root=args.root,
    )
    dataset_id = args.dataset_id or default_dataset_id(args.env, args.k, args.split)
    print(f"Wrote {dataset_id} to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
