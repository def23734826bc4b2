"""The Optuna search space of the project's algorithms, as rl-zoo3's ``-optimize`` samples it.

:func:`sample_peril_params` samples PERIL's own hyperparameters (:data:`SEARCH_SPACE`), :func:`convert_peril_params`
turns a stored trial's parameters into constructor arguments, and :func:`sampler_for` gives the zoo's per-algorithm
sampler (registered by :func:`sb3_peril.zoo.register`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import optuna

#: the search space of :func:`sample_peril_params` (``w_bc``/``w_mi`` only for variants that use them,
#: ``w_aux`` only for ``peril_a``)
SEARCH_SPACE: dict[str, str] = {
    "learning_rate": "log-uniform [1e-4, 1e-3]",
    "gamma": "categorical 0.95, 0.98, 0.99",
    "batch_size_pow": "int [7, 8] (batch_size 128 or 256)",
    "ent_coef": "categorical 0.05, 0.1, 0.2, auto",
    "latent_dim": "categorical 4, 8, 16",
    "reward_scale": "categorical 1, 5, 25",
    "w_kl": "log-uniform [1e-5, 1]",
    "w_bc": "log-uniform [0.1, 2] (peril, peril_a)",
    "w_mi": "log-uniform [0.05, 1] (peril, peril_a)",
    "w_aux": "log-uniform [1, 8] (peril_a)",
}


def sample_peril_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any], variant: str = "peril"
) -> dict[str, Any]:
    """Optuna sampler of PERIL's own hyperparameters (the zoo's sampler signature); see :data:`SEARCH_SPACE`.

    :param trial: the Optuna trial.
    :param n_actions: action dimension (unused).
    :param n_envs: number of envs (unused).
    :param additional_args: the zoo's extra arguments (unused).
    :param variant: the preset whose weights are searched.
    :return: constructor arguments of :class:`~sb3_peril.PERIL`.
    """
    trial.suggest_float("learning_rate", 1e-4, 1e-3, log=True)
    trial.suggest_categorical("gamma", [0.95, 0.98, 0.99])
    trial.suggest_int("batch_size_pow", 7, 8)
    trial.suggest_categorical("ent_coef", ["0.05", "0.1", "0.2", "auto"])
    trial.suggest_categorical("latent_dim", [4, 8, 16])
    trial.suggest_categorical("reward_scale", [1.0, 5.0, 25.0])
    trial.suggest_float("w_kl", 1e-5, 1.0, log=True)
    if variant in ("peril", "peril_a"):
        trial.suggest_float("w_bc", 0.1, 2.0, log=True)
        trial.suggest_float("w_mi", 0.05, 1.0, log=True)
    if variant == "peril_a":
        trial.suggest_float("w_aux", 1.0, 8.0, log=True)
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
