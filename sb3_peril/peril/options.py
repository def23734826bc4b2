"""PERIL's settings: a variant's preset with the explicitly given options over it, the checks of every setting, and
their declaration (:class:`PERILSettings`, which :class:`~sb3_peril.PERIL` inherits).

Each check raises a ``ValueError`` naming the argument and what it accepts, before anything is built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import Schedule

from sb3_peril import __version__
from sb3_peril.demonstrations import Demonstrations
from sb3_peril.peril.presets import (
    ADAPTATION_ACTIONS,
    ADAPTATION_BELIEFS,
    ENCODER_TYPES,
    PRESETS,
    TASK_INFERENCE_NAMES,
    TASK_INFERENCES,
    TaskInference,
    check_choice,
    get_preset,
)
from sb3_peril.peril.task_buffers import TaskBuffers

#: the options a preset sets (each also an argument of :class:`~sb3_peril.PERIL`, ``None`` there meaning "the preset's")
OPTION_NAMES = tuple(PRESETS["peril"])


def resolve_options(variant: str, given: Mapping[str, Any], family: str | None = None) -> dict[str, Any]:
    """The options of ``variant``'s preset, with each value of ``given`` that is not ``None`` over it, typed and checked.

    :param variant: a preset name (:data:`~sb3_peril.peril.presets.VARIANTS`).
    :param given: explicit values by option name (``None``: the preset's).
    :param family: the env's task family, for the options the preset sets per family
        (:data:`~sb3_peril.peril.presets.FAMILY_OPTIONS`); ``None``: the preset as it is.
    :raises ValueError: for an unknown variant or option, or a value out of range.
    """
    preset = get_preset(variant, family)
    unknown = sorted(set(given) - set(preset))
    if unknown:
        raise ValueError(f"unknown PERIL options {unknown}; the options are {', '.join(OPTION_NAMES)}")
    merged = {**preset, **{name: value for name, value in given.items() if value is not None}}
    options = {**_flags_weights_and_counts(merged), **_choices(merged)}
    options.update(_training_conditions(merged, options))
    _check_weights_and_combinations(options)
    return options


#: the options that are switches, the loss weights and the step counts
_FLAGS = (
    "use_demo_context",
    "demo_augmentation",
)
_WEIGHTS = ("w_kl", "w_bc", "w_mi", "w_aux", "w_infer", "w_reward")
_COUNTS = ("pretraining_steps", "critic_warmup_updates")


def _flags_weights_and_counts(merged: Mapping[str, Any]) -> dict[str, Any]:
    """The switches as ``bool``, the loss weights as ``float`` (checked later, with the combinations) and the step
    counts as non-negative ``int``."""
    options: dict[str, Any] = {name: bool(merged[name]) for name in _FLAGS}
    options.update({name: float(merged[name]) for name in _WEIGHTS})
    for name in _COUNTS:
        value = merged[name]
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        options[name] = int(value)
    return options


def _choices(merged: Mapping[str, Any]) -> dict[str, str]:
    """The options that name one of a few choices, each checked against its accepted names."""
    accepted = {
        "task_inference": TASK_INFERENCE_NAMES,
        "encoder_type": ENCODER_TYPES,
        "adaptation_belief": ADAPTATION_BELIEFS,
        "adaptation_actions": ADAPTATION_ACTIONS,
    }
    return {name: check_choice(name, merged[name], names) for name, names in accepted.items()}


def _training_conditions(merged: Mapping[str, Any], options: Mapping[str, Any]) -> dict[str, float]:
    """``condition_share`` in [0, 1], checked against the training context."""
    share = merged["condition_share"]
    if not (_is_number(share) and 0.0 <= share <= 1.0):
        raise ValueError(f"condition_share must be a number in [0, 1], got {share!r}")
    if share > 0 and TASK_INFERENCES[options["task_inference"]].training_context != "mixed":
        raise ValueError(
            f"condition_share > 0 needs task_inference='peril' (its training contexts are drawn like meta-test "
            f"contexts, as those of L_infer), got task_inference={options['task_inference']!r}"
        )
    return {"condition_share": float(share)}


def _check_weights_and_combinations(options: Mapping[str, Any]) -> None:
    """Raise for a loss weight that is negative or not finite, and for options that need each other."""
    for name in _WEIGHTS:
        if not math.isfinite(options[name]) or options[name] < 0:
            raise ValueError(f"{name} must be a finite non-negative number, got {options[name]!r}")
    if options["adaptation_belief"] == "particles" and options["w_reward"] <= 0:
        raise ValueError(
            "adaptation_belief='particles' needs w_reward > 0 (the particle belief weighs its candidates with the reward "
            f"decoder that L_reward trains), got w_reward={options['w_reward']!r}"
        )
    if not options["use_demo_context"] and (
        options["w_bc"] > 0 or options["w_mi"] > 0 or options["demo_augmentation"] or options["condition_share"] > 0
    ):
        raise ValueError(
            "use_demo_context=False (no demonstrations) cannot be combined with w_bc, w_mi, demo_augmentation or "
            "condition_share"
        )


def check_sac_settings(arguments: PERILArguments) -> None:
    """Check the settings PERIL hands to SAC and the episode limit: ``learning_rate`` a positive number (or a
    schedule), ``gamma`` in (0, 1], ``tau`` in (0, 1], ``ent_coef`` a positive number, ``"auto"`` or
    ``"auto_<positive number>"`` (as SB3 reads it), ``max_episode_steps`` ``None`` or a positive integer.

    :param arguments: the arguments of :class:`~sb3_peril.PERIL` that hold them.
    :raises ValueError: naming the first argument out of its range and what it accepts.
    """
    learning_rate = arguments.learning_rate
    if not callable(learning_rate) and not (_is_number(learning_rate) and 0 < learning_rate < math.inf):
        raise ValueError(f"learning_rate must be a positive number or a schedule (progress -> rate), got {learning_rate!r}")
    for name, value in (("gamma", arguments.gamma), ("tau", arguments.tau)):
        if not (_is_number(value) and 0 < value <= 1):
            raise ValueError(f"{name} must be a number in (0, 1], got {value!r}")
    ent_coef = arguments.ent_coef
    if not _is_entropy_coefficient(ent_coef):
        raise ValueError(
            f"ent_coef must be a positive number, 'auto' or 'auto_<initial value>' (e.g. 'auto_0.1'), got {ent_coef!r}"
        )
    steps = arguments.max_episode_steps
    if steps is not None and (not isinstance(steps, (int, np.integer)) or isinstance(steps, bool) or steps < 1):
        raise ValueError(f"max_episode_steps must be a positive integer or None (the env's limit), got {steps!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and math.isfinite(value)


def _is_entropy_coefficient(value: Any) -> bool:
    """Whether SB3's SAC reads ``value`` as an entropy coefficient: a positive number, ``"auto"`` or
    ``"auto_<positive number>"``."""
    if isinstance(value, str):
        if value == "auto":
            return True
        if not value.startswith("auto_"):
            return False
        try:
            initial = float(value[len("auto_") :])
        except ValueError:
            return False
        return math.isfinite(initial) and initial > 0
    return _is_number(value) and value > 0


def check_counts(positive: Mapping[str, Any], non_negative: Mapping[str, Any]) -> None:
    """Check that each value of ``positive`` is an integer >= 1 and each of ``non_negative`` an integer >= 0.

    :raises ValueError: naming the first argument that is not.
    """
    for bound, values in ((1, positive), (0, non_negative)):
        for name, value in values.items():
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < bound:
                kind = "a positive integer" if bound else "a non-negative integer"
                raise ValueError(f"{name} must be {kind}, got {value!r}")


@dataclass(frozen=True)
class PERILArguments:
    """The arguments of :class:`~sb3_peril.PERIL` other than its env, policy, variant, precisions and the options of a
    preset, as given (see PERIL for each): SAC's (:meth:`sac_kwargs`), which SAC keeps, and PERIL's own, which
    :meth:`PERILSettings._configure` keeps; :meth:`check` checks both where PERIL checks them."""

    learning_rate: float | Schedule
    buffer_size: int
    batch_size: int
    tau: float
    gamma: float
    gradient_steps: int
    ent_coef: str | float
    target_update_interval: int
    target_entropy: str | float
    stats_window_size: int
    tensorboard_log: str | None
    policy_kwargs: dict[str, Any] | None
    verbose: int
    seed: int | None
    device: th.device | str
    n_envs: int
    train_tasks: Sequence[Any] | None
    test_tasks: Sequence[Any] | None
    task_seed: int
    n_demos: int
    expert: Any
    demo_seed: int
    demo_cache_dir: str | None
    max_demos: int
    n_epochs: int
    tasks_per_epoch: int
    meta_batch_size: int
    steps_prior: int
    steps_posterior: int
    initial_steps: int
    context_batch_size: int
    bc_batch_size: int
    max_context_size: int
    latent_dim: int
    reward_scale: float
    max_episode_steps: int | None

    def check(self) -> None:
        """Check the counts (:func:`check_counts`), then the settings of SAC and the episode limit
        (:func:`check_sac_settings`).

        :raises ValueError: naming the first argument out of its range and what it accepts.
        """
        positive = {
            "n_demos": self.n_demos,
            "n_epochs": self.n_epochs,
            "tasks_per_epoch": self.tasks_per_epoch,
            "meta_batch_size": self.meta_batch_size,
            "batch_size": self.batch_size,
            "max_context_size": self.max_context_size,
            "max_demos": self.max_demos,
            "n_envs": self.n_envs,
            "latent_dim": self.latent_dim,
        }
        non_negative = {
            "steps_prior": self.steps_prior,
            "steps_posterior": self.steps_posterior,
            "initial_steps": self.initial_steps,
            "context_batch_size": self.context_batch_size,
            "bc_batch_size": self.bc_batch_size,
            "gradient_steps": self.gradient_steps,
        }
        check_counts(positive, non_negative)
        check_sac_settings(self)

    def sac_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of SAC's ``__init__`` that PERIL hands on as they were given."""
        return {
            "learning_rate": self.learning_rate,
            "buffer_size": self.buffer_size,
            "batch_size": self.batch_size,
            "tau": self.tau,
            "gamma": self.gamma,
            "gradient_steps": self.gradient_steps,
            "ent_coef": self.ent_coef,
            "target_update_interval": self.target_update_interval,
            "target_entropy": self.target_entropy,
            "stats_window_size": self.stats_window_size,
            "tensorboard_log": self.tensorboard_log,
            "policy_kwargs": self.policy_kwargs,
            "verbose": self.verbose,
            "seed": self.seed,
            "device": self.device,
        }


class PERILSettings:
    """The settings of :class:`~sb3_peril.PERIL` beyond SAC's, declared with their types; :meth:`_configure` resolves,
    checks and keeps them."""

    # the options of the preset (sb3_peril.peril.presets)
    use_demo_context: bool
    demo_augmentation: bool
    w_kl: float
    w_bc: float
    w_mi: float
    w_aux: float
    w_infer: float
    w_reward: float
    pretraining_steps: int
    critic_warmup_updates: int
    task_inference: str
    adaptation_belief: str
    adaptation_actions: str
    encoder_type: str
    condition_share: float
    # the other settings of __init__, and the state of a training run
    #: the sb3-peril version of the model, recorded in its saved data (:mod:`sb3_peril.peril.saved_models`)
    sb3_peril_version: str
    variant: str
    env_id: str | None
    n_demos: int
    n_epochs: int
    tasks_per_epoch: int
    meta_batch_size: int
    max_context_size: int
    max_demos: int
    latent_dim: int
    steps_prior: int
    steps_posterior: int
    initial_steps: int
    context_batch_size: int
    bc_batch_size: int
    demo_seed: int
    task_seed: int
    train_tasks: list[Any]
    test_tasks: list[Any]
    demonstrations: list[Demonstrations] | None
    task_buffers: TaskBuffers | None
    demo_cache_dir: str | None
    expert: Any
    reward_scale: float
    max_episode_steps: int | None
    descriptor_dim: int
    n_epochs_done: int
    pretraining_steps_done: int
    _initial_collection_done: bool

    @property
    def inference(self) -> TaskInference:
        """The values of the option ``task_inference`` (:data:`~sb3_peril.peril.presets.TASK_INFERENCES`): how task
        inference is trained and acted on."""
        return TASK_INFERENCES[self.task_inference]

    def _configure(self, variant: str, arguments: PERILArguments, options: dict[str, Any], family: str | None = None) -> None:
        """Resolve the options (``options`` over the variant's preset for the env's task family ``family``) and check
        and keep the other ``arguments`` of ``__init__``."""
        unknown = sorted(set(options) - set(OPTION_NAMES))
        if unknown:
            raise TypeError(f"PERIL got unexpected arguments {unknown}; its options are {', '.join(OPTION_NAMES)}")
        for name, value in resolve_options(variant, options, family).items():
            setattr(self, name, value)
        self.sb3_peril_version = __version__
        self.variant = variant.lower()
        self.env_id = None
        arguments.check()
        heldout = self.inference.n_heldout_demos
        if arguments.n_demos + heldout > arguments.max_demos:
            origin = (
                f"the {variant.lower()!r} preset's task_inference={self.task_inference!r}"
                if options.get("task_inference") is None
                else f"task_inference={self.task_inference!r} as given"
            )
            raise ValueError(
                f"n_demos + n_heldout_demos ({arguments.n_demos} + {heldout}) must not exceed max_demos "
                f"({arguments.max_demos}): {origin} holds out {heldout} (demonstrations cloned by L_bc); raise "
                "max_demos or pass task_inference='paper'"
            )
        self.n_demos = int(arguments.n_demos)
        self.n_epochs = int(arguments.n_epochs)
        self.tasks_per_epoch = int(arguments.tasks_per_epoch)
        self.meta_batch_size = int(arguments.meta_batch_size)
        self.max_context_size = int(arguments.max_context_size)
        self.max_demos = int(arguments.max_demos)
        self.latent_dim = int(arguments.latent_dim)
        self.steps_prior = int(arguments.steps_prior)
        self.steps_posterior = int(arguments.steps_posterior)
        self.initial_steps = int(arguments.initial_steps)
        self.context_batch_size = int(arguments.context_batch_size)
        self.bc_batch_size = int(arguments.bc_batch_size)
        self.demo_seed = int(arguments.demo_seed)
        self.task_seed = int(arguments.task_seed)
        self.demo_cache_dir, self.expert = arguments.demo_cache_dir, arguments.expert
        self.reward_scale, self.max_episode_steps = float(arguments.reward_scale), arguments.max_episode_steps
        self.train_tasks = list(arguments.train_tasks or [])
        self.test_tasks = list(arguments.test_tasks or [])
        self.demonstrations = None
        self.descriptor_dim = 1
        self.task_buffers = None
        self.n_epochs_done = 0
        self.pretraining_steps_done = 0
        self._initial_collection_done = False
