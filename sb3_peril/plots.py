"""Figures from rl-zoo3 run folders: learning curves (paper Figure 4) and t-SNE of adaptation latents (Figures 5-6).

- ``sb3-peril plot-curves -f logs --env Reach2D-v0 Peg2D-v0 --algos peril peril_a metail pearl -o curves.png``:
  test-task success after 3 rollouts against collected transitions, one panel per env and one line per method
  (mean over the runs ``<folder>/<algo>/<env>_<n>/evaluations.npz``, shaded min-max), from the evaluations written
  by :class:`sb3_peril.zoo.MetaTestEvalCallback`. ``--key`` plots another per-task quantity of ``evaluations.npz``
  (``results``: mean return, ``zero_shot``: zero-shot success, ``k_shots``).
- ``sb3-peril plot-latents logs/peril/Multi2D-v0_1 [more runs] -o latents.png``: t-SNE of the latents ``z`` drawn
  during meta-test adaptation (every rollout of every test task), coloured by task (left) and by task family
  (right), one row per run; from ``latents.npz`` (written by the evaluation callback; ``--eval`` picks which
  evaluation, default the last) or, with ``--from-model`` or when it is missing, by adapting the run's saved model.
- ``sb3-peril plot-train -a peril -e Reach2D-v0 -f logs -w 10 -o train.png``: rl-zoo3's ``plot_train`` (training
  episodes), which only shows its figure, written to a PNG instead.

Every command writes a PNG (``-o/--output``) with matplotlib's Agg backend and opens no window: they work on a
headless machine. ``plot-curves`` names, on stderr (a :class:`MissingRunsWarning` from :func:`plot_curves`), every
algorithm it left out for lack of runs with evaluations.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_peril.task_interface import task_to_dict

#: keys of ``evaluations.npz`` that ``plot-curves`` can plot, with their axis labels
CURVE_KEYS = {
    "successes": "test-task success after 3 rollouts",
    "zero_shot": "test-task zero-shot success",
    "results": "mean return of the adaptation rollouts",
    "k_shots": "K-shot (mean over solved test tasks)",
    "ep_lengths": "mean rollout length",
}


class MissingRunsWarning(UserWarning):
    """:func:`plot_curves` left out an (algorithm, env) because none of its runs has evaluations."""


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    return plt


def run_folders(log_folder: str | os.PathLike[str], algo: str, env_id: str) -> list[Path]:
    """The zoo's run folders ``<log_folder>/<algo>/<env_id>_<n>`` (sorted by ``n``).

    :param log_folder: the zoo's log folder (``-f``).
    :param algo: the algorithm.
    :param env_id: the env id.
    """
    folder = Path(log_folder) / algo
    if not folder.is_dir():
        return []
    pattern = re.compile(rf"^{re.escape(env_id)}_(\d+)$")
    runs = [(int(m.group(1)), p) for p in folder.iterdir() if p.is_dir() and (m := pattern.match(p.name))]
    return [p for _, p in sorted(runs)]


def curve_of(run: str | os.PathLike[str], key: str = "successes") -> tuple[np.ndarray, np.ndarray]:
    """``(timesteps, value)`` of one run's ``evaluations.npz``: ``key`` averaged over the test tasks per evaluation.

    For ``k_shots`` the mean is over the tasks solved (``nan`` if none).

    :param run: run folder.
    :param key: a key of ``evaluations.npz`` (see :data:`CURVE_KEYS`).
    :raises FileNotFoundError: without ``evaluations.npz``.
    :raises KeyError: if the key is missing.
    """
    path = Path(run) / "evaluations.npz"
    with np.load(path, allow_pickle=False) as data:
        if key not in data:
            raise KeyError(f"{path} has no {key!r} (it has {', '.join(data.files)})")
        timesteps = np.asarray(data["timesteps"], dtype=np.float64).reshape(-1)
        values = np.asarray(data[key], dtype=np.float64).reshape(len(timesteps), -1)
    if key == "k_shots":
        finite = np.where(np.isfinite(values), values, np.nan)
        with np.errstate(all="ignore"):
            mean = np.array([np.nanmean(row) if np.isfinite(row).any() else np.nan for row in finite])
        return timesteps, mean
    return timesteps, values.mean(axis=1)


def aggregate(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean, min and max of several runs' curves on the timesteps of the shortest run (others interpolated).

    :param curves: ``(timesteps, values)`` of each run.
    :return: ``(timesteps, mean, low, high)``.
    """
    if not curves:
        raise ValueError("aggregate needs at least one curve")
    grid = min((t for t, _ in curves), key=lambda t: t[-1] if len(t) else 0.0)
    stacked = np.stack([np.interp(grid, t, v) if len(t) > 1 else np.full(len(grid), v[0]) for t, v in curves])
    return grid, stacked.mean(axis=0), stacked.min(axis=0), stacked.max(axis=0)


def plot_curves(
    log_folders: Sequence[str | os.PathLike[str]],
    env_ids: Sequence[str],
    algos: Sequence[str],
    output: str | os.PathLike[str],
    key: str = "successes",
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Learning curves of several methods (paper Figure 4): one panel per env, one line per (folder, algo).

    :param log_folders: the zoo's log folders.
    :param env_ids: the env ids (one panel each).
    :param algos: the algorithms (one line each).
    :param output: the PNG to write.
    :param key: what to plot (see :data:`CURVE_KEYS`).
    :param labels: a label per log folder (default the folder names when several are given).
    :param title: figure title.
    :return: the PNG path.
    :raises FileNotFoundError: if no run has evaluations.
    :warns MissingRunsWarning: naming each (algo, env) left out because none of its runs has evaluations (the other
        lines are drawn).
    """
    if key not in CURVE_KEYS:
        raise ValueError(f"key must be one of {', '.join(CURVE_KEYS)}, got {key!r}")
    if labels is not None and len(labels) != len(log_folders):
        raise ValueError(f"labels: expected one per log folder ({len(log_folders)}), got {len(labels)}")
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(env_ids), figsize=(4.5 * len(env_ids), 3.6), squeeze=False)
    left_out: dict[str, list[str]] = {}
    n_lines = sum(
        _plot_panel(ax, env_id, log_folders, algos, key, labels, left_out.setdefault(env_id, []))
        for ax, env_id in zip(axes[0], env_ids)
    )
    if n_lines == 0:
        plt.close(fig)
        raise FileNotFoundError(
            f"no evaluations.npz for algos {list(algos)} and envs {list(env_ids)} under {[str(f) for f in log_folders]}"
        )
    if any(left_out.values()):
        missing = "; ".join(f"{', '.join(names)} on {env_id}" for env_id, names in left_out.items() if names)
        message = f"left out for lack of runs (<folder>/<algo>/<env>_<n>/evaluations.npz): {missing}"
        warnings.warn(message, MissingRunsWarning, stacklevel=2)
    if title:
        fig.suptitle(title)
    return _save_figure(plt, fig, output)


def _plot_panel(
    ax: Any,
    env_id: str,
    log_folders: Sequence[str | os.PathLike[str]],
    algos: Sequence[str],
    key: str,
    labels: Any,
    left_out: list[str],
) -> int:
    """One panel of :func:`plot_curves`: a line (the mean over runs, shaded between their min and max) per (folder,
    algo); the number of lines drawn. The name of each (folder, algo) without a run with evaluations is appended to
    ``left_out``."""
    n_lines = 0
    for f, folder in enumerate(log_folders):
        for algo in algos:
            curves = []
            for run in run_folders(folder, algo, env_id):
                try:
                    curves.append(curve_of(run, key))
                except FileNotFoundError:
                    continue
            name = algo if len(log_folders) == 1 and labels is None else f"{algo} ({(labels or log_folders)[f]})"
            if not curves:
                left_out.append(name)
                continue
            grid, mean, low, high = aggregate(curves)
            line = ax.plot(grid, mean, label=f"{name}, {len(curves)} run{'s' if len(curves) > 1 else ''}")[0]
            if len(curves) > 1:
                ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2)
            n_lines += 1
    ax.set_title(env_id)
    ax.set_xlabel("collected transitions")
    ax.set_ylabel(CURVE_KEYS[key])
    if key in ("successes", "zero_shot"):
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return n_lines


def _save_figure(plt: Any, fig: Any, output: str | os.PathLike[str]) -> Path:
    """Write ``fig`` to the PNG ``output`` (its folder made if needed), close it, return the path."""
    fig.tight_layout()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=120)
    plt.close(fig)
    return output


# -------------------------------------------------------------------------------- latents
def _env_id_of(run: Path) -> str:
    match = re.match(r"^(.*)_\d+$", run.name)
    if not match:
        raise ValueError(f"{run} is not a zoo run folder (<env>_<n>)")
    return match.group(1)


def latents_from_model(
    run: str | os.PathLike[str], n_rollouts: int = 3, best: bool = False, seed: int = 0
) -> dict[str, np.ndarray]:
    """Adapt the run's saved model to its test tasks and return the latents in ``latents.npz``'s layout (one eval).

    :param run: run folder ``<log>/<algo>/<env>_<n>``.
    :param n_rollouts: adaptation rollouts per test task.
    :param best: use ``best_model.zip`` instead of the final model.
    :param seed: seed of the rollouts.
    """
    from sb3_peril.peril import PERIL

    run = Path(run)
    env_id = _env_id_of(run)
    path = run / ("best_model.zip" if best else f"{env_id}.zip")
    model = PERIL.load(path)
    summary = model.evaluate_tasks(n_rollouts=n_rollouts, seed=seed)
    fields = [task_to_dict(r.task) for r in summary["results"]]
    width = max(len(f.get("goal", [])) for f in fields)
    goals = np.full((len(fields), width), np.nan)
    for i, f in enumerate(fields):
        goals[i, : len(f.get("goal", []))] = f.get("goal", [])
    return {
        "timesteps": np.asarray([model.num_timesteps]),
        "latents": np.stack([r.latents for r in summary["results"]])[None],
        "task_index": np.arange(len(fields)),
        "task_family": np.asarray([str(f.get("family", "")) for f in fields]),
        "task_goal": goals,
        "task_alpha": np.asarray([float(f.get("alpha", 0.0)) for f in fields]),
        "k_shots": np.asarray(summary["k_shots"], dtype=np.float64)[None],
        "env_id": np.asarray(env_id),
        "variant": np.asarray(model.variant),
    }


def load_latents(run: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The contents of a run's ``latents.npz`` (no pickles).

    :param run: run folder.
    """
    with np.load(Path(run) / "latents.npz", allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


def embed_2d(latents: np.ndarray, perplexity: float = 30.0, seed: int = 0) -> np.ndarray:
    """2-D t-SNE embedding of ``latents`` ``[n, |z|]`` (perplexity capped below ``n``; PCA for fewer than 5 points).

    :param latents: the points.
    :param perplexity: t-SNE perplexity (capped at ``(n - 1) / 3``).
    :param seed: random state.
    """
    points = np.asarray(latents, dtype=np.float64).reshape(len(latents), -1)
    n = len(points)
    if points.shape[1] <= 2:
        return np.pad(points, ((0, 0), (0, 2 - points.shape[1])))
    if n < 5:
        centred = points - points.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        return np.asarray(centred @ vt[:2].T)
    from sklearn.manifold import TSNE

    tsne = TSNE(n_components=2, perplexity=min(float(perplexity), (n - 1) / 3.0), init="pca", random_state=seed)
    return np.asarray(tsne.fit_transform(points))


def plot_latents(
    runs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str],
    evaluation: int = -1,
    from_model: bool = False,
    n_rollouts: int = 3,
    perplexity: float = 30.0,
    seed: int = 0,
) -> Path:
    """t-SNE of the adaptation latents of each run, coloured by task and by family (paper Figures 5-6).

    :param runs: run folders.
    :param output: the PNG to write.
    :param evaluation: which evaluation of ``latents.npz`` (default the last).
    :param from_model: adapt the saved model instead of reading ``latents.npz`` (also used when it is missing).
    :param n_rollouts: rollouts per test task when adapting the model.
    :param perplexity: t-SNE perplexity.
    :param seed: t-SNE random state (and rollout seed).
    :return: the PNG path.
    """
    if not runs:
        raise ValueError("runs: give at least one run folder")
    plt = _pyplot()
    fig, axes = plt.subplots(len(runs), 2, figsize=(9.0, 4.0 * len(runs)), squeeze=False)
    for row, run in zip(axes, runs):
        _plot_latent_row(plt, row, Path(run), evaluation, from_model, n_rollouts, perplexity, seed)
    return _save_figure(plt, fig, output)


def _plot_latent_row(
    plt: Any, row: Any, run: Path, evaluation: int, from_model: bool, n_rollouts: int, perplexity: float, seed: int
) -> None:
    """One row of :func:`plot_latents`: the run's t-SNE coloured by test task (left) and by family (right)."""
    data = latents_from_model(run, n_rollouts, seed=seed) if from_model or not (run / "latents.npz").is_file() else None
    data = data or load_latents(run)
    latents = np.asarray(data["latents"])[evaluation]  # [n_tasks, n_rollouts, |z|]
    n_tasks, n_r = latents.shape[:2]
    points = embed_2d(latents.reshape(n_tasks * n_r, -1), perplexity, seed)
    task_of_point = np.repeat(np.arange(n_tasks), n_r)
    families = np.asarray(data["task_family"]).astype(str)
    family_of_point = np.repeat(families, n_r)
    step = int(np.asarray(data["timesteps"]).reshape(-1)[evaluation])
    name = f"{run.parent.name} on {_env_id_of(run)} ({step} steps)"
    cmap = plt.get_cmap("tab20" if n_tasks > 10 else "tab10")
    for t in range(n_tasks):
        sel = task_of_point == t
        row[0].scatter(points[sel, 0], points[sel, 1], s=28, color=cmap(t % cmap.N), label=f"task {t}")
    row[0].set_title(f"{name}: by test task")
    if n_tasks <= 12:
        row[0].legend(fontsize=7, ncol=2)
    markers = "osD^v<>p*h"
    for f, family in enumerate(sorted(set(families.tolist()))):
        sel = family_of_point == family
        row[1].scatter(
            points[sel, 0], points[sel, 1], s=28, marker=markers[f % len(markers)], color=f"C{f}", label=family or "?"
        )
    row[1].set_title(f"{name}: by family")
    row[1].legend(fontsize=8)
    for ax in row:
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("t-SNE 1")
        ax.set_ylabel("t-SNE 2")


# ------------------------------------------------------------------------------------ CLIs
def main_curves(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sb3-peril plot-curves``.

    :param argv: arguments (default ``sys.argv[1:]``).
    :return: exit status.
    """
    parser = argparse.ArgumentParser(
        prog="sb3-peril plot-curves",
        description="Test-task success against collected transitions for several methods (paper Figure 4).",
    )
    parser.add_argument("-f", "--log-folders", nargs="+", default=["logs"], help="rl-zoo3 log folders (default logs)")
    parser.add_argument("-e", "--env", nargs="+", required=True, help="env ids, one panel each")
    parser.add_argument(
        "-a", "--algos", nargs="+", default=["peril", "peril_a", "metail", "pearl"], help="algorithms, one line each"
    )
    parser.add_argument("-k", "--key", default="successes", choices=sorted(CURVE_KEYS), help="what to plot")
    parser.add_argument("-l", "--labels", nargs="+", default=None, help="a label per log folder")
    parser.add_argument("-o", "--output", default="curves.png", help="PNG to write (default curves.png)")
    parser.add_argument("--title", default=None, help="figure title")
    args = parser.parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MissingRunsWarning)
        path = plot_curves(
            args.log_folders, args.env, args.algos, args.output, key=args.key, labels=args.labels, title=args.title
        )
    for warning in caught:
        if issubclass(warning.category, MissingRunsWarning):
            print(f"sb3-peril plot-curves: {warning.message}", file=sys.stderr)
        else:
            warnings.showwarning(warning.message, warning.category, warning.filename, warning.lineno)
    print(f"Wrote {path}")
    return 0


@contextlib.contextmanager
def _show_saves_to(output: Path) -> Iterator[list[Path]]:
    """While open, ``pyplot.show()`` writes the current figure to ``output`` (Agg backend: nothing opens a window);
    the paths written are appended to the list it yields."""
    plt = _pyplot()
    written: list[Path] = []

    def save(*args: Any, **kwargs: Any) -> None:
        output.parent.mkdir(parents=True, exist_ok=True)
        plt.gcf().savefig(output, dpi=120)
        plt.close(plt.gcf())
        written.append(output)

    shown = plt.show
    plt.show = save
    try:
        yield written
    finally:
        plt.show = shown


def main_train(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sb3-peril plot-train``: rl-zoo3's ``plot_train`` (training episodes of the zoo's monitor
    files), its figure written to ``-o`` instead of shown, so that it works on a headless machine.

    :param argv: arguments (default ``sys.argv[1:]``): every flag of ``python -m rl_zoo3.plots.plot_train`` and
        ``-o/--output`` (default ``train.png``).
    :return: exit status.
    """
    from rl_zoo3.plots.plot_train import plot_train

    from sb3_peril.zoo.argv_rewriting import patched_argv, pop_option

    args = list(sys.argv[1:] if argv is None else argv)
    output = Path(pop_option(args, "-o") or pop_option(args, "--output") or "train.png")
    if "-h" in args or "--help" in args:
        print("sb3-peril plot-train: rl-zoo3's plot_train, the figure written to -o/--output PNG (default train.png)")
    with patched_argv(["sb3-peril plot-train", *args]), _show_saves_to(output) as written:
        plot_train()
    if not written:
        raise FileNotFoundError(f"plot_train drew no figure for {' '.join(args)}")
    print(f"Wrote {output}")
    return 0


def main_latents(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sb3-peril plot-latents``.

    :param argv: arguments (default ``sys.argv[1:]``).
    :return: exit status.
    """
    parser = argparse.ArgumentParser(
        prog="sb3-peril plot-latents",
        description="t-SNE of meta-test adaptation latents coloured by task and by family (paper Figures 5-6).",
    )
    parser.add_argument("runs", nargs="+", help="run folders logs/<algo>/<env>_<n>, one row each")
    parser.add_argument("-o", "--output", default="latents.png", help="PNG to write (default latents.png)")
    parser.add_argument("--eval", type=int, default=-1, help="which evaluation of latents.npz (default -1: the last)")
    parser.add_argument("--from-model", action="store_true", help="adapt the saved model instead of reading latents.npz")
    parser.add_argument("--n-rollouts", type=int, default=3, help="rollouts per test task with --from-model (default 3)")
    parser.add_argument("--perplexity", type=float, default=30.0, help="t-SNE perplexity (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="random state (default 0)")
    args = parser.parse_args(argv)
    path = plot_latents(
        args.runs,
        args.output,
        evaluation=args.eval,
        from_model=args.from_model,
        n_rollouts=args.n_rollouts,
        perplexity=args.perplexity,
        seed=args.seed,
    )
    print(f"Wrote {path}")
    return 0
