"""rl-zoo3 integration: PERIL and its baselines as zoo algorithms, their Optuna search space, and meta-test evaluation.

rl-zoo3 has no plugin mechanism. :func:`register` puts the algorithms into the zoo's one ``ALGOS`` dict (shared by
``train``, ``enjoy`` and ``record_video``) and the samplers/converters into ``rl_zoo3.hyperparams_opt``'s
``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``:

================  ===========================  =========================================================
``--algo``        class                        variant (:data:`sb3_peril.PRESETS`)
================  ===========================  =========================================================
``peril``         :class:`ZooPERIL`            ``peril``
``peril_a``       :class:`PERILA`              ``peril_a`` (PERIL + auxiliary belief loss)
``metail``        :class:`MetaIL`              ``metail`` (its tuning's choice: the recipe as written)
``metail_paper``  :class:`MetaILPaper`         ``metail_paper`` (the paper's recipe as written)
``pearl``         :class:`PEARL`               ``pearl`` (its tuning's choice)
``pearl_paper``   :class:`PEARLPaper`          ``pearl_paper`` (the paper's recipe as written)
================  ===========================  =========================================================

The modules: :mod:`~sb3_peril.zoo.algorithms` (the classes above, which also accept a Minari dataset as
``demonstrations``), :mod:`~sb3_peril.zoo.search_space` (``-optimize``), :mod:`~sb3_peril.zoo.registration`,
:mod:`~sb3_peril.zoo.configs` (the ``hyperparams/`` files and budgets), :mod:`~sb3_peril.zoo.evaluation` (meta-test
evaluation and the layout of ``evaluations.npz``), :mod:`~sb3_peril.zoo.experiment` (the zoo's ``ExperimentManager``
with that evaluation), and the command line: :mod:`~sb3_peril.zoo.cli` (``sb3-peril``), :mod:`~sb3_peril.zoo.train`,
:mod:`~sb3_peril.zoo.enjoy`, :mod:`~sb3_peril.zoo.record_video` and :mod:`~sb3_peril.zoo.argv_rewriting`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sb3_peril.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from sb3_peril.zoo.algorithms import PEARL, PERILA, ZOO_ALGOS, MetaIL, MetaILPaper, PEARLPaper, ZooPERIL
    from sb3_peril.zoo.configs import BUDGETS, budget_kwargs, default_config, hyperparams_dir
    from sb3_peril.zoo.evaluation import MetaTestEvalCallback, MetaTestTrialEvalCallback, meta_test_score
    from sb3_peril.zoo.experiment import PERILExperimentManager
    from sb3_peril.zoo.registration import register
    from sb3_peril.zoo.search_space import SEARCH_SPACE, convert_peril_params, sample_peril_params

#: the public names by module, imported on first use, so that the ``sb3-peril`` command line
#: (:mod:`sb3_peril.zoo.cli`) imports rl-zoo3, torch and Optuna only for a command that needs them
_MODULES = {
    "sb3_peril.zoo.algorithms": ("PEARL", "PERILA", "ZOO_ALGOS", "MetaIL", "MetaILPaper", "PEARLPaper", "ZooPERIL"),
    "sb3_peril.zoo.configs": ("BUDGETS", "budget_kwargs", "default_config", "hyperparams_dir"),
    "sb3_peril.zoo.evaluation": ("MetaTestEvalCallback", "MetaTestTrialEvalCallback", "meta_test_score"),
    "sb3_peril.zoo.experiment": ("PERILExperimentManager",),
    "sb3_peril.zoo.registration": ("register",),
    "sb3_peril.zoo.search_space": ("SEARCH_SPACE", "convert_peril_params", "sample_peril_params"),
}
_LAZY = {name: module for module, names in _MODULES.items() for name in names}

__getattr__, __dir__ = lazy_exports(__name__, globals(), _LAZY)


__all__ = [
    "BUDGETS",
    "PEARL",
    "PERILA",
    "SEARCH_SPACE",
    "ZOO_ALGOS",
    "MetaIL",
    "MetaILPaper",
    "MetaTestEvalCallback",
    "MetaTestTrialEvalCallback",
    "PEARLPaper",
    "PERILExperimentManager",
    "ZooPERIL",
    "budget_kwargs",
    "convert_peril_params",
    "default_config",
    "hyperparams_dir",
    "meta_test_score",
    "register",
    "sample_peril_params",
]
