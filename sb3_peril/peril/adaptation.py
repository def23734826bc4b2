"""Meta-test adaptation (paper Algorithm 3): one trial on a task (its evaluation protocol over many trials and tasks is
:mod:`sb3_peril.peril.evaluation`).

For a test task: the context starts as its ``k`` demonstrations; for ``r = 1..R``: draw ``z ~ q_phi(z|c)``, roll
out the policy ``pi(a|o, z)`` for one episode, add the trajectory to the context (true sparse rewards). The K-shot
of the task is the (0-based) index of its first successful rollout, ``inf`` if none; ``K = 0`` is zero-shot.

A rollout succeeds when ``info["is_success"]`` (or ``info["sparse_reward"] > 0``) holds at any step, under every
meta-test condition (:mod:`sb3_peril.meta_test_conditions`): what success means is the env's to say.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch as th

from sb3_peril.demonstration_checks import check_demonstrations_for, env_id_of
from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
from sb3_peril.meta_test_conditions import check_condition, trial_demonstrations
from sb3_peril.peril.collection import action_dist_params
from sb3_peril.peril.particle_belief import ParticleBelief, check_belief, latent_bank
from sb3_peril.peril.presets import LATENT_SCHEDULES, TaskInference, check_choice
from sb3_peril.task_interface import DEFAULT_EPISODE_LIMIT, is_success, set_task, sparse_reward


class AdaptableModel(Protocol):
    """What adaptation needs of a model (:class:`~sb3_peril.PERIL` has it): its policy with the context encoder,
    its meta-test settings, its test tasks and a way to make a single env and demonstrations."""

    policy: Any
    adaptation_actions: str
    adaptation_belief: str
    use_demo_context: bool
    max_episode_steps: int | None
    test_tasks: list[Any]
    n_demos: int
    expert: Any
    demo_seed: int
    demo_cache_dir: str | None
    demonstrations: list[Demonstrations] | None

    @property
    def inference(self) -> TaskInference: ...

    def make_single_env(self) -> gym.Env: ...

    def make_eval_envs(self, n: int) -> list[gym.Env]: ...


@dataclass
class AdaptationResult:
    """Result of adapting to one task.

    :param task: the task.
    :param returns: dense return of each rollout ``[R]``.
    :param successes: whether each rollout succeeded ``[R]``.
    :param latents: the ``z`` of each rollout ``[R, |z|]``.
    :param k_shot: index of the first successful rollout (``inf`` if none).
    :param lengths: steps of each rollout ``[R]``.
    :param demonstrated_task: the task the demonstrations showed (``task`` but under ``condition="altered"``).
    """

    task: Any
    returns: np.ndarray
    successes: np.ndarray
    latents: np.ndarray
    k_shot: float
    lengths: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    demonstrated_task: Any = None


def k_shot_of(successes: Sequence[bool]) -> float:
    """Index of the first ``True`` in ``successes``, ``inf`` if none."""
    hits = np.flatnonzero(np.asarray(successes, dtype=bool))
    return float(hits[0]) if len(hits) else float("inf")


def demos_from_expert(model: AdaptableModel, env: gym.Env, tasks: Sequence[Any], seed: int) -> list[Demonstrations]:
    """The demonstrations of ``tasks`` that adaptation generates when none are given: the model's ``n_demos`` per task
    from its expert, seeded apart from the training tasks' (``demo_seed + 7919 + seed``)."""
    return generate_demonstrations(
        env, tasks, model.n_demos, expert=model.expert, seed=model.demo_seed + 7919 + seed, cache_dir=model.demo_cache_dir
    )


def _episode_latent(
    policy: Any,
    context: tuple[th.Tensor, th.Tensor],
    schedule: str,
    exploring: bool,
    generator: th.Generator,
    std_scale: float,
) -> th.Tensor:
    """``z`` for one rollout from its context (the demonstrations' rows and the agent's own): the posterior mean, or a
    draw from the posterior with its std times ``std_scale`` (``"sample"``, or ``"explore"`` while ``exploring``)."""
    mu, var = policy.posterior(*context)
    if schedule == "sample" or (schedule in ("explore", "explore_keep") and exploring):
        return mu + std_scale * var.sqrt() * th.randn(mu.shape, generator=generator, device=policy.device)
    return mu


def adapt(
    model: AdaptableModel,
    task: Any,
    demos: Demonstrations | None = None,
    n_rollouts: int = 3,
    deterministic: bool | None = None,
    latent_schedule: str | None = None,
    env: gym.Env | None = None,
    seed: int | None = 0,
    frozen: bool = False,
    allow_task_mismatch: bool = False,
    condition: str = "exact",
    std_scale: float = 1.0,
    belief: str | None = None,
    particle_bank: tuple[th.Tensor, float] | None = None,
) -> AdaptationResult:
    """Adapt ``model`` to ``task`` (Algorithm 3): one trial of ``n_rollouts`` rollouts, all from the same start.

    :param model: a (trained) PERIL model.
    :param task: the task.
    :param demos: its demonstrations (``None``: generated with the model's expert unless the model uses no
        demonstration context, e.g. PEARL).
    :param n_rollouts: number ``R`` of rollouts.
    :param deterministic: act on the mean of the squashed Gaussian, or draw from it (``False``, as in training: in the
        contact families the mean action jams where the stochastic one slides in); ``None``: the model's option
        ``adaptation_actions`` (``"mean"`` or ``"sample"``).
    :param latent_schedule: ``"sample"`` (a fresh ``z ~ q(z|c)`` each rollout, Algorithm 3), ``"mean"``, ``"explore"``
        (the mean at the first rollout and once one succeeded, else sampled) or ``"explore_keep"`` (after a success
        the ``z`` that succeeded); ``None``: that of the model's ``task_inference``.
    :param env: a single env (default: a copy of the model's env).
    :param seed: seeds the start pose (every rollout of the trial resets with it) and the latent draws; ``None`` for
        unseeded.
    :param frozen: keep the context at the demonstrations (the ablation that measures what exploring adds).
    :param allow_task_mismatch: use ``demos`` even when they record another task (a deliberate mismatch); by default
        demonstrations of another task are refused.
    :param condition: what the demonstrations show, ``"exact"``, ``"altered"`` (``demos`` must be ``None``: they are
        recorded on the moved task) or ``"truncated"`` (:mod:`sb3_peril.meta_test_conditions`).
    :param std_scale: factor on the posterior's std in the latent draws (10 with ``frozen``: the ablation that tells
        inference from jitter).
    :param belief: ``"posterior"`` (the encoder's posterior of the context, drawn as ``latent_schedule`` says) or
        ``"particles"`` (:mod:`sb3_peril.peril.particle_belief`: candidate latents weighed by the reward decoder at
        every step, the policy acting on one until another is clearly more likely; needs a model trained with
        ``w_reward`` > 0 and its training tasks' demonstrations; ``latent_schedule`` and ``std_scale`` then play no
        part); ``None``: the model's option ``adaptation_belief``. With ``frozen`` the posterior's path, the
        ablation's, is taken either way.
    :param particle_bank: the candidate latents and their spacing (:func:`~sb3_peril.peril.particle_belief.latent_bank`
        of the training tasks' latents; ``None``: made here), so that many trials share one.
    :raises ValueError: for demonstrations of another task or env, or actions outside the action space (the model
        and the env are left as they were); for ``belief="particles"`` without a reward decoder or training
        demonstrations.
    """
    schedule = checked_schedule(model, n_rollouts, std_scale, condition, latent_schedule)
    particles = model_belief(model, belief) == "particles" and not frozen
    if particles and particle_bank is None:
        particle_bank = model_particle_bank(model)
    env = model.make_single_env() if env is None else env
    trial = new_trial(model, env, task, demos, seed, allow_task_mismatch, condition, particle_bank if particles else None)
    run_trials(model, [trial], int(n_rollouts), model_deterministic(model, deterministic), schedule, frozen, float(std_scale))
    return trial.result()


def model_deterministic(model: AdaptableModel, deterministic: bool | None) -> bool:
    """``deterministic``, or for ``None`` whether the model's option ``adaptation_actions`` is ``"mean"``."""
    if deterministic is None:
        return model.adaptation_actions == "mean"
    return bool(deterministic)


def checked_schedule(
    model: AdaptableModel, n_rollouts: int, std_scale: float, condition: str, latent_schedule: str | None
) -> str:
    """The trial's latent schedule, after checking the arguments of :func:`adapt` (``ValueError`` naming the bad one)."""
    if int(n_rollouts) != n_rollouts or n_rollouts < 1:
        raise ValueError(f"n_rollouts must be a positive integer, got {n_rollouts!r}")
    if not (isinstance(std_scale, (int, float)) and 0 < std_scale < np.inf):
        raise ValueError(f"std_scale must be a positive number, got {std_scale!r}")
    check_condition(condition)
    schedule = model.inference.latent_schedule if latent_schedule is None else latent_schedule
    return check_choice("latent_schedule", schedule, LATENT_SCHEDULES)


@dataclass
class Trial:
    """One adaptation trial under way in its own env: its prior context, the agent's own rows so far (the context
    update of Algorithm 3, line 5), its generator of latent draws and its rollouts' outcomes."""

    task: Any
    shown: Any
    env: gym.Env
    seed: int | None
    demo_rows: th.Tensor
    generator: th.Generator
    belief: ParticleBelief | None
    explore_rows: th.Tensor
    latent_of_success: th.Tensor
    rollouts: list[tuple[float, bool, np.ndarray, int]] = field(default_factory=list)  # return, success, z, length

    def solved(self) -> bool:
        return any(success for _, success, _, _ in self.rollouts)

    def result(self) -> AdaptationResult:
        returns, successes, latents, lengths = zip(*self.rollouts)
        return AdaptationResult(
            task=self.task,
            returns=np.asarray(returns),
            successes=np.asarray(successes, dtype=bool),
            latents=np.stack(latents),
            k_shot=k_shot_of(successes),
            lengths=np.asarray(lengths, dtype=np.int64),
            demonstrated_task=self.shown,
        )


def new_trial(
    model: AdaptableModel,
    env: gym.Env,
    task: Any,
    demos: Demonstrations | None,
    seed: int | None,
    allow_task_mismatch: bool,
    condition: str,
    particle_bank: tuple[th.Tensor, float] | None,
) -> Trial:
    """A trial of ``task`` in ``env`` (set to it), before its first rollout; with a ``particle_bank``, its belief is
    the particle belief."""
    policy = model.policy
    demo_rows, generator, shown = _start_trial(model, env, task, demos, seed, allow_task_mismatch, condition)
    belief = None
    if particle_bank is not None:
        assert policy.reward_decoder is not None
        with th.no_grad():
            mean, _ = policy.posterior(demo_rows)
        belief = ParticleBelief(mean, *particle_bank, policy.reward_decoder)
    latent_dim = policy.latent_dim
    return Trial(
        task, shown, env, seed, demo_rows, generator, belief, demo_rows[:0], th.zeros(latent_dim, device=policy.device)
    )


def run_trials(
    model: AdaptableModel,
    trials: Sequence[Trial],
    n_rollouts: int,
    deterministic: bool,
    schedule: str,
    frozen: bool,
    std_scale: float,
) -> None:
    """Run ``n_rollouts`` rollouts of every trial, side by side (rollout ``r`` of all of them at once, one forward
    pass of the policy a step), each trial choosing its ``z`` from its own context before each rollout."""
    policy = model.policy
    for r in range(n_rollouts):
        latents = []
        for trial in trials:
            solved = trial.solved()
            with th.no_grad():
                if trial.belief is not None:
                    z = trial.belief.most_likely()
                elif schedule == "explore_keep" and solved:
                    z = trial.latent_of_success  # act again on the belief that last succeeded
                else:
                    context = policy.cap_context(trial.demo_rows, trial.explore_rows)
                    z = _episode_latent(policy, context, schedule, r > 0 and not solved, trial.generator, std_scale)
            latents.append(z)
        for trial, z, (rows, total, success) in zip(trials, latents, _rollouts(model, trials, latents, deterministic, r)):
            if not frozen:  # context update c <- c U tau (Algorithm 3, line 5)
                trial.explore_rows = th.cat([trial.explore_rows, policy.as_context(rows)])
            trial.latent_of_success = z if success else trial.latent_of_success
            trial.rollouts.append((total, success, z.cpu().numpy(), len(rows)))


def _start_trial(
    model: AdaptableModel,
    env: gym.Env,
    task: Any,
    demos: Demonstrations | None,
    seed: int | None,
    allow_task_mismatch: bool = False,
    condition: str = "exact",
) -> tuple[th.Tensor, th.Generator, Any]:
    """Set ``env`` to ``task`` and the policy to evaluation; return the trial's prior context (``demos`` under
    ``condition``, checked first, generated when ``None``; empty without demo context), its generator of latent draws
    (seeded with ``seed``) and the task the demonstrations show (another under ``altered``, which is a deliberate
    mismatch)."""
    policy = model.policy
    shown = task
    if model.use_demo_context:
        base = 0 if seed is None else int(seed)
        demos, shown = trial_demonstrations(
            env, task, demos, condition, lambda shown_task: demos_from_expert(model, env, [shown_task], base)[0], base
        )
    demo_rows = _demonstration_context(model, env, task, demos, allow_task_mismatch or condition == "altered")
    policy.set_training_mode(False)
    generator = th.Generator(device=policy.device)
    if seed is not None:
        generator.manual_seed(int(seed))
    set_task(env, task)
    return demo_rows, generator, shown


def _demonstration_context(
    model: AdaptableModel, env: gym.Env, task: Any, demos: Demonstrations | None, allow_task_mismatch: bool = False
) -> th.Tensor:
    """The trial's prior context: ``demos`` (checked) as packed rows, empty without demo context."""
    policy = model.policy
    if demos is not None:
        check_demonstrations_for(demos, task, "demos", adaptation_env_id(model, env), env.action_space, allow_task_mismatch)
        demos.check(policy.obs_dim, policy.action_dim, name="demos")
    if demos is not None and model.use_demo_context:
        return policy.as_context(demos, name="demos")
    return th.zeros((0, policy.transition_dim), device=policy.device)


def model_belief(model: AdaptableModel, belief: str | None) -> str:
    """``belief`` checked, or for ``None`` the model's option ``adaptation_belief``."""
    return check_belief(model.adaptation_belief if belief is None else belief)


def model_particle_bank(model: AdaptableModel) -> tuple[th.Tensor, float]:
    """The particle belief's candidate latents and their spacing, from the model's training tasks' demonstrations
    (:func:`~sb3_peril.peril.particle_belief.latent_bank`).

    :raises ValueError: for a model without a reward decoder or without its training tasks' demonstrations.
    """
    if getattr(model.policy, "reward_decoder", None) is None:
        raise ValueError('belief="particles" needs a model trained with a reward decoder (w_reward > 0)')
    if not model.demonstrations:
        raise ValueError('belief="particles" needs the training tasks\' demonstrations (model.demonstrations)')
    means, _ = model.policy.demonstration_posteriors(model.demonstrations)  # one context per training task
    with th.no_grad():
        return latent_bank(th.as_tensor(means, dtype=th.float32, device=model.policy.device))


def _action_noise(seed: int | None, rollout: int, shape: tuple[int, int], device: th.device) -> th.Tensor:
    """The standard normal noise ``shape = [steps, |a|]`` of rollout ``rollout`` of a trial: from its own generator,
    seeded by ``(seed, rollout)`` (unseeded for ``seed=None``), so that the same trial run adapting and frozen draws
    the same noise and the two are compared pair by pair."""
    noise = th.Generator(device=device)
    if seed is None:
        noise.seed()
    else:
        noise.manual_seed(int(np.random.SeedSequence([int(seed), rollout]).generate_state(1)[0]))
    return th.randn(shape, generator=noise, device=device)


def _rollouts(
    model: AdaptableModel, trials: Sequence[Trial], latents: Sequence[th.Tensor], deterministic: bool, rollout: int
) -> list[tuple[np.ndarray, float, bool]]:
    """One episode of ``pi(a|o, z)`` in each trial's env from the trial's start (``reset(seed=seed)``), all stepped
    together: one forward pass of the policy over the trials still running at each step. For each trial: its
    transitions as context rows ``[T, 2|o| + |a| + 1]`` with their true sparse rewards, its dense return and whether
    it succeeded (``info["is_success"]`` at any step). With a particle belief, each row
    updates the trial's belief as soon as it is observed and its next step acts on the most likely latent."""
    policy = model.policy
    horizon = int(model.max_episode_steps or DEFAULT_EPISODE_LIMIT)
    z = th.stack(list(latents))
    noise = None
    if not deterministic:
        shape = (horizon, policy.action_dim)
        noise = th.stack([_action_noise(trial.seed, rollout, shape, policy.device) for trial in trials])
    obs = [trial.env.reset(seed=None if trial.seed is None else int(trial.seed))[0] for trial in trials]
    rows: list[list[np.ndarray]] = [[] for _ in trials]
    totals = [0.0] * len(trials)
    solved = [False] * len(trials)
    running = list(range(len(trials)))
    for step in range(horizon):
        if not running:
            break
        with th.no_grad():
            obs_t = th.as_tensor(np.stack([np.asarray(obs[i], dtype=np.float32) for i in running]), device=policy.device)
            mean, log_std = action_dist_params(policy.actor, policy.actor_input(obs_t, z[running]))
            if noise is not None:  # a draw of the squashed Gaussian, as SB3's actor makes it
                mean = mean + log_std.exp() * noise[running, step]
            actions = th.tanh(mean).cpu().numpy()
        still_running = []
        for i, scaled in zip(running, actions):
            next_obs, reward, terminated, truncated, info = trials[i].env.step(policy.unscale_action(scaled))
            solved[i] = solved[i] or is_success(info)
            row = np.concatenate(
                [np.asarray(obs[i], dtype=np.float32), scaled, [sparse_reward(info)], np.asarray(next_obs, dtype=np.float32)]
            )
            rows[i].append(row)
            belief = trials[i].belief
            if belief is not None:
                belief.observe(th.as_tensor(row, dtype=th.float32, device=policy.device).unsqueeze(0))
                z[i] = belief.most_likely()
            totals[i] += float(reward)
            obs[i] = next_obs
            if not (terminated or truncated):
                still_running.append(i)
        running = still_running
    return [(np.stack(r), total, done) for r, total, done in zip(rows, totals, solved)]


def adaptation_env_id(model: Any, env: gym.Env) -> str | None:
    """The id of the env adaptation runs on: its spec's, else the model's."""
    return env_id_of(env) or getattr(model, "env_id", None)
