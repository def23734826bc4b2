"""One run of the reproduction sweep (``benchmarks/reproduce.py``): meta-train a method on a family, evaluate on the
test tasks with the evaluation protocol every ``eval_freq`` environment steps and at the end, and return the record."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from bench_learning import EVAL_SEED, budget_config, meta_test_tasks, protocol, provenance
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter, Logger

import peril_envs
from sb3_peril import PERIL, NoisyBC
from sb3_peril.peril.options import OPTION_NAMES


class MetaTestCurve(BaseCallback):
    """Evaluates with ``evaluate`` after the first collection that reaches each multiple of ``every`` steps, short of
    ``total`` (the final evaluation follows the last update). ``seconds`` / ``epoch_seconds``: time spent evaluating
    in all / in the timed collection epochs (not in the initial collection). ``on_point``, if given, receives each
    point as it is added (``benchmarks/tune.py`` reports it to ASHA)."""

    def __init__(
        self,
        every: int,
        total: int,
        evaluate: Callable[[], dict[str, Any]],
        on_point: Callable[[dict[str, float]], None] | None = None,
    ) -> None:
        super().__init__()
        self.every, self.total, self.evaluate, self.on_point = every, total, evaluate, on_point
        self.next_at, self.seconds, self.epoch_seconds = every, 0.0, 0.0
        self.points: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.num_timesteps < self.next_at or self.num_timesteps >= self.total:
            return
        start = time.perf_counter()
        summary = self.evaluate()
        self.seconds += time.perf_counter() - start
        if getattr(self.model, "_initial_collection_done", False):
            self.epoch_seconds += time.perf_counter() - start
        self.points.append(
            {
                "timesteps": float(self.num_timesteps),
                "zero_shot_rate": summary["zero_shot_rate"],
                "success_after_3": summary["success_after_3"],
                "k_mean_capped": summary["k_mean_capped"],
            }
        )
        if self.on_point is not None:
            self.on_point(self.points[-1])
        while self.next_at <= self.num_timesteps:
            self.next_at += self.every


class EpochTimes(KVWriter):
    """Sums the collection and update seconds PERIL logs each epoch."""

    def __init__(self) -> None:
        self.totals = {"time/collection_s": 0.0, "time/update_s": 0.0}

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        for key in self.totals:
            self.totals[key] += float(key_values.get(key, 0.0))

    def close(self) -> None:
        pass


def measure_run(config: dict[str, Any]) -> dict[str, Any]:
    """The record of one run (see ``reproduce.py``) for ``config``: ``env_id``, ``method``, ``seed``, ``budget``,
    ``eval_freq``, ``n_trials``, ``n_rollouts``, ``n_timesteps`` (``None``: the budget's), ``overrides``, ``command``,
    ``condition`` (of the curve and the record's rows), ``extra_conditions`` (the final model's protocol under each,
    in ``record["conditions"]``), ``held_out`` (``None``, or a 2D family left out of Multi2D's meta-training and
    evaluated on: its own family's test tasks, the same as its in-family runs'), ``model_path`` (where the trained
    model is saved before its final evaluation; absent or ``None``: not saved) and ``device`` (torch's; absent:
    ``"cpu"``)."""
    env_id, method, seed = config["env_id"], config["method"], int(config["seed"])
    device = config.get("device", "cpu")
    variant = method if method != "noisy_bc" else "peril"
    settings = budget_config(env_id, variant, config["budget"])
    settings.update(config["overrides"])
    total = int(settings.pop("n_timesteps") if config["n_timesteps"] is None else config["n_timesteps"])
    settings.pop("n_timesteps", None)
    held_out = config.get("held_out")
    if held_out is None:
        env = gym.make(env_id)
        test_env_id, n_split = env_id, (settings["n_train_tasks"], settings["n_test_tasks"])
    else:
        env = gym.make(env_id, families=[family for family in peril_envs.FAMILIES_2D if family != held_out])
        test_env_id = f"{held_out}-v0"
        own = budget_config(test_env_id, variant, config["budget"])
        n_split = (own["n_train_tasks"], int(config["overrides"].get("n_test_tasks", own["n_test_tasks"])))
    test_tasks, test_demos = meta_test_tasks(env, test_env_id, *n_split, settings["n_demos"])
    n_trials, n_rollouts = int(config["n_trials"]), int(config["n_rollouts"])
    condition = config.get("condition", "exact")
    curve_demos = None if condition == "altered" else test_demos
    record: dict[str, Any] = {
        "env": env_id,
        "method": method,
        "seed": seed,
        "budget": config["budget"],
        "condition": condition,
        "n_trials": n_trials,
        "n_rollouts": n_rollouts,
        "device": device,
        **provenance(config["command"]),
    }
    start = time.perf_counter()
    model: Any
    if held_out is not None:
        record["held_out"] = held_out
    if method == "noisy_bc":
        model = NoisyBC(env, n_demos=settings["n_demos"], seed=seed, device=device)
        record["config"] = {
            "n_demos": settings["n_demos"],
            "noise_fraction": model.noise_fraction,
            "learning_rate": model.learning_rate,
            "n_steps": model.n_steps,
        }
        record["curve"], train_s, times = [], 0.0, {"time/collection_s": 0.0, "time/update_s": 0.0}
        curve_s = curve_epoch_s = 0.0
    else:
        model = PERIL(env_id if held_out is None else env, variant=method, seed=seed, device=device, **settings)
        record["config"] = {**settings, "learning_rate": model.learning_rate, "n_timesteps": total}
        record["options"] = {name: getattr(model, name) for name in OPTION_NAMES}  # the preset as the family resolved it
        epoch_times = EpochTimes()
        model.set_logger(Logger(None, [epoch_times]))
        curve = MetaTestCurve(
            int(config["eval_freq"]),
            total,
            lambda: model.evaluate_tasks(
                test_tasks, curve_demos, n_rollouts, seed=EVAL_SEED, n_trials=n_trials, condition=condition
            ),
        )
        model.learn(total_timesteps=total, callback=curve)
        train_s, times = time.perf_counter() - start, epoch_times.totals
        if config.get("model_path"):  # kept before the final evaluation, for measuring it again (--reevaluate)
            Path(config["model_path"]).parent.mkdir(parents=True, exist_ok=True)
            model.save(config["model_path"])
        curve_s, curve_epoch_s = curve.seconds, curve.epoch_seconds
        record["curve"] = curve.points
        record["num_timesteps"] = int(model.num_timesteps)
    evaluated = time.perf_counter()
    rows, adaptive = protocol(model, test_tasks, test_demos, n_rollouts, n_trials, condition)
    record.update(rows)
    extra = [c for c in config.get("extra_conditions", []) if c != condition]
    if extra:  # the same model under the other meta-test conditions
        record["conditions"] = {c: protocol(model, test_tasks, test_demos, n_rollouts, n_trials, c)[0] for c in extra}
    final_s = time.perf_counter() - evaluated
    final_point = {key: record["adaptive"][key] for key in ("zero_shot_rate", "success_after_3", "k_mean_capped")}
    record["curve"].append({"timesteps": float(record.get("num_timesteps", 0)), **final_point})
    record["wall_s"] = {
        "total": time.perf_counter() - start,
        "collection": times["time/collection_s"] - curve_epoch_s,  # the curve's evaluations ran inside epochs
        "updates": times["time/update_s"],
        "evaluation": curve_s + final_s,
        # demonstrations, the initial collection and pre-training
        "other": train_s - times["time/collection_s"] - times["time/update_s"] - (curve_s - curve_epoch_s),
    }
    record["final_eval_mean_return"] = float(np.mean(adaptive["mean_return_per_rollout"]))
    if env_id == "Multi2D-v0" and method != "noisy_bc":
        record["latents"] = adaptation_latents(adaptive, n_trials)
        if held_out is not None:  # beside them, the latents of the meta-trained families' tasks (Figure 6)
            record["latents"] = trained_family_latents(model, env, settings, held_out, record["latents"], n_rollouts)
    return record


def trained_family_latents(
    model: PERIL, env: gym.Env, settings: dict[str, Any], held_out: str, latents: dict[str, Any], n_rollouts: int
) -> dict[str, Any]:
    """``latents`` (the held-out family's) followed by those of one trial on each Multi2D test task of the families
    the model was meta-trained on."""
    tasks, demos = meta_test_tasks(env, "Multi2D-v0", settings["n_train_tasks"], settings["n_test_tasks"], settings["n_demos"])
    kept = [i for i, task in enumerate(tasks) if task.family != held_out]
    summary = model.evaluate_tasks([tasks[i] for i in kept], [demos[i] for i in kept], n_rollouts, seed=EVAL_SEED)
    trained = adaptation_latents(summary, 1)
    return {key: latents[key] + trained[key] for key in ("families", "z")}


def adaptation_latents(summary: dict[str, Any], n_trials: int) -> dict[str, Any]:
    """The latents ``z`` of every rollout of each test task's first trial (``z`` ``[n_tasks][n_rollouts][|z|]``,
    4 decimals) and the task's family, for the t-SNE figures of the paper's Figures 5 and 6."""
    firsts = summary["results"][::n_trials]  # task-major: the trials of a task are consecutive
    return {
        "families": [result.task.family for result in firsts],
        "z": [np.round(np.asarray(result.latents, dtype=np.float64), 4).tolist() for result in firsts],
    }
