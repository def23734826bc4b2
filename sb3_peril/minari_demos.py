"""Demonstrations as local Minari datasets (``minari[hdf5]``; no hub).

Writing: :func:`write_demonstrations` stores the ``k`` demonstrations of each task as Minari episodes, with the task
list and the format version in the dataset's metadata (the layout: :mod:`sb3_peril.minari_format`), so any Minari
tool reads them; loading reads JSON and HDF5 datasets only and never unpickles anything.

Loading: :func:`load_demonstrations` takes a dataset id (looked up in Minari's local root,
``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``) or a path to a dataset folder, and gives back one
:class:`~sb3_peril.demonstrations.Demonstrations` per task in the dataset's task order, each with its ``task``.

Command line: ``sb3-peril demos --env Peg2D-v0`` (as many demonstrations per task as the ``--algo`` preset needs;
see ``sb3-peril demos --help``).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import warnings
from collections.abc import Sequence
from typing import Any

from sb3_peril.demonstrations import Demonstrations
from sb3_peril.minari_format import (
    FORMAT_VERSION,
    METADATA_KEY,
    check_writable,
    episode_buffers,
    episode_metadata,
    minari_root,
    peril_metadata,
    read_metadata,
    reading_episodes,
    resolve_data_path,
    task_demonstrations,
)
from sb3_peril.progress import PhaseProgress
from sb3_peril.task_interface import task_from_dict


def default_dataset_id(env_id: str, k: int, split: str = "train") -> str:
    """The dataset id ``sb3-peril demos`` uses by default, e.g. ``peril/Peg2D/expert-k3-train-v0``.

    :param env_id: environment id (``Peg2D-v0`` or ``peril_envs:Peg2D-v0``).
    :param k: demonstrations per task.
    :param split: ``train`` or ``test``.
    """
    name = env_id.split(":")[-1].rsplit("-v", 1)[0]
    return f"peril/{name}/expert-k{int(k)}-{split}-v0"


# ---------------------------------------------------------------------------------- writing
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
    overwrite: bool = False,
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
    :param overwrite: replace a dataset of the same id (it is kept if writing the new one fails).
    :return: the dataset folder (``<root>/<dataset_id>``).
    :raises ValueError: if ``demos`` is empty, the dataset exists (without ``overwrite``), demonstrations have
        different shapes, or one records another env than ``env_id``.
    """
    check_writable(demos, seeds)
    for i, d in enumerate(demos):
        if d.env_id is not None and d.env_id.split(":")[-1] != env_id.split(":")[-1]:
            raise ValueError(f"demos[{i}] were recorded on {d.env_id!r}, not on env_id={env_id!r}")
    k = demos[0].n_demos
    dataset_id = dataset_id or default_dataset_id(env_id, k, split)
    metadata = peril_metadata(demos, env_id, split, extra_metadata)
    path = dataset_path(dataset_id, root)
    if path.exists() and not overwrite:
        raise ValueError(existing_dataset_message(dataset_id, path))
    kept = path.with_name(f"{path.name}.replaced-{os.getpid()}") if path.exists() else None
    if kept is not None:
        path.rename(kept)
    try:
        _create_dataset(demos, env_id, dataset_id, root, split, seeds, metadata, description, algorithm_name)
    except BaseException:
        if kept is not None:
            shutil.rmtree(path, ignore_errors=True)
            kept.rename(path)
        raise
    if kept is not None:
        shutil.rmtree(kept)
    return path


def dataset_path(dataset_id: str, root: str | os.PathLike[str] | None = None) -> pathlib.Path:
    """Where the dataset ``dataset_id`` lives: ``<root>/<dataset_id>``, Minari's root by default.

    :param dataset_id: a Minari dataset id.
    :param root: Minari datasets root (default ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``).
    """
    with minari_root(root):
        from minari.storage.datasets_root_dir import get_dataset_path

        return pathlib.Path(get_dataset_path(dataset_id)).resolve()


def existing_dataset_message(dataset_id: str, path: pathlib.Path) -> str:
    """The error of a dataset id that is taken."""
    return (
        f"dataset {dataset_id!r} already exists at {path}: pass --overwrite (overwrite=True) to replace it, or choose "
        "another --dataset-id"
    )


def _create_dataset(
    demos: Sequence[Demonstrations],
    env_id: str,
    dataset_id: str,
    root: str | os.PathLike[str] | None,
    split: str,
    seeds: Sequence[Sequence[int]] | None,
    metadata: dict[str, Any],
    description: str | None,
    algorithm_name: str,
) -> None:
    """Minari's ``create_dataset_from_buffers``, with the project's metadata."""
    import minari

    k = demos[0].n_demos
    with minari_root(root):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # Minari warns about unset authorship fields
            dataset = minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=episode_buffers(demos, seeds),
                env=env_id.split(":")[-1],
                algorithm_name=algorithm_name,
                author="sb3-peril",
                description=description or f"{k} demonstrations per task of {len(demos)} {split} tasks of {env_id}",
                data_format="hdf5",
            )
        dataset.storage.update_metadata({METADATA_KEY: metadata})
        dataset.storage.update_episode_metadata(episode_metadata(demos))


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
    overwrite: bool = False,
    verbose: int = 0,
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
    :param overwrite: replace a dataset of the same id.
    :param verbose: with 1, print how many tasks are done (:mod:`sb3_peril.progress`).
    :return: the dataset folder.
    :raises ValueError: for an env that is not a ``peril_envs`` task family, another split name, or a dataset id
        that is taken (without ``overwrite``), before anything is generated.
    """
    import gymnasium as gym

    import peril_envs
    from sb3_peril.demonstrations import generate_demonstrations

    target = dataset_id or default_dataset_id(env_id, k, split)
    check_request(env_id, split, target, root, overwrite)
    train, test = peril_envs.task_split(env_id, n_train, n_test, seed=task_seed)
    tasks = {"train": train, "test": test, "all": train + test}[split]
    if n_tasks is not None:
        tasks = tasks[: int(n_tasks)]
    env = gym.make(env_id.split(":")[-1])
    progress = PhaseProgress("Demonstrations", len(tasks), "tasks", verbose)
    progress.say(f"{k} per task on {len(tasks)} {split} tasks, rolled by the expert")
    try:
        demos = generate_demonstrations(env, tasks, n_demos=k, seed=demo_seed, on_task=progress.update)
    finally:
        env.close()
    progress.say(f"{len(tasks)} tasks done in {progress.elapsed():.1f} s")
    seeds = [[demo_seed + 1000 * i + j for j in range(k)] for i in range(len(tasks))]
    extra = {
        "expert": "peril_envs.experts.expert_for",
        "task_seed": int(task_seed),
        "demo_seed": int(demo_seed),
        "n_train": int(n_train),
        "n_test": int(n_test),
    }
    return write_demonstrations(
        demos, env_id, dataset_id=target, root=root, split=split, seeds=seeds, extra_metadata=extra, overwrite=overwrite
    )


def check_request(
    env_id: str, split: str, dataset_id: str, root: str | os.PathLike[str] | None = None, overwrite: bool = False
) -> None:
    """Check what :func:`generate_and_write` is asked for before anything is generated.

    :param env_id: the env: a ``peril_envs`` task family.
    :param split: ``train``, ``test`` or ``all``.
    :param dataset_id: the dataset id to write.
    :param root: Minari datasets root.
    :param overwrite: whether a dataset of that id may be replaced.
    :raises ValueError: for another env or split, a malformed dataset id, or one that is taken (without
        ``overwrite``).
    """
    import peril_envs

    if env_id.split(":")[-1] not in peril_envs.ENV_IDS:
        raise ValueError(
            f"env: {env_id!r} is not a task family of peril_envs with a scripted expert; the families are "
            f"{', '.join(peril_envs.ENV_IDS)} (for an env of your own, write its demonstrations with write_demonstrations)"
        )
    if split not in ("train", "test", "all"):
        raise ValueError(f"split must be one of train, test, all, got {split!r}")
    try:
        from minari.dataset.minari_dataset import parse_dataset_id
    except ImportError:  # pragma: no cover  (another Minari layout: Minari checks the id when it writes)
        pass
    else:
        parse_dataset_id(dataset_id)  # a ValueError naming the form of an id, before anything is generated
    if not overwrite and dataset_path(dataset_id, root).exists():
        raise ValueError(existing_dataset_message(dataset_id, dataset_path(dataset_id, root)))


# ---------------------------------------------------------------------------------- loading
def load_dataset(name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None) -> Any:
    """The :class:`minari.MinariDataset` of a dataset id or folder (local only, never downloads).

    :param name_or_path: a dataset id (e.g. ``peril/Peg2D/expert-k3-train-v0``) or a dataset folder.
    :param root: Minari datasets root for ids (default Minari's).
    :raises FileNotFoundError: when there is no such dataset.
    :raises ValueError: naming the file when its metadata or HDF5 file is truncated or corrupt.
    """
    from minari import MinariDataset

    data_path = resolve_data_path(name_or_path, root)
    read_metadata(data_path)
    with reading_episodes(data_path):
        return MinariDataset(data_path)


def dataset_metadata(name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The project's ``"peril"`` metadata of a dataset (plain JSON).

    :param name_or_path: dataset id or folder.
    :param root: Minari datasets root for ids.
    :raises FileNotFoundError: when there is no such dataset.
    :raises ValueError: if the dataset was not written by :func:`write_demonstrations`, or its metadata file is
        truncated or corrupt (named).
    """
    metadata = read_metadata(resolve_data_path(name_or_path, root))
    if METADATA_KEY not in metadata:
        raise ValueError(f"{name_or_path}: not a sb3-peril demonstrations dataset (no {METADATA_KEY!r} metadata)")
    peril = metadata[METADATA_KEY]
    if int(peril.get("format", -1)) != FORMAT_VERSION:
        raise ValueError(f"{name_or_path}: demonstrations format {peril.get('format')} is not supported ({FORMAT_VERSION})")
    return dict(peril)


def load_demonstrations(
    name_or_path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None, env_id: str | None = None
) -> list[Demonstrations]:
    """Load a dataset written by :func:`write_demonstrations`: one :class:`Demonstrations` per task, in order, each
    with its task and the dataset's env id.

    :param name_or_path: dataset id or folder.
    :param root: Minari datasets root for ids (default Minari's).
    :param env_id: the env the demonstrations are for: a dataset recorded on another env is refused.
    :raises FileNotFoundError: when there is no such dataset.
    :raises ValueError: if the dataset is not a sb3-peril demonstrations dataset or is inconsistent, was recorded on
        another env than ``env_id``, or one of its files is truncated or corrupt (named).
    """
    peril = dataset_metadata(name_or_path, root)
    recorded = str(peril["env_id"])
    if env_id is not None and recorded.split(":")[-1] != env_id.split(":")[-1]:
        raise ValueError(f"{name_or_path}: demonstrations recorded on {recorded!r}, used on the environment {env_id!r}")
    dataset = load_dataset(name_or_path, root)
    tasks = [task_from_dict(fields) for fields in peril["tasks"]]
    counts = [int(n) for n in peril["n_demos"]]
    episode_ids = list(range(dataset.total_episodes))
    if sum(counts) != len(episode_ids):
        raise ValueError(f"{name_or_path}: {len(episode_ids)} episodes, the metadata announces {sum(counts)}")
    per_task: list[list[Any]] = [[] for _ in tasks]
    with reading_episodes(resolve_data_path(name_or_path, root)):
        attributes = dataset.storage.get_episode_metadata(episode_ids)
        for episode, attrs in zip(dataset.iterate_episodes(episode_ids), attributes):
            i, j = int(attrs["task_index"]), int(attrs["demo_index"])
            if not 0 <= i < len(tasks) or j != len(per_task[i]):
                raise ValueError(f"{name_or_path}: episode {episode.id} has task_index {i} / demo_index {j} out of order")
            per_task[i].append(episode)
    for i, episodes in enumerate(per_task):
        if len(episodes) != counts[i]:
            raise ValueError(f"{name_or_path}: task {i} has {len(episodes)} episodes, the metadata announces {counts[i]}")
    dense = bool(peril.get("has_dense_rewards", True))
    horizon = int(peril["horizon"])
    return [task_demonstrations(task, episodes, horizon, dense, recorded) for task, episodes in zip(tasks, per_task)]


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
    parser.add_argument(
        "--algo", default="peril", help="the algorithm (preset) the demonstrations are for, which sets --k's default (peril)"
    )
    parser.add_argument(
        "--k",
        type=int,
        default=None,
        help="demonstrations per task (default: what --algo trains with, n_demos + n_heldout_demos on training tasks, "
        "6 for peril; n_demos, 3, on test tasks)",
    )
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
    parser.add_argument("--overwrite", action="store_true", help="replace a dataset of the same id")
    return parser


def demonstrations_needed(algo: str, env_id: str, split: str = "train") -> int:
    """The demonstrations per task that the preset of ``algo`` uses on ``env_id``'s family with PERIL's default
    ``n_demos``: ``n_demos + n_heldout_demos`` on training tasks (``train``, ``all``), where ``L_bc`` clones the
    held-out ones, and ``n_demos`` on test tasks, the context meta-test shows.

    :param algo: a preset (:data:`sb3_peril.PRESETS`), as ``--algo`` names it.
    :param env_id: the environment id.
    :param split: ``train``, ``test`` or ``all``.
    :raises ValueError: for an unknown preset, naming the known ones.
    """
    import inspect

    import gymnasium as gym

    from sb3_peril import PERIL
    from sb3_peril.peril.presets import PRESETS, TASK_INFERENCES, VARIANTS, get_preset

    if algo.lower() not in PRESETS:
        raise ValueError(f"--algo: unknown algorithm {algo!r}; the presets are {', '.join(VARIANTS)}")
    n_demos = int(inspect.signature(PERIL.__init__).parameters["n_demos"].default)
    if split == "test":
        return n_demos
    try:
        family: str | None = gym.spec(env_id.split(":")[-1]).name
    except gym.error.Error:  # an unknown env: check_request names it
        family = None
    return n_demos + TASK_INFERENCES[get_preset(algo, family)["task_inference"]].n_heldout_demos


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sb3-peril demos``.

    :param argv: arguments (default ``sys.argv[1:]``).
    :return: exit status.
    """
    import peril_envs  # noqa: F401  (registers the ids)

    args = build_parser().parse_args(argv)
    if args.k is None:
        args.k = demonstrations_needed(args.algo, args.env, args.split)
    if args.k < 1:
        raise SystemExit("--k must be >= 1")
    dataset_id = args.dataset_id or default_dataset_id(args.env, args.k, args.split)
    check_request(args.env, args.split, dataset_id, args.root, args.overwrite)
    print(f"Writing {dataset_id} to {dataset_path(dataset_id, args.root)}", flush=True)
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
        overwrite=args.overwrite,
        verbose=1,
    )
    print(f"Wrote {dataset_id} to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
