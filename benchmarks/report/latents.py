"""The adaptation latents of the Multi2D runs (their JSON's ``latents``: each test task's family and the ``z`` of
every rollout of its first trial) as numbers for ``benchmarks/report``: how well they cluster by family.

Two measures, on the latents themselves (not on their t-SNE embedding, which only the figures use):

- the silhouette score by family (sklearn, euclidean): from -1 to 1, above 0 when a latent is nearer its own family's
  latents than the next family's on average (about 0.25 and less is read as no substantial structure, 0.5 and more
  as clear clusters);
- the nearest-neighbour family accuracy: how often the nearest latent of another test task (the rollouts of the same
  task left out, which would share its family trivially) belongs to the same family; chance is the sum of the squared
  family shares.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .runs import Run


@dataclass(frozen=True)
class Clustering:
    """The clustering of one run's latents by family."""

    silhouette: float
    nn_accuracy: float
    chance: float
    n_points: int


def latent_points(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(z [points, |z|], family [points], task [points])`` of a run's latents, ``None`` without them."""
    latents = run.record.get("latents")
    if not latents or not latents.get("z"):
        return None
    z = [np.asarray(task_z, dtype=np.float64).reshape(len(task_z), -1) for task_z in latents["z"]]
    families = np.concatenate([[family] * len(task_z) for family, task_z in zip(latents["families"], z)])
    tasks = np.concatenate([[i] * len(task_z) for i, task_z in enumerate(z)])
    return np.concatenate(z), families.astype(str), tasks


def clustering(run: Run) -> Clustering | None:
    """The :class:`Clustering` of a run's latents; ``None`` without latents or with fewer than two families."""
    points = latent_points(run)
    if points is None:
        return None
    z, families, tasks = points
    names, counts = np.unique(families, return_counts=True)
    if len(names) < 2 or len(z) <= len(names):
        return None
    from sklearn.metrics import silhouette_score

    distances = np.linalg.norm(z[:, None, :] - z[None, :, :], axis=-1)
    distances[tasks[:, None] == tasks[None, :]] = np.inf  # the task's own rollouts are left out
    nearest = np.argmin(distances, axis=1)
    shares = counts / counts.sum()
    return Clustering(
        silhouette=float(silhouette_score(z, families)),
        nn_accuracy=float(np.mean(families[nearest] == families)),
        chance=float(np.sum(shares**2)),
        n_points=len(z),
    )


def mean_clustering(runs: Sequence[Run]) -> Clustering | None:
    """The mean of :func:`clustering` over the runs that have it; ``None`` if none has."""
    values = [c for c in (clustering(run) for run in runs) if c is not None]
    if not values:
        return None
    return Clustering(
        silhouette=float(np.mean([c.silhouette for c in values])),
        nn_accuracy=float(np.mean([c.nn_accuracy for c in values])),
        chance=float(np.mean([c.chance for c in values])),
        n_points=int(np.mean([c.n_points for c in values])),
    )


def family_rates(run: Run, metric_key: str = "per_task_success_after_3") -> dict[str, float]:
    """A per-task rate of a run averaged per family of its latents' tasks (empty without latents)."""
    latents = run.record.get("latents")
    if not latents:
        return {}
    rates = np.asarray(run.record["adaptive"][metric_key], dtype=np.float64)
    families = np.asarray(latents["families"], dtype=str)
    if len(families) != len(rates):
        return {}
    return {str(f): float(rates[families == f].mean()) for f in sorted(set(families.tolist()))}


def silhouette_words(value: float) -> str:
    """The usual reading of a silhouette score."""
    if value >= 0.5:
        return "clear clusters"
    if value > 0.25:
        return "weak clusters"
    return "no substantial cluster structure"


def first_with_latents(runs: Sequence[Run]) -> Run | None:
    """The run of lowest seed among ``runs`` that has latents (the one the t-SNE figures draw)."""
    return next((run for run in runs if latent_points(run) is not None), None)
