"""Ray Tune as the benchmarks' engine: a list of run configurations as trials, one CPU each, on a local Ray (or a
running cluster), optionally with a scheduler that stops trials early (``benchmarks/tune.py``'s ASHA). Each trial
writes its own result file, so a sweep killed part-way resumes by leaving the finished runs out of the next call
(``benchmarks/reproduce.py``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any


def run_trials(
    trainable: Callable[[dict[str, Any]], Any],
    runs: list[dict[str, Any]],
    name: str,
    storage: Path,
    max_concurrent: int = 0,
    address: str | None = None,
    scheduler: Any = None,
) -> list[dict[str, Any]]:
    """Run ``trainable`` once per element of ``runs`` (its config ``{"run": run}``) as Ray Tune trials, one CPU each,
    and return the runs in the order Ray reports them.

    :param name: the experiment's name under ``storage`` (Ray's own records of the trials).
    :param max_concurrent: most trials at once (0: one per CPU).
    :param address: a running Ray cluster (``None``: a local Ray, shut down at the end).
    :param scheduler: a Ray Tune trial scheduler (``None``: every trial runs to its end).
    :raises SystemExit: when a trial failed, with the first error.
    """
    import ray
    from ray import tune

    ray.init(address=address, include_dashboard=False, configure_logging=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        tuner = tune.Tuner(
            tune.with_resources(trainable, {"cpu": 1}),
            param_space={"run": tune.grid_search(runs)},
            tune_config=tune.TuneConfig(scheduler=scheduler, max_concurrent_trials=max_concurrent or None),
            run_config=tune.RunConfig(name=name, storage_path=str(storage.resolve()), verbose=0),
        )
        results = tuner.fit()
        errors = [r.error for r in results if r.error is not None]
        if errors:
            raise SystemExit(f"{len(errors)} trial(s) of {name} failed; the first error: {errors[0]}")
        return [r.config["run"] for r in results]
    finally:
        ray.shutdown()
