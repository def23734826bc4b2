"""Demonstrations: the documented container PERIL consumes, and their generation from a scripted expert.

A :class:`Demonstrations` holds the ``k`` demonstrations of one task as padded arrays::

    observations       [k, T, |o|]   float32
    actions            [k, T, |a|]   float32, in the action space (PERIL rescales Box actions to [-1, 1])
    sparse_rewards     [k, T]        float32, 0 or 1 (``info["sparse_reward"]``), what the context encoder sees
    next_observations  [k, T, |o|]   float32
    task               the task they demonstrate (a ``peril_envs.Task`` or any hashable value; ``None``: unknown)
    rewards            [k, T]        optional dense rewards (their sum ranks demonstrations for augmentation)
    lengths            [k]           optional true lengths (<= T) of padded demonstrations
    env_id             the id of the env they were recorded on (``None``: unknown)

Every consumer checks ``task`` and ``env_id`` against the task and the env it uses them for
(:mod:`sb3_peril.demonstration_checks`).

:func:`generate_demonstrations` rolls an expert (by default ``peril_envs.experts.expert_for(env)``) on each task,
reproducibly from ``seed``, and caches the result in memory (and on disk with ``cache_dir``).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_peril.task_interface import episode_limit, set_task, sparse_reward

_FIELDS_3D = ("observations", "actions", "next_observations")


@dataclass
class Demonstrations:
    """The ``k`` demonstrations of one task (shapes in the module docstring).

    :raises ValueError: when the arrays do not have consistent shapes (the message names the field).
    """

    observations: np.ndarray
    actions: np.ndarray
    sparse_rewards: np.ndarray
    next_observations: np.ndarray
    task: Any = None
    rewards: np.ndarray | None = None
    lengths: np.ndarray | None = field(default=None)
    env_id: str | None = None

    def __post_init__(self) -> None:
        if self.env_id is not None and not isinstance(self.env_id, str):
            raise ValueError(f"Demonstrations.env_id must be an environment id (a str) or None, got {self.env_id!r}")
        for name in (*_FIELDS_3D, "sparse_rewards"):
            try:
                array = np.asarray(getattr(self, name), dtype=np.float32)
            except (TypeError, ValueError) as error:
                raise ValueError(f"Demonstrations.{name} must be a numeric array, got {type(getattr(self, name))}") from error
            setattr(self, name, array)
        for name in _FIELDS_3D:
            if getattr(self, name).ndim != 3:
                raise ValueError(
                    f"Demonstrations.{name} must have shape [k, T, dim] (k demos of T steps), "
                    f"got shape {getattr(self, name).shape}"
                )
        k, horizon = self.observations.shape[:2]
        if k == 0 or horizon == 0:
            raise ValueError(
                f"Demonstrations need at least one demo of at least one step, got shape {self.observations.shape}"
            )
        if self.next_observations.shape != self.observations.shape:
            raise ValueError(
                f"Demonstrations.next_observations must have the shape of observations {self.observations.shape}, "
                f"got {self.next_observations.shape}"
            )
        if self.actions.shape[:2] != (k, horizon):
            raise ValueError(f"Demonstrations.actions must have shape [{k}, {horizon}, |a|], got {self.actions.shape}")
        if self.sparse_rewards.shape != (k, horizon):
            raise ValueError(
                f"Demonstrations.sparse_rewards must have shape [{k}, {horizon}], got {self.sparse_rewards.shape}"
            )
        if self.rewards is not None:
            self.rewards = np.asarray(self.rewards, dtype=np.float32)
            if self.rewards.shape != (k, horizon):
                raise ValueError(f"Demonstrations.rewards must have shape [{k}, {horizon}], got {self.rewards.shape}")
        if self.lengths is None:
            self.lengths = np.full(k, horizon, dtype=np.int64)
        else:
            self.lengths = np.asarray(self.lengths, dtype=np.int64)
            if self.lengths.shape != (k,) or self.lengths.min() < 1 or self.lengths.max() > horizon:
                raise ValueError(f"Demonstrations.lengths must be {k} integers in [1, {horizon}], got {self.lengths!r}")
        for name in (*_FIELDS_3D, "sparse_rewards"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"Demonstrations.{name} contains NaN or infinite values")
        odd = self.sparse_rewards[(self.sparse_rewards != 0.0) & (self.sparse_rewards != 1.0)]
        if odd.size:
            raise ValueError(
                "Demonstrations.sparse_rewards must be 0 or 1 (info['sparse_reward'], the success signal the context "
                f"encoder reads), got {odd.size} other values such as {float(odd[0])!r}"
            )

    # ----------------------------------------------------------------- views
    @property
    def n_demos(self) -> int:
        """Number ``k`` of demonstrations."""
        return int(self.observations.shape[0])

    @property
    def horizon(self) -> int:
        """Padded length ``T``."""
        return int(self.observations.shape[1])

    @property
    def obs_dim(self) -> int:
        return int(self.observations.shape[2])

    @property
    def action_dim(self) -> int:
        return int(self.actions.shape[2])

    @property
    def returns(self) -> np.ndarray:
        """Return of each demonstration: dense if ``rewards`` is given, else sparse."""
        rewards = self.sparse_rewards if self.rewards is None else self.rewards
        assert self.lengths is not None
        valid = np.arange(self.horizon)[None, :] < self.lengths[:, None]
        return (rewards * valid).sum(axis=1).astype(np.float64)

    def check(self, obs_dim: int, action_dim: int, name: str = "demonstrations") -> None:
        """Raise a ``ValueError`` naming ``name`` unless observations and actions have the given widths."""
        if self.obs_dim != obs_dim or self.action_dim != action_dim:
            raise ValueError(
                f"{name}: demonstrations of task {self.task!r} have observations of width {self.obs_dim} and actions of "
                f"width {self.action_dim}, the environment needs {obs_dim} and {action_dim}"
            )

    def trajectories(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Each demonstration as ``(obs, actions, sparse_rewards, next_obs)`` cut to its length."""
        assert self.lengths is not None
        return [
            (self.observations[i, :n], self.actions[i, :n], self.sparse_rewards[i, :n], self.next_observations[i, :n])
            for i, n in enumerate(self.lengths)
        ]

    def context(self) -> np.ndarray:
        """All transitions as packed context rows ``(o, a, r_sparse, o')``: ``[sum of lengths, width]``."""
        rows = [np.concatenate([o, a, r[:, None], o2], axis=1) for o, a, r, o2 in self.trajectories()]
        return np.concatenate(rows, axis=0).astype(np.float32)

    def select(self, indices: Sequence[int]) -> Demonstrations:
        """A new container with the demonstrations at ``indices``."""
        idx = np.asarray(indices, dtype=np.int64)
        return Demonstrations(
            observations=self.observations[idx],
            actions=self.actions[idx],
            sparse_rewards=self.sparse_rewards[idx],
            next_observations=self.next_observations[idx],
            task=self.task,
            rewards=None if self.rewards is None else self.rewards[idx],
            lengths=None if self.lengths is None else self.lengths[idx],
            env_id=self.env_id,
        )


# --------------------------------------------------------------------------- generation
ExpertFactory = Callable[[gym.Env], Any]

_MEMORY_CACHE: dict[tuple[Any, ...], list[Demonstrations]] = {}


def default_expert_factory(env: gym.Env) -> Any:
    """``peril_envs.experts.expert_for(env)``; a clear error if no expert exists for the env."""
    try:
        from peril_envs.experts import expert_for  # type: ignore[attr-defined]
    except ImportError as error:
        raise ValueError(
            "demonstrations=None needs a scripted expert from peril_envs.experts.expert_for, which is not available "
            f"({error}); pass demonstrations=... or expert=..."
        ) from error
    return expert_for(env)


#: when the noise of :func:`rollout_expert` starts: at the first step, or after the first rewarded one
NOISE_STARTS = ("start", "success")


def rollout_expert(
    env: gym.Env,
    expert: Any,
    seed: int,
    max_steps: int,
    action_noise: float | Sequence[float] = 0.0,
    noise_from: str = "start",
) -> dict[str, np.ndarray]:
    """One episode of ``expert`` on ``env`` (its task already set), as arrays of the episode's length.

    :param action_noise: with a std > 0 (in the action space's units; one for every action dimension, or one per
        dimension), the env steps with the expert's action plus Gaussian noise drawn from ``seed`` (clipped to the
        space), and the episode records the expert's action without the noise: demonstrations that visit states off
        the expert's path, labelled with its correction there (DART, Laskey et al., CoRL 2017).
    :param noise_from: ``"start"``: noise at every step; ``"success"``: from the step after the first rewarded one
        (the goal reached, then disturbed: the demonstration shows how to get back to it).
    """
    obs, _ = env.reset(seed=seed)
    std = np.asarray(action_noise, dtype=np.float64)
    noise = np.random.default_rng(seed) if np.any(std > 0) else None
    perturbing = noise_from == "start"
    if hasattr(expert, "reset"):
        expert.reset()
    out: dict[str, list[Any]] = {k: [] for k in ("observations", "actions", "rewards", "sparse_rewards", "next_observations")}
    low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]
    for _ in range(max_steps):
        action, _ = expert.predict(obs, state=None, episode_start=None, deterministic=True)
        action = np.clip(np.asarray(action, dtype=np.float32), low, high)
        executed = action
        if noise is not None and perturbing:
            executed = np.clip(action + noise.normal(0.0, 1.0, action.shape) * std, low, high).astype(np.float32)
        next_obs, reward, terminated, truncated, info = env.step(executed)
        out["observations"].append(obs)
        out["actions"].append(action)
        out["rewards"].append(float(reward))
        out["sparse_rewards"].append(sparse_reward(info))
        out["next_observations"].append(next_obs)
        perturbing = perturbing or out["sparse_rewards"][-1] > 0
        obs = next_obs
        if terminated or truncated:
            break
    return {k: np.asarray(v, dtype=np.float32) for k, v in out.items()}


def _stack(episodes: list[dict[str, np.ndarray]], task: Any, horizon: int, env_id: str | None) -> Demonstrations:
    k = len(episodes)
    lengths = np.array([len(e["observations"]) for e in episodes], dtype=np.int64)
    arrays: dict[str, np.ndarray] = {}
    for key, value in episodes[0].items():
        padded = np.zeros((k, horizon, *value.shape[1:]), dtype=np.float32)
        for i, e in enumerate(episodes):
            padded[i, : len(e[key])] = e[key]
        arrays[key] = padded
    return Demonstrations(task=task, lengths=lengths, env_id=env_id, **arrays)


def generate_demonstrations(
    env: gym.Env,
    tasks: Sequence[Any],
    n_demos: int = 3,
    expert: Any = None,
    seed: int = 0,
    max_steps: int | None = None,
    cache_dir: str | None = None,
    action_noise: float | Sequence[float] = 0.0,
    noise_from: str = "start",
    on_task: Callable[[int], None] | None = None,
) -> list[Demonstrations]:
    """Roll an expert ``n_demos`` times on each task: one :class:`Demonstrations` per task, in the order of ``tasks``,
    each with its task and the env's id (``env.spec.id``, ``None`` without a spec).

    Reproducible: demo ``j`` of task ``i`` starts from ``env.reset(seed=seed + 1000 * i + j)``.

    :param env: a single (non-vectorised) env with ``set_task``.
    :param tasks: the tasks.
    :param n_demos: ``k``.
    :param expert: an object with SB3's ``predict`` signature, or a callable ``env -> expert`` called after each
        ``set_task`` (default ``peril_envs.experts.expert_for``).
    :param seed: base seed.
    :param max_steps: episode cap (default: the env's ``max_episode_steps``, else 60).
    :param cache_dir: if given, results are also cached there as ``.npz``, keyed by what they are made from (env id
        and kwargs, tasks, k, seed, episode cap, package version) and checked on load: a file made from other settings,
        or whose first and last demonstrations the expert no longer rolls, is made again.
    :param action_noise: std of the Gaussian noise added to the action the env steps with, one number or one per
        action dimension, while the demonstrations record the expert's own (:func:`rollout_expert`); 0: the expert's
        path.
    :param noise_from: when the noise starts, ``"start"`` or ``"success"`` (after the first rewarded step).
    :param on_task: called with the number of tasks done after each task's demonstrations are rolled (progress
        output; not called for demonstrations found in a cache).
    """
    if int(n_demos) != n_demos or n_demos < 1:
        raise ValueError(f"n_demos must be a positive integer, got {n_demos!r}")
    action_noise = check_action_noise(action_noise, tuple(env.action_space.shape or ()))
    if noise_from not in NOISE_STARTS:
        raise ValueError(f"noise_from must be one of {', '.join(repr(n) for n in NOISE_STARTS)}, got {noise_from!r}")
    noise_from = noise_from if any(action_noise) else "start"  # without noise, one path whatever the start
    spec = getattr(env, "spec", None)
    if max_steps is None:
        max_steps = episode_limit(spec)
    env_id = getattr(spec, "id", None)
    key = (
        (env_id, tuple(tasks), int(n_demos), int(seed), int(max_steps), action_noise, noise_from)
        if env_id is not None and expert is None
        else None
    )
    if key is not None and key in _MEMORY_CACHE:
        return list(_MEMORY_CACHE[key])
    factory: Callable[[gym.Env], Any]
    if expert is None:
        factory = default_expert_factory
    elif callable(expert) and not hasattr(expert, "predict"):
        factory = expert
    else:
        factory = lambda _env: expert  # noqa: E731

    def roll(i: int, j: int) -> dict[str, np.ndarray]:
        set_task(env, tasks[i])
        env.reset(seed=seed + 1000 * i + j)
        return rollout_expert(env, factory(env), seed + 1000 * i + j, max_steps, action_noise, noise_from)

    path = description = None
    if cache_dir is not None and key is not None:
        description = _cache_description(key, getattr(spec, "kwargs", None))
        digest = hashlib.sha256(description.encode()).hexdigest()[:16]
        path = os.path.join(cache_dir, f"demos_{env_id}_{digest}.npz")
        cached = _checked_cache(path, description, tasks, roll, env_id)
        if cached is not None:
            _MEMORY_CACHE[key] = cached
            return list(cached)
    result = []
    for i, task in enumerate(tasks):
        result.append(_stack([roll(i, j) for j in range(int(n_demos))], task, max_steps, env_id))
        if on_task is not None:
            on_task(i + 1)
    if key is not None:
        _MEMORY_CACHE[key] = result
    if path is not None and description is not None:
        save_demonstrations_npz(path, result, description)
    return list(result)


def check_action_noise(action_noise: Any, action_shape: tuple[int, ...]) -> tuple[float, ...]:
    """``action_noise`` (one std, or one per action dimension) as one finite std >= 0 per action dimension.

    :raises ValueError: for a negative or non-finite std, or a count of stds other than the action's dimensions.
    """
    try:
        std = np.asarray(action_noise, dtype=np.float64)
    except (TypeError, ValueError):
        std = np.array([np.nan])
    size = int(np.prod(action_shape))
    if std.ndim > 1 or (std.ndim == 1 and std.size != size) or not np.all(np.isfinite(std)) or np.any(std < 0):
        raise ValueError(
            f"action_noise must be a finite std >= 0 (in the action space's units), or {size} of them (one per action "
            f"dimension), got {action_noise!r}"
        )
    return tuple(float(v) for v in np.broadcast_to(std, (size,)))


def _cache_description(key: tuple[Any, ...], env_kwargs: Any) -> str:
    """What a cached file is made from: env id and kwargs, the tasks, ``k``, seed, episode cap, action noise and the
    package version (the expert is the env's default one)."""
    env_id, tasks, n_demos, seed, max_steps, action_noise, noise_from = key
    described: dict[str, Any] = {
        "env_id": env_id,
        "env_kwargs": sorted((env_kwargs or {}).items()),
        "tasks": list(tasks),
        "n_demos": n_demos,
        "seed": seed,
        "max_steps": max_steps,
        "expert": "peril_envs.experts.expert_for",
        "sb3_peril": _package_version(),
    }
    if any(std > 0 for std in action_noise):  # files made without noise keep their description
        described.update(action_noise=action_noise, noise_from=noise_from)
    return repr(described)


def _package_version() -> str:
    try:
        from importlib.metadata import version

        return version("sb3-peril")
    except Exception:  # pragma: no cover  (not installed)
        return "unknown"


def _checked_cache(
    path: str,
    description: str,
    tasks: Sequence[Any],
    roll: Callable[[int, int], dict[str, np.ndarray]],
    env_id: str | None,
) -> list[Demonstrations] | None:
    """The demonstrations cached in ``path`` when it was made from ``description`` and its first and last
    demonstrations are what the expert rolls today (so that a change of the env or the expert is caught); ``None``
    (with a warning when the file exists) otherwise, to generate them afresh."""
    if not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            stored = str(data["description"]) if "description" in data else None
        demos = load_demonstrations_npz(path, tasks, env_id) if stored == description else None
    except (OSError, ValueError, KeyError) as error:
        warnings.warn(f"demonstration cache {path} is unreadable ({error}); generating the demonstrations again", stacklevel=3)
        return None
    if demos is None:
        warnings.warn(f"demonstration cache {path} was made from other settings; generating them again", stacklevel=3)
        return None
    last = len(tasks) - 1
    for i, j in ((0, 0), (last, demos[last].n_demos - 1)):
        fresh, cached = roll(i, j), demos[i]
        assert cached.lengths is not None
        n = int(cached.lengths[j])
        same = len(fresh["observations"]) == n and all(
            np.array_equal(fresh[name], getattr(cached, name)[j, :n]) for name in ("observations", "actions", "sparse_rewards")
        )
        if not same:
            warnings.warn(
                f"demonstration cache {path}: demonstration {j} of task {i} differs from the expert's today (the env or "
                "the expert changed); generating the demonstrations again",
                stacklevel=3,
            )
            return None
    return demos


def save_demonstrations_npz(path: str, demos: Sequence[Demonstrations], description: str | None = None) -> None:
    """Save a list of demonstrations (arrays and env ids; tasks are given back to :func:`load_demonstrations_npz`),
    with ``description``, what they were made from, when given. The file is written whole or not at all.

    :param path: the ``.npz`` file.
    :param demos: the demonstrations.
    :param description: what they were made from (stored as is).
    """
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for i, d in enumerate(demos):
        for name in (*_FIELDS_3D, "sparse_rewards", "rewards", "lengths"):
            value = getattr(d, name)
            if value is not None:
                arrays[f"{i}/{name}"] = value
        if d.env_id is not None:
            arrays[f"{i}/env_id"] = np.array(d.env_id)
    arrays["n"] = np.array(len(demos))
    if description is not None:
        arrays["description"] = np.array(description)
    partial = f"{path}.{os.getpid()}.partial.npz"
    np.savez(partial, **arrays)  # type: ignore[arg-type]
    os.replace(partial, path)


def load_demonstrations_npz(path: str, tasks: Sequence[Any], env_id: str | None = None) -> list[Demonstrations]:
    """Load what :func:`save_demonstrations_npz` wrote (no pickles), attaching ``tasks`` in order.

    :param path: the ``.npz`` file.
    :param tasks: the task of each saved :class:`Demonstrations`, in order.
    :param env_id: the env id of demonstrations whose file records none (files written before env ids were saved).
    """
    with np.load(path, allow_pickle=False) as data:
        n = int(data["n"])
        if n != len(tasks):
            raise ValueError(f"{path} holds demonstrations of {n} tasks, got {len(tasks)} tasks")
        return [
            Demonstrations(
                observations=data[f"{i}/observations"],
                actions=data[f"{i}/actions"],
                sparse_rewards=data[f"{i}/sparse_rewards"],
                next_observations=data[f"{i}/next_observations"],
                rewards=data.get(f"{i}/rewards", None),
                lengths=data.get(f"{i}/lengths", None),
                task=task,
                env_id=str(data[f"{i}/env_id"]) if f"{i}/env_id" in data else env_id,
            )
            for i, task in enumerate(tasks)
        ]
