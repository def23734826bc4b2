"""Ray Tune as the benchmarks' engine: a list of run configurations as trials, on a local Ray or a running cluster,
with the resources each trial asks for, retries of trials whose worker died, and optionally a scheduler that stops
trials early (``benchmarks/tune.py``'s ASHA).

A trial hands its result back to the driver through Ray (its reported metrics, and files as a Tune checkpoint in the
run's storage), and ``on_complete`` runs on the driver as each trial finishes: ``benchmarks/reproduce.py`` writes the
run's JSON and model there, so that nothing depends on the worker nodes sharing the driver's disk, and a sweep killed
part-way resumes by leaving the runs whose JSON the driver holds out of the next call."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: what a trial asks for when the caller names nothing: one CPU, no GPU
DEFAULT_RESOURCES = {"cpu": 1.0, "gpu": 0.0}


@dataclass
class TrialsOutcome:
    """What :func:`run_trials` ran: the runs that finished, and those that failed on every try with their last error."""

    finished: list[dict[str, Any]] = field(default_factory=list)
    failed: list[tuple[dict[str, Any], str]] = field(default_factory=list)


def storage_uri(storage: Path | str) -> str:
    """``storage`` as Ray Tune's ``storage_path``: a URI (``s3://``, ``gs://``, ...) as it is, a path made absolute."""
    text = str(storage)
    return text if "://" in text else str(Path(text).resolve())


def trial_device(gpu_ids: list[Any]) -> str:
    """The torch device of a trial that Ray gave the GPUs ``gpu_ids`` (``ray.get_gpu_ids()``, a fraction of one
    included): ``"cuda"`` with any, else ``"cpu"``."""
    return "cuda" if len(gpu_ids) > 0 else "cpu"


def torch_threads(assigned: dict[str, float]) -> int:
    """Torch's threads for a trial that Ray gave ``assigned`` (``get_assigned_resources()``): its whole CPUs, at
    least one (two 1-thread trials side by side outrun one 2-thread trial on a small machine)."""
    return max(1, int(assigned.get("CPU", 1.0)))


def _completion_callback(on_complete: Callable[[dict[str, Any], dict[str, Any], Any], None]) -> Any:
    """A Ray Tune callback (run on the driver) calling ``on_complete(run, last_result, checkpoint)`` per finished trial."""
    from ray import tune

    class OnComplete(tune.Callback):  # type: ignore[misc]
        def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
            on_complete(trial.config["run"], trial.last_result, trial.checkpoint)

    return OnComplete()


def _check_resources(resources: dict[str, float], address: str | None) -> None:
    """Refuse, on a local Ray, a request no node can meet (its trials would wait forever); a cluster may still grow."""
    import ray

    if address is not None:
        return
    available = ray.cluster_resources()
    for name, key in (("cpu", "CPU"), ("gpu", "GPU")):
        if resources.get(name, 0.0) > available.get(key, 0.0):
            raise SystemExit(f"a trial asks for {resources[name]:g} {name}(s), the local Ray has {available.get(key, 0):g}")


def check_storage(storage: str, name: str) -> None:
    """Refuse a ``storage`` that some node of the cluster cannot reach (a path on the driver's own disk, with worker
    machines): the driver leaves a marker there and a task on every alive node looks for it. Ray would otherwise find
    out only when a trial reports its checkpoint, after its training.

    :raises SystemExit: naming the nodes that do not see the marker.
    """
    import ray
    from pyarrow import fs as pafs
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    filesystem, root = pafs.FileSystem.from_uri(storage)
    filesystem.create_dir(f"{root}/{name}")
    with filesystem.open_output_stream(f"{root}/{name}/.reachable"):
        pass

    @ray.remote(num_cpus=0)
    def sees_marker() -> bool:
        from pyarrow import fs as node_pafs

        node_fs, node_root = node_pafs.FileSystem.from_uri(storage)
        return bool(node_fs.get_file_info(f"{node_root}/{name}/.reachable").type != node_pafs.FileType.NotFound)

    nodes = [node for node in ray.nodes() if node["Alive"]]
    checks = [sees_marker.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)) for n in nodes]
    blind = [n["NodeManagerAddress"] for n, seen in zip(nodes, ray.get([c.remote() for c in checks])) if not seen]
    if blind:
        raise SystemExit(
            f"the storage {storage} is not reachable from the node(s) {', '.join(blind)}: pass --storage a mount every node "
            "shares or a cloud URI (docs/cluster.md)"
        )


def run_trials(
    trainable: Callable[[dict[str, Any]], Any],
    runs: list[dict[str, Any]],
    name: str,
    storage: Path | str,
    max_concurrent: int = 0,
    address: str | None = None,
    scheduler: Any = None,
    resources: dict[str, float] | None = None,
    max_failures: int = 0,
    on_complete: Callable[[dict[str, Any], dict[str, Any], Any], None] | None = None,
) -> TrialsOutcome:
    """Run ``trainable`` once per element of ``runs`` (its config ``{"run": run}``) as Ray Tune trials and return
    which finished and which failed on every try.

    :param name: the experiment's name under ``storage`` (Ray's own records of the trials, and their checkpoints).
    :param storage: Ray Tune's ``storage_path``: a local path, a mount every node shares, or a cloud URI.
    :param max_concurrent: most trials at once (0: as many as the resources allow).
    :param address: a running Ray cluster (``None``: a local Ray, shut down at the end).
    :param scheduler: a Ray Tune trial scheduler (``None``: every trial runs to its end).
    :param resources: what each trial asks for, ``{"cpu": ..., "gpu": ...}`` (fractions allowed; ``None``: one CPU).
    :param max_failures: how many times a failed trial (its worker killed, or an error) is run again.
    :param on_complete: called on the driver as each trial finishes, with its run, its last reported metrics and its
        last checkpoint (or ``None``).
    """
    import ray
    from ray import tune

    resources = {**DEFAULT_RESOURCES, **(resources or {})}
    ray.init(address=address, include_dashboard=False, configure_logging=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        _check_resources(resources, address)
        if address is not None:
            check_storage(storage_uri(storage), name)
        tuner = tune.Tuner(
            tune.with_resources(trainable, resources),
            param_space={"run": tune.grid_search(runs)},
            tune_config=tune.TuneConfig(scheduler=scheduler, max_concurrent_trials=max_concurrent or None),
            run_config=tune.RunConfig(
                name=name,
                storage_path=storage_uri(storage),
                verbose=0,
                failure_config=tune.FailureConfig(max_failures=max_failures),
                callbacks=[_completion_callback(on_complete)] if on_complete is not None else None,
            ),
        )
        results = tuner.fit()
        outcome = TrialsOutcome()
        for result in (results[i] for i in range(len(results))):
            run = (result.config or {})["run"]
            if result.error is None:
                outcome.finished.append(run)
            else:
                outcome.failed.append((run, str(result.error).strip().splitlines()[-1]))
        return outcome
    finally:
        ray.shutdown()
