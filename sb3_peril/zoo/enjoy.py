"""Watch a trained agent with rl-zoo3: ``sb3-peril enjoy --algo peril --env Peg2D-v0`` (``python -m sb3_peril.zoo.enjoy``).

Every flag of ``python -m rl_zoo3.enjoy`` works. On top: the project's algorithms are registered, ``--algo``
defaults to ``peril``, ``--gym-packages peril_envs`` is implied, ``-f`` defaults to ``logs`` (the zoo's default
``rl-trained-agents`` holds no PERIL agent) and ``--no-render`` is implied (the envs render ``rgb_array`` only:
use ``record_video`` for pictures).

The zoo's loop calls ``model.predict(obs, state, episode_start)``: PERIL carries its task posterior in ``state``,
starting from the prior (no demonstrations); the loop never sees the sparse reward, so the posterior stays the prior
(``predict`` never invents a reward) and the agent acts task-agnostically on tasks the env draws at each reset. For
meta-test adaptation from demonstrations on the held-out test tasks, with the true sparse rewards entering the
context, use ``--meta-test`` (an sb3-peril flag): it loads the same model and prints the K-shot metrics of
``PERIL.evaluate_tasks`` over ``--n-rollouts`` rollouts (acting as the model's option ``adaptation_actions`` says,
``--deterministic`` for the mean action).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from sb3_peril.zoo.algorithms import ZOO_ALGOS
from sb3_peril.zoo.argv_rewriting import (
    ensure_gym_package,
    flag_value,
    patched_argv,
    pop_option,
    pop_switch,
    with_run_defaults,
)
from sb3_peril.zoo.registration import register

#: adaptation rollouts per test task of ``--meta-test`` without ``--n-rollouts``
DEFAULT_N_ROLLOUTS = 3

EXTRA_HELP = f"""sb3-peril enjoy: rl-zoo3's enjoy with the project's algorithms registered (peril, peril_a, metail,
  metail_paper, pearl, pearl_paper).
  --algo defaults to peril and -f to logs; --gym-packages peril_envs and --no-render are implied (the envs render
  rgb_array only: sb3-peril record_video makes videos). sb3-peril's own flags:
  --meta-test           instead of watching, meta-test the model on the held-out test tasks: adaptation from
                        demonstrations with the true sparse rewards in the context, K-shot metrics printed
                        (PERIL.evaluate_tasks); reads --algo, --env, -f, --exp-id, --load-best, --load-checkpoint,
                        --load-last-checkpoint, --device, --seed and --deterministic
  --n-rollouts N        adaptation rollouts per test task of --meta-test (default {DEFAULT_N_ROLLOUTS})
rl-zoo3's own flags follow.
"""


def prepare_argv(argv: Sequence[str]) -> list[str]:
    """The command line handed to ``rl_zoo3.enjoy`` for ``argv``.

    :param argv: the arguments (without the program name).
    """
    args = with_run_defaults(argv)
    if "--no-render" not in args:
        args.append("--no-render")
    return ensure_gym_package(args)


def meta_test(argv: Sequence[str], n_rollouts: int) -> dict[str, float]:
    """Load the model the zoo's flags in ``argv`` designate and print its meta-test K-shot metrics.

    :param argv: zoo enjoy arguments (``--algo``, ``--env``, ``-f``, ``--exp-id``, ``--load-best``, ...).
    :param n_rollouts: adaptation rollouts per test task.
    :return: the scalar metrics.
    """
    from rl_zoo3.utils import ALGOS, get_model_path

    register()
    args = model_flags(argv)
    check_run_folder(args.folder, args.algo)
    check_best_model(args)
    try:
        _, model_path, _ = get_model_path(
            args.exp_id, args.folder, args.algo, args.env, args.load_best, args.load_checkpoint, args.load_last_checkpoint
        )
    except (AssertionError, ValueError) as error:  # rl_zoo3 asserts that the run folder exists
        raise FileNotFoundError(
            f"--meta-test: no trained {args.algo} model of {args.env} under {os.path.join(args.folder, args.algo)} "
            f"({error}); train one with sb3-peril train --algo {args.algo} --env {args.env}, or pass -f / --exp-id"
        ) from error
    print(f"Loading {model_path}")
    model = ALGOS[args.algo].load(model_path, device=args.device)
    if not hasattr(model, "evaluate_tasks"):
        raise SystemExit(f"--meta-test needs a PERIL model (--algo {', '.join(ZOO_ALGOS)}), got --algo {args.algo}")
    summary = model.evaluate_tasks(n_rollouts=n_rollouts, deterministic=True if args.deterministic else None, seed=args.seed)
    metrics = {key: float(summary[key]) for key in ("k_min", "k_mean", "k_max", "zero_shot_rate", "success_after_3")}
    print(f"Meta-test on {summary['n_tasks']} held-out test tasks, {n_rollouts} rollouts each:")
    for key, value in metrics.items():
        print(f"  {key}: {value:.3f}")
    print(f"  success rate per rollout: {[round(v, 3) for v in summary['success_rate_per_rollout']]}")
    return metrics


def model_flags(argv: Sequence[str]) -> argparse.Namespace:
    """The flags of ``argv`` that say which model to load (and ``--device``, ``--seed``, ``--deterministic``), as
    rl-zoo3's enjoy reads them; the others are left.

    :param argv: zoo enjoy arguments.
    """
    from huggingface_sb3 import EnvironmentName

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default="peril")
    parser.add_argument("--env", type=EnvironmentName, required=True)
    parser.add_argument("-f", "--folder", default="logs")
    parser.add_argument("--exp-id", type=int, default=0)
    parser.add_argument("--load-best", action="store_true")
    parser.add_argument("--load-checkpoint", type=int)
    parser.add_argument("--load-last-checkpoint", action="store_true")
    parser.add_argument("--device", default="auto")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--deterministic", action="store_true")
    return parser.parse_known_args(list(argv))[0]


def check_best_model(args: argparse.Namespace) -> None:
    """With ``--load-best``, check that the run has a best model. As rl-zoo3, ``--load-best`` never falls back to
    another model: a run that stopped before its first evaluation has none, and the error says so and how to load
    its last model instead.

    :param args: the flags of :func:`model_flags`.
    :raises FileNotFoundError: naming the missing file and the run's last model.
    """
    if not args.load_best:
        return
    from rl_zoo3.utils import get_latest_run_id

    exp_id = args.exp_id or get_latest_run_id(os.path.join(args.folder, args.algo), args.env)
    run = os.path.join(args.folder, args.algo, f"{args.env}_{exp_id}")
    if exp_id <= 0 or not os.path.isdir(run) or os.path.isfile(os.path.join(run, "best_model.zip")):
        return  # rl-zoo3 names a missing run itself
    last = os.path.join(run, f"{args.env}.zip")
    how = f"drop --load-best to load the run's last model, {last}" if os.path.isfile(last) else "the run saved no model"
    raise FileNotFoundError(
        f"--load-best: {run} has no best_model.zip (a run saves one at its first evaluation, every --eval-freq steps); {how}"
    )


def check_run_folder(folder: str, algo: str) -> None:
    """Check that ``<folder>/<algo>`` (where the zoo keeps the runs of ``algo``) exists.

    :param folder: the ``-f`` folder.
    :param algo: the ``--algo``.
    :raises FileNotFoundError: naming the folder and how to make a run there.
    """
    runs = os.path.join(folder, algo)
    if not os.path.isdir(runs):
        raise FileNotFoundError(
            f"no {algo} runs in {runs!r} (no such folder): train one with sb3-peril train --algo {algo}, or point -f "
            "at the folder that holds the runs"
        )


def main(argv: Sequence[str] | None = None) -> None:
    """Run rl-zoo3's ``enjoy`` (or ``--meta-test``) with the project's algorithms registered.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    wants_help = "-h" in args or "--help" in args
    run_meta_test = pop_switch(args, "--meta-test")
    n_rollouts = int(pop_option(args, "--n-rollouts") or DEFAULT_N_ROLLOUTS)
    args = prepare_argv(args)
    register()
    if wants_help:  # our flags, then the zoo's (its parser prints them and exits), wherever the runs are
        print(EXTRA_HELP)
        run_meta_test = False
    else:
        check_run_folder(flag_value(args, "-f", "--folder") or "logs", flag_value(args, "--algo") or "peril")
        if flag_value(args, "--env") is not None:  # without --env rl-zoo3's parser names what is missing
            check_best_model(model_flags(args))
    if run_meta_test:
        meta_test(args, n_rollouts)
        return
    import rl_zoo3.enjoy as zoo_enjoy

    with patched_argv(["sb3_peril.enjoy", *args]):
        zoo_enjoy.enjoy()


if __name__ == "__main__":
    main()
