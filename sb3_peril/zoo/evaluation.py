"""Meta-test evaluation (paper Algorithm 3) of the project's algorithms during rl-zoo3 training and tuning.

Evaluation (``--eval-freq``) is meta-test adaptation on the model's held-out test tasks:
:class:`MetaTestEvalCallback` writes ``evaluations.npz`` in the run folder, where ``rl_zoo3.plots`` reads it, with

- ``timesteps`` ``[n_evals]``: environment steps collected so far;
- ``results`` ``[n_evals, n_tasks]``: mean dense return over the adaptation rollouts of each test task;
- ``ep_lengths`` ``[n_evals, n_tasks]``: mean rollout length of each test task;
- ``successes`` ``[n_evals, n_tasks]``: whether each test task was solved within 3 rollouts (``K < 3``), so
  ``successes.mean(1)`` is the success after 3 rollouts (``rl_zoo3.plots.all_plots --key successes``);
- ``k_shots`` ``[n_evals, n_tasks]`` (``inf`` if never solved), ``zero_shot`` ``[n_evals, n_tasks]``,
  ``success_per_rollout`` / ``returns_per_rollout`` ``[n_evals, n_tasks, n_rollouts]``;

and ``latents.npz`` (the adaptation latents of every evaluation with the test tasks' family, goal and alpha) for
``sb3-peril plot-latents``. ``--eval-episodes`` is the number of adaptation rollouts per test task (at least 3).
The score of an evaluation (best model, Optuna objective) is :func:`meta_test_score`;
:class:`MetaTestTrialEvalCallback` reports it to ``-optimize`` trials.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import optuna
from rl_zoo3.callbacks import TrialEvalCallback
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_peril import PERIL
from sb3_peril.task_interface import task_to_dict


def meta_test_score(summary: dict[str, Any]) -> float:
    """The score of a meta-test evaluation: success after 3 rollouts, ties broken by the dense return.

    ``success_after_3 + 1e-5 * clip(mean return, -500, 500)``: the return term stays within +-0.005, strictly below
    one task's worth of success for fewer than 100 test tasks, so it only orders evaluations with equal success
    (useful for Optuna when no trial solves a task yet).

    :param summary: the result of :meth:`PERIL.evaluate_tasks <sb3_peril.PERIL.evaluate_tasks>`.
    """
    mean_return = float(np.mean(summary["mean_return_per_rollout"]))
    return float(summary["success_after_3"]) + 1e-5 * float(np.clip(mean_return, -500.0, 500.0))


class MetaTestEvalCallback(EvalCallback):
    """``EvalCallback`` whose evaluation is meta-test adaptation on the model's held-out test tasks.

    Every ``eval_freq`` calls, :meth:`PERIL.evaluate_tasks <sb3_peril.PERIL.evaluate_tasks>` adapts to each test task
    from its ``k`` demonstrations over ``max(n_eval_episodes, 3)`` rollouts; the results go to
    ``<log_path>/evaluations.npz`` and ``<log_path>/latents.npz`` (layout in :mod:`sb3_peril.zoo.evaluation`), to the logger
    (``eval/success_after_3``, ``eval/success_rate`` (the same), ``eval/zero_shot_rate``, ``eval/k_min``,
    ``eval/k_mean``, ``eval/k_max``, ``eval/mean_reward``, ``eval/mean_ep_length``), and the best model by
    :func:`meta_test_score` to ``<best_model_save_path>/best_model.zip``. A model that is not a PERIL gets the
    ordinary ``EvalCallback`` evaluation.

    :param eval_env: evaluation env (its first sub-env is used when it is a ``DummyVecEnv``, else a copy of the
        model's env).
    :param callback_on_new_best: called on a new best score.
    :param callback_after_eval: called after each evaluation.
    :param n_eval_episodes: adaptation rollouts per test task (at least 3 are made).
    :param eval_freq: evaluate every ``eval_freq`` calls (environment steps / ``n_envs``).
    :param log_path: folder of ``evaluations.npz`` and ``latents.npz``.
    :param best_model_save_path: folder of ``best_model.zip``.
    :param deterministic: act on the actor's mean (``None``: the model's option ``adaptation_actions``).
    :param render: unused (kept for the zoo's signature).
    :param verbose: verbosity.
    :param warn: unused for PERIL models.
    :param n_eval_tasks: evaluate on the first ``n_eval_tasks`` test tasks only (default all).
    :param seed: seed of the adaptation rollouts (the same at every evaluation, so curves compare like with like).
    """

    def __init__(
        self,
        eval_env: gym.Env | VecEnv,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        n_eval_episodes: int = 5,
        eval_freq: int = 10000,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool | None = None,
        render: bool = False,
        verbose: int = 1,
        warn: bool = True,
        n_eval_tasks: int | None = None,
        seed: int = 0,
    ) -> None:
        super().__init__(
            eval_env,
            callback_on_new_best=callback_on_new_best,
            callback_after_eval=callback_after_eval,
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            log_path=log_path,
            best_model_save_path=best_model_save_path,
            deterministic=bool(deterministic),
            render=render,
            verbose=verbose,
            warn=warn,
        )
        #: what meta-test evaluation is told (``None``: the model's option ``adaptation_actions``)
        self.meta_test_deterministic = deterministic
        self.n_eval_tasks = n_eval_tasks
        self.eval_seed = int(seed)
        self.latents_path = None if log_path is None else os.path.join(log_path, "latents.npz")
        self.best_score = -np.inf
        self.last_summary: dict[str, Any] | None = None
        self._history: dict[str, list[np.ndarray]] = {}
        self._latents_history: list[np.ndarray] = []

    @property
    def n_rollouts(self) -> int:
        """Adaptation rollouts per test task."""
        return max(int(self.n_eval_episodes), 3)

    def _single_env(self, model: PERIL) -> gym.Env:
        """The env the adaptation rollouts run in.

        :param model: the model.
        """
        if isinstance(self.eval_env, DummyVecEnv):
            return self.eval_env.envs[0]
        return model.make_single_env()

    def _init_callback(self) -> None:
        if not isinstance(self.model, PERIL):
            super()._init_callback()
            return
        for folder in (self.best_model_save_path, None if self.log_path is None else os.path.dirname(self.log_path)):
            if folder is not None:
                os.makedirs(folder, exist_ok=True)
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.init_callback(self.model)

    def _on_step(self) -> bool:
        if not isinstance(self.model, PERIL):
            return super()._on_step()
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            return self.evaluate()
        return True

    def evaluate(self) -> bool:
        """Run one meta-test evaluation now, log and save it; return whether training should continue."""
        model = self.model
        assert isinstance(model, PERIL)
        tasks = self._evaluation_tasks(model)
        summary = model.evaluate_tasks(
            tasks,
            n_rollouts=self.n_rollouts,
            deterministic=self.meta_test_deterministic,
            env=self._single_env(model),
            seed=self.eval_seed,
        )
        model.policy.set_training_mode(False)
        self.last_summary = summary
        results = summary["results"]
        returns = np.stack([r.returns for r in results])
        lengths = np.stack([r.lengths for r in results]).astype(np.float64)
        score = meta_test_score(summary)
        self.last_mean_reward = score
        self._record(summary, returns, lengths, score)
        if self.log_path is not None:
            np.savez(self.log_path, **{key: np.stack(values) for key, values in self._history.items()})  # type: ignore[arg-type]
        if self.latents_path is not None:
            self._save_latents(model, tasks, results)
        self._log(summary, returns, lengths, score, len(tasks))
        return self._after_evaluation(model, score)

    def _evaluation_tasks(self, model: PERIL) -> list[Any]:
        """The test tasks evaluated on: the model's, the first ``n_eval_tasks`` of them if that is set.

        :param model: the model.
        :raises ValueError: if there are none.
        """
        tasks = list(model.test_tasks)
        if self.n_eval_tasks is not None:
            tasks = tasks[: int(self.n_eval_tasks)]
        if not tasks:
            raise ValueError("MetaTestEvalCallback: the model has no test tasks to evaluate on")
        return tasks

    def _record(self, summary: dict[str, Any], returns: np.ndarray, lengths: np.ndarray, score: float) -> None:
        """Append one evaluation to the history written to ``evaluations.npz``.

        :param summary: the result of :meth:`PERIL.evaluate_tasks <sb3_peril.PERIL.evaluate_tasks>`.
        :param returns: dense returns ``[n_tasks, n_rollouts]``.
        :param lengths: rollout lengths ``[n_tasks, n_rollouts]``.
        :param score: the evaluation's :func:`meta_test_score`.
        """
        k_shots = np.asarray(summary["k_shots"], dtype=np.float64)
        record = {
            "timesteps": np.asarray(self.num_timesteps),
            "results": returns.mean(axis=1),
            "ep_lengths": lengths.mean(axis=1),
            "successes": k_shots < 3,
            "k_shots": k_shots,
            "zero_shot": k_shots == 0,
            "success_per_rollout": np.stack([r.successes for r in summary["results"]]),
            "returns_per_rollout": returns,
            "scores": np.asarray(score),
        }
        for key, value in record.items():
            self._history.setdefault(key, []).append(value)

    def _log(self, summary: dict[str, Any], returns: np.ndarray, lengths: np.ndarray, score: float, n_tasks: int) -> None:
        """Write one evaluation's metrics to the logger (and print them with ``verbose >= 1``), then dump the logger.

        :param summary: the result of :meth:`PERIL.evaluate_tasks <sb3_peril.PERIL.evaluate_tasks>`.
        :param returns: dense returns ``[n_tasks, n_rollouts]``.
        :param lengths: rollout lengths ``[n_tasks, n_rollouts]``.
        :param score: the evaluation's :func:`meta_test_score`.
        :param n_tasks: the number of test tasks evaluated on.
        """
        self.logger.record("eval/success_after_3", float(summary["success_after_3"]))
        self.logger.record("eval/success_rate", float(summary["success_after_3"]))
        self.logger.record("eval/zero_shot_rate", float(summary["zero_shot_rate"]))
        for key in ("k_min", "k_mean", "k_max"):
            self.logger.record(f"eval/{key}", float(summary[key]))
        self.logger.record("eval/mean_reward", float(returns.mean()))
        self.logger.record("eval/mean_ep_length", float(lengths.mean()))
        self.logger.record("eval/score", score)
        if self.verbose >= 1:
            print(
                f"Meta-test eval num_timesteps={self.num_timesteps}: success after 3 rollouts "
                f"{100 * summary['success_after_3']:.0f}%, zero-shot {100 * summary['zero_shot_rate']:.0f}%, "
                f"K-mean {summary['k_mean']:.2f}, mean return {returns.mean():.2f} ({n_tasks} test tasks x "
                f"{self.n_rollouts} rollouts)"
            )
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)

    def _after_evaluation(self, model: PERIL, score: float) -> bool:
        """Keep the best model and run the callbacks after an evaluation; return whether training should continue.

        :param model: the model.
        :param score: the evaluation's :func:`meta_test_score`.
        """
        continue_training = True
        if score > self.best_score:
            self.best_score = score
            self.best_mean_reward = score
            if self.verbose >= 1:
                print("New best meta-test score!")
            if self.best_model_save_path is not None:
                model.save(os.path.join(self.best_model_save_path, "best_model"))
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training

    def _save_latents(self, model: PERIL, tasks: Sequence[Any], results: Sequence[Any]) -> None:
        """Write the adaptation latents of every evaluation so far, with the test tasks, to ``latents.npz``.

        :param model: the model.
        :param tasks: the test tasks evaluated on.
        :param results: their adaptation results.
        """
        self._latents_history.append(np.stack([r.latents for r in results]))
        fields = [task_to_dict(t) for t in tasks]
        goals = [np.asarray(f.get("goal", []), dtype=np.float64) for f in fields]
        width = max((len(g) for g in goals), default=0)
        goal_array = np.full((len(tasks), width), np.nan)
        for i, g in enumerate(goals):
            goal_array[i, : len(g)] = g
        assert self.latents_path is not None
        np.savez(
            self.latents_path,
            timesteps=np.stack(self._history["timesteps"]),
            latents=np.stack(self._latents_history),
            task_index=np.arange(len(tasks)),
            task_family=np.asarray([str(f.get("family", "")) for f in fields]),
            task_goal=goal_array,
            task_alpha=np.asarray([float(f.get("alpha", 0.0)) for f in fields]),
            k_shots=np.stack(self._history["k_shots"]),
            env_id=np.asarray(str(model.env_id or "")),
            variant=np.asarray(model.variant),
        )


class MetaTestTrialEvalCallback(TrialEvalCallback, MetaTestEvalCallback):
    """The zoo's ``TrialEvalCallback`` (Optuna reporting and pruning) on :class:`MetaTestEvalCallback`'s evaluation.

    The value reported to the trial (and the trial's objective) is :func:`meta_test_score`.

    :param eval_env: evaluation env.
    :param trial: the Optuna trial.
    :param n_eval_episodes: adaptation rollouts per test task (at least 3).
    :param eval_freq: evaluate every ``eval_freq`` calls.
    :param deterministic: act on the actor's mean (``None``: the model's option ``adaptation_actions``).
    :param verbose: verbosity.
    :param best_model_save_path: folder of the trial's best model (``--optimization-log-path``).
    :param log_path: folder of the trial's ``evaluations.npz``.
    """

    def __init__(
        self,
        eval_env: VecEnv,
        trial: optuna.Trial,
        n_eval_episodes: int = 5,
        eval_freq: int = 10000,
        deterministic: bool | None = None,
        verbose: int = 0,
        best_model_save_path: str | None = None,
        log_path: str | None = None,
    ) -> None:
        super().__init__(
            eval_env,
            trial,
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            deterministic=deterministic,  # type: ignore[arg-type]  # forwarded to MetaTestEvalCallback, which takes None
            verbose=verbose,
            best_model_save_path=best_model_save_path,
            log_path=log_path,
        )
