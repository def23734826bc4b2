"""Train with rl-zoo3: ``sb3-peril train --algo peril --env Peg2D-v0`` (or ``python -m sb3_peril.train ...``).

Every flag of ``python -m rl_zoo3.train`` works (``-n``, ``--eval-freq``, ``--eval-episodes``, ``-params``, ``-conf``,
``-optimize``, ``--storage``, ``--study-name``, ``--n-trials``, ``-f``, ``--seed``, ``--vec-env``, ``-P``, ...). On top:

- the project's algorithms ``peril``, ``peril_a``, ``metail``, ``metail_paper``, ``pearl``, ``pearl_paper`` are registered
  (:func:`sb3_peril.zoo.register`); ``--algo`` defaults to ``peril``;
- ``--gym-packages peril_envs`` is implied;
- for those algorithms the hyperparameters come from the project's ``hyperparams/peril.yml`` (the paper's values)
  unless ``-conf`` is given; ``--budget cpu`` picks ``hyperparams/cpu/peril.yml`` instead (a budget that runs in
  minutes on 2 CPU cores: README.md, section "First run", has the measured time);
- ``--eval-freq`` evaluates by meta-test adaptation on the held-out test tasks
  (:class:`sb3_peril.zoo.MetaTestEvalCallback`), and ``-optimize`` trials are scored the same way.

Runs go where the zoo puts them: ``logs/<algo>/<env>_<n>/`` with ``<env>.zip``, ``evaluations.npz``,
``best_model.zip`` and ``<env>/config.yml``.

Tuning (``-optimize``) samples PERIL's own hyperparameters (:data:`sb3_peril.zoo.SEARCH_SPACE`) and scores each trial
by :func:`sb3_peril.zoo.meta_test_score` (success after 3 rollouts on the test tasks). Several processes, on one
machine or many, tune one study through a shared Optuna storage: a journal file (``--storage study.log``, works on
a shared file system) or a database URL. Tested example (two workers on one machine)::

    sb3-peril train --algo peril --env Reach2D-v0 --budget cpu -optimize --n-trials 10 --n-evaluations 4 \
        --storage logs/peril_reach2d.log --study-name peril-reach2d --seed 1 &
    sb3-peril train --algo peril --env Reach2D-v0 --budget cpu -optimize --n-trials 10 --n-evaluations 4 \
        --storage logs/peril_reach2d.log --study-name peril-reach2d --seed 2 &
    wait

With SQLite/PostgreSQL (``--storage sqlite:///peril.db``) create the study once before starting several workers at
the same instant (``optuna create-study --storage sqlite:///peril.db --study-name peril-reach2d --direction
maximize``): workers creating a fresh database schema together race. Give each worker its own ``--seed`` (the
samplers are seeded with it). Train with the best trial's values with ``--storage ... --study-name ...
--trial-id N`` (N > 0: the zoo ignores trial 0).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from sb3_peril.zoo.algorithms import ZOO_ALGOS
from sb3_peril.zoo.argv_rewriting import ensure_gym_package, flag_value, has_flag, patched_argv, pop_option
from sb3_peril.zoo.configs import BUDGETS, default_config
from sb3_peril.zoo.experiment import PERILExperimentManager
from sb3_peril.zoo.registration import register

EXTRA_HELP = """sb3-peril train: rl-zoo3's train with the project's algorithms registered (peril, peril_a, metail,
  metail_paper, pearl, pearl_paper).
  --algo defaults to peril; --gym-packages peril_envs is implied; hyperparameters default to the project's
  hyperparams/peril.yml, and
  --budget {paper,cpu,cpu5x,metaworld}  pick hyperparams/peril.yml (paper, default), hyperparams/cpu/peril.yml
                        (minutes on 2 cores; the measured time: README.md, section "First run"),
                        hyperparams/cpu5x/peril.yml (five times the cpu budget's env steps) or
                        hyperparams/metaworld/peril.yml (Meta-World's ML1 environments, ML10)
rl-zoo3's own flags follow.
"""


def prepare_argv(argv: Sequence[str]) -> list[str]:
    """The command line handed to ``rl_zoo3.train`` for ``argv`` (see the module docstring).

    :param argv: the arguments of ``sb3_peril.train`` (without the program name).
    :raises SystemExit: for an unknown algorithm, or ``--budget`` with ``-conf`` or with an algorithm that is not the
        project's.
    """
    args = list(argv)
    budget = pop_option(args, "--budget")
    if budget is not None and budget not in BUDGETS:
        raise SystemExit(f"--budget must be one of {', '.join(BUDGETS)}, got {budget!r}")
    if not has_flag(args, "--algo"):
        args = ["--algo", "peril", *args]
    algo = flag_value(args, "--algo")
    check_algo(algo, budget)
    has_conf = has_flag(args, "-conf", "--conf-file")
    if budget is not None and has_conf:
        raise SystemExit("--budget and -conf both choose the hyperparameter file: pass one of them")
    if algo in ZOO_ALGOS and not has_conf:
        args += ["--conf-file", str(default_config(algo, budget or "paper"))]
    return ensure_gym_package(args)


def check_algo(algo: str | None, budget: str | None) -> None:
    """Check ``--algo`` before rl-zoo3 parses it: an algorithm neither the project's nor rl-zoo3's, or one of
    rl-zoo3's own with ``--budget`` (the budgets' files have entries for the project's algorithms only), is refused in
    one line that names the known ones.

    :param algo: the value of ``--algo`` (``None``: left to rl-zoo3's parser).
    :param budget: the value of ``--budget`` (``None``: not given).
    :raises SystemExit: naming the algorithm and the known ones.
    """
    if algo is None or algo in ZOO_ALGOS:
        return
    from rl_zoo3.utils import ALGOS

    ours = ", ".join(ZOO_ALGOS)
    if algo not in ALGOS:
        zoo = ", ".join(name for name in ALGOS if name not in ZOO_ALGOS)
        raise SystemExit(f"--algo: unknown algorithm {algo!r}; the project's are {ours}, rl-zoo3's {zoo}")
    if budget is not None:
        raise SystemExit(
            f"--budget {budget} chooses a hyperparameter file of the project's algorithms ({ours}), and --algo {algo} is "
            "rl-zoo3's: drop --budget (rl-zoo3's own file) or pass -conf"
        )


def main(argv: Sequence[str] | None = None) -> None:
    """Run rl-zoo3's ``train`` with the project's algorithms, hyperparameters and meta-test evaluation.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    raw = list(sys.argv[1:] if argv is None else argv)
    if "-h" in raw or "--help" in raw:
        print(EXTRA_HELP)
    args = prepare_argv(raw)

    import rl_zoo3.train as zoo_train

    register()
    # rl_zoo3.train.train() builds its ExperimentManager by this module-level name
    zoo_train.ExperimentManager = PERILExperimentManager  # type: ignore[misc]
    with patched_argv(["sb3_peril.train", *args]):
        zoo_train.train()


if __name__ == "__main__":
    main()
