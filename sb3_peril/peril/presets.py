"""The variants of the paper as presets of one algorithm: each is only a set of flags and weights.

================  ============  ======  =====  =====  =====  ============  ============  ==============  ==========
variant           demo context  w_kl    w_bc   w_mi   w_aux  augmentation  pre-training  task inference  paper
================  ============  ======  =====  =====  =====  ============  ============  ==============  ==========
``peril``         yes           0.0001  4.0    0.0    0.0    yes           4000          fixed (below)   PERIL
``peril_a``       yes           0.0001  4.0    0.0    4.0    yes           4000          fixed (below)   PERIL-A
``peril_paper``   yes           0.1     0.5    0.2    0.0    yes           1000          as written      PERIL
``metail``        yes           0.1     0.0    0.0    0.0    no            0             as written      MetaIL
``metail_paper``  yes           0.1     0.0    0.0    0.0    no            0             as written      MetaIL
``pearl``         no            0.0023  0.0    0.0    0.0    no            0             as written      PEARL
``pearl_paper``   no            0.1     0.0    0.0    0.0    no            0             as written      PEARL
================  ============  ======  =====  =====  =====  ============  ============  ==============  ==========

The baselines ``metail`` and ``pearl`` are the configurations chosen by their tuning searches (``benchmarks/tune.py``:
the same number of trials as PERIL's search, on validation tasks of Peg2D and Key2D, seed 0; trials and choices in
``benchmarks/results/tuning/``); ``metail_paper`` and ``pearl_paper`` are the paper's recipes as written. MetaIL's
search chose its recipe as written (every drawn configuration solved no validation task), so ``metail`` and
``metail_paper`` are the same. PEARL's chose ``w_kl`` 0.00227 and a learning rate of 7.84e-4
(:data:`LEARNING_RATES`; 17.5% of validation trials solved within 3 rollouts against 15% as written, within noise).

In the task families Peg2D and Stick2D, ``peril`` and ``peril_a`` also read the agent's own rollouts
(:data:`FAMILY_OPTIONS`: ``encoder_type="pooled"``, ``condition_share`` 0.5, ``w_infer`` 4, below, and
``critic_warmup_updates`` 200, above), and in Reach2D they adapt with the particle belief (``w_reward`` 10 and
``adaptation_belief="particles"``, below); an env of another family, or one without a registered id, gets the preset
as the table has it.

"demo context" means the context starts from the task's demonstrations (at collection, in training and at meta-test);
without it (PEARL) the prior context is empty and no demonstration is used anywhere. Any value given explicitly to
:class:`~sb3_peril.PERIL` overrides its preset.

**Task inference, paper against ours.** The paper's recipe as written (``peril_paper``) does not learn to tell tasks
apart on our families: its encoder is reached in pre-training by ``L_KL`` alone and collapses to the prior, and the
critic's gradient is too weak and too noisy to pull it out in a CPU budget (see README, "Learning results"). The
fixed presets change these things, each a named option of :class:`~sb3_peril.PERIL`:

- ``bc_to_encoder`` (paper ``False``): ``L_bc`` also trains the encoder, i.e. ``z`` is not detached in Eq. 15.
  Cloning the task's demonstrated actions is then a supervised signal that forces ``z`` to carry the task.
- ``bc_loss`` (paper ``"nll"``, the log-likelihood of Eq. 15): ``"mse"`` is the squared error of the squashed actor
  mean against the demonstrated action. The log-likelihood's gradient is dominated by the log-std of saturated
  (|a| near 1) expert actions; the squared error is the same maximum-likelihood fit at a fixed std.
- ``w_bc`` 4 (paper 0.5): chosen on validation tasks (``benchmarks/bench_learning.py --split validation``, never the
  test split) of the two families that fell short with 1: Key2D (one seed, before the 2D env fixes) 42% zero-shot /
  78% within 3 rollouts against 34% / 70% (8 gave 40% / 80%), Reach3D 95% zero-shot against 3% in ad-hoc runs.
  Imitation carries the cloned policy through the RL phase, where the critic's early targets would otherwise pull it
  away. Remade on Reach3D's validation tasks at ``w_mi`` 0 (two seeds): 1 gave 96% / 98% and 96% / 100%, 4 gave
  98% / 98% and 100% / 100%, and 1 let zero-shot fall 35 and 30 points below its value after pre-training in the
  first RL epochs against 15 and 10 (``benchmarks/results/learning_validation/w_bc_reach3d/``).
- ``w_mi`` 0 (paper 0.2, Eq. 14 off): ``L_info`` maximises ``log q(z_b | the agent's own trajectory)`` and so trains
  a failed rollout to confirm the ``z`` it was collected with; on the validation tasks of every family (two seeds,
  ``benchmarks/results/learning_validation/l_info/`` against ``l_info_preset/``) 0 gave Key2D 50% / 90% and
  60% / 94% (zero-shot / within 3 rollouts) against 38% / 72% and 34% / 76%, and took Reach3D's fall of zero-shot in
  the first RL epochs from 70 and 55 points to 15 and 10; the other families moved by at most 10 points either way.
- ``w_kl`` 0.0001 (paper 0.1): the KL of a product of ~200 factors to the prior is large against a BC loss of ~0.1;
  at 0.1 it squeezes the posterior means of all tasks together.
- ``pretraining_steps`` 4000 at ``pretraining_learning_rate`` 1e-3 (paper 1000 at 3e-4): pre-training is where the
  encoder learns to read demonstrations, and it is cheap (no env steps).
- ``pretraining_patience`` 0 (as the paper: all ``pretraining_steps`` steps): with ``n`` > 0 pre-training stops once
  its ``L_bc`` on a tenth of the training tasks, held out of pre-training, has not improved for ``n`` checks of 200
  steps (:func:`sb3_peril.peril.updates.run_pretraining`). It is off because it costs results: on Key2D validation
  tasks (one seed, 1 thread) patience 4 gave 32% zero-shot / 64% within 3 rollouts (30% / 58% with a float32 encoder,
  stopped at 2800 steps) against 40% / 90% with all 4000 steps (``benchmarks/results/speed_recipe/ablation/``): the
  held-out tasks' ``L_bc`` flattens long before what RL builds on is learnt.
- ``critic_warmup_updates`` 0 (paper: none): with ``n`` > 0 the first ``n`` updates of the RL phase train the actor
  on ``w_bc L_bc`` alone and keep ``L_critic`` off the encoder while the critic fits; both join after them. Off in the
  preset: on Reach3D validation tasks it does not stop the first RL epoch's fall of zero-shot (65% to 15% with a
  200-update warm-up), while ``w_mi`` 0 nearly does (80% to 65%; ``benchmarks/results/learning_validation/``). On
  (200, the first RL epoch) for the pooled encoder of Peg2D and Stick2D (:data:`FAMILY_OPTIONS`), whose zero-shot it
  keeps through the first epoch; see ``benchmarks/results/learning_validation/critic_warmup/contact/NOTES.md``.
- ``n_heldout_demos`` (paper 0): ``L_bc`` clones demonstrations of the task that are not in the context ``z`` was
  inferred from (3 more are generated per training task). Cloning the context's own demonstrations lets ``z``
  memorise those trajectories instead of the task, and the encoder then fails on new demonstrations. Four pairs of
  validation runs against the paper's 0 (``benchmarks/results/learning_validation/paper_values/NOTES.md``: Key2D
  seeds 0 and 1, Reach3D and Peg2D seed 0) tie: 85% zero-shot / 96% within 3 rollouts with 3 against 84% / 97% with
  0, two pairs each way; Peg2D's pooled encoder keeps 10 points of zero-shot with 3 (96% against 86%), and 0 trains
  9-14% faster on Key2D and Reach3D (no faster on Peg2D). So 3 stays, the value every result was made with.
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
  drifting away from it. ``actor_q_scale=0`` switches the scaling off (the paper's ``L_actor``; ``None`` means the
  preset's, as for every option): on Key2D validation tasks (seed 0) that gave 40% zero-shot / 70% within 3 rollouts
  against 74% / 94% (``benchmarks/results/learning_validation/paper_values/``).

- ``demo_noise`` and ``demo_noise_from`` (paper: none; 0 and ``"start"`` in every preset): the training tasks'
  demonstrations recorded under Gaussian action noise of that std (one, or one per action dimension) from the first
  step or from the step after the first rewarded one, labelled with the expert's own action (DART, Laskey et al.,
  2017: states off the expert's path, with its correction there). Off: tried against Key2D's handle swept past
  alpha, on validation tasks (seed 0), 0.3 on every dimension after the first success gave 36% zero-shot / 62%
  within 3 rollouts and 0.5 on the turn alone 18% / 32%, against 64% / 92% without
  (``benchmarks/results/learning_validation/key2d_turning/demo_noise/``).

- ``encoder_type`` (paper ``"product"``, the product of Gaussian factors): ``"pooled"`` pools the per-transition
  features of the demonstrations, the agent's own rows and the rewarded rows of each apart and reads the posterior
  from their means with a network (:class:`~sb3_peril.peril.context_encoder.PooledContextEncoder`), so that a
  failed rollout can move the belief and one rewarded row of its own can override the demonstrations;
  ``"corrected"`` keeps the product over the demonstrations' rows and shifts its mean and scales its variance with a
  network on the agent's own rows (:class:`~sb3_peril.peril.context_encoder.CorrectedProductEncoder`). No preset uses
  it yet (``benchmarks/results/learning_validation/beyond/corrected_demos/NOTES.md``).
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
  posterior alike: Reach2D's zero-shot on validation tasks fell from 80% to 10-30% in the first RL epoch at every
  weight tried, ``benchmarks/results/learning_validation/beyond/infer/``.) On per family (:data:`FAMILY_OPTIONS`),
  where the validation tasks chose it: with ``encoder_type="pooled"``, ``condition_share`` 0.5, ``w_infer`` 4 and
  ``w_mi`` 0 Peg2D and Stick2D adapt and keep their exact figures (truncated, within 3 rollouts: Peg2D 94%
  against 54% frozen, Stick2D 80% against 16%; exact zero-shot / within 3: Peg2D 92% / 100% against the preset's
  90% / 100%, Stick2D 98% / 100% and 94% / 100% against 90% / 100% and 94% / 100%; ``beyond/infer_all/`` against
  ``l_info/``). Key2D keeps the preset: there the options adapt under no condition (altered 0% within 3 against 2%
  frozen, truncated 4% against 2%, ``beyond/infer_all/``, where a rollout must hold alpha for 5 steps), adapting from
  its own rollouts costs within-3 success against the frozen posterior (92% against 96%, 88% against 90%), and with
  the cpu budget's Key2D temperature (``ent_coef`` 0.03, ``hyperparams/cpu/peril.yml``) the product encoder gave 80%
  zero-shot / 97% within 3 over two seeds against the options' 71% / 91%
  (``benchmarks/results/learning_validation/key2d_turning/``, ``product_ent/`` against ``ent_coef/``). The reaching
  families keep the product encoder without the conditions: the pooled encoder loses their exact figures (Reach3D 42%
  / 56% with or without the conditions against 98% / 98%, ``beyond/isolate/``; Reach2D 82% / 94% and 98% / 100%
  against 100% / 100% and 98% / 100%), though Reach2D then adapts (truncated 48% within 3 against 13% frozen, two
  seeds), and the product encoder with the conditions adapts nowhere (Reach3D, README "Meta-test conditions").
- ``act_under_conditions`` (paper: none; off in every preset): with training conditions, the actor and the critics
  of a task whose last collection was under a condition take their ``z`` from what the agent was shown (the
  condition's demonstrations, alone or with the trajectories it collected under them), as at meta-test, and learn
  the true task's reward with it; ``L_bc`` leaves those tasks out (it clones the true task, whose ``z`` a shown
  context does not hold). Without it the policy only ever acts on a belief of the true task, so a belief that
  cannot single out the goal (a reaching goal moved 60 px in an unknown direction lies anywhere on a ring) gets
  the behaviour of its mean, the ring's centre; with it the critic can learn what a search of the ring earns.
- ``terminate_on_success`` (paper: none; off in every preset): the training env's episodes end at their first
  success (the env's ``terminate_on_success``; the meta-test envs are left as they are). With the dense reward's
  cost per step, reaching the goal sooner is then worth more than staying near where it may be: a search pays, and
  hovering at the centre of the places the goal may be does not.
- ``w_reward`` (paper: none; 0 in every preset but Reach2D's, 10, for its particle belief below): the weight of
  ``L_reward``, the reward decoder's cross-entropy of the sparse rewards of the training contexts' rows and the replay
  rows given the ``z`` of the task's context, detached (:class:`~sb3_peril.peril.reward_decoder.RewardDecoder`; it
  never trains the encoder). With it > 0 the model has the decoder that meta-test adaptation's particle belief needs
  (``adapt(..., belief="particles")``, :mod:`sb3_peril.peril.particle_belief`): candidate latents weighed by how well
  each predicts the sparse rewards seen so far, updated at every step, so that a rollout that reached a place without
  reward rules out the latents of a goal there, and the policy moves on to the most likely one left within the same
  episode.
- ``reward_decoder_input`` (paper: none; ``"transition"`` in every preset): what the reward decoder reads of a row,
  ``"transition"`` ``(o, a, o')`` or ``"next_obs"`` ``o'`` alone (:mod:`sb3_peril.peril.reward_decoder`). On Reach3D's
  validation tasks (seed 0, ``w_reward`` 10, ``benchmarks/results/learning_validation/beyond/reward_decoder_input/``)
  the transition decoder gave the demonstrations' rewarded rows 0.97 under their task's latent, 0.64 under other
  tasks' and 0.11 with random actions in place of theirs: it read the action's size (the expert stops at the goal),
  hardly the place. ``"next_obs"`` reads the place (0.74 against 0.02) but is blurred at the 1 cm success radius: with
  it the particle belief finds 14% of the moved goals within 10 rollouts under ``altered`` (4% with the transition
  decoder) and loses 40 points of exact zero-shot, so no preset uses it.
- ``adaptation_belief`` (paper ``"posterior"``, the encoder's posterior of the context, Algorithm 3): the belief that
  meta-test adaptation holds when ``adapt`` / ``evaluate_tasks`` are not told one; ``"particles"`` is the particle
  belief above and needs ``w_reward`` > 0. ``"posterior"`` in every preset but Reach2D's (:data:`FAMILY_OPTIONS`:
  ``"particles"`` with ``w_reward`` 10), chosen on its validation tasks (seed 0,
  ``benchmarks/results/learning_validation/beyond/particles/``): under ``altered`` (the goal moved 60 px) 42% within
  3 rollouts and 60% within 10 against the frozen posterior's 8% and 16% (and 8% / 20% with its std widened 10x),
  under ``exact`` 96% zero-shot and 96% within 3 against 98% and 100% frozen. Elsewhere it costs exact figures
  (Key2D 90% within 3 against 100%, Reach3D 30% zero-shot against 84%) or adds nothing (Peg2D).

- ``adaptation_actions`` (paper: not said; ``"sample"`` in every preset): how meta-test adaptation acts when ``adapt``
  / ``evaluate_tasks`` are not told (their ``deterministic``): ``"sample"`` draws each action from the actor's squashed
  Gaussian, as in training and collection; ``"mean"`` acts on its mean (``deterministic=True``). In the contact
  families the mean action jams at the mouth where the stochastic policy slides in (an ad-hoc measurement on Peg2D
  validation tasks: 70% zero-shot on the mean, 97% sampled). The std that ``"sample"`` adds is the actor's own, which
  ``bc_loss="mse"`` leaves untrained in pre-training (about 1, pre-tanh): on ML1's push-v3 after pre-training alone
  the sampled actions solved 20% of 30 validation tasks and the mean 93% (pick-place-v3: 7% and 87%;
  ``benchmarks/results/pretraining/ML1-*_peril_s0_metaworld.txt``), and after whole runs on push's validation tasks
  (two seeds) the mean solved 100% within 3 trials against 62% and 46% sampled
  (``benchmarks/results/learning_validation/metaworld_actions/``), while on reach's the mean stopped short of some
  goals on every trial (within 3: 62% and 56% on the mean, 100% and 100% sampled): the ``metaworld`` budget's file
  sets it per env, for every variant alike (:data:`BUDGET_OPTIONS`), ``"sample"`` for reach and ``"mean"`` for the
  others.
"""

from __future__ import annotations

from typing import Any

#: accepted values of the string options
BC_LOSSES = ("nll", "mse")
ENCODER_TYPES = ("product", "pooled", "corrected")
TRAINING_CONTEXTS = ("demos", "mixed")
LATENT_SCHEDULES = ("sample", "mean", "explore", "explore_keep")
ADAPTATION_BELIEFS = ("posterior", "particles")
ADAPTATION_ACTIONS = ("sample", "mean")
REWARD_DECODER_INPUTS = ("transition", "next_obs")

_PAPER_INFERENCE: dict[str, Any] = {
    "bc_to_encoder": False,
    "bc_loss": "nll",
    "training_context": "demos",
    "latent_schedule": "sample",
    "adaptation_belief": "posterior",
    "adaptation_actions": "sample",
    "reward_decoder_input": "transition",
    "n_heldout_demos": 0,
    "normalize_context": False,
    "pretraining_learning_rate": None,
    "pretraining_patience": 0,
    "critic_warmup_updates": 0,
    "critic_encoder_weight": 1.0,
    "actor_q_scale": None,
    "encoder_type": "product",
    "condition_share": 0.0,
    "w_infer": 1.0,
    "act_under_conditions": False,
    "terminate_on_success": False,
    "demo_noise": 0.0,
    "demo_noise_from": "start",
}
_FIXED_INFERENCE: dict[str, Any] = {
    "bc_to_encoder": True,
    "bc_loss": "mse",
    "training_context": "mixed",
    "latent_schedule": "explore",
    "adaptation_belief": "posterior",
    "adaptation_actions": "sample",
    "reward_decoder_input": "transition",
    "n_heldout_demos": 3,
    "normalize_context": True,
    "pretraining_learning_rate": 1e-3,
    "pretraining_patience": 0,
    "critic_warmup_updates": 0,
    "critic_encoder_weight": 0.1,
    "actor_q_scale": 1.0,
    "encoder_type": "product",
    "condition_share": 0.0,
    "w_infer": 1.0,
    "act_under_conditions": False,
    "terminate_on_success": False,
    "demo_noise": 0.0,
    "demo_noise_from": "start",
}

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
    "metail": _META_RL,  # the tuning's choice is the recipe as written (benchmarks/results/tuning/NOTES.md)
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
#: the variants whose tuning (benchmarks/results/tuning/choices.json) chose another learning rate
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
