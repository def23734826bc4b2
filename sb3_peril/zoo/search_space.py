"""The Optuna search space of the project's algorithms, as rl-zoo3's ``-optimize`` samples it.

:func:`sample_peril_params` samples PERIL's own hyperparameters (:data:`SEARCH_SPACE`), :func:`convert_peril_params`
turns a stored trial's parameters into constructor arguments, and :func:`sampler_for` gives the zoo's per-algorithm
sampler (registered by :func:`sb3_peril.zoo.register`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import optuna

from sb3_peril.peril.presets import PRESETS, VARIANTS, get_preset

#: the ranges of the budget's options, the same for every variant; each holds the value of both budget files
#: (``hyperparams/peril.yml``, ``hyperparams/cpu/peril.yml``) and PERIL's defaults (``reward_scale`` 1)
LEARNING_RATE_RANGE = (1e-4, 1e-3)
GAMMAS = (0.95, 0.98, 0.99)
BATCH_SIZE_POWS = (6, 8)  # batch_size 64 (cpu budget) to 256 (paper budget)
ENT_COEFS = ("0.03", "0.05", "0.1", "0.2", "auto")
LATENT_DIMS = (4, 8, 16)
REWARD_SCALES = (1.0, 5.0, 25.0)

#: the preset weights that are searched, each log-uniform over ``[preset / spread, preset * spread]`` around the
#: variant's own preset value (:data:`~sb3_peril.peril.presets.PRESETS`), and only where that preset turns it on
#: (a value > 0: a weight that is off stays off, e.g. ``w_aux`` outside ``peril_a``)
WEIGHT_SPREADS: dict[str, float] = {"w_kl": 10.0, "w_bc": 4.0, "w_mi": 4.0, "w_aux": 4.0}


def weight_ranges(variant: str) -> dict[str, tuple[float, float]]:
    """The log-uniform ranges of the preset weights that ``variant``'s search samples, derived from its preset.

    :param variant: a preset's name (:data:`~sb3_peril.peril.presets.VARIANTS`).
    :return: ``{weight: (low, high)}`` with the preset's value inside, for every weight of :data:`WEIGHT_SPREADS` that
        the preset turns on.
    :raises ValueError: for an unknown variant.
    """
    preset = get_preset(variant)
    return {
        name: (float(preset[name]) / spread, float(preset[name]) * spread)
        for name, spread in WEIGHT_SPREADS.items()
        if preset[name] > 0
    }


def _describe_weight(name: str) -> str:
    """The line of :data:`SEARCH_SPACE` for the weight ``name``: its range in each variant that searches it."""
    ranges = {variant: weight_ranges(variant) for variant in VARIANTS}
    by_variant = [f"{variant} [{r[name][0]:g}, {r[name][1]:g}]" for variant, r in ranges.items() if name in r]
    return f"log-uniform [preset / {WEIGHT_SPREADS[name]:g}, preset x {WEIGHT_SPREADS[name]:g}]: " + ", ".join(by_variant)


#: the search space of :func:`sample_peril_params`, in words; the weights' ranges are those of :func:`weight_ranges`
SEARCH_SPACE: dict[str, str] = {
    "learning_rate": f"log-uniform [{LEARNING_RATE_RANGE[0]:g}, {LEARNING_RATE_RANGE[1]:g}]",
    "gamma": "categorical " + ", ".join(f"{g:g}" for g in GAMMAS),
    "batch_size_pow": f"int [{BATCH_SIZE_POWS[0]}, {BATCH_SIZE_POWS[1]}] (batch_size "
    f"{2 ** BATCH_SIZE_POWS[0]} to {2 ** BATCH_SIZE_POWS[1]})",
    "ent_coef": "categorical " + ", ".join(ENT_COEFS),
    "latent_dim": "categorical " + ", ".join(str(d) for d in LATENT_DIMS),
    "reward_scale": "categorical " + ", ".join(f"{r:g}" for r in REWARD_SCALES),
    **{name: _describe_weight(name) for name in WEIGHT_SPREADS if any(PRESETS[v][name] > 0 for v in VARIANTS)},
}


def sample_peril_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any], variant: str = "peril"
) -> dict[str, Any]:
    """Optuna sampler of PERIL's own hyperparameters (the zoo's sampler signature); see :data:`SEARCH_SPACE`.

    :param trial: the Optuna trial.
    :param n_actions: action dimension (unused).
    :param n_envs: number of envs (unused).
    :param additional_args: the zoo's extra arguments (unused).
    :param variant: the preset whose weights are searched, around its own values (:func:`weight_ranges`).
    :return: constructor arguments of :class:`~sb3_peril.PERIL`.
    """
    trial.suggest_float("learning_rate", *LEARNING_RATE_RANGE, log=True)
    trial.suggest_categorical("gamma", list(GAMMAS))
    trial.suggest_int("batch_size_pow", *BATCH_SIZE_POWS)
    trial.suggest_categorical("ent_coef", list(ENT_COEFS))
    trial.suggest_categorical("latent_dim", list(LATENT_DIMS))
    trial.suggest_categorical("reward_scale", list(REWARD_SCALES))
    for name, (low, high) in weight_ranges(variant).items():
        trial.suggest_float(name, low, high, log=True)
    return convert_peril_params(dict(trial.params))


def convert_peril_params(params: dict[str, Any]) -> dict[str, Any]:
    """Trial parameters (as Optuna stores them) to constructor arguments of :class:`~sb3_peril.PERIL`.

    The zoo calls it on a stored trial's parameters for ``--storage ... --study-name ... --trial-id ...``.

    :param params: ``trial.params``.
    """
    hyperparams = dict(params)
    if "batch_size_pow" in hyperparams:
        hyperparams["batch_size"] = 2 ** int(hyperparams.pop("batch_size_pow"))
    if "ent_coef" in hyperparams and hyperparams["ent_coef"] != "auto":
        hyperparams["ent_coef"] = float(hyperparams["ent_coef"])
    if "latent_dim" in hyperparams:
        hyperparams["latent_dim"] = int(hyperparams["latent_dim"])
    return hyperparams


def sampler_for(variant: str) -> Callable[[optuna.Trial, int, int, dict[str, Any]], dict[str, Any]]:
    """The zoo's sampler (``HYPERPARAMS_SAMPLER`` signature) of ``variant``'s search space.

    :param variant: the preset whose weights are searched (see :func:`sample_peril_params`).
    """

    def sampler(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
        return sample_peril_params(trial, n_actions, n_envs, additional_args, variant=variant)

    sampler.__name__ = f"sample_{variant}_params"
    sampler.__doc__ = f"Optuna sampler of the {variant!r} preset (see :func:`sample_peril_params`)."
    return sampler
