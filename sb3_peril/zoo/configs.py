"""The project's rl-zoo3 hyperparameter files and their budgets."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

#: budgets with their own hyperparameter files: ``paper`` is ``hyperparams/peril.yml``, ``cpu``
#: ``hyperparams/cpu/peril.yml``, ``cpu5x`` (the cpu budget with five times its env steps, for learning curves)
#: ``hyperparams/cpu5x/peril.yml``, ``metaworld`` (Meta-World's ML1 environments and ML10) ``hyperparams/metaworld/peril.yml``
#: (every variant shares its budget's file)
BUDGETS = ("paper", "cpu", "cpu5x", "metaworld")


def hyperparams_dir() -> Path:
    """The project's ``hyperparams/`` folder.

    Looked up in order: ``$SB3_PERIL_HYPERPARAMS``; ``hyperparams/`` next to the ``sb3_peril`` package (a source
    checkout or an editable install); ``<sys.prefix>/share/sb3-peril/hyperparams`` (a regular install).

    :raises FileNotFoundError: if none exists.
    """
    candidates = []
    if os.environ.get("SB3_PERIL_HYPERPARAMS"):
        candidates.append(Path(os.environ["SB3_PERIL_HYPERPARAMS"]))
    candidates.append(Path(__file__).resolve().parents[2] / "hyperparams")
    candidates.append(Path(sys.prefix) / "share" / "sb3-peril" / "hyperparams")
    for candidate in candidates:
        if (candidate / "peril.yml").is_file():
            return candidate
    raise FileNotFoundError(f"the sb3-peril hyperparams folder was not found (looked in {', '.join(map(str, candidates))})")


def default_config(algo: str, budget: str = "paper") -> Path:
    """The hyperparameter file of ``algo`` for ``budget`` (see :data:`BUDGETS`): ``<algo>.yml`` if the folder has
    one, else ``peril.yml``, the budget every variant shares (the variants differ only in their presets, so that they
    compare at equal cost).

    :param algo: a zoo algorithm of :data:`sb3_peril.zoo.ZOO_ALGOS`.
    :param budget: ``paper`` (the paper's A.4 values), ``cpu`` (a small budget for 2 CPU cores), ``cpu5x`` or
        ``metaworld``.
    """
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {', '.join(BUDGETS)}, got {budget!r}")
    folder = hyperparams_dir() if budget == "paper" else hyperparams_dir() / budget
    own = folder / f"{algo}.yml"
    return own if own.is_file() else folder / "peril.yml"


#: keys of a hyperparameter file's entry that are the zoo's, not constructor arguments of :class:`~sb3_peril.PERIL`
ZOO_ONLY_KEYS = ("n_timesteps", "policy")


def budget_kwargs(env_id: str, budget: str = "cpu", algo: str = "peril") -> dict[str, Any]:
    """The constructor arguments of :class:`~sb3_peril.PERIL` that ``budget``'s hyperparameter file gives ``env_id``,
    for the Python API: ``PERIL(env_id, **budget_kwargs(env_id, "cpu"))`` trains what ``sb3-peril train --budget cpu``
    trains (``learn()`` runs the file's ``n_timesteps``: its ``n_epochs`` after the initial collection).

    :param env_id: an env id with an entry in the file (e.g. ``"Reach2D-v0"``).
    :param budget: one of :data:`BUDGETS`.
    :param algo: the zoo algorithm whose file is read (every variant shares its budget's file).
    :return: the entry without the zoo's own keys (:data:`ZOO_ONLY_KEYS`).
    :raises ValueError: for an unknown budget, or an env without an entry (naming the envs that have one).
    """
    import yaml

    path = default_config(algo, budget)
    entries = yaml.safe_load(path.read_text())
    key = env_id.split(":")[-1]
    if key not in entries:
        raise ValueError(f"{path} has no entry for {env_id!r}; it has {', '.join(entries)}")
    return {name: value for name, value in entries[key].items() if name not in ZOO_ONLY_KEYS}
