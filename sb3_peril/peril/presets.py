"""The variants of the paper as presets of one algorithm: each is only a set of flags and weights.

================  ============  ======  =====  =====  =====  ============  ============  ==============  ==========
variant           demo context  w_kl    w_bc   w_mi   w_aux  augmentation  pre-training  task inference  paper
================  ============  ======  =====  =====  =====  ============  ============  ==============  ==========
``peril``         yes           0.0001  4.0    0.0    0.0    yes           4000          ``"peril"``     PERIL
``peril_a``       yes           0.0001  4.0    0.0    4.0    yes           4000          ``"peril"``     PERIL-A
``peril_paper``   yes           0.1     0.5    0.2    0.0    yes           1000          ``"paper"``     PERIL
``metail``        yes           0.1     0.0    0.0    0.0    no            0             ``"paper"``     MetaIL
``metail_paper``  yes           0.1     0.0    0.0    0.0    no            0             ``"paper"``     MetaIL
``pearl``         no            0.0023  0.0    0.0    0.0    no            0             ``"paper"``     PEARL
``pearl_paper``   no            0.1     0.0    0.0    0.0    no            0             ``"paper"``     PEARL
================  ============  ======  =====  =====  =====  ============  ============  ==============  ==========

The baselines ``metail`` and ``pearl`` are the configurations chosen by their own tuning searches (``benchmarks/tune.py``:
the same number of trials as PERIL's search, on validation tasks, never the test split), so that no method is
compared at settings searched less than PERIL's; ``metail_paper`` and ``pearl_paper`` are the paper's recipes as
written. MetaIL's search kept its recipe as written (no drawn configuration did better), so ``metail`` and
``metail_paper`` are the same. PEARL's chose ``w_kl`` 0.00227 and a learning rate of 7.84e-4 (:data:`LEARNING_RATES`).

In the task families Peg2D and Stick2D, ``peril`` and ``peril_a`` also read the agent's own rollouts
(:data:`FAMILY_OPTIONS`: ``encoder_type="pooled"``, ``condition_share`` 0.5, ``w_infer`` 4, below, and
``critic_warmup_updates`` 200, above), and in Reach2D they adapt with the particle belief (``w_reward`` 10 and
``adaptation_belief="particles"``, below); an env of another family, or one without a registered id, gets the preset
as the table has it.

"demo context" means the context starts from the task's demonstrations (at collection, in training and at meta-test);
without it (PEARL) the prior context is empty and no demonstration is used anywhere. Any value given explicitly to
:class:`~sb3_peril.PERIL` overrides its preset.

Every value below that departs from the paper was chosen on validation tasks; ``benchmarks/RESULTS.md`` (section
"Where each preset value comes from") names the runs behind each, and ``docs/algorithm.md`` gives the losses these
options change.

**Task inference, paper against ours.** The paper's recipe as written (``peril_paper``) does not learn to tell tasks
apart on our families: its encoder is reached in pre-training by ``L_KL`` alone and collapses to the prior, and the
critic's gradient is too weak and too noisy to pull it out in a CPU budget. The fixed presets change these things:
a few loss weights and pre-training's length, and the option ``task_inference``, one named choice of nine values that
move together (:data:`TASK_INFERENCES`: ``"paper"``, the paper's as written, in every preset but ``peril`` and
``peril_a``, which take ``"peril"``). The nine are fields of :class:`TaskInference`; each is given below by its name
with ``"peril"``'s value against the paper's:

- ``bc_to_encoder`` (paper ``False``): ``L_bc`` also trains the encoder, i.e. ``z`` is not detached in Eq. 15.
  Cloning the task's demonstrated actions is then a supervised signal that forces ``z`` to carry the task.
- ``bc_loss`` (paper ``"nll"``, the log-likelihood of Eq. 15): ``"mse"`` is the squared error of the squashed actor
  mean against the demonstrated action. The log-likelihood's gradient is dominated by the log-std of saturated
  (|a| near 1) expert actions; the squared error is the same maximum-likelihood fit at a fixed std.
- ``w_bc`` 4 (paper 0.5): imitation carries the cloned policy through the RL phase, where the critic's early targets
  would otherwise pull it away; with a smaller weight Key2D and Reach3D lost much of what pre-training taught them.
- ``w_mi`` 0 (paper 0.2, Eq. 14 off): ``L_info`` maximises ``log q(z_b | the agent's own trajectory)`` and so trains
  a failed rollout to confirm the ``z`` it was collected with; without it Key2D learns more and Reach3D keeps its
  zero-shot through the first RL epochs, and no family loses beyond noise.
- ``w_kl`` 0.0001 (paper 0.1): the KL of a product of ~200 factors to the prior is large against a BC loss of ~0.1;
  at 0.1 it squeezes the posterior means of all tasks together.
- ``pretraining_steps`` 4000 at ``pretraining_learning_rate`` 1e-3 (of ``task_inference``; paper 1000 at 3e-4):
  pre-training is where the encoder learns to read demonstrations, and it is cheap (no env steps).
- ``critic_warmup_updates`` 0 (paper: none): with ``n`` > 0 the first ``n`` updates of the RL phase train the actor
  on ``w_bc L_bc`` alone and keep ``L_critic`` off the encoder while the critic fits; both join after them. Off in the
  preset: on Reach3D it does not stop the first RL epoch's fall of zero-shot, which ``w_mi`` 0 nearly does. On (200,
  the first RL epoch) for the pooled encoder of Peg2D and Stick2D (:data:`FAMILY_OPTIONS`), whose zero-shot it keeps
  through the first epoch.
- ``n_heldout_demos`` (paper 0): ``L_bc`` clones demonstrations of the task that are not in the context ``z`` was
  inferred from (3 more are generated per training task). Cloning the context's own demonstrations lets ``z``
  memorise those trajectories instead of the task, and the encoder then fails on new demonstrations. Against the
  paper's 0 it ties on the product encoder's families (where 0 trains a little faster) and keeps more zero-shot for
  Peg2D's pooled encoder, so 3 stays, the value every result was made with.
- ``normalize_context`` (paper ``False``): the encoder standardises each transition feature by the mean and std of
  the training demonstrations. A goal moves the raw observations by a few percent of their range (Peg2D's hole
  needs its height to within 4 px of 720), too fine for an MLP on raw inputs to resolve.
- ``training_context`` (paper ``"demos"``, every training context holds all ``k`` demonstrations plus rows of
  ``X_i``): ``"mixed"`` draws each task's context like a meta-test context: demonstrations only, demonstrations plus
  whole trajectories of the agent's own, or the agent's own only, and posterior-phase trajectories also reach
  ``X_i``. ``L_bc`` then takes its ``z`` from that same context, so the encoder learns to read the agent's own
  transitions (a success's sparse reward marks the goal as a demonstration's does).
- ``latent_schedule`` (paper ``"sample"``, a fresh ``z ~ q(z|c)`` each rollout): ``"explore"`` acts on the
  posterior mean at the first rollout and once the agent has succeeded in the task, and samples ``z`` while it has
  not.
- ``critic_encoder_weight`` 0.1 (paper 1): ``L_critic`` still trains the encoder (Eq. 11), at a tenth of its
  gradient, so that the critic's early, noisy targets do not undo what ``L_bc`` taught it.
- ``actor_q_scale`` 1 (paper: none): ``L_actor`` is divided by the batch's mean ``|Q|`` (as TD3+BC, Fujimoto and
  Gu 2021), so that ``w_bc L_bc`` keeps its weight as ``Q`` grows and RL refines the cloned policy instead of
  drifting away from it. The paper's unscaled ``L_actor`` learns Key2D markedly worse.

- ``encoder_type`` (paper ``"product"``, the product of Gaussian factors): ``"pooled"`` pools the per-transition
  features of the demonstrations, the agent's own rows and the rewarded rows of each apart and reads the posterior
  from their means with a network (:class:`~sb3_peril.peril.context_encoder.PooledContextEncoder`), so that a
  failed rollout can move the belief and one rewarded row of its own can override the demonstrations;
  ``"corrected"`` keeps the product over the demonstrations' rows and shifts its mean and scales its variance with a
  network on the agent's own rows (:class:`~sb3_peril.peril.context_encoder.CorrectedProductEncoder`). No preset uses
  it yet.
- ``condition_share`` (paper 0): the share of the tasks of each collection epoch collected, and then trained, with
  a context of demonstrations that do not show the task as it is (``sb3_peril.meta_test_conditions``): those of a
  moved copy of the task (``"altered"``, drawn afresh for each collection) or its own cut before their first
  rewarded row (``"truncated"``), half each. The rollouts are collected in the true task under that belief, with
  its true rewards; the task's training contexts then hold those demonstrations and the agent's own trajectories,
  ``L_info`` never uses them (they were collected with a ``z`` of the wrong task). ``L_infer`` (weight ``w_infer``)
  is ``L_bc`` of the true task's held-out demonstrations with ``z`` inferred from demonstrations plus the agent's own
  rows, the shown demonstrations for a task under a condition and its own for every other task with own rows (with
  wrong ones only, the encoder learns that its own rows always contradict the demonstrations), through the frozen
  actor, so that it trains the encoder alone; the actor and the critics keep learning with the ``z`` of the true
  task's context, so that a ``z`` keeps meaning one task. Only then does the encoder have to read the agent's own
  rows. (A forward KL to the true context's posterior, tried first, lets the encoder lower it by making every
  posterior alike.) On per family (:data:`FAMILY_OPTIONS`), where the validation tasks chose it: with
  ``encoder_type="pooled"``, ``condition_share`` 0.5, ``w_infer`` 4 and ``w_mi`` 0 Peg2D and Stick2D adapt from
  their own rollouts and keep their exact figures. Key2D keeps the preset: there the options buy no adaptation, and
  the product encoder at the cpu budget's lower Key2D temperature (``ent_coef`` 0.03, ``hyperparams/cpu/peril.yml``)
  does better. The reaching families keep the product encoder without the conditions: the pooled encoder loses their
  exact figures, and the product encoder with the conditions adapts nowhere.
- ``w_reward`` (paper: none; 0 in every preset but Reach2D's, 10, for its particle belief below): the weight of
  ``L_reward``, the reward decoder's cross-entropy of the sparse rewards of the training contexts' rows and the replay
  rows given the ``z`` of the task's context, detached (:class:`~sb3_peril.peril.reward_decoder.RewardDecoder`; it
  never trains the encoder). With it > 0 the model has the decoder that meta-test adaptation's particle belief needs
  (``adapt(..., belief="particles")``, :mod:`sb3_peril.peril.particle_belief`): candidate latents weighed by how well
  each predicts the sparse rewards seen so far, updated at every step, so that a rollout that reached a place without
  reward rules out the latents of a goal there, and the policy moves on to the most likely one left within the same
  episode.
- ``adaptation_belief`` (paper ``"posterior"``, the encoder's posterior of the context, Algorithm 3): the belief that
  meta-test adaptation holds when ``adapt`` / ``evaluate_tasks`` are not told one; ``"particles"`` is the particle
  belief above and needs ``w_reward`` > 0. ``"posterior"`` in every preset but Reach2D's (:data:`FAMILY_OPTIONS`:
  ``"particles"`` with ``w_reward`` 10), the one family where, under ``altered``, the particle belief finds the moved
  goal far more often than the frozen posterior at a small cost under ``exact``. Elsewhere it costs exact figures
  (Key2D, Reach3D) or adds nothing (Peg2D).

- ``adaptation_actions`` (paper: not said; ``"sample"`` in every preset): how meta-test adaptation acts when ``adapt``
  / ``evaluate_tasks`` are not told (their ``deterministic``): ``"sample"`` draws each action from the actor's squashed
  Gaussian, as in training and collection; ``"mean"`` acts on its mean (``deterministic=True``). In the contact
  families the mean action jams at the mouth where the stochastic policy slides in. The std that ``"sample"`` adds is
  the actor's own, which ``bc_loss="mse"`` leaves untrained in pre-training (about 1, pre-tanh): on Meta-World's push
  and pick-place the sampled actions miss where the mean succeeds, while on reach the mean stops short of some goals
  that sampling reaches. So the ``metaworld`` budget's file sets it per env, for every variant alike
  (:data:`BUDGET_OPTIONS`), ``"sample"`` for reach and ``"mean"`` for the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: accepted values of the string options
ENCODER_TYPES = ("product", "pooled", "corrected")
LATENT_SCHEDULES = ("sample", "mean", "explore", "explore_keep")
ADAPTATION_BELIEFS = ("posterior", "particles")
ADAPTATION_ACTIONS = ("sample", "mean")


@dataclass(frozen=True)
class TaskInference:
    """How task inference is trained and acted on: the values of one choice of the option ``task_inference``, which
    move together (the module's docstring gives each against the paper's).

    :param bc_to_encoder: ``L_bc`` also trains the encoder (``z`` not detached in Eq. 15).
    :param bc_loss: ``L_bc`` as the log-likelihood (``"nll"``, Eq. 15) or the squared error of the squashed actor mean
        (``"mse"``).
    :param training_context: the training contexts: ``k`` demonstrations plus rows of ``X_i`` (``"demos"``) or drawn
        like meta-test contexts (``"mixed"``).
    :param latent_schedule: how collection draws ``z`` and how meta-test adaptation does when not told
        (:data:`LATENT_SCHEDULES`).
    :param n_heldout_demos: the demonstrations per training task that ``L_bc`` clones beyond those of the context.
    :param normalize_context: the encoder standardises its input by the training demonstrations' statistics.
    :param pretraining_learning_rate: the optimisers' learning rate in pre-training (``None``: the run's).
    :param critic_encoder_weight: the scale of ``L_critic``'s gradient on the encoder.
    :param actor_q_scale: ``L_actor`` divided by the batch's mean ``|Q|`` times this (``None``: unscaled, as the
        paper).
    """

    bc_to_encoder: bool
    bc_loss: str
    training_context: str
    latent_schedule: str
    n_heldout_demos: int
    normalize_context: bool
    pretraining_learning_rate: float | None
    critic_encoder_weight: float
    actor_q_scale: float | None


#: the choices of ``task_inference``: the paper's as written, and PERIL's (the presets ``peril`` and ``peril_a``)
TASK_INFERENCES: dict[str, TaskInference] = {
    "paper": TaskInference(
        bc_to_encoder=False,
        bc_loss="nll",
        training_context="demos",
        latent_schedule="sample",
        n_heldout_demos=0,
        normalize_context=False,
        pretraining_learning_rate=None,
        critic_encoder_weight=1.0,
        actor_q_scale=None,
    ),
    "peril": TaskInference(
        bc_to_encoder=True,
        bc_loss="mse",
        training_context="mixed",
        latent_schedule="explore",
        n_heldout_demos=3,
        normalize_context=True,
        pretraining_learning_rate=1e-3,
        critic_encoder_weight=0.1,
        actor_q_scale=1.0,
    ),
}
#: accepted values of ``task_inference``
TASK_INFERENCE_NAMES = tuple(TASK_INFERENCES)

#: the options of every preset beyond its task inference, as the paper has them
_SHARED_INFERENCE: dict[str, Any] = {
    "adaptation_belief": "posterior",
    "adaptation_actions": "sample",
    "critic_warmup_updates": 0,
    "encoder_type": "product",
    "condition_share": 0.0,
    "w_infer": 1.0,
}
_PAPER_INFERENCE: dict[str, Any] = {"task_inference": "paper", **_SHARED_INFERENCE}
_FIXED_INFERENCE: dict[str, Any] = {"task_inference": "peril", **_SHARED_INFERENCE}

_PERIL_FIXED: dict[str, Any] = {
    "use_demo_context": True,
    "w_kl": 1e-4,
    "w_bc": 4.0,
    "w_mi": 0.0,
    "w_aux": 0.0,
    "w_reward": 0.0,
    "demo_augmentation": True,
    "pretraining_steps": 4000,
    **_FIXED_INFERENCE,
}
_META_RL: dict[str, Any] = {
    "use_demo_context": True,
    "w_kl": 0.1,
    "w_bc": 0.0,
    "w_mi": 0.0,
    "w_aux": 0.0,
    "w_reward": 0.0,
    "demo_augmentation": False,
    "pretraining_steps": 0,
    **_PAPER_INFERENCE,
}

_PEARL_PAPER: dict[str, Any] = {**_META_RL, "use_demo_context": False}

#: the presets, by variant name
PRESETS: dict[str, dict[str, Any]] = {
    "peril": _PERIL_FIXED,
    "peril_a": {**_PERIL_FIXED, "w_aux": 4.0},
    "peril_paper": {**_META_RL, "w_bc": 0.5, "w_mi": 0.2, "demo_augmentation": True, "pretraining_steps": 1000},
    "metail": _META_RL,  # the tuning's choice is the recipe as written: no drawn configuration did better
    "metail_paper": _META_RL,
    "pearl": {**_PEARL_PAPER, "w_kl": 0.00227},  # the tuning's choice, with its learning rate (LEARNING_RATES)
    "pearl_paper": _PEARL_PAPER,
}

#: variant names
VARIANTS = tuple(PRESETS)
#: the options a budget's file may set for every variant alike, over their presets: how meta-test acts, which the
#: methods of a comparison must share (``hyperparams/metaworld/peril.yml`` sets it; see ``adaptation_actions`` above)
BUDGET_OPTIONS = ("adaptation_actions",)

#: the learning rate a variant's optimisers take when none is given: SB3's and the paper's 3e-4
DEFAULT_LEARNING_RATE = 3e-4
#: the variants whose tuning search (``benchmarks/tune.py``) chose another learning rate than the default
LEARNING_RATES: dict[str, float] = {"pearl": 0.000784}

#: the variants whose options differ per task family (:data:`FAMILY_OPTIONS`)
FAMILY_VARIANTS = ("peril", "peril_a")
#: per task family (an env id's name, ``"Peg2D"`` for ``Peg2D-v0``), the options of :data:`FAMILY_VARIANTS` that
#: differ from their presets, each chosen on validation tasks (see the module's docstring, ``encoder_type``)
FAMILY_OPTIONS: dict[str, dict[str, Any]] = {
    **{
        family: {"encoder_type": "pooled", "condition_share": 0.5, "w_infer": 4.0, "critic_warmup_updates": 200}
        for family in ("Peg2D", "Stick2D")
    },
    "Reach2D": {"w_reward": 10.0, "adaptation_belief": "particles"},
}


def get_preset(variant: str, family: str | None = None) -> dict[str, Any]:
    """The flags and weights of ``variant`` (a copy), for the task family ``family`` where :data:`FAMILY_OPTIONS`
    has options of its own (``None``: the variant's preset as it is).

    :raises ValueError: for an unknown variant, listing the accepted ones.
    """
    if not isinstance(variant, str) or variant.lower() not in PRESETS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    preset = dict(PRESETS[variant.lower()])
    if variant.lower() in FAMILY_VARIANTS and family is not None:
        preset.update(FAMILY_OPTIONS.get(family, {}))
    return preset


def preset_learning_rate(variant: str) -> float:
    """The learning rate ``variant`` takes when none is given (:data:`LEARNING_RATES`, else
    :data:`DEFAULT_LEARNING_RATE`).

    :raises ValueError: for an unknown variant, listing the accepted ones.
    """
    get_preset(variant)
    return LEARNING_RATES.get(variant.lower(), DEFAULT_LEARNING_RATE)


def check_choice(name: str, value: Any, accepted: tuple[str, ...]) -> str:
    """``value`` if it is one of ``accepted``, else a ``ValueError`` naming ``name`` and the accepted values."""
    if not isinstance(value, str) or value not in accepted:
        raise ValueError(f"{name} must be one of {', '.join(repr(a) for a in accepted)}, got {value!r}")
    return value
