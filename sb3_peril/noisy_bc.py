"""Noisy-BC, the paper's imitation baseline: behaviour cloning of a test task's demonstrations, with noise.

For each task, a deterministic MLP policy ``o -> a`` (tanh output, rescaled to the action space) is fitted by mean
squared error on the task's ``k`` demonstrations, whose observations are perturbed with Gaussian noise of
``noise_fraction`` (0.0406) of the spread of the initial observations of the env (estimated from ``n_spread_resets``
resets on the task). It has no task inference: each rollout starts afresh (``deterministic=False`` adds action noise
of the same size), so its K-shot measures how far cloning alone goes. ``evaluate_tasks`` fits the policies of all its
trials in one batched pass (:meth:`NoisyBC.fit_many`), each the same as it would be alone.

The defaults (noise 0.0406, learning rate 1.04e-3, 2000 steps) are the choice of its tuning search
(``benchmarks/tune.py``), given the same number of trials on validation tasks as every other method's so that the
baseline is compared at its best, not at settings searched less than PERIL's; they solve many more validation trials
than the values it had before (:data:`UNTUNED`: noise 0.2, learning rate 1e-3, 500 steps).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn

from sb3_peril.demonstration_checks import check_actions, check_demonstrations_for, env_id_of
from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
from sb3_peril.meta_test_conditions import check_condition, trial_demonstrations
from sb3_peril.peril.adaptation import AdaptationResult, k_shot_of
from sb3_peril.peril.evaluation import demonstrations_per_task, summarize
from sb3_peril.task_interface import episode_limit, is_success, set_task

#: the settings Noisy-BC had before its tuning search, the search's starting point (its configuration 0)
UNTUNED: dict[str, Any] = {"noise_fraction": 0.2, "learning_rate": 1e-3, "n_steps": 500}


class NoisyBC:
    """Noisy behaviour cloning, with the same ``adapt`` / ``evaluate_tasks`` interface as :class:`~sb3_peril.PERIL`.

    :param env: a single env (an id or a ``gym.Env``) with ``set_task``.
    :param n_demos: ``k`` demonstrations per task.
    :param noise_fraction: std of the observation noise, as a fraction of the initial-observation spread.
    :param n_steps: gradient steps of each fit.
    :param batch_size: batch size of the fit.
    :param net_arch: hidden layers of the policy.
    :param learning_rate: Adam learning rate.
    :param expert: expert for generated demonstrations (see :func:`~sb3_peril.demonstrations.generate_demonstrations`).
    :param demo_seed: seed of generated demonstrations.
    :param n_spread_resets: resets used to estimate the initial-observation spread.
    :param seed: seed of the fits.
    :param device: torch device.
    """

    def __init__(
        self,
        env: gym.Env | str,
        n_demos: int = 3,
        noise_fraction: float = 0.0406,
        n_steps: int = 2000,
        batch_size: int = 64,
        net_arch: Sequence[int] = (64, 64),
        learning_rate: float = 1.04e-3,
        expert: Any = None,
        demo_seed: int = 0,
        n_spread_resets: int = 20,
        seed: int = 0,
        device: str | th.device = "cpu",
    ) -> None:
        if isinstance(env, str):
            import peril_envs  # noqa: F401

            env = gym.make(env)
        if not isinstance(env.observation_space, gym.spaces.Box) or not isinstance(env.action_space, gym.spaces.Box):
            raise TypeError(
                f"env: NoisyBC needs Box observation and action spaces, got {env.observation_space}, {env.action_space}"
            )
        if noise_fraction < 0:
            raise ValueError(f"noise_fraction must be >= 0, got {noise_fraction}")
        self.env = env
        self.n_demos = int(n_demos)
        self.noise_fraction = float(noise_fraction)
        self.n_steps = int(n_steps)
        self.batch_size = int(batch_size)
        self.net_arch = list(net_arch)
        self.learning_rate = float(learning_rate)
        self.expert = expert
        self.demo_seed = int(demo_seed)
        self.n_spread_resets = int(n_spread_resets)
        self.seed = int(seed)
        self.device = th.device(device)
        self.use_demo_context = True
        spec = getattr(env, "spec", None)
        self.max_episode_steps = episode_limit(spec)

    def _initial_spread(self, task: Any, seed: int) -> np.ndarray:
        set_task(self.env, task)
        starts = np.stack([self.env.reset(seed=seed + 10_000 + i)[0] for i in range(self.n_spread_resets)])
        return starts.std(axis=0) + 1e-6

    def fit(self, demos: Demonstrations, spread: np.ndarray, seed: int = 0) -> nn.Module:
        """Fit a policy to ``demos`` with observation noise ``noise_fraction * spread``: :meth:`fit_many` of one.

        :param demos: the demonstrations to clone.
        :param spread: the spread of the initial observations (the noise's scale).
        :param seed: seed of the fit.
        :raises ValueError: for demonstrations of the wrong widths or with actions outside the action space.
        """
        return self.fit_many([demos], [spread], [seed])[0]

    def fit_many(
        self, demos: Sequence[Demonstrations], spreads: Sequence[np.ndarray], seeds: Sequence[int]
    ) -> list[nn.Module]:
        """Fit one policy per ``(demos, spread, seed)``, all in one batched pass: each step of the fit updates every
        policy at once (their weights stacked, ``[policies, in, out]``; Adam is elementwise, so they train as they would
        apart). Each policy draws its initial weights, batches and noise from its own seed, so it is the same whatever
        it is fitted with.

        :param demos: the demonstrations each policy clones.
        :param spreads: the spread of the initial observations for each (the noise's scale).
        :param seeds: the seed of each fit.
        :raises ValueError: for demonstrations of the wrong widths or with actions outside the action space, or lists
            of different lengths.
        """
        if not len(demos) == len(spreads) == len(seeds):
            raise ValueError(
                f"demos, spreads and seeds must have one entry per fit, got {len(demos)}, {len(spreads)}, {len(seeds)}"
            )
        obs_dim, action_dim = self.env.observation_space.shape[0], self.env.action_space.shape[0]  # type: ignore[index]
        low, high = self.env.action_space.low, self.env.action_space.high  # type: ignore[attr-defined]
        for d in demos:
            d.check(obs_dim, action_dim, name="demos")
            check_actions(d, low, high, "demos")
        nets = []
        for seed in seeds:
            th.manual_seed(int(seed))
            nets.append(nn.Sequential(*create_mlp(obs_dim, action_dim, self.net_arch, nn.ReLU), nn.Tanh()).to(self.device))
        stacked = _StackedMLP(nets)
        optimizer = th.optim.Adam(stacked.parameters(), lr=self.learning_rate)
        obs = [np.concatenate([o for o, _, _, _ in d.trajectories()]) for d in demos]
        actions = [np.concatenate([2.0 * (a - low) / (high - low) - 1.0 for _, a, _, _ in d.trajectories()]) for d in demos]
        lengths = [len(o) for o in obs]
        n, longest = len(demos), max(lengths)
        obs_t = th.zeros((n, longest, obs_dim), dtype=th.float32, device=self.device)
        actions_t = th.zeros((n, longest, action_dim), dtype=th.float32, device=self.device)
        for i, (o, a) in enumerate(zip(obs, actions)):
            obs_t[i, : len(o)] = th.as_tensor(o, dtype=th.float32, device=self.device)
            actions_t[i, : len(a)] = th.as_tensor(a, dtype=th.float32, device=self.device)
        noise = th.as_tensor(
            np.stack([self.noise_fraction * np.asarray(sp, dtype=np.float64) for sp in spreads]), dtype=th.float32
        ).to(self.device)[:, None, :]
        generators = [th.Generator(device=self.device).manual_seed(int(seed)) for seed in seeds]
        rows = th.arange(n, device=self.device)[:, None]
        for first in range(0, self.n_steps, _DRAW_CHUNK):
            count = min(_DRAW_CHUNK, self.n_steps - first)
            # each fit's draws for the next steps from its own generator, one call per fit and chunk
            idx = th.stack(
                [
                    th.randint(0, length, (count, self.batch_size), generator=g, device=self.device)
                    for length, g in zip(lengths, generators)
                ]
            )
            eps = th.stack([th.randn((count, self.batch_size, obs_dim), generator=g, device=self.device) for g in generators])
            for step in range(count):
                batch = idx[:, step]  # [fits, batch]
                noisy = obs_t[rows, batch] + noise * eps[:, step]
                loss = (stacked(noisy) - actions_t[rows, batch]).pow(2).mean(dim=(1, 2)).sum()  # each fit's own MSE
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
        return stacked.unstack(nets)

    def _trial(
        self, task: Any, demos: Demonstrations | None, seed: int | None, allow_task_mismatch: bool, condition: str
    ) -> tuple[Demonstrations, Any, np.ndarray, int]:
        """A trial's demonstrations under ``condition`` (checked), the task they show, the spread and the base seed."""
        env, base = self.env, 0 if seed is None else int(seed)
        if demos is not None:
            check_demonstrations_for(demos, task, "demos", env_id_of(env), env.action_space, allow_task_mismatch)
        demos, shown = trial_demonstrations(
            env,
            task,
            demos,
            condition,
            lambda shown_task: generate_demonstrations(
                env, [shown_task], self.n_demos, expert=self.expert, seed=self.demo_seed + 7919 + base
            )[0],
            base,
        )
        return demos, shown, self._initial_spread(task, base), base

    def _roll(
        self,
        net: nn.Module,
        task: Any,
        shown: Any,
        n_rollouts: int,
        deterministic: bool,
        env: gym.Env,
        seed: int | None,
    ) -> AdaptationResult:
        """The trial's ``n_rollouts`` rollouts of the fitted ``net`` from the same start (no adaptation between them)."""
        base = 0 if seed is None else int(seed)
        set_task(env, task)
        low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]
        rng = np.random.default_rng(base)
        returns, successes, lengths = [], [], []
        for _r in range(int(n_rollouts)):
            obs, _ = env.reset(seed=None if seed is None else base)  # every rollout of a trial from the same start
            total, solved, steps = 0.0, False, 0
            for _ in range(self.max_episode_steps):
                with th.no_grad():
                    action = net(th.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)).cpu().numpy()
                if not deterministic:
                    action = np.clip(action + rng.normal(0.0, self.noise_fraction, size=action.shape), -1.0, 1.0)
                obs, reward, terminated, truncated, info = env.step(low + (action + 1.0) * 0.5 * (high - low))
                total += float(reward)
                solved = solved or is_success(info)
                steps += 1
                if terminated or truncated:
                    break
            returns.append(total)
            successes.append(solved)
            lengths.append(steps)
        return AdaptationResult(
            task=task,
            returns=np.asarray(returns),
            successes=np.asarray(successes, dtype=bool),
            latents=np.zeros((int(n_rollouts), 0), dtype=np.float32),
            k_shot=k_shot_of(successes),
            lengths=np.asarray(lengths, dtype=np.int64),
            demonstrated_task=shown,
        )

    def adapt(
        self,
        task: Any,
        demos: Demonstrations | None = None,
        n_rollouts: int = 3,
        deterministic: bool = True,
        env: gym.Env | None = None,
        seed: int | None = 0,
        allow_task_mismatch: bool = False,
        condition: str = "exact",
    ) -> AdaptationResult:
        """Fit on the task's demonstrations, then roll out ``n_rollouts`` times (no adaptation between rollouts).

        :param task: the task.
        :param demos: its demonstrations (``None``: generated with the expert).
        :param n_rollouts: number of rollouts.
        :param deterministic: act without action noise.
        :param env: a single env (default: this one's).
        :param seed: seeds the start pose, the fit and the action noise.
        :param allow_task_mismatch: fit demonstrations that record another task (a deliberate mismatch).
        :param condition: what the demonstrations show, as
            :func:`sb3_peril.peril.adaptation.adapt` (``"altered"`` records them on the moved task: ``demos`` ``None``).
        :raises ValueError: for demonstrations of another task or env, or actions outside the action space.
        """
        if int(n_rollouts) != n_rollouts or n_rollouts < 1:
            raise ValueError(f"n_rollouts must be a positive integer, got {n_rollouts!r}")
        check_condition(condition, demos)
        shown_demos, shown, spread, base = self._trial(task, demos, seed, allow_task_mismatch, condition)
        net = self.fit(shown_demos, spread, seed=self.seed + base)
        return self._roll(net, task, shown, n_rollouts, deterministic, self.env if env is None else env, seed)

    def evaluate_tasks(
        self,
        tasks: Sequence[Any],
        demos: Sequence[Demonstrations] | dict[Any, Demonstrations] | None = None,
        n_rollouts: int = 10,
        deterministic: bool = False,
        seed: int = 0,
        n_trials: int = 1,
        allow_task_mismatch: bool = False,
        condition: str = "exact",
    ) -> dict[str, Any]:
        """K-shot metrics over ``n_trials`` trials per task, seeded as :func:`sb3_peril.peril.evaluation.evaluate_tasks`
        (see :func:`sb3_peril.peril.evaluation.summarize`). Every trial's policy is fitted in one batched pass
        (:meth:`fit_many`), each the same as :meth:`adapt` fits it alone.

        :param tasks: the tasks.
        :param demos: one ``Demonstrations`` per task (a list in order or a dict by task); ``None`` generates them.
        :param n_rollouts: rollouts per trial.
        :param deterministic: act without action noise.
        :param seed: base seed of the trials.
        :param n_trials: trials per task.
        :param allow_task_mismatch: use demonstrations that record other tasks (a deliberate mismatch).
        :param condition: the meta-test condition (:mod:`sb3_peril.meta_test_conditions`), recorded in the summary;
            ``demos`` must be ``None`` with ``"altered"``.
        :raises ValueError: before any fit, for demonstrations of another task or env (a list in another order too).
        """
        tasks = list(tasks)
        check_condition(condition, demos)
        checked = demonstrations_per_task(tasks, demos, self.env, env_id_of(self.env), allow_task_mismatch)
        if int(n_trials) != n_trials or n_trials < 1:
            raise ValueError(f"n_trials must be a positive integer, got {n_trials!r}")
        if int(n_rollouts) != n_rollouts or n_rollouts < 1:
            raise ValueError(f"n_rollouts must be a positive integer, got {n_rollouts!r}")
        trials = [
            (task, seed + 100 * i + trial, None if checked is None else checked[i])
            for i, task in enumerate(tasks)
            for trial in range(int(n_trials))
        ]
        prepared = [self._trial(task, d, trial_seed, allow_task_mismatch, condition) for task, trial_seed, d in trials]
        nets = self.fit_many([p[0] for p in prepared], [p[2] for p in prepared], [self.seed + p[3] for p in prepared])
        results = [
            self._roll(net, task, p[1], n_rollouts, deterministic, self.env, trial_seed)
            for net, p, (task, trial_seed, _) in zip(nets, prepared, trials)
        ]
        summary = summarize(results)
        summary["n_tasks"] = len(tasks)
        summary["condition"] = condition
        return summary


#: steps of a fit whose batches and noise each fit draws at once (one call of its generator per chunk)
_DRAW_CHUNK = 250


class _StackedMLP(nn.Module):
    """Policies of the same shape (``Linear`` / ``ReLU`` layers, ``Tanh`` output) stacked into one batched MLP:
    ``[policies, rows, in] -> [policies, rows, out]``, their weights ``[policies, in, out]``, initialised from ``nets``.

    :param nets: the policies (``create_mlp`` layers and a final ``Tanh``).
    """

    def __init__(self, nets: Sequence[nn.Sequential]) -> None:
        super().__init__()
        layers = [[m for m in net if isinstance(m, nn.Linear)] for net in nets]
        self.weights = nn.ParameterList(
            nn.Parameter(th.stack([ls[j].weight.detach().t() for ls in layers])) for j in range(len(layers[0]))
        )
        self.biases = nn.ParameterList(
            nn.Parameter(th.stack([ls[j].bias.detach() for ls in layers])[:, None, :]) for j in range(len(layers[0]))
        )

    def forward(self, x: th.Tensor) -> th.Tensor:
        last = len(self.weights) - 1
        for j, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = th.baddbmm(b, x, w)
            x = th.relu(x) if j < last else th.tanh(x)
        return x

    def unstack(self, nets: Sequence[nn.Sequential]) -> list[nn.Module]:
        """``nets`` with the fitted weights written back, each in evaluation mode."""
        with th.no_grad():
            for i, net in enumerate(nets):
                for j, layer in enumerate(m for m in net if isinstance(m, nn.Linear)):
                    layer.weight.copy_(self.weights[j][i].t())
                    layer.bias.copy_(self.biases[j][i, 0])
        return [net.eval() for net in nets]
