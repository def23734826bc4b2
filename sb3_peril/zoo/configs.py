"""The project's rl-zoo3 hyperparameter files and their budgets."""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: budgets with their own hyperparameter files: ``paper`` is ``hyperparams/peril.yml``, ``cpu``
#: ``hyperparams/cpu/peril.yml`` (every variant shares its budget's file)
BUDGETS = ("paper", "cpu")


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
    :param budget: ``paper`` (the paper's A.4 values) or ``cpu`` (a small budget for 2 CPU cores).
    """
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {', '.join(BUDGETS)}, got {budget!r}")
    folder = hyperparams_dir() if budget == "paper" else hyperparams_dir() / budget
    own = folder / f"{algo}.yml"
    return own if own.is_file() else folder / "peril.yml"
