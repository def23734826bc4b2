"""Plot commands on run folders laid out as the zoo and the meta-test callback write them (synthetic data)."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sb3_peril.plots import (
    MissingRunsWarning,
    aggregate,
    curve_of,
    embed_2d,
    main_train,
    plot_curves,
    plot_latents,
    run_folders,
)

REPO = Path(__file__).resolve().parent.parent


def fake_run(log: Path, algo: str, env_id: str, n: int, level: float, n_evals: int = 4, n_tasks: int = 10) -> Path:
    """A run folder with an ``evaluations.npz`` whose success rises to ``level``."""
    run = log / algo / f"{env_id}_{n}"
    run.mkdir(parents=True)
    rng = np.random.default_rng(n)
    rates = np.linspace(0.0, level, n_evals)
    successes = rng.uniform(size=(n_evals, n_tasks)) < rates[:, None]
    k_shots = np.where(successes, rng.integers(0, 3, size=(n_evals, n_tasks)), np.inf)
    np.savez(
        run / "evaluations",
        timesteps=np.arange(1, n_evals + 1) * 25_000,
        results=rng.normal(-100, 10, size=(n_evals, n_tasks)),
        ep_lengths=np.full((n_evals, n_tasks), 60.0),
        successes=successes,
        k_shots=k_shots,
        zero_shot=k_shots == 0,
    )
    return run


def fake_latents(run: Path, families: list[str], n_rollouts: int = 3, latent_dim: int = 8) -> None:
    """A ``latents.npz`` with one cluster per test task (two evaluations)."""
    rng = np.random.default_rng(0)
    n_tasks = len(families)
    centres = rng.normal(scale=5.0, size=(n_tasks, 1, latent_dim))
    latents = np.stack([centres + rng.normal(size=(n_tasks, n_rollouts, latent_dim)) for _ in range(2)])
    np.savez(
        run / "latents",
        timesteps=np.array([50_000, 100_000]),
        latents=latents.astype(np.float32),
        task_index=np.arange(n_tasks),
        task_family=np.asarray(families),
        task_goal=rng.uniform(size=(n_tasks, 2)),
        task_alpha=np.zeros(n_tasks),
        k_shots=np.zeros((2, n_tasks)),
        env_id=np.asarray("Multi2D-v0"),
        variant=np.asarray("peril"),
    )


def assert_png(path: Path, min_size: tuple[int, int] = (300, 200)) -> None:
    assert path.is_file()
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size[0] >= min_size[0] and image.size[1] >= min_size[1]
        assert len(set(np.asarray(image.convert("L")).reshape(-1).tolist())) > 10  # not a blank canvas


def run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "sb3_peril.cli", *args], cwd=cwd, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def test_plot_curves_command_writes_a_png_per_figure(tmp_path: Path) -> None:
    log = tmp_path / "logs"
    for algo, level in (("peril", 0.9), ("peril_a", 0.8), ("metail", 0.5), ("pearl", 0.1)):
        for n in (1, 2):
            for env_id in ("Reach2D-v0", "Peg2D-v0"):
                fake_run(log, algo, env_id, n, level)
    proc = run_cli(["plot-curves", "-f", "logs", "-e", "Reach2D-v0", "Peg2D-v0", "-o", "figure4.png"], tmp_path)
    assert "figure4.png" in proc.stdout
    assert_png(tmp_path / "figure4.png", (900, 300))
    plot_curves([log], ["Reach2D-v0"], ["peril", "pearl"], tmp_path / "k.png", key="k_shots")
    assert_png(tmp_path / "k.png")


def test_plot_curves_without_evaluations_fails_clearly(tmp_path: Path) -> None:
    (tmp_path / "logs" / "peril" / "Reach2D-v0_1").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="no evaluations"):
        plot_curves([tmp_path / "logs"], ["Reach2D-v0"], ["peril"], tmp_path / "x.png")
    with pytest.raises(ValueError, match="key"):
        plot_curves([tmp_path / "logs"], ["Reach2D-v0"], ["peril"], tmp_path / "x.png", key="nope")


def test_plot_curves_names_the_algorithms_it_left_out_for_lack_of_runs(tmp_path: Path) -> None:
    log = tmp_path / "logs"
    fake_run(log, "peril", "Reach2D-v0", 1, 0.9)
    fake_run(log, "peril", "Peg2D-v0", 1, 0.9)
    fake_run(log, "metail", "Reach2D-v0", 1, 0.5)
    (log / "pearl" / "Peg2D-v0_1").mkdir(parents=True)  # a run folder without evaluations counts as no run
    with pytest.warns(MissingRunsWarning) as caught:
        plot_curves([log], ["Reach2D-v0", "Peg2D-v0"], ["peril", "metail", "pearl"], tmp_path / "x.png")
    assert [str(w.message).split(": ", 1)[1] for w in caught] == ["pearl on Reach2D-v0; metail, pearl on Peg2D-v0"]
    assert_png(tmp_path / "x.png")
    proc = run_cli(["plot-curves", "-f", "logs", "-e", "Peg2D-v0", "-a", "peril", "pearl", "-o", "y.png"], tmp_path)
    assert proc.stderr.strip().splitlines()[-1] == (
        "sb3-peril plot-curves: left out for lack of runs (<folder>/<algo>/<env>_<n>/evaluations.npz): pearl on Peg2D-v0"
    )
    assert_png(tmp_path / "y.png")


def test_plot_curves_warns_nothing_when_every_line_is_drawn(tmp_path: Path) -> None:
    fake_run(tmp_path / "logs", "peril", "Reach2D-v0", 1, 0.9)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MissingRunsWarning)
        plot_curves([tmp_path / "logs"], ["Reach2D-v0"], ["peril"], tmp_path / "x.png")


def fake_monitor(run: Path, n_episodes: int) -> None:
    """A zoo run folder's ``0.monitor.csv`` (SB3's Monitor format) of ``n_episodes`` episodes of 60 steps."""
    run.mkdir(parents=True, exist_ok=True)
    rows = "".join(f"{-100.0 + i:.1f},60,{0.5 * i:.1f}\n" for i in range(n_episodes))
    (run / "0.monitor.csv").write_text('#{"t_start": 0.0, "env_id": "Reach2D-v0"}\nr,l,t\n' + rows)


def test_plot_train_writes_rl_zoo3_figure_to_a_png_without_a_display(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake_monitor(tmp_path / "logs" / "peril" / "Reach2D-v0_1", 30)
    monkeypatch.delenv("DISPLAY", raising=False)
    assert (
        main_train(["-a", "peril", "-e", "Reach2D-v0", "-f", str(tmp_path / "logs"), "-w", "5", "-o", str(tmp_path / "t.png")])
        == 0
    )
    assert_png(tmp_path / "t.png")


def test_curves_read_and_aggregate_the_runs(tmp_path: Path) -> None:
    log = tmp_path / "logs"
    short = fake_run(log, "peril", "Reach2D-v0", 2, 1.0, n_evals=3)
    fake_run(log, "peril", "Reach2D-v0", 10, 1.0, n_evals=5)
    fake_run(log, "peril", "Reach2D-v0-other", 1, 1.0)
    assert [p.name for p in run_folders(log, "peril", "Reach2D-v0")] == ["Reach2D-v0_2", "Reach2D-v0_10"]
    timesteps, success = curve_of(short)
    with np.load(short / "evaluations.npz") as data:
        np.testing.assert_array_equal(success, data["successes"].mean(axis=1))
    np.testing.assert_array_equal(timesteps, [25_000, 50_000, 75_000])
    grid, mean, low, high = aggregate(
        [(np.array([0.0, 10.0]), np.array([0.0, 1.0])), (np.array([0.0, 5.0, 20.0]), np.array([1.0, 1.0, 0.0]))]
    )
    np.testing.assert_allclose(grid, [0.0, 10.0])
    np.testing.assert_allclose(mean, [0.5, (1.0 + 2 / 3) / 2])
    np.testing.assert_allclose(low, [0.0, 2 / 3])
    np.testing.assert_allclose(high, [1.0, 1.0])


def test_plot_latents_command_writes_a_png(tmp_path: Path) -> None:
    log = tmp_path / "logs"
    families = ["Reach2D", "Peg2D", "Stick2D", "Key2D"] * 3
    single = fake_run(log, "peril", "Multi2D-v0", 1, 0.5)
    fake_latents(single, families)
    other = fake_run(log, "metail", "Multi2D-v0", 1, 0.5)
    fake_latents(other, families)
    run_cli(["plot-latents", str(single), str(other), "-o", "latents.png", "--eval", "0"], tmp_path)
    assert_png(tmp_path / "latents.png", (900, 700))


def test_tsne_keeps_the_task_clusters_apart() -> None:
    rng = np.random.default_rng(1)
    centres = np.array([[20.0] * 8, [-20.0] * 8])
    points = np.concatenate([c + rng.normal(size=(6, 8)) for c in centres])
    embedded = embed_2d(points, seed=0)
    assert embedded.shape == (12, 2)
    a, b = embedded[:6], embedded[6:]
    within = max(np.ptp(a, axis=0).max(), np.ptp(b, axis=0).max())
    between = np.linalg.norm(a.mean(axis=0) - b.mean(axis=0))
    assert between > within
    assert embed_2d(points[:3]).shape == (3, 2)  # too few points for t-SNE: PCA


def test_plot_latents_from_a_saved_model(tmp_path: Path) -> None:
    from sb3_peril import PERIL

    run = tmp_path / "logs" / "pearl" / "Reach2D-v0_1"
    run.mkdir(parents=True)
    model = PERIL("Reach2D-v0", variant="pearl", n_train_tasks=4, n_test_tasks=3, meta_batch_size=2, tasks_per_epoch=2)
    model.save(run / "Reach2D-v0")
    plot_latents([run], tmp_path / "from_model.png", from_model=True, n_rollouts=2)
    assert_png(tmp_path / "from_model.png")
