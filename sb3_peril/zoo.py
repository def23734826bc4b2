"""rl-zoo3 integration: PERIL and its baselines as zoo algorithms, their Optuna samplers, and meta-test evaluation.

rl-zoo3 has no plugin mechanism. :func:`register` puts the algorithms into the zoo's one ``ALGOS`` dict (shared by
``train``, ``enjoy`` and ``record_video``) and the samplers/converters into ``rl_zoo3.hyperparams_opt``'s
``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``:

=============  ===========================  =====================================================
``--algo``     class                        variant (:mod:`sb3_peril.peril.presets`)
=============  ===========================  =====================================================
``peril``      :class:`ZooPERIL`            ``peril``
``peril_a``    :class:`PERILA`              ``peril_a`` (PERIL + auxiliary belief loss)
``metail``     :class:`MetaIL`              ``metail``
``pearl``      :class:`PEARL`               ``pearl``
=============  ===========================  =====================================================

Each is a small :class:`~sb3_peril.PERIL` subclass that fixes ``variant``; it also accepts ``demonstrations`` as a
Minari dataset id or folder (see :mod:`sb3_peril.minari_demos`), so a YAML entry can say
``demonstrations: peril/Peg2D/expert-k3-train-v0``; without ``train_tasks`` the dataset's tasks become the
training tasks.

Evaluation (``--eval-freq``) is meta-test adaptation (paper Algorithm 3) on the model's held-out test tasks:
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
The score of an evaluation (best model, Optuna objective) is :func:`meta_test_score`.

:class:`PERILExperimentManager` is the zoo's ``ExperimentManager`` with that evaluation for these algorithms (in
training and in ``-optimize`` trials); ``sb3_peril.train`` runs the zoo's ``train`` with it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import optuna
from rl_zoo3.callbacks import SaveVecNormalizeCallback, TrialEvalCallback
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_peril.demonstrations import Demonstrations
from sb3_peril.peril import PERIL
from sb3_peril.task_interface import task_to_dict

# ------------------------------------------------------------------------------ algorithms


def _load_dataset_demonstrations(value: Any) -> list[Demonstrations] | None:
    """Demonstrations from a Minari dataset id or folder (``None`` if ``value`` is not a string or path)."""
    if isinstance(value, (str, os.PathLike)):
        from sb3_peril.minari_demos import load_demonstrations

        return load_demonstrations(value)
    return None


class ZooPERIL(PERIL):
    """:class:`~sb3_peril.PERIL` with a fixed ``variant``, as registered in rl-zoo3 (``--algo peril``).

    Accepts everything :class:`~sb3_peril.PERIL` accepts, and ``demonstrations`` given as a Minari dataset id or
    folder written by ``sb3-peril demos`` (its tasks become ``train_tasks`` unless those are given).

    :param env: the environment (see :class:`~sb3_peril.PERIL`).
    :param policy: the policy.
    :param variant: must be ``None`` or the class's variant (it is fixed by the class).
    :param demonstrations: as :class:`~sb3_peril.PERIL`, or a Minari dataset id / folder.
    :param kwargs: the other arguments of :class:`~sb3_peril.PERIL`.
    """

    #: the preset of this zoo algorithm
    zoo_variant: ClassVar[str] = "peril"

    def __init__(
        self,
        env: Any = None,
        policy: Any = "MlpPolicy",
        variant: str | None = None,
        demonstrations: Any = None,
        **kwargs: Any,
    ) -> None:
        if variant is not None and str(variant).lower() != self.zoo_variant:
            raise ValueError(
                f"variant: {type(self).__name__} (rl-zoo3 algo {self.zoo_variant!r}) is the {self.zoo_variant!r} preset, "
                f"got variant={variant!r}; use --algo {variant} instead"
            )
        loaded = _load_dataset_demonstrations(demonstrations)
        if loaded is not None:
            demonstrations = loaded
            if kwargs.get("train_tasks") is None:
                kwargs["train_tasks"] = [d.task for d in loaded]
            else:
                demonstrations = {d.task: d for d in loaded}
        super().__init__(env=env, policy=policy, variant=self.zoo_variant, demonstrations=demonstrations, **kwargs)

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", **kwargs: Any) -> Any:  # type: ignore[override]
        """:meth:`PERIL.load <stable_baselines3.common.base_class.BaseAlgorithm.load>`, with dataset demonstrations.

        rl-zoo3 passes the YAML's hyperparameters when it continues training (``-i``): a ``demonstrations`` dataset
        id or folder is loaded here, ``variant`` must match the class.

        :param path: the saved model.
        :param env: the environment.
        :param device: the device.
        :param kwargs: attributes to overwrite after loading (as SB3).
        """
        variant = kwargs.pop("variant", None)
        if variant is not None and str(variant).lower() != cls.zoo_variant:
            raise ValueError(f"variant: {cls.__name__} is the {cls.zoo_variant!r} preset, got variant={variant!r}")
        loaded = _load_dataset_demonstrations(kwargs.get("demonstrations"))
        if loaded is not None:
            kwargs["demonstrations"] = loaded
        model = super().load(path, env=env, device=device, **kwargs)
        if loaded is not None and model.train_tasks:
            model.demonstrations = model._check_demonstrations({d.task: d for d in loaded})
        return model


class PERILA(ZooPERIL):
    """PERIL-A (PERIL with the auxiliary belief loss) as a zoo algorithm (``--algo peril_a``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "peril_a"


class MetaIL(ZooPERIL):
    """MetaIL as a zoo algorithm (``--algo metail``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "metail"


class PEARL(ZooPERIL):
    """PEARL (no demonstrations) as a zoo algorithm (``--algo pearl``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "pearl"


#: the zoo algorithms of the project, by ``--algo`` name
ZOO_ALGOS: dict[str, type[ZooPERIL]] = {"peril": ZooPERIL, "peril_a": PERILA, "metail": MetaIL, "pearl": PEARL}

# ------------------------------------------------------------------------------ Optuna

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


def _sampler_for(variant: str) -> Callable[[optuna.Trial, int, int, dict[str, Any]], dict[str, Any]]:
    def sampler(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
        return sample_peril_params(trial, n_actions, n_envs, additional_args, variant=variant)

    sampler.__name__ = f"sample_{variant}_params"
    sampler.__doc__ = f"Optuna sampler of the {variant!r} preset (see :func:`sample_peril_params`)."
    return sampler


def register() -> None:
    """Register the project's algorithms with rl-zoo3 (idempotent).

    Puts :data:`ZOO_ALGOS` into ``rl_zoo3.ALGOS`` and their samplers/converters into
    ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``, and imports ``peril_envs`` (which
    registers the environment ids). Call it before the zoo's entry points.
    """
    import rl_zoo3.hyperparams_opt as zoo_opt
    from rl_zoo3.utils import ALGOS

    import peril_envs  # noqa: F401

    for name, cls in ZOO_ALGOS.items():
        ALGOS[name] = cls
        zoo_opt.HYPERPARAMS_SAMPLER[name] = _sampler_for(name)  # type: ignore[assignment]
        zoo_opt.HYPERPARAMS_CONVERTER[name] = convert_peril_params  # type: ignore[assignment]


# ------------------------------------------------------------------------------ hyperparameter files

#: budgets with their own hyperparameter files: ``paper`` is ``hyperparams/<algo>.yml``, ``cpu``
#: ``hyperparams/cpu/<algo>.yml``
BUDGETS = ("paper", "cpu")


def hyperparams_dir() -> Path:
    """The project's ``hyperparams/`` folder.

    Looked up in order: ``$SB3_PERIL_HYPERPARAMS``; ``hyperparams/`` next to the ``sb3_peril`` package (a source
    checkout or an editable install); ``<sys.prefix>/share/sb3-peril/hyperparams`` (a regular install).

    :raises FileNotFoundError: if none exists.
    """
    import sys

    candidates = []
    if os.environ.get("SB3_PERIL_HYPERPARAMS"):
        candidates.append(Path(os.environ["SB3_PERIL_HYPERPARAMS"]))
    candidates.append(Path(__file__).resolve().parent.parent / "hyperparams")
    candidates.append(Path(sys.prefix) / "share" / "sb3-peril" / "hyperparams")
    for candidate in candidates:
        if (candidate / "peril.yml").is_file():
            return candidate
    raise FileNotFoundError(f"the sb3-peril hyperparams folder was not found (looked in {', '.join(map(str, candidates))})")


def default_config(algo: str, budget: str = "paper") -> Path:
    """The hyperparameter file of ``algo`` for ``budget`` (see :data:`BUDGETS`).

    :param algo: a zoo algorithm of :data:`ZOO_ALGOS`.
    :param budget: ``paper`` (the paper's A.4 values) or ``cpu`` (a small budget for 2 CPU cores).
    """
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {', '.join(BUDGETS)}, got {budget!r}")
    folder = hyperparams_dir() if budget == "paper" else hyperparams_dir() / budget
    return folder / f"{algo}.yml"


# ------------------------------------------------------------------------------ meta-test evaluation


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
    ``<log_path>/evaluations.npz`` and ``<log_path>/latents.npz`` (layout in :mod:`sb3_peril.zoo`), to the logger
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
    :param deterministic: deterministic actions.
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
        deterministic: bool = False,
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
            deterministic=deterministic,
            render=render,
            verbose=verbose,
            warn=warn,
        )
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
        tasks = list(model.test_tasks)
        if self.n_eval_tasks is not None:
            tasks = tasks[: int(self.n_eval_tasks)]
        if not tasks:
            raise ValueError("MetaTestEvalCallback: the model has no test tasks to evaluate on")
        summary = model.evaluate_tasks(
            tasks,
            n_rollouts=self.n_rollouts,
            deterministic=self.deterministic,
            env=self._single_env(model),
            seed=self.eval_seed,
        )
        model.policy.set_training_mode(False)
        self.last_summary = summary
        results = summary["results"]
        returns = np.stack([r.returns for r in results])
        successes = np.stack([r.successes for r in results])
        lengths = np.stack([r.lengths for r in results]).astype(np.float64)
        k_shots = np.asarray(summary["k_shots"], dtype=np.float64)
        score = meta_test_score(summary)
        self.last_mean_reward = score
        record = {
            "timesteps": np.asarray(self.num_timesteps),
            "results": returns.mean(axis=1),
            "ep_lengths": lengths.mean(axis=1),
            "successes": k_shots < 3,
            "k_shots": k_shots,
            "zero_shot": k_shots == 0,
            "success_per_rollout": successes,
            "returns_per_rollout": returns,
            "scores": np.asarray(score),
        }
        for key, value in record.items():
            self._history.setdefault(key, []).append(value)
        if self.log_path is not None:
            np.savez(self.log_path, **{key: np.stack(values) for key, values in self._history.items()})  # type: ignore[arg-type]
        if self.latents_path is not None:
            self._save_latents(model, tasks, results)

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
                f"K-mean {summary['k_mean']:.2f}, mean return {returns.mean():.2f} ({len(tasks)} test tasks x "
                f"{self.n_rollouts} rollouts)"
            )
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)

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
    :param deterministic: deterministic actions.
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
        deterministic: bool = False,
        verbose: int = 0,
        best_model_save_path: str | None = None,
        log_path: str | None = None,
    ) -> None:
        super().__init__(
            eval_env,
            trial,
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            deterministic=deterministic,
            verbose=verbose,
            best_model_save_path=best_model_save_path,
            log_path=log_path,
        )


class PERILExperimentManager(ExperimentManager):
    """The zoo's ``ExperimentManager``, evaluating the project's algorithms by meta-test adaptation.

    For an algorithm of :data:`ZOO_ALGOS`: ``--eval-freq`` adds a :class:`MetaTestEvalCallback` instead of the
    zoo's ``EvalCallback``, and ``-optimize`` trials report :func:`meta_test_score` (a trial whose losses turn NaN
    is pruned instead of stopping the study). Other algorithms behave exactly as in the zoo.
    """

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
                    deterministic=False,  # meta-test acts as the policy was trained (see PERIL.evaluate_tasks)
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


def is_zoo_algo(model: BaseAlgorithm | str) -> bool:
    """Whether ``model`` (a model or an ``--algo`` name) is one of the project's zoo algorithms.

    :param model: a model or an algorithm name.
    """
    if isinstance(model, str):
        return model in ZOO_ALGOS
    return isinstance(model, PERIL)
