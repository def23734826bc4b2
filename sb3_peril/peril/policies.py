"""PERIL's policy: SAC's actor and twin critics conditioned on a latent task belief ``z``, plus the context encoder
``q_phi(z|c)`` and the belief module ``d_lambda(b|z)``, so that ``save``/``load`` keep all of them.

- actor ``pi_theta(a|o, z)``: ``[o, z] -> 256 -> 256 -> (mean, log_std)``, tanh-squashed (A.4 swaps actor and critic sizes);
- critics ``Q_theta(o, a, z)``: SB3's twin ``[o, a, z] -> 256 -> 256 -> 1`` with target copies;
- encoder (:class:`~sb3_peril.peril.context_encoder.ContextEncoder`) and belief module
  (:class:`~sb3_peril.peril.belief.BeliefModule`) share one optimiser, ``encoder_optimizer``.

Networks are built on the augmented observation space ``Box(|o| + |z|)``: callers concatenate ``[obs, z]``.

``predict(obs, state, episode_start)`` carries the task context in ``state`` (one row per env, see
:meth:`PERILPolicy.initial_state`) and draws ``z`` from its posterior at each episode start (Algorithm 3).
``predict`` does not see rewards, so it never adds a transition to the context: :meth:`PERILPolicy.observe` does,
with the true sparse reward, and :meth:`PERIL.adapt <sb3_peril.peril.peril.PERIL.adapt>` runs that loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.sac.policies import SACPolicy
from torch import nn

from sb3_peril.peril.belief import BeliefModule
from sb3_peril.peril.context_encoder import make_encoder
from sb3_peril.peril.context_rows import joins_context, thinned_rows
from sb3_peril.peril.precision import MixedPrecisionMLP, check_precision
from sb3_peril.peril.presets import ENCODER_TYPES, check_choice
from sb3_peril.peril.reward_decoder import RewardDecoder


def _checked_spaces(
    observation_space: spaces.Space, action_space: spaces.Space, use_sde: bool, latent_dim: int
) -> tuple[spaces.Box, spaces.Box]:
    """The spaces, checked for what :class:`PERILPolicy` needs: 1-D Boxes, no gSDE, a positive integer ``latent_dim``."""
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise TypeError(f"PERILPolicy needs a 1-D Box observation space, got {observation_space}")
    if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
        raise TypeError(f"PERILPolicy needs a 1-D Box action space, got {action_space}")
    if use_sde:
        raise ValueError("PERILPolicy: use_sde=True is not supported")
    if int(latent_dim) != latent_dim or latent_dim < 1:
        raise ValueError(f"latent_dim must be a positive integer, got {latent_dim!r}")
    return observation_space, action_space


def _augmented_space(observation_space: spaces.Box, latent_dim: int) -> spaces.Box:
    """The space of ``[obs, z]``, the input of the actor and the critics: the observation's bounds, then unbounded
    latent entries."""
    low = np.concatenate([observation_space.low, np.full(latent_dim, -np.inf)]).astype(np.float32)
    high = np.concatenate([observation_space.high, np.full(latent_dim, np.inf)]).astype(np.float32)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def _checked_demo_rows(max_context_size: int, max_demo_rows: int | None) -> int:
    """The most demonstration rows of a context: ``max_demo_rows`` (``None``: all ``max_context_size`` rows), at most
    ``max_context_size``; a ``ValueError`` unless it is positive."""
    rows = min(max_context_size, max_context_size if max_demo_rows is None else int(max_demo_rows))
    if rows < 1:
        raise ValueError(f"max_demo_rows must be a positive integer or None, got {max_demo_rows!r}")
    return rows


class PERILPolicy(SACPolicy):
    """Policy class of PERIL: SAC actor and critics on ``[obs, z]``, with the context encoder and the belief module.

    :param observation_space: observation space (a 1-D ``Box``).
    :param action_space: action space (a ``Box``).
    :param lr_schedule: learning rate schedule (every optimiser uses it).
    :param net_arch: actor/critic hidden layers (default ``[256, 256]``).
    :param activation_fn: activation function.
    :param latent_dim: size ``|z|`` of the latent task belief.
    :param encoder_feature_dim: size ``d`` of the encoder's per-transition features.
    :param encoder_arch: hidden layers of the per-transition encoder MLP.
    :param factor_arch: hidden layers of the encoder's factor MLP.
    :param descriptor_dim: size ``|b|`` of the task descriptor the belief module predicts.
    :param belief_arch: hidden layers of the belief module.
    :param max_context_size: transitions a context holds before only rewarded ones join it (demonstrations first,
        then the agent's own in their order, :func:`~sb3_peril.peril.context_rows.joins_context`).
    :param max_demo_rows: most demonstration rows in a context (``None``: ``max_context_size``); beyond it the
        demonstrations' rows are thinned to evenly spaced ones, the last kept (:func:`thinned_rows`).
    :param encoder_precision: arithmetic of the encoder's MLPs, ``"float32"``, ``"bfloat16"`` or ``"auto"`` (see
        :mod:`sb3_peril.peril.context_encoder`).
    :param network_precision: arithmetic of the actor's and the critics' hidden layers, ``"float32"``, ``"bfloat16"``
        or ``"auto"`` (:mod:`sb3_peril.peril.precision`); their output layers, the actor's mean and log-std and the
        critics' Q-values, stay float32.
    :param encoder_type: ``"product"`` (the paper's product of Gaussians) or ``"pooled"`` (pooled evidence that tells
        demonstrations from the agent's own rows, see :mod:`sb3_peril.peril.context_encoder`).
    :param reward_decoder: also build the reward decoder ``p_psi(r | o, a, o', z)``
        (:class:`~sb3_peril.peril.reward_decoder.RewardDecoder`, trained with ``w_reward`` > 0; in the encoder
        optimiser), which the particle belief of meta-test adaptation needs.
    :param use_sde: must be False (not supported).
    :param log_std_init: initial log std of the actor.
    :param use_expln: see SAC.
    :param clip_mean: see SAC.
    :param features_extractor_class: features extractor (applied to ``[obs, z]``).
    :param features_extractor_kwargs: its keyword arguments.
    :param normalize_images: unused (no images), kept for SB3 compatibility.
    :param optimizer_class: optimiser class.
    :param optimizer_kwargs: optimiser keyword arguments (without the learning rate).
    :param n_critics: number of critics.
    :param share_features_extractor: see SAC.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        latent_dim: int = 8,
        encoder_feature_dim: int = 64,
        encoder_arch: list[int] | None = None,
        factor_arch: list[int] | None = None,
        descriptor_dim: int = 2,
        belief_arch: list[int] | None = None,
        max_context_size: int = 256,
        max_demo_rows: int | None = None,
        encoder_precision: str = "float32",
        network_precision: str = "float32",
        encoder_type: str = "product",
        reward_decoder: bool = False,
        use_sde: bool = False,
        log_std_init: float = -3,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
    ) -> None:
        observation_space, action_space = _checked_spaces(observation_space, action_space, use_sde, latent_dim)
        self.latent_dim, self.descriptor_dim = int(latent_dim), int(descriptor_dim)
        self.encoder_feature_dim, self.max_context_size = int(encoder_feature_dim), int(max_context_size)
        self.encoder_arch, self.factor_arch, self.belief_arch = encoder_arch, factor_arch, belief_arch
        self.max_demo_rows = _checked_demo_rows(self.max_context_size, max_demo_rows)
        self.encoder_precision = check_precision(encoder_precision, "encoder_precision")
        self.network_precision = check_precision(network_precision, "network_precision")
        self.encoder_type = check_choice("encoder_type", encoder_type, ENCODER_TYPES)
        self.use_reward_decoder = bool(reward_decoder)
        self.obs_dim, self.action_dim = int(observation_space.shape[0]), int(action_space.shape[0])
        self.augmented_observation_space = _augmented_space(observation_space, self.latent_dim)
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            use_sde=use_sde,
            log_std_init=log_std_init,
            use_expln=use_expln,
            clip_mean=clip_mean,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            n_critics=n_critics,
            share_features_extractor=share_features_extractor,
        )

    # ------------------------------------------------------------------ build
    def make_features_extractor(self) -> BaseFeaturesExtractor:
        """Features extractor on ``[obs, z]``."""
        return self.features_extractor_class(self.augmented_observation_space, **self.features_extractor_kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        for kwargs in (self.actor_kwargs, self.critic_kwargs):
            kwargs["observation_space"] = self.augmented_observation_space
        super()._build(lr_schedule)
        if self.network_precision != "float32":
            self._mixed_precision_networks()
        self.encoder = make_encoder(
            self.encoder_type,
            self.obs_dim,
            self.action_dim,
            latent_dim=self.latent_dim,
            feature_dim=self.encoder_feature_dim,
            transition_arch=self.encoder_arch,
            factor_arch=self.factor_arch,
            activation_fn=self.activation_fn,
            precision=self.encoder_precision,
        ).to(self.device)
        self.belief = BeliefModule(self.latent_dim, self.descriptor_dim, self.belief_arch, self.activation_fn).to(self.device)
        self.reward_decoder: RewardDecoder | None = None
        if self.use_reward_decoder:  # initialised aside from the global generator, which the actor and critics drew from
            with th.random.fork_rng(devices=[]):
                self.reward_decoder = RewardDecoder(self.obs_dim, self.action_dim, self.latent_dim, None, self.activation_fn)
            self.reward_decoder.to(self.device)
        decoder = [] if self.reward_decoder is None else list(self.reward_decoder.parameters())
        # encoder step: L_critic + w_kl L_KL + w_mi L_info + w_aux L_aux reaches phi (and lambda through L_aux), and
        # w_reward L_reward the reward decoder psi
        self.encoder_optimizer = self.optimizer_class(
            [*self.encoder.parameters(), *self.belief.parameters(), *decoder],
            lr=lr_schedule(1),  # type: ignore[call-arg]
            **self.optimizer_kwargs,
        )

    def _mixed_precision_networks(self) -> None:
        """Run the actor's and the critics' hidden layers at ``network_precision``: the same layers, with the same
        parameters (the optimisers' and the state dict's), in a :class:`MixedPrecisionMLP`."""
        self.actor.latent_pi = MixedPrecisionMLP(list(self.actor.latent_pi.children()), self.network_precision)
        for critic in (self.critic, self.critic_target):
            for idx, q_net in enumerate(critic.q_networks):
                # the output layer, the Q-value, in float32
                mixed = MixedPrecisionMLP(list(q_net.children()), self.network_precision, n_float32=1)
                critic.q_networks[idx] = mixed
                critic.add_module(f"qf{idx}", mixed)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            {
                "latent_dim": self.latent_dim,
                "encoder_feature_dim": self.encoder_feature_dim,
                "encoder_arch": self.encoder_arch,
                "factor_arch": self.factor_arch,
                "descriptor_dim": self.descriptor_dim,
                "belief_arch": self.belief_arch,
                "max_context_size": self.max_context_size,
                "max_demo_rows": self.max_demo_rows,
                "encoder_precision": self.encoder_precision,
                "network_precision": self.network_precision,
                "encoder_type": self.encoder_type,
                "reward_decoder": self.use_reward_decoder,
                "share_features_extractor": self.share_features_extractor,
            }
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        super().set_training_mode(mode)
        self.encoder.train(mode)
        self.belief.train(mode)
        if self.reward_decoder is not None:
            self.reward_decoder.train(mode)

    # --------------------------------------------------------------- helpers
    @property
    def transition_dim(self) -> int:
        """Width of one context transition ``(o, a, r_sparse, o')``."""
        return self.encoder.transition_dim

    @staticmethod
    def actor_input(obs: th.Tensor, z: th.Tensor) -> th.Tensor:
        """``[obs, z]`` (``z`` broadcast over leading dimensions of ``obs`` when it has fewer)."""
        if z.shape[:-1] != obs.shape[:-1]:
            z = z.expand(*obs.shape[:-1], z.shape[-1])
        return th.cat([obs, z], dim=-1)

    def as_context(self, context: Any, name: str = "context") -> th.Tensor:
        """A context given as packed rows ``[n, width]`` (array/tensor) or a ``Demonstrations`` -> tensor on device.

        :raises ValueError: naming ``name`` when the width is wrong.
        """
        if context is None:
            return th.zeros((0, self.transition_dim), device=self.device)
        if hasattr(context, "trajectories") and callable(context.trajectories):
            context = np.concatenate(self.demonstration_rows(context))
        tensor = th.as_tensor(np.asarray(context, dtype=np.float32), device=self.device)
        if tensor.dim() != 2 or tensor.shape[1] != self.transition_dim:
            raise ValueError(
                f"{name} must be packed transitions (o, a, r_sparse, o') of shape [n, {self.transition_dim}] "
                f"(|o|={self.obs_dim}, |a|={self.action_dim}), got shape {tuple(tensor.shape)}"
            )
        return tensor

    def demonstration_rows(self, demos: Any) -> list[np.ndarray]:
        """Each trajectory of a ``Demonstrations`` as packed rows ``(o, a, r_sparse, o')`` (float32), its actions in
        the policy's [-1, 1] scale, as the buffers store them."""
        return [
            np.concatenate([o, self.scale_action(a), np.asarray(r)[:, None], o2], axis=1, dtype=np.float32)
            for o, a, r, o2 in demos.trajectories()
        ]

    def cap_context(self, demo_rows: th.Tensor, explore_rows: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The context kept, as its demonstration rows and its own rows: the demonstration rows (thinned to
        ``max_demo_rows``, :func:`thinned_rows`), then the exploration rows in their order while the context holds
        fewer than ``max_context_size`` rows, and every rewarded one after that (:func:`joins_context`, the rule of
        :meth:`observe`)."""
        demo_index, kept = self.capped_rows(len(demo_rows), explore_rows)
        return demo_rows[demo_index], explore_rows[kept]

    def capped_rows(self, n_demo: int, explore_rows: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Which rows :meth:`cap_context` keeps: the indices of the demonstration rows, and those of the exploration
        rows in the order they are kept."""
        demo_index = thinned_rows(n_demo, self.max_demo_rows, explore_rows.device)
        index = th.arange(len(explore_rows), device=explore_rows.device)
        room = max(self.max_context_size - len(demo_index), 0)
        rows_held = len(demo_index) + index.clamp_max(room)  # every row joins until the context is full
        rewarded = explore_rows[:, self.obs_dim + self.action_dim] > 0
        return demo_index, index[joins_context(rows_held, rewarded, self.max_context_size)]

    def posterior(self, context: th.Tensor, own_rows: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor]:
        """Posterior mean and variance ``[|z|]`` of one context: ``context`` ``[n, width]`` the demonstrations' rows,
        ``own_rows`` the agent's own (the prior when both are empty)."""
        if own_rows is None or len(own_rows) == 0:
            mu, var = self.encoder(context.unsqueeze(0))
            return mu[0], var[0]
        rows = th.cat([context, own_rows]).unsqueeze(0)
        own = th.arange(rows.shape[1], device=rows.device) >= len(context)
        mu, var = self.encoder(rows, own=own.unsqueeze(0))
        return mu[0], var[0]

    def demonstration_posteriors(self, demos: Any) -> tuple[np.ndarray, np.ndarray]:
        """Posterior means and standard deviations ``[n, |z|]`` of each of ``n`` contexts (``Demonstrations`` or packed
        rows), e.g. to see how far apart the encoder puts tasks."""
        means, stds = [], []
        with th.no_grad():
            for context in demos:
                mu, var = self.posterior(self.as_context(context))
                means.append(mu.cpu().numpy())
                stds.append(var.sqrt().cpu().numpy())
        return np.stack(means), np.stack(stds)

    # ------------------------------------------------------- predict (state)
    @property
    def state_dim(self) -> int:
        """Width of one row of the ``predict`` state: ``z``, the context's pooled statistics
        (:meth:`ContextEncoder.pool`), ``z_set``."""
        return self.latent_dim + self.encoder.statistics_dim + 1

    def initial_state(self, n_envs: int = 1, context: Any = None) -> np.ndarray:
        """A ``predict`` state for ``n_envs`` envs whose posterior starts from ``context`` (demonstrations).

        :param n_envs: number of envs.
        :param context: packed transitions ``[n, width]``, a ``Demonstrations``, or ``None`` (the prior).
        """
        rows = self.as_context(context)
        state = np.zeros((n_envs, self.state_dim), dtype=np.float32)
        if len(rows):
            with th.no_grad():
                kept = rows[thinned_rows(len(rows), self.max_demo_rows, rows.device)]
                pooled = self.encoder.pool(self.encoder.row_statistics(kept, own=False))
            state[:, self.latent_dim : -1] = pooled.cpu().numpy()
        return state

    def _check_state(self, state: Any, n_envs: int) -> np.ndarray:
        state_array = np.array(state[0] if isinstance(state, tuple) else state, dtype=np.float32)
        if state_array.ndim == 1:
            state_array = state_array[None]
        if state_array.shape != (n_envs, self.state_dim):
            raise ValueError(
                f"state must be an array of shape [{n_envs}, {self.state_dim}] (from PERILPolicy.initial_state or "
                f"a previous predict), got shape {state_array.shape}"
            )
        return state_array

    def observe(
        self,
        state: np.ndarray,
        observation: np.ndarray,
        action: np.ndarray,
        sparse_reward: np.ndarray | float,
        next_observation: np.ndarray,
    ) -> np.ndarray:
        """The ``predict`` state with one transition per env added to its context (Algorithm 3, line 5).

        ``predict`` never adds a transition itself, since it does not see the reward: call this after each
        ``env.step`` with the true sparse reward (``info["sparse_reward"]``) to adapt online. Once a context holds
        ``max_context_size`` transitions, only transitions with a sparse reward join it (a success is never lost): the
        rule of :meth:`cap_context`, so that a ``predict`` / ``observe`` loop infers what ``adapt`` infers.

        :param state: ``[n_envs, state_dim]`` from :meth:`initial_state` or :meth:`predict`.
        :param observation: the observations the actions were taken in ``[n_envs, |o|]`` (or ``[|o|]``).
        :param action: the actions, in the env's units, as ``predict`` returned them.
        :param sparse_reward: the sparse rewards ``[n_envs]`` (or a scalar for one env).
        :param next_observation: the observations after the step (before any auto-reset: with an SB3 VecEnv, take
            ``info["terminal_observation"]`` where an episode ended).
        :raises ValueError: naming the argument of the wrong width or count, a sparse reward that is not 0 or 1, or a
            value that is not finite (``state`` is left as it was).
        """
        obs = self._observed("observation", observation, self.obs_dim, "|o|")
        next_obs = self._observed("next_observation", next_observation, self.obs_dim, "|o|")
        n_envs = obs.shape[0]
        state_array = self._check_state(state, n_envs)
        raw_actions = self._observed("action", action, self.action_dim, "|a|")
        reward = np.asarray(sparse_reward, dtype=np.float32).reshape(-1)
        if next_obs.shape[0] != n_envs or raw_actions.shape[0] != n_envs or reward.size not in (1, n_envs):
            raise ValueError(
                f"observe: observation, action, sparse_reward and next_observation must hold one entry per env; got "
                f"{n_envs} observations, {raw_actions.shape[0]} actions, {reward.size} sparse rewards and "
                f"{next_obs.shape[0]} next observations"
            )
        if np.all(np.isfinite(reward)) and not np.all((reward == 0.0) | (reward == 1.0)):
            raise ValueError(f"observe: sparse_reward must be 0 or 1 (info['sparse_reward']), got {sparse_reward!r}")
        reward = np.broadcast_to(reward, (n_envs,))
        rows = np.concatenate([obs, self.scale_action(raw_actions), reward[:, None], next_obs], axis=1)
        if not np.all(np.isfinite(rows)):
            raise ValueError("observe: observation, action, sparse_reward and next_observation must be finite, one per env")
        zd = self.latent_dim
        with th.no_grad():
            row_stats = self.encoder.row_statistics(th.as_tensor(rows, device=self.device), own=True).cpu().numpy()
            count = self.encoder.count_of(th.as_tensor(state_array[:, zd:-1])).cpu().numpy()[:, 0]
        joins = joins_context(th.as_tensor(count), th.as_tensor(reward > 0), self.max_context_size).numpy()
        state_array[:, zd:-1] += joins.astype(np.float32)[:, None] * row_stats
        return state_array

    @staticmethod
    def _observed(name: str, value: Any, width: int, symbol: str) -> np.ndarray:
        """``value`` as ``[n_envs, width]`` float32 rows, or a ``ValueError`` naming ``name`` and the width it needs."""
        array = np.asarray(value, dtype=np.float32)
        if array.ndim not in (1, 2) or array.shape[-1] != width:
            raise ValueError(
                f"observe: {name} must have {symbol}={width} values per env (shape [{width}] or [n_envs, {width}]), "
                f"got shape {array.shape}"
            )
        return array.reshape(-1, width)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) for ``observation``, with the task context carried in ``state`` (a ``[n_envs, state_dim]`` array).

        At each episode start ``z`` is drawn from the posterior of the context (its mean if ``deterministic``) and
        kept for the episode. ``predict`` never changes the context: :meth:`observe` adds transitions with their true
        sparse reward. ``state=None`` starts from the prior; a new task needs a new state (:meth:`initial_state`).
        """
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        assert isinstance(obs_tensor, th.Tensor)
        obs_tensor = obs_tensor.float()
        if not th.isfinite(obs_tensor).all():
            raise ValueError(f"observation must be finite, got {observation!r}")
        n_envs = obs_tensor.shape[0]
        if state is None:
            state_array = self.initial_state(n_envs)
            starts = np.ones(n_envs, dtype=bool)
        else:
            state_array = self._check_state(state, n_envs)
            starts = np.zeros(n_envs, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
            starts = np.broadcast_to(starts.reshape(-1), (n_envs,))
        zd = self.latent_dim
        s = th.as_tensor(state_array, device=self.device)
        z, pooled, z_set = s[:, :zd], s[:, zd:-1], s[:, -1]
        with th.no_grad():
            # new z at episode starts (Algorithm 3, line 3)
            resample = th.as_tensor(starts.copy(), device=self.device) | (z_set < 0.5)
            if bool(resample.any()):
                mu, var = self.encoder.posterior_from(pooled)
                new_z = mu if deterministic else self.encoder.sample(mu, var)
                z = th.where(resample.unsqueeze(-1), new_z, z)
            actions = self.actor(self.actor_input(obs_tensor, z), deterministic=deterministic)
        new_state = th.cat([z, pooled, th.ones_like(z_set).unsqueeze(-1)], dim=-1)
        np_actions = actions.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        np_actions = self.unscale_action(np_actions)
        if not vectorized_env:
            np_actions = np_actions.squeeze(axis=0)
        return np_actions, new_state.cpu().numpy()

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Actions with ``z`` the prior mean (0): the task-agnostic policy; use :meth:`predict` for adaptation."""
        assert isinstance(observation, th.Tensor)
        z = th.zeros((*observation.shape[:-1], self.latent_dim), device=observation.device)
        return self.actor(self.actor_input(observation.float(), z), deterministic)


MlpPolicy = PERILPolicy
