"""What PERIL checks of what it is built with: the env and its task interface, the task split, the demonstrations.

The env must have 1-D Box spaces with finite action bounds and the task interface of :mod:`sb3_peril.task_interface`.
Without explicit tasks, the split is the env's ``sample_tasks(n_train + n_test, numpy.random.default_rng(task_seed))``
(the same as ``peril_envs.task_split`` for the registered families).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_peril.demonstration_checks import check_demonstrations_for, demonstrations_by_task, env_id_of
from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
from sb3_peril.peril.options import PERILSettings
from sb3_peril.peril.policies import PERILPolicy
from sb3_peril.peril.task_buffers import TaskBuffers
from sb3_peril.task_interface import DEFAULT_EPISODE_LIMIT, episode_limit, set_task


def make_task_env(env: GymEnv | str, n_envs: int) -> tuple[GymEnv, str | None]:
    """The env (made from an id with ``n_envs`` sub-envs), checked; and its id when one was given.

    :raises ValueError: for an unregistered id or unbounded actions.
    :raises TypeError: for another kind of object, non-Box spaces, or an env without the task interface.
    """
    env_id = None
    if isinstance(env, str):
        env_id = env
        try:
            if n_envs > 1:
                from stable_baselines3.common.env_util import make_vec_env

                env = make_vec_env(env, n_envs=n_envs)
            else:
                env = gym.make(env)
        except gym.error.Error as error:
            raise ValueError(f"env {env!r} is not a registered environment id: {error}") from error
    if not isinstance(env, (gym.Env, VecEnv)):
        raise TypeError(f"env must be an environment id, a gymnasium.Env or an SB3 VecEnv, got {type(env).__name__}")
    for name, space in (("observation", env.observation_space), ("action", env.action_space)):
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"env: PERIL needs a 1-D Box {name} space, got {space}")
    if not np.all(np.isfinite(env.action_space.low)) or not np.all(np.isfinite(env.action_space.high)):  # type: ignore[attr-defined]
        raise ValueError(f"env: the action space must have finite bounds, got {env.action_space}")
    missing = [name for name in ("set_task", "sample_tasks") if not env_has(env, name)]
    if missing:
        raise TypeError(
            f"env must implement the task interface set_task(task) and sample_tasks(n, rng) (a peril_envs.TaskEnv); "
            f"{type(env).__name__} lacks {', '.join(missing)}"
        )
    return env, env_id


def any_env_id(env: Any) -> str | None:
    """The id of an env given as an id, a ``gym.Env`` or a ``VecEnv`` (``None`` when it has no spec)."""
    if env is None or isinstance(env, str):
        return env
    if isinstance(env, VecEnv):
        return getattr(env.get_attr("spec", indices=0)[0], "id", None)
    return env_id_of(env)


def task_family_of(env: Any) -> str | None:
    """The task family of ``env`` as the per-family presets name it: the name of its registered id (``"Peg2D"`` for
    ``"Peg2D-v0"``, a ``gym.Env`` made from it, or a ``VecEnv`` of such); ``None`` for an env without a registered id."""
    env_id = any_env_id(env)
    if env_id is None:
        return None
    try:
        return str(gym.spec(env_id).name)
    except gym.error.Error:
        return None


def env_has(env: GymEnv, name: str) -> bool:
    """Whether a (vectorised or wrapped) env has the attribute ``name``."""
    if isinstance(env, VecEnv):
        try:
            return bool(env.has_attr(name))
        except Exception:  # pragma: no cover
            return False
    try:
        env.get_wrapper_attr(name)
        return True
    except AttributeError:
        return False


def setup_tasks(env: VecEnv, settings: PERILSettings, n_train_tasks: int, n_test_tasks: int) -> None:
    """Complete ``settings`` from the env: the task split (the env's own draw where none is given), checked against
    the env and the meta-batch sizes, the env id, the task descriptor's size and the episode limit.

    :raises ValueError: for unhashable or duplicate tasks, tasks both in the train and the test split, too few
        tasks, or a task the env rejects.
    """
    spec = env.get_attr("spec", indices=0)[0]
    train, test = list(settings.train_tasks), list(settings.test_tasks)
    if not train or not test:
        if n_train_tasks < 1 or n_test_tasks < 0:
            raise ValueError(f"n_train_tasks must be >= 1 and n_test_tasks >= 0, got {n_train_tasks} and {n_test_tasks}")
        rng = np.random.default_rng(settings.task_seed)
        tasks = env.env_method("sample_tasks", n_train_tasks + n_test_tasks, rng, indices=0)[0]
        train, test = train or list(tasks[:n_train_tasks]), test or list(tasks[n_train_tasks:])
        own = env.get_attr("n_split_train_tasks", indices=0)[0] if env_has(env, "n_split_train_tasks") else None
        if own is not None and n_train_tasks != own and not settings.test_tasks:
            warnings.warn(
                f"n_train_tasks={n_train_tasks}, but the env's own split has {own} training tasks, which sample_tasks "
                f"gives first (its n_split_train_tasks): PERIL's training and test tasks then mix the split's; pass "
                f"n_train_tasks={own} for its own",
                UserWarning,
                stacklevel=3,
            )
    check_task_split(train, test)
    for name, value in (
        ("meta_batch_size (R={})", settings.meta_batch_size),
        ("tasks_per_epoch ({})", settings.tasks_per_epoch),
    ):
        if value > len(train):
            raise ValueError(f"{name.format(value)} must not exceed the number of training tasks ({len(train)})")
    _check_tasks(env, spec, {"train_tasks": train, "test_tasks": test})
    settings.env_id = getattr(spec, "id", None) if settings.env_id is None else settings.env_id
    settings.train_tasks, settings.test_tasks, settings.descriptor_dim = train, test, 1
    if env_has(env, "task_descriptor"):
        settings.descriptor_dim = max(int(np.asarray(env.env_method("task_descriptor", train[0], indices=0)[0]).size), 1)
    elif settings.w_aux > 0:
        raise ValueError("w_aux > 0 (PERIL-A) needs an env with task_descriptor(task)")
    if settings.max_episode_steps is None:
        settings.max_episode_steps = episode_limit(spec)


def check_task_split(train: list[Any], test: list[Any]) -> None:
    """Check that the tasks are hashable values, that the training tasks are distinct and that no task is both a
    training and a test task (a test-set leak).

    :param train: the training tasks.
    :param test: the test tasks.
    :raises ValueError: naming the offending tasks.
    """
    for name, tasks in (("train_tasks", train), ("test_tasks", test)):
        for i, task in enumerate(tasks):
            try:
                hash(task)
            except TypeError as error:
                raise ValueError(
                    f"{name}[{i}] must be a hashable value (a peril_envs.Task, a frozen dataclass, a tuple...), got "
                    f"{type(task).__name__} {task!r}: tasks are keys of the demonstrations and of the task buffers"
                ) from error
    if len(set(train)) != len(train):
        raise ValueError("train_tasks must not contain duplicates")
    shared = [task for task in dict.fromkeys(train) if task in set(test)]
    if shared:
        raise ValueError(
            f"train_tasks and test_tasks share {len(shared)} tasks (a test-set leak): {', '.join(map(repr, shared[:3]))}"
            + (", ..." if len(shared) > 3 else "")
        )


def _check_tasks(env: VecEnv, spec: Any, splits: dict[str, list[Any]]) -> None:
    """Check that the env accepts every task of ``splits`` (name -> tasks), on a local copy of the env when it has a
    spec: the env keeps its task whatever the outcome (and a ``SubprocVecEnv`` worker would die on an error). An env
    without a spec is checked itself, and left drawing its own tasks."""
    local = gym.make(spec.id, **(spec.kwargs or {})) if spec is not None else None

    def accept(task: Any) -> None:
        if local is not None:
            set_task(local, task)
        else:
            env.env_method("set_task", task, indices=0)

    try:
        for name, tasks in splits.items():
            for task in tasks:
                try:
                    accept(task)
                except (TypeError, ValueError) as error:
                    raise ValueError(f"{name}: the env rejects the task {task!r}: {error}") from error
    finally:
        if local is not None:
            local.close()
        else:
            with contextlib.suppress(TypeError, ValueError):  # leave the env drawing its own tasks, as it was given
                env.env_method("set_task", None, indices=0)


def check_demonstrations(
    demonstrations: Any, settings: PERILSettings, observation_space: Any, action_space: Any
) -> list[Demonstrations]:
    """One :class:`Demonstrations` per training task, in order, from a list or a dict keyed by task, each checked
    against its task, the env id, the spaces and ``n_demos`` (:mod:`sb3_peril.demonstration_checks`). Warns once
    when some hold fewer than ``n_demos + n_heldout_demos`` demonstrations.

    :raises ValueError: for a missing task, a wrong count, demonstrations of another task or env, actions outside
        the action space or too few demonstrations in a task.
    :raises TypeError: for another container or element type.
    """
    train_tasks = settings.train_tasks
    named = demonstrations_by_task(demonstrations, train_tasks, "demonstrations", "training task")
    obs_dim, action_dim, n_demos = observation_space.shape[0], action_space.shape[0], settings.n_demos
    for (name, d), task in zip(named, train_tasks):
        if not isinstance(d, Demonstrations):
            raise TypeError(f"{name} must be a sb3_peril.Demonstrations, got {type(d).__name__}")
        d.check(obs_dim, action_dim, name=name)
        check_demonstrations_for(d, task, name, settings.env_id, action_space, allow_task_mismatch=None)
        if d.n_demos < n_demos:
            raise ValueError(f"{name} holds {d.n_demos} demonstrations, n_demos={n_demos} are needed")
    demos = [d for _, d in named]
    _warn_few_heldout(demos, settings)
    return demos


def _warn_few_heldout(demos: list[Demonstrations], settings: PERILSettings) -> None:
    """One warning when some tasks hold fewer than ``n_demos + n_heldout_demos`` demonstrations: ``L_bc`` then clones
    fewer held-out demonstrations there, or the context's own where none is left."""
    heldout = settings.inference.n_heldout_demos
    wanted = settings.n_demos + heldout
    short = [d.n_demos for d in demos if d.n_demos < wanted]
    if heldout > 0 and short and settings.use_demo_context:
        warnings.warn(
            f"demonstrations: {len(short)} of {len(demos)} training tasks hold fewer than n_demos + n_heldout_demos "
            f"({settings.n_demos} + {heldout} = {wanted}) demonstrations (the fewest: {min(short)}); "
            "L_bc clones fewer held-out demonstrations there, and the context's own where none is left. "
            f"task_inference={settings.task_inference!r} holds out n_heldout_demos={heldout}: give {wanted} "
            "demonstrations per task, or pass task_inference='paper'",
            stacklevel=4,
        )


def single_env_like(env: VecEnv | None, env_id: str | None) -> gym.Env:
    """A fresh single env like the training env: the registered env of its spec, with the spec's kwargs (the outer
    wrappers, such as ``Monitor``, cannot be re-created).

    :raises ValueError: when there is neither an env with a spec nor an env id.
    """
    spec = None if env is None else env.get_attr("spec", indices=0)[0]
    if spec is None and env_id is not None:
        spec = gym.spec(env_id)
    if spec is None:
        if isinstance(env, DummyVecEnv):
            raise ValueError("the env has no spec to make a copy from: pass env=... to adapt/evaluate_tasks")
        raise ValueError("no environment: pass env=... (or load the model with an env)")
    return gym.make(spec.id, **(spec.kwargs or {}))


def build_task_buffers(policy: PERILPolicy, settings: PERILSettings, buffer_size: int) -> TaskBuffers:
    """The task buffers of a training run (``buffer_size`` replay rows split between the tasks), with every task's
    demonstrations in ``D_i`` (actions in the policy's [-1, 1] scale); with ``normalize_context``, the encoder's input
    standardisation fitted on those demonstrations."""
    demonstrations, n_tasks = settings.demonstrations, len(settings.train_tasks)
    horizon = int(settings.max_episode_steps or DEFAULT_EPISODE_LIMIT)
    to_encoder = settings.steps_prior + settings.steps_posterior * (settings.inference.training_context == "mixed")
    buffers = TaskBuffers(
        n_tasks,
        policy.obs_dim,
        policy.action_dim,
        policy.latent_dim,
        replay_capacity=max(buffer_size // n_tasks, horizon),
        encoder_capacity=max(to_encoder, settings.initial_steps, horizon) + horizon,
        max_episode_steps=max([horizon] + ([d.horizon for d in demonstrations] if demonstrations else [])),
        max_demos=settings.max_demos,
        descriptor_dim=settings.descriptor_dim,
        device=policy.device,
        max_demo_rows=policy.max_demo_rows,
    )
    if demonstrations is not None:
        for i, demos in enumerate(demonstrations):
            for rows in policy.demonstration_rows(demos):
                buffers.add_demo(i, rows, 0.0)
            buffers.demo_return[i, : demos.n_demos] = demos.returns
        if settings.inference.normalize_context:
            demo_rows = buffers.demo_context[buffers.demo_len[:, :, None] > np.arange(buffers.horizon)]
            policy.encoder.fit_normalization(th.as_tensor(demo_rows, dtype=th.float32, device=policy.device))
    return buffers


def training_demonstrations(
    env: gym.Env, settings: PERILSettings, on_task: Callable[[int], None] | None = None
) -> list[Demonstrations]:
    """``n_demos + n_heldout_demos`` demonstrations of every training task from the settings' expert (cached in
    ``demo_cache_dir`` when set); ``on_task`` is called with the number of tasks done after each (progress output)."""
    return generate_demonstrations(
        env,
        settings.train_tasks,
        settings.n_demos + settings.inference.n_heldout_demos,
        expert=settings.expert,
        seed=settings.demo_seed,
        cache_dir=settings.demo_cache_dir,
        on_task=on_task,
    )
