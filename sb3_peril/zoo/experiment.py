"""The zoo's ``ExperimentManager`` with meta-test evaluation for the project's algorithms."""

from __future__ import annotations

import contextlib
import os
import shutil
from typing import Any

import optuna
from rl_zoo3.callbacks import SaveVecNormalizeCallback
from rl_zoo3.exp_manager import ExperimentManager

from sb3_peril.zoo.algorithms import ZOO_ALGOS
from sb3_peril.zoo.evaluation import MetaTestEvalCallback, MetaTestTrialEvalCallback


def _missing_folders(path: str) -> list[str]:
    """``path`` and those of its parent folders that do not exist yet, innermost first (empty if ``path`` exists)."""
    missing, folder = [], os.path.abspath(path)
    while not os.path.isdir(folder):
        missing.append(folder)
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    return missing


class PERILExperimentManager(ExperimentManager):
    """The zoo's ``ExperimentManager``, evaluating the project's algorithms by meta-test adaptation.

    For an algorithm of :data:`ZOO_ALGOS`: ``--eval-freq`` adds a :class:`MetaTestEvalCallback` instead of the
    zoo's ``EvalCallback``, and ``-optimize`` trials report :func:`~sb3_peril.zoo.evaluation.meta_test_score` (a
    trial whose losses turn NaN is pruned instead of stopping the study). Other algorithms behave exactly as in the
    zoo, except that a run whose set-up fails leaves no run folder behind (for every algorithm).
    """

    def setup_experiment(self) -> Any:
        """The zoo's set-up; when it fails (e.g. hyperparameters PERIL refuses), the run folder it made, and the
        folders above it that it made, are removed, so that a failed start leaves nothing behind."""
        made = _missing_folders(self.save_path)
        try:
            return super().setup_experiment()
        except BaseException:
            if made:
                shutil.rmtree(made[0], ignore_errors=True)
                for folder in made[1:]:
                    with contextlib.suppress(OSError):  # only while empty: another run may have started there
                        os.rmdir(folder)
            raise

    def create_callbacks(self) -> None:
        """The zoo's callbacks, with :class:`MetaTestEvalCallback` as the evaluation of the project's algorithms."""
        if self.algo not in ZOO_ALGOS:
            super().create_callbacks()
            return
        eval_freq, self.eval_freq = self.eval_freq, -1
        try:
            super().create_callbacks()  # progress bar and checkpoints
        finally:
            self.eval_freq = eval_freq
        if self.eval_freq > 0 and not self.optimize_hyperparameters:
            self.eval_freq = max(self.eval_freq // self.n_envs, 1)
            if self.verbose > 0:
                print("Creating test environment (meta-test adaptation on the held-out test tasks)")
            self.callbacks.append(
                MetaTestEvalCallback(
                    self.create_envs(self.n_eval_envs, eval_env=True),
                    callback_on_new_best=SaveVecNormalizeCallback(save_freq=1, save_path=self.params_path),
                    best_model_save_path=self.save_path,
                    n_eval_episodes=self.n_eval_episodes,
                    log_path=self.save_path,
                    eval_freq=self.eval_freq,
                    deterministic=None,  # meta-test acts as the model's option adaptation_actions says
                    verbose=self.verbose,
                )
            )

    def objective(self, trial: optuna.Trial) -> float:
        """The zoo's objective; for the project's algorithms the trial is scored by meta-test adaptation.

        :param trial: the Optuna trial.
        """
        if self.algo not in ZOO_ALGOS:
            return super().objective(trial)
        import rl_zoo3.exp_manager as zoo_exp_manager

        # the zoo builds its TrialEvalCallback by name inside objective(); ours falls back to the zoo's evaluation
        # for models that are not PERIL, so the swap is harmless for other algorithms
        zoo_exp_manager.TrialEvalCallback = MetaTestTrialEvalCallback  # type: ignore[misc]
        try:
            return super().objective(trial)
        except FloatingPointError as error:
            print(f"Trial {trial.number} pruned: {error}")
            raise optuna.TrialPruned(str(error)) from error
