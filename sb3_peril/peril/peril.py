"""PERIL: Probabilistic Embeddings for hybrid meta-Reinforcement and Imitation Learning, as an SB3 SAC subclass.

Meta-training (paper Algorithms 1 and 2): an initial collection on every training task, ``pretraining_steps`` steps
of ``L_bc + w_kl L_KL (+ w_aux L_aux)`` on the demonstrations, then epochs of collection
(:mod:`sb3_peril.peril.collection`) on ``tasks_per_epoch`` sampled tasks and ``gradient_steps`` updates
(:mod:`sb3_peril.peril.updates`, :mod:`sb3_peril.peril.losses`), each over ``meta_batch_size`` tasks in one forward
pass. The options, and why the ``peril`` preset departs from the paper's recipe, are in :mod:`sb3_peril.peril.presets`;
meta-test adaptation (Algorithm 3) is :mod:`sb3_peril.peril.adaptation`, its evaluation protocol
:mod:`sb3_peril.peril.evaluation`.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import save_to_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.utils import update_learning_rate as update_learning_rate_of
from stable_baselines3.sac import SAC

import peril_envs  # noqa: F401  (registers the environment ids)
from sb3_peril.demonstrations import Demonstrations, default_expert_factory, generate_demonstrations
from sb3_peril.meta_test_conditions import altered_task
from sb3_peril.peril.adaptation import AdaptationResult, adapt
from sb3_peril.peril.collection import CollectionSettings, TaskCollector, collect_with_callback
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.evaluation import evaluate_tasks
from sb3_peril.peril.losses import EntropyTemperature, LossSettings, training_losses
from sb3_peril.peril.options import PERILArguments, PERILSettings
from sb3_peril.peril.policies import MlpPolicy, PERILPolicy
from sb3_peril.peril.precision import check_precision
from sb3_peril.peril.presets import preset_learning_rate
from sb3_peril.peril.saved_models import checked_model_file, load_task_buffers
from sb3_peril.peril.task_setup import (
    build_task_buffers,
    check_demonstrations,
    env_has,
    make_task_env,
    setup_tasks,
    single_env_like,
    task_family_of,
    training_demonstrations,
)
from sb3_peril.peril.updates import run_pretraining, training_step
from sb3_peril.progress import PhaseProgress, progress_bar_of

SelfPERIL = TypeVar("SelfPERIL", bound="PERIL")

#: the names of the losses logged each update, in the order they are logged
LOSS_NAMES = ("critic", "actor", "bc", "kl", "info", "aux", "infer", "reward", "ent_coef")


def _env_and_policy(env: Any, policy: Any, aliases: dict[str, type[BasePolicy]]) -> tuple[Any, Any]:
    """``(env, policy)``: ``PERIL(env)`` is the documented form; SB3's ``PERIL("MlpPolicy", env)`` works too."""
    if isinstance(env, str) and env in aliases:
        env, policy = policy, env
    if isinstance(policy, str) and policy not in aliases:
        raise ValueError(f"policy must be one of {list(aliases)} or a PERILPolicy class, got {policy!r}")
    return env, policy


class PERIL(SAC, PERILSettings):
    """PERIL (meta-RL + meta-IL with probabilistic task embeddings), built on SB3's SAC.

    Usable as ``PERIL("Peg2D-v0").learn()``.

    :param env: an env id, ``gym.Env`` or ``VecEnv`` with ``set_task`` / ``sample_tasks``; ``None`` only when loading.
    :param policy: the policy (``"MlpPolicy"`` or a ``PERILPolicy`` subclass).
    :param variant: preset of options (:mod:`sb3_peril.peril.presets`), e.g. ``peril``, ``peril_a``, ``metail``, ``pearl``.
    :param learning_rate: learning rate of every optimiser (actor, critics, encoder and belief module); ``None``: the
        variant's (:func:`~sb3_peril.peril.presets.preset_learning_rate`: 3e-4, except a tuned baseline's own).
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
    :param demonstrations: one ``Demonstrations`` per training task (list or dict by task); ``None``: from ``expert``.
    :param expert: an object with SB3's ``predict``, or a callable ``env -> expert`` (default: the family's expert).
    :param demo_seed: seed of the generated demonstrations.
    :param demo_cache_dir: directory where generated demonstrations are cached (``None``: memory only).
    :param max_demos: capacity of each demonstration buffer ``D_i`` (augmentation replaces the worst when full).
    :param n_epochs: number of epochs ``learn()`` runs without ``total_timesteps``.
    :param tasks_per_epoch: tasks collected from each epoch.
    :param meta_batch_size: ``R``, tasks per gradient step.
    :param steps_prior: ``K_prior``, steps per task per epoch with ``z`` from the demonstration posterior.
    :param steps_posterior: ``K_post``, steps per task per epoch with posterior sampling.
    :param initial_steps: steps per training task of the initial collection.
    :param context_batch_size: transitions of ``X_i`` in each training context.
    :param bc_batch_size: demonstration transitions per task in ``L_bc``.
    :param max_context_size: transitions a context holds before only rewarded ones join it.
    :param latent_dim: ``|z|``.
    :param encoder_precision: arithmetic of the context encoder's MLPs: ``"auto"`` (bfloat16 where the hardware
        multiplies it natively, else float32), ``"float32"`` or ``"bfloat16"`` (:mod:`sb3_peril.peril.context_encoder`).
    :param network_precision: arithmetic of the actor's and the critics' hidden layers: ``"float32"`` (the default),
        ``"bfloat16"`` or ``"auto"`` (as ``encoder_precision``); outputs, losses, parameters and optimiser states stay
        float32 (:mod:`sb3_peril.peril.precision`).
    :param reward_scale: factor on the dense reward the critic learns from.
    :param max_episode_steps: ``H``, a positive integer (default: the env's ``max_episode_steps``, else 60).
    :param stats_window_size: window of the rollout statistics.
    :param tensorboard_log: tensorboard log directory.
    :param policy_kwargs: keyword arguments of the policy.
    :param verbose: verbosity.
    :param seed: random seed.
    :param device: device (``"auto"``, ``"cpu"``, ``"cuda"``...).
    :param _init_setup_model: whether to build the networks (``False`` when loading).
    :param options: options by name over the variant's (``None``: the preset's), each described in
        :mod:`sb3_peril.peril.presets`: ``w_kl``, ``w_bc``, ``w_mi``, ``w_aux``, ``task_inference``...
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}  # type: ignore[assignment]
    policy: PERILPolicy

    def __init__(
        self,
        env: GymEnv | str | None = None,
        policy: str | type[PERILPolicy] = "MlpPolicy",
        variant: str = "peril",
        learning_rate: float | Schedule | None = None,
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
        context_batch_size: int = 64,
        bc_batch_size: int = 64,
        max_context_size: int = 256,
        latent_dim: int = 8,
        encoder_precision: str = "auto",
        network_precision: str = "float32",
        reward_scale: float = 1.0,
        max_episode_steps: int | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        **options: Any,
    ) -> None:
        env, policy = _env_and_policy(env, policy, self.policy_aliases)
        if learning_rate is None:
            learning_rate = preset_learning_rate(variant)
        arguments = PERILArguments(
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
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
            n_envs=n_envs,
            train_tasks=train_tasks,
            test_tasks=test_tasks,
            task_seed=task_seed,
            n_demos=n_demos,
            expert=expert,
            demo_seed=demo_seed,
            demo_cache_dir=demo_cache_dir,
            max_demos=max_demos,
            n_epochs=n_epochs,
            tasks_per_epoch=tasks_per_epoch,
            meta_batch_size=meta_batch_size,
            steps_prior=steps_prior,
            steps_posterior=steps_posterior,
            initial_steps=initial_steps,
            context_batch_size=context_batch_size,
            bc_batch_size=bc_batch_size,
            max_context_size=max_context_size,
            latent_dim=latent_dim,
            reward_scale=reward_scale,
            max_episode_steps=max_episode_steps,
        )
        self._configure(variant, arguments, options, task_family_of(env))
        self.encoder_precision = check_precision(encoder_precision, "encoder_precision")
        self.network_precision = check_precision(network_precision, "network_precision")
        if env is not None:
            env, self.env_id = make_task_env(env, n_envs)
        # the ignore: SAC takes env=None (a model without an env, as SB3's load makes it)
        super().__init__(policy, env, learning_starts=0, train_freq=1, _init_setup_model=False, **arguments.sac_kwargs())  # type: ignore[arg-type]
        if env is not None:
            setup_tasks(self.env, self, n_train_tasks, n_test_tasks)  # type: ignore[arg-type]
            if demonstrations is not None:
                self.demonstrations = check_demonstrations(demonstrations, self, self.observation_space, self.action_space)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        sizes = {
            "latent_dim": self.latent_dim,
            "descriptor_dim": self.descriptor_dim,
            "max_context_size": self.max_context_size,
            # the demonstrations leave context_batch_size rows of a context to the agent's own, and keep at least half
            # of it (sb3_peril.peril.context_rows)
            "max_demo_rows": max(self.max_context_size - self.context_batch_size, self.max_context_size // 2, 1),
            "encoder_precision": self.encoder_precision,
            "network_precision": self.network_precision,
            "encoder_type": self.encoder_type,
            "reward_decoder": self.w_reward > 0,
        }
        self.policy_kwargs = {**sizes, **self.policy_kwargs}
        # SB3 would allocate a ReplayBuffer of buffer_size: PERIL uses TaskBuffers (allocated lazily in learn)
        buffer_size, self.buffer_size = self.buffer_size, 1
        super()._setup_model()
        self.buffer_size = buffer_size
        self.replay_buffer = None
        self._rng = np.random.default_rng(self.seed)

    def _create_aliases(self) -> None:
        super()._create_aliases()
        self.encoder = self.policy.encoder
        self.belief = self.policy.belief

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "encoder", "belief", "task_buffers", "_rng", "_eval_env", "_more_eval_envs"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        return [*state_dicts, "policy.encoder_optimizer"], variables

    def save_replay_buffer(self, path: str | pathlib.Path | Any) -> None:
        """Save the task buffers (replay, encoder and demonstration buffers of every training task)."""
        if self.task_buffers is None:
            raise ValueError("there are no task buffers to save: call learn() first")
        save_to_pkl(path, self.task_buffers, self.verbose)

    def load_replay_buffer(self, path: str | pathlib.Path | Any, truncate_last_traj: bool = True) -> None:
        """Load task buffers saved by :meth:`save_replay_buffer` (:func:`~sb3_peril.peril.saved_models.load_task_buffers`)."""
        buffers = load_task_buffers(path, len(self.train_tasks or ()), self.verbose)
        buffers.device = self.device
        self.task_buffers = buffers
        self._initial_collection_done = bool(np.any(buffers.replay_size > 0))

    @classmethod
    def load(cls: type[SelfPERIL], path: str | pathlib.Path | Any, *args: Any, **kwargs: Any) -> SelfPERIL:
        """SB3's ``load`` of a file first checked to hold a saved PERIL model (:mod:`sb3_peril.peril.saved_models`)."""
        return super().load(checked_model_file(path), *args, **kwargs)

    def make_single_env(self) -> gym.Env:
        """A fresh single env like the training env (for demonstrations and adaptation), made once."""
        if getattr(self, "_eval_env", None) is None:
            self._eval_env = single_env_like(self.env, self.env_id)
        return self._eval_env

    def make_eval_envs(self, n: int) -> list[gym.Env]:
        """``n`` single envs like the training env, for trials run side by side: :meth:`make_single_env`'s first, then
        others made as it is; made once and kept for the next evaluation."""
        envs = [self.make_single_env(), *getattr(self, "_more_eval_envs", [])]
        envs += [single_env_like(self.env, self.env_id) for _ in range(int(n) - len(envs))]
        self._more_eval_envs = envs[1:]
        return envs[: int(n)]

    def _default_total_timesteps(self) -> int:
        steps = 0 if self._initial_collection_done else self.initial_steps * len(self.train_tasks)
        remaining_epochs = max(self.n_epochs - self.n_epochs_done, 0)
        return steps + remaining_epochs * self.tasks_per_epoch * (self.steps_prior + self.steps_posterior)

    def _collect(
        self,
        tasks: Sequence[int],
        steps_prior: int,
        steps_posterior: int,
        callback: BaseCallback,
        budget: int,
        with_conditions: bool = True,
        progress: PhaseProgress | None = None,
    ) -> bool:
        """Collect ``steps_prior + steps_posterior`` steps on each task (:mod:`sb3_peril.peril.collection`), a share
        ``condition_share`` of them under a training condition when ``with_conditions``, telling ``progress`` the steps
        collected; False if a callback asked to stop."""
        assert self.env is not None and self.task_buffers is not None
        conditions = self._training_conditions() if with_conditions else ()
        collector = TaskCollector(
            self.env,
            self.task_buffers,
            self.policy,
            self.train_tasks,
            self._collection_settings(),
            self._rng,
            self._shown_demos,
            conditions,
        )
        go_on = collect_with_callback(self, collector, tasks, steps_prior, steps_posterior, callback, budget, progress)
        self._n_augmented += collector.n_augmented
        return go_on

    def _collection_settings(self) -> CollectionSettings:
        """The settings of collection (:class:`~sb3_peril.peril.collection.CollectionSettings`), from this model's."""
        return CollectionSettings(
            n_demos=self.n_demos,
            use_demo_context=self.use_demo_context,
            reward_scale=self.reward_scale,
            training_context=self.inference.training_context,
            demo_augmentation=self.demo_augmentation,
            condition_share=self.condition_share,
        )

    def _training_conditions(self) -> tuple[str, ...]:
        """The conditions of ``condition_share``: ``"truncated"``, and ``"altered"`` where the env has
        ``altered_task``."""
        if self.condition_share <= 0:
            return ()
        return ("altered", "truncated") if env_has(self.env, "altered_task") else ("truncated",)  # type: ignore[arg-type]

    def _shown_demos(self, task_index: int, condition: str) -> list[np.ndarray]:
        """The ``n_demos`` demonstrations (packed rows, one array each) shown to training task ``task_index`` under
        ``condition``: its own cut before their first rewarded row (``"truncated"``), or the expert's on a moved copy
        of the task drawn afresh (``"altered"``, :func:`sb3_peril.meta_test_conditions.altered_task`)."""
        assert self.task_buffers is not None
        if condition == "truncated":
            return ContextSampler(self.task_buffers).truncated_demos(task_index, self.n_demos, self._rng)
        env, seed = self.make_single_env(), int(self._rng.integers(2**31))
        shown = altered_task(env, self.train_tasks[task_index], seed)
        expert = default_expert_factory if self.expert is None else self.expert  # not kept in the in-memory cache
        return self.policy.demonstration_rows(generate_demonstrations(env, [shown], self.n_demos, expert=expert, seed=seed)[0])

    def learn(  # type: ignore[override]
        self: SelfPERIL,
        total_timesteps: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PERIL",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPERIL:
        """Meta-train for ``total_timesteps`` environment steps (``None``: the initial collection, if not done, and the
        rest of ``n_epochs`` epochs); ``callback`` is called at every step, the logs are dumped every ``log_interval``
        epochs; the other arguments as SB3's. With ``verbose >= 1`` each phase prints what it does and how far it is,
        and ``progress_bar=True`` names the phase on SB3's progress bar (:mod:`sb3_peril.progress`)."""
        if self.env is None:
            raise ValueError("PERIL.learn needs an environment: load the model with env=... or call set_env")
        if total_timesteps is None:
            total_timesteps = self._default_total_timesteps()
        elif total_timesteps < 0:
            raise ValueError(f"total_timesteps must be >= 0, got {total_timesteps}")
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())  # SB3's callback protocol: learn's locals, as SB3's learn
        bar = progress_bar_of(callback)  # SB3's progress bar (progress_bar=True), told each phase
        if self.demonstrations is None and self.use_demo_context:
            self._generate_demonstrations(bar)
        self.task_buffers = self.task_buffers or build_task_buffers(self.policy, self, self.buffer_size)
        self._n_augmented = 0
        continue_training = True
        if not self._initial_collection_done and self.num_timesteps < total_timesteps:
            all_tasks, started = list(range(len(self.train_tasks))), self.num_timesteps
            progress = PhaseProgress("Initial collection", len(all_tasks) * self.initial_steps, "steps", self.verbose, bar)
            progress.say(f"{self.initial_steps} steps on each of {len(all_tasks)} training tasks")
            continue_training = self._collect(all_tasks, self.initial_steps, 0, callback, total_timesteps, False, progress)
            progress.say(f"{self.num_timesteps - started} steps done in {progress.elapsed():.1f} s")
            self._initial_collection_done = True
            if continue_training and self.pretraining_steps > 0 and self.use_demo_context:
                self.pretrain(self.pretraining_steps, bar)
        per_epoch = max(self.tasks_per_epoch * (self.steps_prior + self.steps_posterior), 1)
        n_planned = self.n_epochs_done + math.ceil(max(total_timesteps - self.num_timesteps, 0) / per_epoch)
        while continue_training and self.num_timesteps < total_timesteps:
            continue_training = self._run_epoch(callback, total_timesteps, n_planned, bar)
            if continue_training and log_interval > 0 and self.n_epochs_done % log_interval == 0:
                self.dump_logs()
        callback.on_training_end()
        return self

    def _generate_demonstrations(self, bar: Any = None) -> None:
        """The training tasks' demonstrations from the expert (:func:`~sb3_peril.peril.task_setup.training_demonstrations`),
        checked, with their progress (``bar``: SB3's progress bar, or ``None``)."""
        n_tasks, per_task = len(self.train_tasks), self.n_demos + self.inference.n_heldout_demos
        progress = PhaseProgress("Demonstrations", n_tasks, "tasks", self.verbose, bar)
        progress.say(f"{per_task} per task on {n_tasks} training tasks, rolled by the expert")
        demos = training_demonstrations(self.make_single_env(), self, progress.update)
        self.demonstrations = check_demonstrations(demos, self, self.observation_space, self.action_space)
        progress.say(f"{n_tasks} tasks done in {progress.elapsed():.1f} s")

    def _run_epoch(self, callback: BaseCallback, total_timesteps: int, n_planned: int, bar: Any = None) -> bool:
        """One epoch of meta-training, the ``n_epochs_done + 1``-th of ``n_planned``: collection on ``tasks_per_epoch``
        sampled tasks, then ``gradient_steps`` updates, each with its progress; False if a callback asked to stop (SB3
        makes no update after that)."""
        assert self.task_buffers is not None
        label = f"Epoch {self.n_epochs_done + 1}/{n_planned}"
        tasks = self._rng.choice(len(self.train_tasks), self.tasks_per_epoch, replace=False)
        collection = PhaseProgress(
            label, len(tasks) * (self.steps_prior + self.steps_posterior), "steps collected", self.verbose, bar
        )
        started = self.num_timesteps
        if not self._collect(
            tasks.tolist(), self.steps_prior, self.steps_posterior, callback, total_timesteps, True, collection
        ):
            return False
        collection_s = collection.elapsed()
        updating = self.gradient_steps > 0 and np.count_nonzero(self.task_buffers.replay_size) >= self.meta_batch_size
        then = f"; {self.gradient_steps} gradient steps follow" if updating else ""
        collection.say(f"collected {self.num_timesteps - started} steps on {len(tasks)} tasks in {collection_s:.1f} s{then}")
        update = PhaseProgress(label, self.gradient_steps, "gradient steps", self.verbose, bar)
        if updating:
            self.train(self.gradient_steps, self.batch_size, progress=update)
            update.say(f"{self.gradient_steps} gradient steps done in {update.elapsed():.1f} s")
        self.logger.record("time/collection_s", collection_s)
        self.logger.record("time/update_s", update.elapsed())
        self.n_epochs_done += 1
        self.logger.record("time/epochs", self.n_epochs_done)
        self.logger.record("rollout/demos_augmented", self._n_augmented)
        return True

    def _loss_settings(self) -> LossSettings:
        return LossSettings(
            n_demos=self.n_demos,
            context_batch_size=self.context_batch_size,
            bc_batch_size=self.bc_batch_size,
            n_heldout_demos=self.inference.n_heldout_demos,
            use_demo_context=self.use_demo_context,
            training_context=self.inference.training_context,
            bc_to_encoder=self.inference.bc_to_encoder,
            bc_loss=self.inference.bc_loss,
            w_kl=self.w_kl,
            w_bc=self.w_bc,
            w_mi=self.w_mi,
            w_aux=self.w_aux,
            w_infer=self.w_infer,
            w_reward=self.w_reward,
            critic_encoder_weight=self.inference.critic_encoder_weight,
            actor_q_scale=self.inference.actor_q_scale,
            gamma=self.gamma,
        )

    def pretrain(self, steps: int, progress_bar: Any = None) -> None:
        """Pre-training on the demonstrations: ``steps`` steps of ``L_bc`` (actor, and the encoder with
        ``bc_to_encoder``) and ``L_KL (+ L_aux)`` (encoder) (see :func:`sb3_peril.peril.losses.pretraining_losses`,
        :func:`sb3_peril.peril.updates.run_pretraining`); the steps it took are ``pretraining_steps_done``. With
        ``verbose >= 1`` it prints its progress and mean losses (:mod:`sb3_peril.progress`), and tells
        ``progress_bar`` (SB3's, or ``None``) how far it is."""
        assert self.task_buffers is not None
        progress = PhaseProgress("Pre-training", steps, "steps", self.verbose, progress_bar)
        progress.say(f"{steps} steps on the demonstrations of {self.task_buffers.n_tasks} training tasks")
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.policy.encoder_optimizer]
        lr = self.lr_schedule(self._current_progress_remaining)
        for optimizer in optimizers:
            update_learning_rate_of(optimizer, self.inference.pretraining_learning_rate or lr)
        settings = self._loss_settings()
        result = run_pretraining(
            self.policy,
            ContextSampler(self.task_buffers),
            steps,
            self.meta_batch_size,
            settings,
            self._rng,
            self._n_updates,
            self._pretraining_reporter(progress),
        )
        for optimizer in optimizers:
            update_learning_rate_of(optimizer, lr)
        self.pretraining_steps_done = result.steps
        if result.steps > 0:
            for name, value in zip(("bc", "kl", "aux"), result.means):
                if name != "aux" or self.w_aux > 0:
                    self.logger.record(f"train/pretrain_{name}_loss", float(value))
            self.logger.record("train/pretrain_steps", result.steps)
        progress.say(f"{result.steps} steps done in {progress.elapsed():.1f} s, mean {self._loss_text(result.means)}")

    def _loss_text(self, means: np.ndarray) -> str:
        """Pre-training's mean ``bc``, ``kl`` (and ``aux`` where it is trained) losses, as its progress lines show them."""
        text = f"L_bc {means[0]:.4f}, L_KL {means[1]:.4f}"
        return text + (f", L_aux {means[2]:.4f}" if self.w_aux > 0 else "")

    def _pretraining_reporter(self, progress: PhaseProgress) -> Any:
        """The ``on_step`` of :func:`~sb3_peril.peril.updates.run_pretraining`: ``progress`` told each step, its lines
        with the mean losses since the previous line."""
        since: list[np.ndarray] = []

        def mean_losses() -> str:
            text = self._loss_text(np.mean(np.stack(since), axis=0))
            since.clear()
            return text

        def on_step(step: int, values: np.ndarray) -> None:
            since.append(values)
            progress.update(step, mean_losses)

        return on_step

    def train(self, gradient_steps: int, batch_size: int = 256, progress: PhaseProgress | None = None) -> None:
        """``gradient_steps`` PERIL updates, each over ``meta_batch_size`` tasks x ``batch_size`` transitions;
        ``progress`` is told the steps done after each (progress output)."""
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
        names = [*LOSS_NAMES, "ent_coef_loss"] if self.ent_coef_optimizer is not None else list(LOSS_NAMES)
        settings, history = self._loss_settings(), []
        warming_up = dataclasses.replace(settings, critic_encoder_weight=0.0)
        for gradient_step in range(gradient_steps):
            tasks = self._rng.choice(available, self.meta_batch_size, replace=False)
            update = self._n_updates + gradient_step
            # the critic's warm-up: neither the actor (L_actor) nor the encoder (L_critic) follows the critic yet
            warm = update < self.critic_warmup_updates
            losses = self.compute_losses(tasks, batch_size, warming_up if warm else settings)
            history.append(training_step(self.policy, losses, settings, self.ent_coef_optimizer, names, update, not warm))
            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            if progress is not None:
                progress.update(gradient_step + 1)
        self._n_updates += gradient_steps
        if gradient_steps == 0:
            return
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, value in zip(names, np.mean(np.stack(history), axis=0)):
            self.logger.record(f"train/{name}" if name.startswith("ent_coef") else f"train/{name}_loss", float(value))
        self.logger.record("train/importance_weight", float(np.nanmean(np.stack(history)[:, -1].astype(np.float64))))

    def compute_losses(self, tasks: np.ndarray, batch_size: int, settings: LossSettings | None = None) -> dict[str, th.Tensor]:
        """Every PERIL loss for the tasks ``tasks`` (indices of training tasks), each with its graph (see
        :func:`sb3_peril.peril.losses.training_losses`), with ``settings`` (default: the model's)."""
        if self.task_buffers is None:
            raise ValueError("compute_losses needs collected data: call learn()")
        learnt = self.log_ent_coef if self.ent_coef_optimizer is not None else None
        temperature = EntropyTemperature(learnt, getattr(self, "ent_coef_tensor", None), float(self.target_entropy))
        sampler, settings = ContextSampler(self.task_buffers), settings or self._loss_settings()
        return training_losses(self.policy, sampler, tasks, batch_size, settings, self._rng, temperature)

    def adapt(self, task: Any, *args: Any, **kwargs: Any) -> AdaptationResult:
        """Meta-test adaptation (Algorithm 3) on ``task``: :func:`sb3_peril.peril.adaptation.adapt` with this model
        (``demos``, ``n_rollouts``, ``deterministic``, ``latent_schedule``, ``env``, ``seed``, ``frozen``,
        ``allow_task_mismatch``, ``condition``, ``std_scale``, ``belief``: ``None`` for the model's
        ``adaptation_belief``)."""
        return adapt(self, task, *args, **kwargs)

    def evaluate_tasks(self, tasks: Sequence[Any] | None = None, *args: Any, **kwargs: Any) -> dict[str, Any]:
        """K-shot metrics over ``tasks`` (default: the test tasks): :func:`sb3_peril.peril.evaluation.evaluate_tasks`
        with this model (``demos``, ``n_rollouts``, ``deterministic``, ``latent_schedule``, ``env``, ``seed``,
        ``n_trials``, ``frozen``, ``allow_task_mismatch``, ``condition``, ``std_scale``, ``belief``)."""
        return evaluate_tasks(self, tasks, *args, **kwargs)

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) with the task context carried in ``state`` (see :meth:`PERILPolicy.predict`)."""
        return self.policy.predict(observation, state, episode_start, deterministic)

    def observe(self, state: np.ndarray, *args: Any) -> np.ndarray:
        """The ``predict`` state with the transitions of one step added to its context with their true sparse reward:
        :meth:`PERILPolicy.observe` (``observation``, ``action``, ``sparse_reward``, ``next_observation``)."""
        return self.policy.observe(state, *args)

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        env = make_task_env(env, 1)[0] if isinstance(env, str) else env
        super().set_env(env, force_reset)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> tuple[int, BaseCallback]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return super()._setup_learn(*args, **kwargs)
