"""PERIL: Probabilistic Embeddings for hybrid meta-Reinforcement and Imitation Learning, as an SB3 SAC subclass.

Meta-training (paper Algorithms 1 and 2; where the paper is ambiguous, the choices are documented here and in README):

1. initial collection on every training task (``initial_steps`` each, ``z`` from the demonstration posterior),
   then ``pretraining_steps`` of ``L_bc + L_KL (+ L_aux)`` on the demonstrations;
2. each epoch, for ``tasks_per_epoch`` sampled training tasks: ``set_task`` through ``env_method``, clear ``X_i``,
   ``steps_prior`` steps with ``z ~ q(z | demos)`` (to ``B_i`` and ``X_i``), then ``steps_posterior`` steps with the
   posterior updated after each trajectory (to ``B_i``), a trajectory joining ``D_i`` when its return beats the mean
   return of the task's current demonstrations (demo augmentation);
3. then ``gradient_steps`` gradient steps, each over ``meta_batch_size`` (``R``) tasks at once in one forward pass
   over ``[R * batch_size]`` rows:

   - critic step: ``L_critic`` (Eq. 11), ``z`` not detached, so it also reaches the encoder (its gradient there
     scaled by ``critic_encoder_weight``);
   - actor step: ``L_actor`` (Eq. 12, ``z`` detached; divided by the batch's mean ``|Q|`` times ``actor_q_scale``
     when set) ``+ w_bc * L_bc`` (Eq. 15: ``z`` detached as written, or reaching the encoder with ``bc_to_encoder``);
   - encoder step: ``L_critic + w_kl * L_KL + w_mi * L_info`` (Eq. 17 with ``w = min(exp(log pi - log pi_b), 1)``)
     ``+ w_aux * L_aux`` (Eq. 8; it also trains the belief module), ``+ w_bc * L_bc`` with ``bc_to_encoder``.

The task-inference options (``bc_to_encoder``, ``bc_loss``, ``n_heldout_demos``, ``normalize_context``,
``training_context``, ``critic_encoder_weight``, ``actor_q_scale``, ``latent_schedule``) and why the ``peril``
preset departs from the paper's recipe (``peril_paper``) are in :mod:`sb3_peril.peril.presets`.

The behaviour log-probabilities ``log pi_b`` of Eq. 17 are those of the actor that collected each trajectory,
recorded at collection time: identical to a frozen copy of the actor refreshed once per collection epoch, since the
actor does not change during a collection epoch.
"""

from __future__ import annotations

import contextlib
import math
import pathlib
import time
import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, TypeVar, cast

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.utils import update_learning_rate as update_learning_rate_of
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.sac import SAC
from torch.nn import functional as F

import peril_envs  # noqa: F401  (registers the environment ids)
from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
from sb3_peril.peril.adaptation import AdaptationResult, adapt, evaluate_tasks
from sb3_peril.peril.policies import MlpPolicy, PERILPolicy
from sb3_peril.peril.presets import BC_LOSSES, LATENT_SCHEDULES, TRAINING_CONTEXTS, check_choice, get_preset
from sb3_peril.peril.task_buffers import ContextSamples, TaskBuffers
from sb3_peril.task_interface import DEFAULT_EPISODE_LIMIT, episode_limit, sparse_reward

SelfPERIL = TypeVar("SelfPERIL", bound="PERIL")

#: most of the agent's own trajectories in a "mixed" training context (meta-test contexts hold up to R - 1 of them)
MIXED_OWN_TRAJECTORIES = 3

#: demonstration actions are clipped to this magnitude for the BC log-likelihood (atanh stays finite)
BC_ACTION_BOUND = 0.995


def _is_env_like(value: Any) -> bool:
    return isinstance(value, (str, gym.Env, VecEnv))


class PERIL(SAC):
    """PERIL (meta-RL + meta-IL with probabilistic task embeddings), built on SB3's SAC.

    Usable as ``PERIL("Peg2D-v0").learn()``.

    :param env: the environment (an id, a ``gym.Env`` or a ``VecEnv``) with the task interface ``set_task`` /
        ``sample_tasks`` (``peril_envs.TaskEnv``); ``None`` only when loading.
    :param policy: the policy (``"MlpPolicy"`` or a ``PERILPolicy`` subclass).
    :param variant: preset of flags and weights, one of ``peril``, ``peril_a``, ``metail``, ``pearl``
        (see :mod:`sb3_peril.peril.presets`); explicit arguments below override it.
    :param learning_rate: learning rate of every optimiser (actor, critics, encoder and belief module).
    :param buffer_size: total replay capacity, split evenly between the training tasks.
    :param batch_size: RL batch size per task (so ``R * batch_size`` rows per gradient step).
    :param tau: soft update coefficient.
    :param gamma: discount factor.
    :param gradient_steps: training steps ``N_t`` per epoch.
    :param ent_coef: entropy temperature (``0.1`` as the paper; ``"auto"`` learns it as SAC does).
    :param target_update_interval: target network update interval (gradient steps).
    :param target_entropy: target entropy when ``ent_coef="auto"``.
    :param n_envs: number of sub-envs when ``env`` is an id (each collects its own task).
    :param train_tasks: the meta-training tasks (default: ``peril_envs.task_split`` or ``sample_tasks``).
    :param test_tasks: the held-out meta-test tasks (same default).
    :param n_train_tasks: number of training tasks when ``train_tasks`` is not given.
    :param n_test_tasks: number of test tasks when ``test_tasks`` is not given.
    :param task_seed: seed of the task split.
    :param n_demos: ``k``, demonstrations per task.
    :param demonstrations: one :class:`~sb3_peril.demonstrations.Demonstrations` per training task (a list in the
        order of ``train_tasks``, or a dict keyed by task); ``None`` generates them from ``expert``.
    :param expert: the expert used when ``demonstrations`` is ``None``: an object with SB3's ``predict`` or a callable
        ``env -> expert`` (default ``peril_envs.experts.expert_for``).
    :param demo_seed: seed of the generated demonstrations.
    :param demo_cache_dir: directory where generated demonstrations are cached (``None``: memory only).
    :param max_demos: capacity of each demonstration buffer ``D_i`` (augmentation replaces the worst when full).
    :param n_epochs: number of epochs ``learn()`` runs without ``total_timesteps``.
    :param tasks_per_epoch: tasks collected from each epoch.
    :param meta_batch_size: ``R``, tasks per gradient step.
    :param steps_prior: ``K_prior``, steps per task per epoch with ``z`` from the demonstration posterior.
    :param steps_posterior: ``K_post``, steps per task per epoch with posterior sampling.
    :param initial_steps: steps per training task of the initial collection.
    :param pretraining_steps: steps of ``L_bc + L_KL (+ L_aux)`` on the demonstrations before RL (default: preset).
    :param pretraining_learning_rate: learning rate of pre-training (default: preset; ``None`` in it means
        ``learning_rate``).
    :param context_batch_size: transitions of ``X_i`` in each training context.
    :param bc_batch_size: demonstration transitions per task in ``L_bc``.
    :param max_context_size: most transitions in a context.
    :param use_demo_context: whether contexts start from demonstrations (default: preset).
    :param w_kl: weight of ``L_KL`` (default: preset).
    :param w_bc: weight of ``L_bc`` (default: preset).
    :param w_mi: weight of ``L_info`` (default: preset).
    :param w_aux: weight of ``L_aux`` (default: preset).
    :param demo_augmentation: whether good trajectories join ``D_i`` (default: preset).
    :param bc_to_encoder: whether ``L_bc`` also trains the encoder (``z`` not detached in Eq. 15; default: preset).
    :param bc_loss: ``"nll"`` (Eq. 15's log-likelihood) or ``"mse"`` (squared error of the squashed actor mean against
        the demonstrated action; default: preset).
    :param training_context: ``"demos"`` (every training context holds the ``k`` demonstrations plus rows of
        ``X_i``, as the paper) or ``"mixed"`` (demonstrations only, demonstrations plus own trajectories, or own
        trajectories only, drawn per task; posterior-phase trajectories reach ``X_i`` too; default: preset).
    :param n_heldout_demos: demonstrations generated per training task beyond the ``k`` of a context; ``L_bc``
        clones demonstrations that are not in the context it takes ``z`` from, so that ``z`` must carry the task
        rather than the trajectories it saw (0: it clones the context's own, as the paper; default: preset).
    :param normalize_context: whether the encoder standardises its input transitions by the mean and std of the
        training demonstrations (fitted once, before pre-training; default: preset).
    :param critic_encoder_weight: factor on ``L_critic``'s gradient into the encoder (1 in the paper; default: preset).
    :param actor_q_scale: if set, ``L_actor`` is divided by the mean ``|Q|`` of the batch and multiplied by this
        (as TD3+BC), so that ``w_bc L_bc`` keeps its weight against a growing ``Q`` (default: preset).
    :param latent_schedule: how meta-test adaptation picks ``z`` each rollout: ``"sample"`` (Algorithm 3),
        ``"mean"``, or ``"explore"`` (the mean at the first rollout and after a success, a sampled ``z`` otherwise;
        default: preset). See :mod:`sb3_peril.peril.presets`.
    :param latent_dim: ``|z|``.
    :param reward_scale: factor on the dense reward the critic learns from.
    :param max_episode_steps: ``H`` (default: the env's ``max_episode_steps``, else 60).
    :param stats_window_size: window of the rollout statistics.
    :param tensorboard_log: tensorboard log directory.
    :param policy_kwargs: keyword arguments of the policy.
    :param verbose: verbosity.
    :param seed: random seed.
    :param device: device (``"auto"``, ``"cpu"``, ``"cuda"``...).
    :param _init_setup_model: whether to build the networks (``False`` when loading).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}  # type: ignore[assignment]
    policy: PERILPolicy

    def __init__(
        self,
        env: GymEnv | str | None = None,
        policy: str | type[PERILPolicy] = "MlpPolicy",
        variant: str = "peril",
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.98,
        gradient_steps: int = 1000,
        ent_coef: str | float = 0.1,
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        n_envs: int = 1,
        train_tasks: Sequence[Any] | None = None,
        test_tasks: Sequence[Any] | None = None,
        n_train_tasks: int = 40,
        n_test_tasks: int = 10,
        task_seed: int = 0,
        n_demos: int = 3,
        demonstrations: Sequence[Demonstrations] | dict[Any, Demonstrations] | None = None,
        expert: Any = None,
        demo_seed: int = 0,
        demo_cache_dir: str | None = None,
        max_demos: int = 10,
        n_epochs: int = 100,
        tasks_per_epoch: int = 32,
        meta_batch_size: int = 16,
        steps_prior: int = 240,
        steps_posterior: int = 240,
        initial_steps: int = 120,
        pretraining_steps: int | None = None,
        pretraining_learning_rate: float | None = None,
        context_batch_size: int = 64,
        bc_batch_size: int = 64,
        max_context_size: int = 256,
        use_demo_context: bool | None = None,
        w_kl: float | None = None,
        w_bc: float | None = None,
        w_mi: float | None = None,
        w_aux: float | None = None,
        demo_augmentation: bool | None = None,
        bc_to_encoder: bool | None = None,
        bc_loss: str | None = None,
        training_context: str | None = None,
        latent_schedule: str | None = None,
        n_heldout_demos: int | None = None,
        normalize_context: bool | None = None,
        critic_encoder_weight: float | None = None,
        actor_q_scale: float | None = None,
        latent_dim: int = 8,
        reward_scale: float = 1.0,
        max_episode_steps: int | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        # PERIL(env) is the documented form; accept SB3's PERIL("MlpPolicy", env) too
        if isinstance(env, str) and env in self.policy_aliases and (not isinstance(policy, str) or _is_env_like(policy)):
            env, policy = policy, env  # type: ignore[assignment]
        if isinstance(policy, str) and policy not in self.policy_aliases:
            raise ValueError(f"policy must be one of {list(self.policy_aliases)} or a PERILPolicy class, got {policy!r}")
        preset = get_preset(variant)
        self.variant = variant.lower()
        self.use_demo_context = bool(preset["use_demo_context"] if use_demo_context is None else use_demo_context)
        self.w_kl = float(preset["w_kl"] if w_kl is None else w_kl)
        self.w_bc = float(preset["w_bc"] if w_bc is None else w_bc)
        self.w_mi = float(preset["w_mi"] if w_mi is None else w_mi)
        self.w_aux = float(preset["w_aux"] if w_aux is None else w_aux)
        self.demo_augmentation = bool(preset["demo_augmentation"] if demo_augmentation is None else demo_augmentation)
        self.pretraining_steps = int(preset["pretraining_steps"] if pretraining_steps is None else pretraining_steps)
        self.bc_to_encoder = bool(preset["bc_to_encoder"] if bc_to_encoder is None else bc_to_encoder)
        self.bc_loss = check_choice("bc_loss", preset["bc_loss"] if bc_loss is None else bc_loss, BC_LOSSES)
        self.training_context = check_choice(
            "training_context", preset["training_context"] if training_context is None else training_context, TRAINING_CONTEXTS
        )
        self.n_heldout_demos = int(preset["n_heldout_demos"] if n_heldout_demos is None else n_heldout_demos)
        self.critic_encoder_weight = float(
            preset["critic_encoder_weight"] if critic_encoder_weight is None else critic_encoder_weight
        )
        if not 0.0 <= self.critic_encoder_weight < math.inf:
            raise ValueError(f"critic_encoder_weight must be a finite number >= 0, got {critic_encoder_weight!r}")
        scale = preset["actor_q_scale"] if actor_q_scale is None else actor_q_scale
        if scale is not None and not (isinstance(scale, (int, float)) and 0 < scale < math.inf):
            raise ValueError(f"actor_q_scale must be a positive number or None, got {actor_q_scale!r}")
        self.actor_q_scale = None if scale is None else float(scale)
        self.normalize_context = bool(preset["normalize_context"] if normalize_context is None else normalize_context)
        self.latent_schedule = check_choice(
            "latent_schedule", preset["latent_schedule"] if latent_schedule is None else latent_schedule, LATENT_SCHEDULES
        )
        if not self.use_demo_context and (self.w_bc > 0 or self.w_mi > 0 or self.demo_augmentation):
            raise ValueError(
                "use_demo_context=False (no demonstrations) cannot be combined with w_bc, w_mi or demo_augmentation"
            )
        for name, value in (
            ("n_demos", n_demos),
            ("n_epochs", n_epochs),
            ("tasks_per_epoch", tasks_per_epoch),
            ("meta_batch_size", meta_batch_size),
            ("batch_size", batch_size),
            ("max_context_size", max_context_size),
            ("max_demos", max_demos),
            ("n_envs", n_envs),
            ("latent_dim", latent_dim),
        ):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        for name, value in (
            ("steps_prior", steps_prior),
            ("steps_posterior", steps_posterior),
            ("initial_steps", initial_steps),
            ("pretraining_steps", self.pretraining_steps),
            ("context_batch_size", context_batch_size),
            ("bc_batch_size", bc_batch_size),
            ("gradient_steps", gradient_steps),
            ("n_heldout_demos", self.n_heldout_demos),
        ):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        for name, weight in (("w_kl", self.w_kl), ("w_bc", self.w_bc), ("w_mi", self.w_mi), ("w_aux", self.w_aux)):
            if not math.isfinite(weight) or weight < 0:
                raise ValueError(f"{name} must be a finite non-negative number, got {weight!r}")
        if n_demos + self.n_heldout_demos > max_demos:
            raise ValueError(
                f"n_demos + n_heldout_demos ({n_demos} + {self.n_heldout_demos}) must not exceed max_demos ({max_demos})"
            )

        self.env_id: str | None = None
        if env is not None:
            env = self._make_and_check_env(env, n_envs)

        if pretraining_learning_rate is None:
            pretraining_learning_rate = preset["pretraining_learning_rate"]
        if pretraining_learning_rate is not None and not (
            isinstance(pretraining_learning_rate, (int, float)) and 0 < pretraining_learning_rate < math.inf
        ):
            raise ValueError(f"pretraining_learning_rate must be a positive number or None, got {pretraining_learning_rate!r}")
        self.pretraining_learning_rate = None if pretraining_learning_rate is None else float(pretraining_learning_rate)
        self.n_epochs = int(n_epochs)
        self.tasks_per_epoch = int(tasks_per_epoch)
        self.meta_batch_size = int(meta_batch_size)
        self.steps_prior = int(steps_prior)
        self.steps_posterior = int(steps_posterior)
        self.initial_steps = int(initial_steps)
        self.context_batch_size = int(context_batch_size)
        self.bc_batch_size = int(bc_batch_size)
        self.max_context_size = int(max_context_size)
        self.n_demos = int(n_demos)
        self.max_demos = int(max_demos)
        self.demo_seed = int(demo_seed)
        self.demo_cache_dir = demo_cache_dir
        self.expert = expert
        self.latent_dim = int(latent_dim)
        self.reward_scale = float(reward_scale)
        self.task_seed = int(task_seed)
        self.max_episode_steps = max_episode_steps
        self.train_tasks: list[Any] = [] if train_tasks is None else list(train_tasks)
        self.test_tasks: list[Any] = [] if test_tasks is None else list(test_tasks)
        self.demonstrations: list[Demonstrations] | None = None
        self.descriptor_dim = 1
        self.task_buffers: TaskBuffers | None = None
        self.n_epochs_done = 0
        self._initial_collection_done = False
        self._demonstrations_arg = demonstrations

        super().__init__(
            policy,  # type: ignore[arg-type]
            env,  # type: ignore[arg-type]
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=0,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=1,
            gradient_steps=gradient_steps,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        if env is not None:
            self._setup_tasks(n_train_tasks, n_test_tasks)
            if demonstrations is not None:
                self.demonstrations = self._check_demonstrations(demonstrations)
        self._demonstrations_arg = None
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------- env checks
    def _make_and_check_env(self, env: GymEnv | str, n_envs: int) -> GymEnv:
        if isinstance(env, str):
            self.env_id = env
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
        missing = [name for name in ("set_task", "sample_tasks") if not self._env_has(env, name)]
        if missing:
            raise TypeError(
                f"env must implement the task interface set_task(task) and sample_tasks(n, rng) (a peril_envs.TaskEnv); "
                f"{type(env).__name__} lacks {', '.join(missing)}"
            )
        return env

    @staticmethod
    def _env_has(env: GymEnv, name: str) -> bool:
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

    def _setup_tasks(self, n_train_tasks: int, n_test_tasks: int) -> None:
        assert self.env is not None
        if self.env_id is None:
            spec = self.env.get_attr("spec", indices=0)[0]
            self.env_id = getattr(spec, "id", None)
        if not self.train_tasks or not self.test_tasks:
            train, test = self._default_split(n_train_tasks, n_test_tasks)
            self.train_tasks = self.train_tasks or train
            self.test_tasks = self.test_tasks or test
        if len(set(self.train_tasks)) != len(self.train_tasks):
            raise ValueError("train_tasks must not contain duplicates")
        if self.meta_batch_size > len(self.train_tasks):
            raise ValueError(
                f"meta_batch_size (R={self.meta_batch_size}) must not exceed the number of training tasks "
                f"({len(self.train_tasks)})"
            )
        if self.tasks_per_epoch > len(self.train_tasks):
            raise ValueError(
                f"tasks_per_epoch ({self.tasks_per_epoch}) must not exceed the number of training tasks "
                f"({len(self.train_tasks)})"
            )
        # check the tasks against the env, and learn the descriptor size
        try:
            self.env.env_method("set_task", self.train_tasks[0], indices=0)
        except (TypeError, ValueError) as error:
            raise ValueError(f"train_tasks: the env rejects the task {self.train_tasks[0]!r}: {error}") from error
        with contextlib.suppress(TypeError, ValueError):  # leave the env drawing its own tasks, as it was given
            self.env.env_method("set_task", None, indices=0)
        if self._env_has(self.env, "task_descriptor"):
            descriptor = np.asarray(self.env.env_method("task_descriptor", self.train_tasks[0], indices=0)[0])
            self.descriptor_dim = max(int(descriptor.size), 1)
        elif self.w_aux > 0:
            raise ValueError("w_aux > 0 (PERIL-A) needs an env with task_descriptor(task)")
        if self.max_episode_steps is None:
            self.max_episode_steps = episode_limit(self.env.get_attr("spec", indices=0)[0])

    def _default_split(self, n_train: int, n_test: int) -> tuple[list[Any], list[Any]]:
        assert self.env is not None
        if n_train < 1 or n_test < 0:
            raise ValueError(f"n_train_tasks must be >= 1 and n_test_tasks >= 0, got {n_train} and {n_test}")
        try:
            from peril_envs import ENV_IDS, task_split

            if self.env_id is not None and self.env_id.split(":")[-1] in ENV_IDS:
                return task_split(self.env_id, n_train, n_test, seed=self.task_seed)
        except ImportError:  # pragma: no cover
            pass
        tasks = self.env.env_method("sample_tasks", n_train + n_test, np.random.default_rng(self.task_seed), indices=0)[0]
        return list(tasks[:n_train]), list(tasks[n_train:])

    def _check_demonstrations(self, demonstrations: Any) -> list[Demonstrations]:
        n_tasks = len(self.train_tasks)
        if isinstance(demonstrations, dict):
            missing = [t for t in self.train_tasks if t not in demonstrations]
            if missing:
                raise ValueError(f"demonstrations: no Demonstrations for {len(missing)} training tasks, e.g. {missing[0]!r}")
            demos = [demonstrations[t] for t in self.train_tasks]
        elif isinstance(demonstrations, (list, tuple)):
            if len(demonstrations) != n_tasks:
                raise ValueError(
                    f"demonstrations: expected one Demonstrations per training task ({n_tasks}), got {len(demonstrations)}"
                )
            demos = list(demonstrations)
        else:
            raise TypeError(
                f"demonstrations must be a list (one per training task) or a dict task -> Demonstrations, "
                f"got {type(demonstrations).__name__}"
            )
        assert self.observation_space.shape is not None and self.action_space.shape is not None
        for i, d in enumerate(demos):
            if not isinstance(d, Demonstrations):
                raise TypeError(f"demonstrations[{i}] must be a sb3_peril.Demonstrations, got {type(d).__name__}")
            d.check(self.observation_space.shape[0], self.action_space.shape[0], name=f"demonstrations[{i}]")
            if d.n_demos < self.n_demos:
                raise ValueError(f"demonstrations[{i}] holds {d.n_demos} demonstrations, n_demos={self.n_demos} are needed")
        return demos

    # ---------------------------------------------------------------------- model
    def _setup_model(self) -> None:
        self.policy_kwargs = dict(self.policy_kwargs)
        self.policy_kwargs.setdefault("latent_dim", self.latent_dim)
        self.policy_kwargs.setdefault("descriptor_dim", self.descriptor_dim)
        self.policy_kwargs.setdefault("max_context_size", self.max_context_size)
        # SB3 would allocate a ReplayBuffer of buffer_size: PERIL uses TaskBuffers (allocated lazily in learn)
        buffer_size, self.buffer_size = self.buffer_size, 1
        super()._setup_model()
        self.buffer_size = buffer_size
        self.replay_buffer = None
        self.encoder = self.policy.encoder
        self.belief = self.policy.belief
        self._rng = np.random.default_rng(self.seed)

    def _create_aliases(self) -> None:
        super()._create_aliases()
        self.encoder = self.policy.encoder
        self.belief = self.policy.belief

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "encoder",
            "belief",
            "task_buffers",
            "_rng",
            "_demonstrations_arg",
            "_eval_env",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        return [*state_dicts, "policy.encoder_optimizer"], variables

    def save_replay_buffer(self, path: str | pathlib.Path | Any) -> None:
        """Save the task buffers (replay, encoder and demonstration buffers of every training task)."""
        if self.task_buffers is None:
            raise ValueError("there are no task buffers to save: call learn() first")
        save_to_pkl(path, self.task_buffers, self.verbose)

    def load_replay_buffer(self, path: str | pathlib.Path | Any, truncate_last_traj: bool = True) -> None:
        """Load task buffers saved by :meth:`save_replay_buffer`."""
        buffers = load_from_pkl(path, self.verbose)
        if not isinstance(buffers, TaskBuffers):
            raise TypeError(f"{path} does not hold PERIL TaskBuffers but a {type(buffers).__name__}")
        if self.train_tasks and buffers.n_tasks != len(self.train_tasks):
            raise ValueError(f"the task buffers hold {buffers.n_tasks} tasks, the model has {len(self.train_tasks)}")
        buffers.device = self.device
        self.task_buffers = buffers
        self._initial_collection_done = bool(np.any(buffers.replay_size > 0))

    # ------------------------------------------------------------------ helpers
    def _tensor(self, array: np.ndarray) -> th.Tensor:
        return th.as_tensor(array, dtype=th.float32, device=self.device)

    def make_single_env(self) -> gym.Env:
        """A fresh single env like the training env (for demonstrations and adaptation)."""
        if getattr(self, "_eval_env", None) is not None:
            return self._eval_env  # type: ignore[has-type]
        spec = None
        if self.env is not None:
            spec = self.env.get_attr("spec", indices=0)[0]
        if spec is None and self.env_id is not None:
            spec = gym.spec(self.env_id)
        if spec is None:
            if isinstance(self.env, DummyVecEnv):
                raise ValueError("the env has no spec to make a copy from: pass env=... to adapt/evaluate_tasks")
            raise ValueError("no environment: pass env=... (or load the model with an env)")
        # the outer wrappers (Monitor) cannot be re-created: make the registered env with its own kwargs
        self._eval_env = gym.make(spec.id, **(spec.kwargs or {}))
        return self._eval_env

    def _ensure_demonstrations(self) -> None:
        if self.demonstrations is not None or not self.use_demo_context:
            return
        env = self.make_single_env()
        self.demonstrations = generate_demonstrations(
            env,
            self.train_tasks,
            self.n_demos + self.n_heldout_demos,
            expert=self.expert,
            seed=self.demo_seed,
            cache_dir=self.demo_cache_dir,
        )
        self._check_demonstrations(self.demonstrations)

    def _ensure_buffers(self) -> TaskBuffers:
        if self.task_buffers is not None:
            return self.task_buffers
        assert self.observation_space.shape is not None and self.action_space.shape is not None
        n_tasks = len(self.train_tasks)
        horizon = int(self.max_episode_steps or DEFAULT_EPISODE_LIMIT)
        buffers = TaskBuffers(
            n_tasks,
            self.observation_space.shape[0],
            self.action_space.shape[0],
            self.latent_dim,
            replay_capacity=max(self.buffer_size // n_tasks, horizon),
            encoder_capacity=max(
                self.steps_prior + self.steps_posterior * (self.training_context == "mixed"), self.initial_steps, horizon
            )
            + horizon,
            max_episode_steps=max([horizon] + ([d.horizon for d in self.demonstrations] if self.demonstrations else [])),
            max_demos=self.max_demos,
            descriptor_dim=self.descriptor_dim,
            device=self.device,
        )
        if self.demonstrations is not None:
            for i, demos in enumerate(self.demonstrations):
                for obs, actions, sparse, next_obs in demos.trajectories():
                    scaled = self.policy.scale_action(actions)
                    buffers.add_demo(i, buffers.pack(obs, scaled, sparse, next_obs), 0.0)
                buffers.demo_return[i, : demos.n_demos] = demos.returns
            if self.normalize_context:
                demo_rows = buffers.demo_context[buffers.demo_len[:, :, None] > np.arange(buffers.horizon)]
                self.encoder.fit_normalization(self._tensor(demo_rows))
        self.task_buffers = buffers
        return buffers

    def _default_total_timesteps(self) -> int:
        steps = 0 if self._initial_collection_done else self.initial_steps * len(self.train_tasks)
        remaining_epochs = max(self.n_epochs - self.n_epochs_done, 0)
        return steps + remaining_epochs * self.tasks_per_epoch * (self.steps_prior + self.steps_posterior)

    # --------------------------------------------------------------- collection
    def _demo_context_rows(self, task_index: int) -> th.Tensor:
        """``n_demos`` demonstrations of ``D_i`` as packed rows (empty without demo context)."""
        buffers = self.task_buffers
        assert buffers is not None
        if not self.use_demo_context or buffers.demo_count[task_index] == 0:
            return th.zeros((0, buffers.width), device=self.device)
        rows, mask = buffers.demo_rows(np.array([task_index]), self.n_demos, self._rng)
        return self._tensor(rows[0][mask[0]])

    def _sample_latents(self, contexts: list[th.Tensor]) -> th.Tensor:
        """``z ~ q(z|c)`` for each context (one forward pass over the padded contexts)."""
        buffers = self.task_buffers
        assert buffers is not None
        n = max(max(len(c) for c in contexts), 1)
        padded = th.zeros((len(contexts), n, buffers.width), device=self.device)
        mask = th.zeros((len(contexts), n), dtype=th.bool, device=self.device)
        for i, c in enumerate(contexts):
            padded[i, : len(c)] = c
            mask[i, : len(c)] = True
        with th.no_grad():
            mu, var = self.encoder(padded, mask)
            return self.encoder.sample(mu, var)

    def _collect(
        self,
        task_indices: Sequence[int],
        steps_prior: int,
        steps_posterior: int,
        callback: BaseCallback,
        total_timesteps: int,
        clear_encoder: bool = True,
    ) -> bool:
        """Collect ``steps_prior + steps_posterior`` steps on each task, ``n_envs`` tasks at a time.

        :return: False if a callback asked to stop (as SB3, no update follows then); the budget ends collection early.
        """
        env, buffers = self.env, self.task_buffers
        assert env is not None and buffers is not None
        self.policy.set_training_mode(False)
        n_envs = env.num_envs
        horizon = steps_prior + steps_posterior
        callback.on_rollout_start()
        for group_start in range(0, len(task_indices), n_envs):
            group = list(task_indices[group_start : group_start + n_envs])
            active = len(group)
            for j, t in enumerate(group):
                env.env_method("set_task", self.train_tasks[t], indices=j)
                if clear_encoder:
                    buffers.clear_encoder(t)  # Algorithm 2 line 6
            for j in range(active, n_envs):  # idle sub-envs replay the group's first task (their data is dropped)
                env.env_method("set_task", self.train_tasks[group[0]], indices=j)
            obs = np.asarray(env.reset())
            demo_rows = [self._demo_context_rows(t) for t in group]
            explore_rows: list[list[th.Tensor]] = [[] for _ in group]
            latents = self._sample_latents(demo_rows)
            episode: list[dict[str, list[Any]]] = [self._new_episode() for _ in group]
            episode_start_step = [0] * active
            for step in range(horizon):
                with th.no_grad():
                    obs_t = self._tensor(obs[:active])
                    actions_t, log_prob_t = self._fast_action_log_prob(self.policy.actor_input(obs_t, latents))
                buffer_actions = actions_t.cpu().numpy()
                log_probs = log_prob_t.reshape(-1).cpu().numpy()
                env_actions = self.policy.unscale_action(buffer_actions)
                if active < n_envs:
                    env_actions = np.concatenate([env_actions, np.repeat(env_actions[:1], n_envs - active, axis=0)])
                new_obs_raw, rewards, dones, infos = env.step(env_actions)
                new_obs = np.asarray(new_obs_raw)
                self.num_timesteps += active
                callback.update_locals(locals())
                if not callback.on_step():
                    return False
                self._update_info_buffer(infos[:active], dones[:active])
                self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
                finished = []
                for j in range(active):
                    info = infos[j]
                    next_obs = info["terminal_observation"] if dones[j] and "terminal_observation" in info else new_obs[j]
                    ep = episode[j]
                    ep["obs"].append(np.asarray(obs[j], dtype=np.float32))
                    ep["actions"].append(buffer_actions[j])
                    ep["rewards"].append(float(rewards[j]))
                    ep["sparse"].append(sparse_reward(info))
                    ep["next_obs"].append(np.asarray(next_obs, dtype=np.float32))
                    ep["dones"].append(float(dones[j] and not info.get("TimeLimit.truncated", False)))
                    ep["log_probs"].append(log_probs[j])
                    if "task_descriptor" in info:
                        buffers.descriptors[group[j]] = np.asarray(info["task_descriptor"], dtype=np.float32).reshape(-1)[
                            : buffers.descriptor_dim
                        ]
                    if dones[j] or step == horizon - 1:
                        finished.append(j)
                self._episode_num += sum(1 for j in finished if dones[j])
                for j in finished:
                    prior_phase = episode_start_step[j] < steps_prior
                    # the trajectory joins this task's exploration context (used from the posterior phase on)
                    explore_rows[j].append(self._store_episode(group[j], episode[j], latents[j], prior_phase))
                    episode[j] = self._new_episode()
                    episode_start_step[j] = step + 1
                if finished and step < horizon - 1:
                    # z for the next trajectory: demo posterior in the prior phase, hybrid posterior afterwards
                    contexts = []
                    for j in range(active):
                        if episode_start_step[j] < steps_prior:
                            contexts.append(demo_rows[j])
                        else:
                            recent = th.cat(explore_rows[j]) if explore_rows[j] else demo_rows[j][:0]
                            contexts.append(self.policy.cap_context(demo_rows[j], recent))
                    new_latents = self._sample_latents(contexts)
                    for j in finished:
                        latents[j] = new_latents[j]
                obs = new_obs
                if self.num_timesteps >= total_timesteps:
                    for j in range(active):
                        if episode[j]["obs"]:
                            self._store_episode(group[j], episode[j], latents[j], episode_start_step[j] < steps_prior)
                    callback.on_rollout_end()
                    return True  # the budget is reached: learn() ends after this epoch's update
        callback.on_rollout_end()
        return True

    def _fast_action_log_prob(self, actor_input: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Squashed-Gaussian action and its log-probability, without ``torch.distributions`` overhead (collection)."""
        mean, log_std, _ = self.actor.get_action_dist_params(actor_input)
        noise = th.randn_like(mean)
        actions = th.tanh(mean + log_std.exp() * noise)
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - th.log(1 - actions.pow(2) + self._action_dist.epsilon).sum(-1)
        return actions, log_prob

    @staticmethod
    def _new_episode() -> dict[str, list[Any]]:
        return {k: [] for k in ("obs", "actions", "rewards", "sparse", "next_obs", "dones", "log_probs")}

    def _store_episode(self, task_index: int, ep: dict[str, list[Any]], latent: th.Tensor, prior_phase: bool) -> th.Tensor:
        """Store one trajectory in ``B_i`` (and ``X_i`` in the prior phase), augment ``D_i``; return its context rows."""
        buffers = self.task_buffers
        assert buffers is not None
        obs, actions = np.stack(ep["obs"]), np.stack(ep["actions"]).astype(np.float32)
        sparse, next_obs = np.asarray(ep["sparse"], dtype=np.float32), np.stack(ep["next_obs"])
        rewards = np.asarray(ep["rewards"], dtype=np.float32)
        buffers.add_trajectory(
            task_index,
            obs,
            actions,
            rewards * self.reward_scale,
            sparse,
            next_obs,
            np.asarray(ep["dones"], dtype=np.float32),
            latent.cpu().numpy(),
            np.asarray(ep["log_probs"], dtype=np.float32),
            to_encoder=prior_phase or self.training_context == "mixed",
            prior=prior_phase,
        )
        rows = buffers.pack(obs, actions, sparse, next_obs)
        # demo augmentation (Algorithm 1 line 7): the trajectory beats the mean return of the task's demonstrations
        if self.demo_augmentation and not prior_phase and len(obs) == buffers.horizon:
            ret = float(rewards.sum())
            if ret > buffers.demo_mean_return(task_index) and buffers.add_demo(task_index, rows, ret):
                self._n_augmented += 1
        return self._tensor(rows)

    # ---------------------------------------------------------------------- learn
    def learn(  # type: ignore[override]
        self: SelfPERIL,
        total_timesteps: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PERIL",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPERIL:
        """Meta-train.

        :param total_timesteps: environment steps to collect (as SB3 counts them); ``None`` runs the configured
            initial collection and the remaining of ``n_epochs`` epochs.
        :param callback: SB3 callback(s), called at every environment step.
        :param log_interval: dump the logs every ``log_interval`` epochs.
        :param tb_log_name: name of the tensorboard run.
        :param reset_num_timesteps: whether to reset the step counter.
        :param progress_bar: show a progress bar (tqdm/rich).
        """
        if self.env is None:
            raise ValueError("PERIL.learn needs an environment: load the model with env=... or call set_env")
        if total_timesteps is None:
            total_timesteps = self._default_total_timesteps()
        elif total_timesteps < 0:
            raise ValueError(f"total_timesteps must be >= 0, got {total_timesteps}")
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        self._ensure_demonstrations()
        buffers = self._ensure_buffers()
        self._n_augmented = 0
        continue_training = True
        if not self._initial_collection_done and self.num_timesteps < total_timesteps:
            all_tasks = list(range(len(self.train_tasks)))
            continue_training = self._collect(all_tasks, self.initial_steps, 0, callback, total_timesteps)
            self._initial_collection_done = True
            if continue_training and self.pretraining_steps > 0 and self.use_demo_context:
                self.pretrain(self.pretraining_steps)
        while continue_training and self.num_timesteps < total_timesteps:
            tasks = self._rng.choice(len(self.train_tasks), self.tasks_per_epoch, replace=False)
            started = time.perf_counter()
            continue_training = self._collect(
                tasks.tolist(), self.steps_prior, self.steps_posterior, callback, total_timesteps
            )
            if not continue_training:
                break  # a callback returned False: SB3 makes no update after that
            collected = time.perf_counter()
            if self.gradient_steps > 0 and np.count_nonzero(buffers.replay_size) >= self.meta_batch_size:
                self.train(self.gradient_steps, self.batch_size)
            self.logger.record("time/collection_s", collected - started)
            self.logger.record("time/update_s", time.perf_counter() - collected)
            self.n_epochs_done += 1
            self.logger.record("time/epochs", self.n_epochs_done)
            self.logger.record("rollout/demos_augmented", self._n_augmented)
            if log_interval > 0 and self.n_epochs_done % log_interval == 0:
                self.dump_logs()
        callback.on_training_end()
        return self

    # ------------------------------------------------------------------- training
    def _check_finite(self, names: Sequence[str], values: th.Tensor, phase: str) -> np.ndarray:
        array = values.detach().cpu().numpy()
        bad = ~np.isfinite(array)
        if bad.any():
            name = names[int(np.argmax(bad))]
            raise FloatingPointError(
                f"PERIL {phase}: the {name} loss is {array[int(np.argmax(bad))]} at update {self._n_updates}; "
                "training stopped (try a lower learning_rate or reward_scale)"
            )
        return array

    def _bc_rows(self, context: th.Tensor, demo_mask: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """``bc_batch_size`` demonstration transitions per task (uniform among the rows of ``demo_mask``, with
        replacement): observations, actions ``[R, n, .]`` and validity (False for a task without any)."""
        weights = demo_mask.to(th.float32)
        has_rows = weights.sum(1, keepdim=True) > 0
        weights = th.where(has_rows, weights, th.ones_like(weights))
        generator = th.Generator(device=weights.device)
        generator.manual_seed(int(self._rng.integers(2**62)))
        idx = th.multinomial(weights, self.bc_batch_size, replacement=True, generator=generator)
        rows = th.gather(context, 1, idx.unsqueeze(-1).expand(-1, -1, context.shape[-1]))
        valid = th.gather(demo_mask, 1, idx) & has_rows
        od, ad = self.policy.obs_dim, self.policy.action_dim
        return rows[..., :od], rows[..., od : od + ad].clamp(-BC_ACTION_BOUND, BC_ACTION_BOUND), valid

    def _bc_log_prob(self, mean: th.Tensor, log_std: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return self._action_dist.proba_distribution(mean, log_std).log_prob(actions)

    @property
    def _action_dist(self) -> SquashedDiagGaussianDistribution:
        return cast(SquashedDiagGaussianDistribution, self.actor.action_dist)

    def pretrain(self, steps: int) -> None:
        """Pre-training on the demonstrations: ``steps`` steps of ``L_bc`` (actor, and the encoder with
        ``bc_to_encoder``) and ``L_KL (+ L_aux)`` (encoder), each context the ``k`` demonstrations of a task."""
        buffers = self.task_buffers
        assert buffers is not None
        self.policy.set_training_mode(True)
        history = []
        n_tasks = len(self.train_tasks)
        optimizers = [self.actor.optimizer, self.policy.encoder_optimizer]
        lr = self.lr_schedule(self._current_progress_remaining)
        for optimizer in optimizers:
            update_learning_rate_of(
                optimizer, lr if self.pretraining_learning_rate is None else self.pretraining_learning_rate
            )
        for _ in range(steps):
            tasks = self._rng.choice(n_tasks, self.meta_batch_size, replace=False)
            ctx = self._training_context(buffers, tasks, self.n_demos, 0)
            mu, var = self.encoder(ctx.context, ctx.mask)
            z = self.encoder.sample(mu, var)
            kl_loss = self.encoder.kl_to_prior(mu, var).mean()  # L_KL
            aux_loss = self.belief.nll(z, buffers.sample_descriptors(tasks)).mean() if self.w_aux > 0 else kl_loss * 0.0
            obs_d, act_d, valid = self._bc_rows(ctx.clone_rows, ctx.clone_mask)
            z_bc = z if self.bc_to_encoder else z.detach()
            mean, log_std, _ = self.actor.get_action_dist_params(
                self.policy.actor_input(obs_d, z_bc.unsqueeze(1)).flatten(0, 1)
            )
            bc_loss = self._bc_term(mean, log_std, act_d.flatten(0, 1), valid)  # L_bc, Eq. 15
            history.append(self._check_finite(["bc", "kl", "aux"], th.stack([bc_loss, kl_loss, aux_loss]), "pre-training"))
            self.actor.optimizer.zero_grad()
            self.policy.encoder_optimizer.zero_grad()
            (bc_loss + self.w_kl * kl_loss + self.w_aux * aux_loss).backward()
            self.actor.optimizer.step()
            self.policy.encoder_optimizer.step()
        for optimizer in optimizers:
            update_learning_rate_of(optimizer, lr)
        if steps > 0:
            bc_mean, kl_mean, aux_mean = np.mean(np.stack(history), axis=0)
            self.logger.record("train/pretrain_bc_loss", float(bc_mean))
            self.logger.record("train/pretrain_kl_loss", float(kl_mean))
            if self.w_aux > 0:
                self.logger.record("train/pretrain_aux_loss", float(aux_mean))

    def _training_context(self, buffers: TaskBuffers, tasks: np.ndarray, n_demos: int, n_explore: int) -> ContextSamples:
        """The contexts of ``tasks`` for one update: ``training_context="mixed"`` draws them like meta-test contexts
        (in pre-training too, from the initial collection's trajectories), ``"demos"`` as the paper (``n_demos``
        demonstrations plus ``n_explore`` rows of ``X_i``)."""
        if self.training_context == "mixed":
            return buffers.sample_mixed_context(tasks, n_demos, MIXED_OWN_TRAJECTORIES, self._rng, self.n_heldout_demos)
        return buffers.sample_context(tasks, n_demos, n_explore, self._rng, self.n_heldout_demos)

    def _bc_term(self, mean: th.Tensor, log_std: th.Tensor, actions: th.Tensor, valid: th.Tensor) -> th.Tensor:
        """``L_bc`` (Eq. 15) over demonstration rows ``[n]`` of the actor's ``(mean, log_std)``: the negative
        log-likelihood (``bc_loss="nll"``) or the squared error of ``tanh(mean)`` (``"mse"``), averaged over valid rows."""
        flat_valid = valid.reshape(-1).to(mean.dtype)
        if self.bc_loss == "mse":
            per_row = (th.tanh(mean) - actions).pow(2).sum(-1)
        else:
            per_row = -self._bc_log_prob(mean, log_std, actions)
        return (per_row * flat_valid).sum() / flat_valid.sum().clamp_min(1)

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        """``gradient_steps`` PERIL updates, each over ``meta_batch_size`` tasks x ``batch_size`` transitions."""
        buffers = self.task_buffers
        if buffers is None:
            raise ValueError("PERIL.train needs collected data: call learn()")
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer, self.policy.encoder_optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        available = np.flatnonzero(buffers.replay_size > 0)
        if len(available) < self.meta_batch_size:
            raise ValueError(f"only {len(available)} tasks have data, meta_batch_size={self.meta_batch_size} are needed")
        names = ["critic", "actor", "bc", "kl", "info", "aux", "ent_coef"]
        if self.ent_coef_optimizer is not None:
            names.append("ent_coef_loss")
        history = []
        weights_seen = []
        for gradient_step in range(gradient_steps):
            tasks = self._rng.choice(available, self.meta_batch_size, replace=False)
            values, weight = self._train_step(buffers, tasks, batch_size, names)
            history.append(values)
            weights_seen.append(weight)
            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._n_updates += gradient_steps
        if gradient_steps == 0:
            return
        means = np.mean(np.stack(history), axis=0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, value in zip(names, means):
            self.logger.record(f"train/{name}" if name.startswith("ent_coef") else f"train/{name}_loss", float(value))
        self.logger.record("train/importance_weight", float(np.nanmean(weights_seen)) if weights_seen else 1.0)

    def compute_losses(self, tasks: np.ndarray, batch_size: int) -> dict[str, th.Tensor]:
        """Every PERIL loss for the tasks ``tasks`` (indices of training tasks), each with its graph.

        Keys: ``critic`` (Eq. 11), ``actor`` (Eq. 12), ``bc`` (Eq. 15), ``kl``, ``info`` (Eq. 17), ``aux`` (Eq. 8),
        ``ent_coef_loss``, plus the detached ``ent_coef`` and ``importance_weight``.
        """
        buffers = self.task_buffers
        if buffers is None:
            raise ValueError("compute_losses needs collected data: call learn()")
        n_tasks, zd = len(tasks), self.latent_dim
        rb = buffers.sample_replay(tasks, batch_size, self._rng)
        ctx = self._training_context(buffers, tasks, self.n_demos if self.use_demo_context else 0, self.context_batch_size)
        use_info = self.w_mi > 0
        # one encoder pass over the hybrid contexts (and the L_info trajectories)
        if use_info:
            traj = buffers.sample_trajectories(tasks, self._rng)
            mu_n, var_n = self.encoder.factors(th.cat([ctx.context, traj.context], dim=1))
            n_ctx = ctx.context.shape[1]
            mu, var = self.encoder.combine(*self.encoder.natural_params(mu_n[:, :n_ctx], var_n[:, :n_ctx], ctx.mask))
            mu_traj, var_traj = self.encoder.combine(
                *self.encoder.natural_params(mu_n[:, n_ctx:], var_n[:, n_ctx:], traj.mask)
            )
        else:
            mu_n, var_n = self.encoder.factors(ctx.context)
            mu, var = self.encoder.combine(*self.encoder.natural_params(mu_n, var_n, ctx.mask))
        z = self.encoder.sample(mu, var)  # z ~ q_phi(z | c_i), [R, |z|]
        z_rl = z.unsqueeze(1).expand(n_tasks, batch_size, zd).reshape(-1, zd)
        z_rl_bar = z_rl.detach()
        obs = rb.observations.reshape(n_tasks * batch_size, -1)
        next_obs = rb.next_observations.reshape(n_tasks * batch_size, -1)
        actions = rb.actions.reshape(n_tasks * batch_size, -1)
        rewards = rb.rewards.reshape(-1, 1)
        dones = rb.dones.reshape(-1, 1)

        # actor forward over [RL rows | BC rows] at once
        bc_on = self.w_bc > 0 and self.use_demo_context
        n_rl = obs.shape[0]
        actor_rows = [self.policy.actor_input(obs, z_rl_bar)]
        if bc_on:
            if self.training_context == "mixed":
                z_demo = z  # the z of the task's training context, demonstrations or not
            else:
                n_ctx = ctx.context.shape[1]
                mu_demo, var_demo = self.encoder.combine(
                    *self.encoder.natural_params(mu_n[:, :n_ctx], var_n[:, :n_ctx], ctx.demo_mask)
                )
                z_demo = self.encoder.sample(mu_demo, var_demo)  # z ~ q(z | tau_E)
            z_demo = z_demo if self.bc_to_encoder else z_demo.detach()  # detached in Eq. 15 as written
            obs_d, act_d, valid_d = self._bc_rows(ctx.clone_rows, ctx.clone_mask)
            actor_rows.append(self.policy.actor_input(obs_d, z_demo.unsqueeze(1)).flatten(0, 1))
        mean, log_std, _ = self.actor.get_action_dist_params(th.cat(actor_rows, dim=0))
        actions_pi, log_prob = self._action_dist.log_prob_from_params(mean[:n_rl], log_std[:n_rl])
        log_prob = log_prob.reshape(-1, 1)
        if bc_on:
            bc_loss = self._bc_term(mean[n_rl:], log_std[n_rl:], act_d.flatten(0, 1), valid_d)  # L_bc (Eq. 15)
        else:
            bc_loss = th.zeros((), device=self.device)

        # entropy temperature (as SAC)
        ent_coef_loss = th.zeros((), device=self.device)
        if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
            ent_coef = th.exp(self.log_ent_coef.detach())
            assert isinstance(self.target_entropy, float)
            ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
        else:
            ent_coef = self.ent_coef_tensor

        with th.no_grad():
            # one no-grad actor pass: next actions for the target, and log pi_theta of the L_info trajectories
            target_rows = [self.policy.actor_input(next_obs, z_rl_bar)]
            if use_info:
                od, ad = self.policy.obs_dim, self.policy.action_dim
                traj_obs = traj.context[..., :od]
                traj_actions = traj.context[..., od : od + ad]
                target_rows.append(self.policy.actor_input(traj_obs, traj.latents.unsqueeze(1)).flatten(0, 1))
            t_mean, t_log_std, _ = self.actor.get_action_dist_params(th.cat(target_rows, dim=0))
            next_actions, next_log_prob = self._action_dist.log_prob_from_params(t_mean[:n_rl], t_log_std[:n_rl])
            next_q = th.cat(self.critic_target(self.policy.actor_input(next_obs, z_rl_bar), next_actions), dim=1)
            next_q, _ = th.min(next_q, dim=1, keepdim=True)
            next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
            target_q = rewards + (1 - dones) * self.gamma * next_q  # r + V_bar(o', z_bar)
            if use_info:
                log_pi = self._bc_log_prob(t_mean[n_rl:], t_log_std[n_rl:], traj_actions.flatten(0, 1)).reshape(
                    traj.mask.shape
                )
                # truncated importance weight per transition: min(pi_theta / pi_b, 1) (Eq. 17 as fixed)
                w = th.exp(log_pi - traj.log_probs).clamp(max=1.0) * traj.mask
                traj_weight = w.sum(1) / traj.mask.sum(1).clamp_min(1)

        # L_critic (Eq. 11): z keeps its graph, so the critic loss reaches the encoder
        # the encoder receives L_critic's gradient scaled by critic_encoder_weight (the critic its full gradient)
        z_critic = z_rl if self.critic_encoder_weight == 1.0 else z_rl_bar + self.critic_encoder_weight * (z_rl - z_rl_bar)
        current_q = self.critic(self.policy.actor_input(obs, z_critic), actions)
        critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
        assert isinstance(critic_loss, th.Tensor)
        kl_loss = self.encoder.kl_to_prior(mu, var).mean()  # L_KL
        if use_info:
            # L_info (Eq. 17): -E[w * log q_phi(z_collected | tau_b)], only over tasks with a prior-phase trajectory
            log_q = self.encoder.log_prob(traj.latents, mu_traj, var_traj)
            valid = traj.valid.float()
            info_loss = -(valid * traj_weight * log_q).sum() / valid.sum().clamp_min(1)
        else:
            info_loss = th.zeros((), device=self.device)
        if self.w_aux > 0:
            aux_loss = self.belief.nll(z, buffers.sample_descriptors(tasks)).mean()  # L_aux (Eq. 8)
        else:
            aux_loss = th.zeros((), device=self.device)

        # L_actor (Eq. 12): z detached; the critic's weights are frozen here (the actor step never updates them,
        # so their gradients need not be computed)
        self.critic.requires_grad_(False)
        try:
            q_pi = th.cat(self.critic(self.policy.actor_input(obs, z_rl_bar), actions_pi), dim=1)
        finally:
            self.critic.requires_grad_(True)
        min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
        actor_loss = (ent_coef * log_prob - min_q_pi).mean()
        if self.actor_q_scale is not None:
            # L_actor on the scale of Q's mean magnitude (as TD3+BC), so that w_bc L_bc keeps its weight as Q grows
            actor_loss = actor_loss * (self.actor_q_scale / min_q_pi.abs().mean().detach().clamp_min(1e-6))

        return {
            "critic": critic_loss,
            "actor": actor_loss,
            "bc": bc_loss,
            "kl": kl_loss,
            "info": info_loss,
            "aux": aux_loss,
            "ent_coef_loss": ent_coef_loss,
            "ent_coef": ent_coef.detach().reshape(()),
            "importance_weight": traj_weight.mean().detach() if use_info else th.ones((), device=self.device),
        }

    def _train_step(
        self, buffers: TaskBuffers, tasks: np.ndarray, batch_size: int, names: list[str]
    ) -> tuple[np.ndarray, float]:
        """One PERIL update on ``R = len(tasks)`` tasks; returns the loss values and the mean importance weight."""
        losses = self.compute_losses(tasks, batch_size)
        stacked = th.stack([losses[name].detach().float().reshape(()) for name in [*names, "importance_weight"]])
        values = self._check_finite([*names, "importance_weight"], stacked, "training")
        if self.ent_coef_optimizer is not None:
            self.ent_coef_optimizer.zero_grad()
            losses["ent_coef_loss"].backward()
            self.ent_coef_optimizer.step()
        # actor step: L_actor + w_bc L_bc; critic and encoder steps: L_critic + w_kl L_KL + w_mi L_info + w_aux L_aux
        # (the critic optimiser holds theta_Q, the encoder optimiser phi and lambda). The terms reach disjoint
        # parameters, except L_bc, which also reaches the encoder with bc_to_encoder: one backward pass serves all.
        self.actor.optimizer.zero_grad()
        self.critic.optimizer.zero_grad()
        self.policy.encoder_optimizer.zero_grad()
        actor_loss = losses["actor"] + self.w_bc * losses["bc"]
        encoder_loss = losses["critic"] + self.w_kl * losses["kl"] + self.w_mi * losses["info"] + self.w_aux * losses["aux"]
        (actor_loss + encoder_loss).backward()
        self.actor.optimizer.step()
        self.critic.optimizer.step()
        self.policy.encoder_optimizer.step()
        return values[:-1], float(values[-1])

    # ---------------------------------------------------------------- meta-test
    def adapt(
        self,
        task: Any,
        demos: Demonstrations | None = None,
        n_rollouts: int = 3,
        deterministic: bool = False,
        latent_schedule: str | None = None,
        env: gym.Env | None = None,
        seed: int | None = 0,
        frozen: bool = False,
    ) -> AdaptationResult:
        """Meta-test adaptation (Algorithm 3) on ``task``; see :func:`sb3_peril.peril.adaptation.adapt`."""
        return adapt(self, task, demos, n_rollouts, deterministic, latent_schedule, env, seed, frozen)

    def evaluate_tasks(
        self,
        tasks: Sequence[Any] | None = None,
        demos: Sequence[Demonstrations] | dict[Any, Demonstrations] | None = None,
        n_rollouts: int = 10,
        deterministic: bool = False,
        latent_schedule: str | None = None,
        env: gym.Env | None = None,
        seed: int = 0,
        n_trials: int = 1,
        frozen: bool = False,
    ) -> dict[str, Any]:
        """K-shot metrics over ``tasks`` (default: the test tasks); see :func:`sb3_peril.peril.adaptation.evaluate_tasks`."""
        return evaluate_tasks(self, tasks, demos, n_rollouts, deterministic, latent_schedule, env, seed, n_trials, frozen)

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) with the task context carried in ``state`` (see :meth:`PERILPolicy.predict`)."""
        return self.policy.predict(observation, state, episode_start, deterministic)

    def observe(
        self,
        state: np.ndarray,
        observation: np.ndarray,
        action: np.ndarray,
        sparse_reward: np.ndarray | float,
        next_observation: np.ndarray,
    ) -> np.ndarray:
        """The ``predict`` state with the transitions of one step added to its context, with their true sparse
        reward (see :meth:`PERILPolicy.observe`)."""
        return self.policy.observe(state, observation, action, sparse_reward, next_observation)

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        env = self._make_and_check_env(env, 1) if isinstance(env, str) else env
        super().set_env(env, force_reset)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> tuple[int, BaseCallback]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return super()._setup_learn(*args, **kwargs)
