"""rl-zoo3 integration: the real CLIs in subprocesses on a tiny budget, plus the registration, YAML files and sampler.

The subprocess tests share one tiny training run (module fixture): ``sb3-peril train`` writes the zoo's run folder,
``enjoy`` and ``record_video`` run on it, ``-optimize`` runs 2 trials (also with a shared journal storage and two
worker processes).
"""

from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
import yaml

import peril_envs
from sb3_peril import PERIL, PRESETS
from sb3_peril.peril.options import OPTION_NAMES
from sb3_peril.peril.presets import BUDGET_OPTIONS
from sb3_peril.zoo import (
    BUDGETS,
    ZOO_ALGOS,
    MetaTestEvalCallback,
    ZooPERIL,
    convert_peril_params,
    default_config,
    hyperparams_dir,
    meta_test_score,
    register,
    sample_peril_params,
)
from sb3_peril.zoo.search_space import weight_ranges

REPO = Path(__file__).resolve().parents[2]
ENV_ID = "Reach2D-v0"
N_TEST_TASKS = 2
#: a tiny budget: 4 train tasks x 60 initial steps, then one epoch of 2 tasks x (60 + 60) steps
TINY = {
    "n_timesteps": 480,
    "policy": "MlpPolicy",
    "n_train_tasks": 4,
    "n_test_tasks": N_TEST_TASKS,
    "tasks_per_epoch": 2,
    "meta_batch_size": 2,
    "steps_prior": 60,
    "steps_posterior": 60,
    "initial_steps": 60,
    "pretraining_steps": 5,
    "gradient_steps": 5,
    "batch_size": 32,
    "buffer_size": 5000,
}


SEED_AND_THREADS = ["--seed", "1", "--num-threads", "1"]


def _subprocess_env() -> dict[str, str]:
    """The environment of the CLI subprocesses: the repository importable, 1 thread, no display."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    return env


def run_cli(args: list[str], cwd: Path, timeout: float = 150) -> subprocess.CompletedProcess[str]:
    """Run ``python -m sb3_peril.cli ARGS`` in ``cwd`` (1 thread, Agg backend); fail with its output if it fails."""
    env = _subprocess_env()
    env["MINARI_DATASETS_PATH"] = str(cwd / "minari")
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_peril.cli", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    if proc.returncode != 0:
        pytest.fail(f"sb3-peril {' '.join(args)} exited {proc.returncode}\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return proc


def tiny_conf(folder: Path) -> Path:
    """A ``-conf`` YAML with :data:`TINY` for every algorithm's env."""
    path = folder / "tiny.yml"
    path.write_text(yaml.safe_dump({ENV_ID: TINY}))
    return path


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Train PERIL on the tiny budget through the CLI, evaluating twice; return the working folder."""
    work = tmp_path_factory.mktemp("zoo")
    conf = tiny_conf(work)
    run_cli(
        ["train", "--env", ENV_ID, "-conf", str(conf), "--eval-freq", "240", "--eval-episodes", "3", *SEED_AND_THREADS],
        work,
    )
    return work


# ------------------------------------------------------------------------------ CLIs
def test_train_writes_the_zoo_run_folder_with_a_loadable_model(trained_run: Path) -> None:
    run = trained_run / "logs" / "peril" / f"{ENV_ID}_1"
    for name in (f"{ENV_ID}.zip", "best_model.zip", "evaluations.npz", "latents.npz", "0.monitor.csv"):
        assert (run / name).is_file(), name
    for name in ("config.yml", "args.yml", "command.txt"):
        assert (run / ENV_ID / name).is_file(), name
    config = yaml.load((run / ENV_ID / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert dict(config)["n_train_tasks"] == TINY["n_train_tasks"]
    args = yaml.load((run / ENV_ID / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert "peril_envs" in args["gym_packages"]
    model = ZOO_ALGOS["peril"].load(run / f"{ENV_ID}.zip")
    assert isinstance(model, PERIL) and model.variant == "peril"
    assert model.num_timesteps == TINY["n_timesteps"]
    assert len(model.train_tasks) == TINY["n_train_tasks"] and len(model.test_tasks) == N_TEST_TASKS
    _, test_tasks = peril_envs.task_split(ENV_ID, TINY["n_train_tasks"], N_TEST_TASKS)
    assert model.test_tasks == test_tasks  # the held-out tasks of the fixed split
    obs = np.zeros((1, 4), dtype=np.float32)
    action, state = model.predict(obs, deterministic=True)
    assert action.shape == (1, 3) and state is not None


def test_eval_freq_writes_meta_test_evaluations_where_the_zoo_plots_read_them(trained_run: Path) -> None:
    run = trained_run / "logs" / "peril" / f"{ENV_ID}_1"
    with np.load(run / "evaluations.npz", allow_pickle=False) as data:
        assert list(data["timesteps"]) == [240, 480]
        n_evals, n_tasks, n_rollouts = 2, N_TEST_TASKS, 3
        assert data["results"].shape == (n_evals, n_tasks)  # rl_zoo3.plots: results.mean(axis=1)
        assert data["ep_lengths"].shape == (n_evals, n_tasks)
        assert data["successes"].shape == (n_evals, n_tasks) and data["successes"].dtype == bool
        assert data["success_per_rollout"].shape == (n_evals, n_tasks, n_rollouts)
        assert data["returns_per_rollout"].shape == (n_evals, n_tasks, n_rollouts)
        np.testing.assert_allclose(data["results"], data["returns_per_rollout"].mean(axis=2))
        # success after 3 rollouts is K < 3, consistent with the per-rollout successes
        np.testing.assert_array_equal(data["successes"], data["success_per_rollout"][:, :, :3].any(axis=2))
        np.testing.assert_array_equal(data["zero_shot"], data["success_per_rollout"][:, :, 0])
        assert np.all(data["ep_lengths"] == 60)
    with np.load(run / "latents.npz", allow_pickle=False) as latents:
        assert latents["latents"].shape == (2, N_TEST_TASKS, 3, 8)
        assert list(latents["task_family"]) == ["Reach2D"] * N_TEST_TASKS
        assert np.all(np.isfinite(latents["latents"]))


def test_enjoy_runs_on_the_trained_model(trained_run: Path) -> None:
    proc = run_cli(["enjoy", "--env", ENV_ID, "-n", "125", "--num-threads", "1"], trained_run)
    assert proc.stdout.count("Episode Reward") == 2
    assert "Success rate" in proc.stdout


def test_enjoy_meta_test_reports_k_shot_metrics(trained_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from sb3_peril.zoo.enjoy import meta_test, prepare_argv

    monkeypatch.chdir(trained_run)
    metrics = meta_test(prepare_argv(["--env", ENV_ID, "--load-best"]), n_rollouts=3)
    assert set(metrics) == {"k_min", "k_mean", "k_max", "zero_shot_rate", "success_after_3"}
    assert 0.0 <= metrics["success_after_3"] <= 1.0 and metrics["k_min"] <= metrics["k_max"]


def test_record_video_writes_a_video(trained_run: Path) -> None:
    run_cli(["record_video", "--env", ENV_ID, "-n", "30"], trained_run)
    videos = list((trained_run / "logs" / "peril" / f"{ENV_ID}_1" / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


OPTIMIZE = ["--env", ENV_ID, "-optimize", "-n", "240", "--n-evaluations", "1", "--eval-episodes", "3"]
OPTIMIZE += ["--sampler", "random", "--pruner", "none", "--no-optim-plots", "--num-threads", "1"]


def _optimize_command(conf: Path, n_trials: int) -> list[str]:
    return [sys.executable, "-m", "sb3_peril.cli", "train", *OPTIMIZE, "-conf", str(conf), "--n-trials", str(n_trials)]


def _two_workers(tmp_path: Path, storage: str, study: str, n_trials: tuple[int, int] = (1, 1)) -> optuna.Study:
    """Two ``-optimize`` worker processes on one study in ``storage``; return the study."""
    conf = tiny_conf(tmp_path)
    workers = [
        subprocess.Popen(
            [*_optimize_command(conf, n), "--storage", storage, "--study-name", study, "--seed", str(seed)],
            cwd=tmp_path,
            env=_subprocess_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        for seed, n in zip((1, 2), n_trials)
    ]
    outputs = [w.communicate(timeout=240)[0].decode() for w in workers]
    for worker, output in zip(workers, outputs):
        assert worker.returncode == 0, output[-4000:]
    if storage.endswith(".log"):
        journal = optuna.storages.journal.JournalFileBackend(storage)  # type: ignore[attr-defined]
        return optuna.load_study(study_name=study, storage=optuna.storages.JournalStorage(journal))
    return optuna.load_study(study_name=study, storage=storage)


def test_optimize_runs_trials_with_two_workers_on_a_shared_journal_storage(tmp_path: Path) -> None:
    """The documented scaling recipe: workers (here 2 processes, one running 2 trials) share one journal file."""
    study = _two_workers(tmp_path, str(tmp_path / "peril_study.log"), "peril-reach2d", n_trials=(2, 1))
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.COMPLETE] * 3
    assert len({t.params["learning_rate"] for t in study.trials}) == 3
    for trial in study.trials:  # the objective is the meta-test score: success after 3 rollouts (+ a return tie-break)
        assert trial.value is not None and -0.01 <= trial.value <= 1.01
        # the preset's weights that are on (w_mi is off in the peril preset, so it is not searched)
        assert set(trial.params) >= {*weight_ranges("peril"), "latent_dim", "learning_rate"} >= {"w_bc", "w_kl"}
    reports = list((tmp_path / "logs" / "peril").glob("report_*.csv"))
    assert len(reports) == 2  # each worker writes the zoo's report of the study


@pytest.mark.slow
def test_optimize_runs_two_trials_in_memory(tmp_path: Path) -> None:
    conf = tiny_conf(tmp_path)
    proc = run_cli(["train", *OPTIMIZE, "-conf", str(conf), "--n-trials", "2", "--seed", "3"], tmp_path)
    assert (proc.stdout + proc.stderr).count("finished with value") == 2
    reports = list((tmp_path / "logs" / "peril").glob("report_*.csv"))
    lines = reports[0].read_text().strip().splitlines()
    assert len(lines) == 3 and all("COMPLETE" in line for line in lines[1:])


@pytest.mark.slow
def test_optimize_two_workers_share_a_sqlite_storage(tmp_path: Path) -> None:
    # two workers creating the SQLite schema at the same instant race (alembic_version UNIQUE constraint): create
    # the study once first, as the documented recipe says; the journal file storage needs no such step
    storage = f"sqlite:///{tmp_path / 'peril_study.db'}"
    optuna.create_study(storage=storage, study_name="peril-reach2d-sqlite", direction="maximize")
    study = _two_workers(tmp_path, storage, "peril-reach2d-sqlite")
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.COMPLETE] * 2


# ------------------------------------------------------------------------------ registration and files
def test_register_puts_the_algorithms_into_the_zoo() -> None:
    import rl_zoo3
    import rl_zoo3.hyperparams_opt as zoo_opt

    register()
    register()  # idempotent
    for name, cls in ZOO_ALGOS.items():
        assert rl_zoo3.ALGOS[name] is cls
        assert zoo_opt.HYPERPARAMS_CONVERTER[name] is convert_peril_params
        assert callable(zoo_opt.HYPERPARAMS_SAMPLER[name])
    assert {cls.zoo_variant for cls in ZOO_ALGOS.values()} == set(ZOO_ALGOS)


def test_zoo_class_fixes_its_variant() -> None:
    with pytest.raises(ValueError, match="variant"):
        ZOO_ALGOS["pearl"](ENV_ID, variant="peril", n_train_tasks=4, n_test_tasks=1, meta_batch_size=2, tasks_per_epoch=2)
    model = ZOO_ALGOS["peril_a"](ENV_ID, n_train_tasks=4, n_test_tasks=1, meta_batch_size=2, tasks_per_epoch=2)
    assert model.variant == "peril_a" and model.w_aux == 4.0


@pytest.mark.parametrize("variant", list(ZOO_ALGOS))
def test_sampler_and_converter_agree(variant: str) -> None:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    trial = study.ask()
    sampled = sample_peril_params(trial, 3, 1, {}, variant=variant)
    assert convert_peril_params(trial.params) == sampled
    accepted = set(inspect.signature(PERIL.__init__).parameters) | set(OPTION_NAMES)  # arguments and **options
    assert set(sampled) <= accepted, set(sampled) - accepted
    assert sampled["batch_size"] in (64, 128, 256)
    assert ("w_bc" in sampled) == (variant in ("peril", "peril_a"))
    assert ("w_aux" in sampled) == (variant == "peril_a")


def _paper_steps(entry: dict[str, Any]) -> int:
    per_epoch = entry["tasks_per_epoch"] * (entry["steps_prior"] + entry["steps_posterior"])
    return entry["initial_steps"] * entry["n_train_tasks"] + entry["n_epochs"] * per_epoch


@pytest.mark.parametrize("budget", BUDGETS)
@pytest.mark.parametrize("algo", list(ZOO_ALGOS))
def test_hyperparameter_files_have_valid_entries_for_every_env(algo: str, budget: str) -> None:
    path = default_config(algo, budget)
    entries = yaml.safe_load(path.read_text())
    assert set(entries) == set(peril_envs.METAWORLD_IDS if budget == "metaworld" else peril_envs.ENV_IDS)
    assert set(BUDGET_OPTIONS) <= set(OPTION_NAMES)  # options PERIL takes (through **options)
    accepted = set(inspect.signature(PERIL.__init__).parameters) | {"n_timesteps", "n_envs"} | set(BUDGET_OPTIONS)
    lines = path.read_text().splitlines()
    for env_id, entry in entries.items():
        assert set(entry) <= accepted, (env_id, set(entry) - accepted)
        assert entry["policy"] == "MlpPolicy"
        key_line = lines.index(next(line for line in lines if line.startswith(f"{env_id}:")))
        assert lines[key_line + 1].strip().startswith("# budget:"), env_id  # a budget comment per entry
        if budget == "paper":
            assert entry["n_timesteps"] == _paper_steps(entry)
            assert (entry["latent_dim"], entry["gamma"], entry["meta_batch_size"], entry["tasks_per_epoch"]) == (
                8,
                0.98,
                16,
                32,
            )
        else:
            assert entry["n_timesteps"] == entry["n_train_tasks"] * entry["initial_steps"] + entry["n_epochs"] * entry[
                "tasks_per_epoch"
            ] * (entry["steps_prior"] + entry["steps_posterior"])
        assert entry["meta_batch_size"] <= entry["n_train_tasks"]
        # a file holds a budget only: the variant's recipe is its preset (one source of truth), but for how meta-test
        # acts, which every variant of a budget shares
        recipe = set(PRESETS[algo]) - set(BUDGET_OPTIONS)
        assert not set(entry) & recipe, (env_id, set(entry) & recipe)


def test_the_cpu5x_budget_is_the_cpu_budget_with_five_times_its_epochs() -> None:
    # hyperparams/cpu5x/peril.yml says it is the cpu budget "the same in every other value": a setting changed in one
    # file only (as Key2D's ent_coef once was) makes the 5x curves answer a question about another recipe
    cpu, cpu5x = (yaml.safe_load(default_config("peril", budget).read_text()) for budget in ("cpu", "cpu5x"))
    assert set(cpu) == set(cpu5x)
    for env_id, entry in cpu.items():
        longer = cpu5x[env_id]
        assert longer["n_epochs"] == 75 and entry["n_epochs"] == 12, env_id
        per_epoch = entry["tasks_per_epoch"] * (entry["steps_prior"] + entry["steps_posterior"])
        assert longer["n_timesteps"] - entry["n_timesteps"] == (75 - 12) * per_epoch, env_id
        same = {name: value for name, value in entry.items() if name not in ("n_epochs", "n_timesteps")}
        assert {name: longer[name] for name in same} == same and set(longer) == set(entry), env_id


def test_hyperparams_dir_is_the_repository_folder() -> None:
    assert hyperparams_dir() == REPO / "hyperparams"
    assert default_config("peril", "cpu") == REPO / "hyperparams" / "cpu" / "peril.yml"
    with pytest.raises(ValueError, match="budget"):
        default_config("peril", "gpu")


def test_train_command_line_defaults() -> None:
    from sb3_peril.zoo.train import prepare_argv

    args = prepare_argv(["--env", "Peg2D-v0"])
    assert args[:2] == ["--algo", "peril"]
    assert args[args.index("--conf-file") + 1] == str(REPO / "hyperparams" / "peril.yml")
    assert args[args.index("--gym-packages") + 1] == "peril_envs"
    args = prepare_argv(["--algo", "pearl", "--env", "Peg2D-v0", "--budget", "cpu", "--gym-packages", "foo", "-n", "5"])
    assert args[args.index("--conf-file") + 1] == str(REPO / "hyperparams" / "cpu" / "peril.yml")  # one budget for all
    assert args[args.index("--gym-packages") : args.index("--gym-packages") + 3] == ["--gym-packages", "peril_envs", "foo"]
    assert "--budget" not in args
    assert "--conf-file" not in prepare_argv(["--algo", "peril", "-conf", "mine.yml"])
    assert "--conf-file" not in prepare_argv(["--algo", "sac", "--env", "Pendulum-v1"])  # zoo's own file for zoo algos
    with pytest.raises(SystemExit):
        prepare_argv(["--algo", "peril", "-conf", "mine.yml", "--budget", "cpu"])


def test_the_documented_module_paths_still_run() -> None:
    """``python -m sb3_peril.train`` (README) and ``sb3_peril.cli:main`` (older installs' console script) forward."""
    import sb3_peril.cli
    import sb3_peril.zoo.cli

    assert sb3_peril.cli.main is sb3_peril.zoo.cli.main
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_peril.train", "--help"], env=_subprocess_env(), capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "sb3-peril train:" in proc.stdout and "--conf-file" in proc.stdout  # ours, then rl-zoo3's flags


def test_meta_test_score_orders_by_success_then_return() -> None:
    def summary(success: float, mean_return: float) -> dict[str, Any]:
        return {"success_after_3": success, "mean_return_per_rollout": [mean_return]}

    assert meta_test_score(summary(0.1, -1e6)) > meta_test_score(summary(0.0, 1e6))
    assert meta_test_score(summary(0.5, -100)) > meta_test_score(summary(0.5, -200))
    assert meta_test_score(summary(1.0, 0.0)) == 1.0
    assert meta_test_score(summary(1 / 99, -1e6)) > meta_test_score(summary(0.0, 1e6))  # < 100 tasks: success first


def test_meta_test_callback_falls_back_to_the_zoo_evaluation_for_other_models(tmp_path: Path) -> None:
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env("Pendulum-v1", n_envs=1)
    callback = MetaTestEvalCallback(
        make_vec_env("Pendulum-v1", n_envs=1), n_eval_episodes=1, eval_freq=50, log_path=str(tmp_path)
    )
    SAC("MlpPolicy", env, learning_starts=1000, buffer_size=500).learn(50, callback=callback)
    with np.load(tmp_path / "evaluations.npz") as data:
        assert data["results"].shape == (1, 1)  # the ordinary EvalCallback layout
    assert not (tmp_path / "latents.npz").exists()


def test_zoo_peril_accepts_a_minari_dataset_as_demonstrations(tmp_path: Path) -> None:
    from sb3_peril.minari_demos import generate_and_write

    path = generate_and_write(ENV_ID, k=2, n_tasks=3, root=tmp_path)
    model = ZooPERIL(ENV_ID, demonstrations=str(path), n_demos=2, n_test_tasks=1, meta_batch_size=2, tasks_per_epoch=2)
    train, _ = peril_envs.task_split(ENV_ID)
    assert model.train_tasks == train[:3]  # the dataset's tasks became the training tasks
    assert model.demonstrations is not None and [d.task for d in model.demonstrations] == train[:3]


# ------------------------------------------------------------------------------ watching a run
@pytest.fixture(scope="module")
def tensorboard_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny PERIL training through the CLI with the zoo's ``-tb``; return the working folder."""
    work = tmp_path_factory.mktemp("zoo_tb")
    conf = tiny_conf(work)
    run_cli(
        [
            "train",
            "--env",
            ENV_ID,
            "-conf",
            str(conf),
            "--eval-freq",
            "240",
            "--eval-episodes",
            "3",
            "-tb",
            "tb",
            *SEED_AND_THREADS,
        ],
        work,
    )
    return work


def test_tensorboard_gets_the_losses_and_the_meta_test_metrics(tensorboard_run: Path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = sorted((tensorboard_run / "tb").rglob("events.out.tfevents.*"))
    assert events, "no tensorboard event file"
    accumulator = EventAccumulator(str(events[0]))
    accumulator.Reload()
    tags = set(accumulator.Tags()["scalars"])
    expected = {
        "train/critic_loss", "train/actor_loss", "train/bc_loss", "train/kl_loss", "train/info_loss",
        "train/importance_weight", "train/pretrain_bc_loss", "time/collection_s", "time/update_s",
        "eval/zero_shot_rate", "eval/success_after_3", "eval/k_mean",
    }  # fmt: skip
    assert expected <= tags, expected - tags
    for tag in expected - {"eval/k_mean"}:  # K-mean is inf while a test task is never solved
        assert all(np.isfinite(event.value) for event in accumulator.Scalars(tag)), tag


def test_rl_zoo3_plot_scripts_read_our_run_folders(tensorboard_run: Path) -> None:
    import pickle

    conf = tiny_conf(tensorboard_run)
    for algo in ("metail", "pearl"):
        run_cli(["train", "--algo", algo, "--env", ENV_ID, "-conf", str(conf), "--eval-freq", "240", "--eval-episodes", "3",
                 *SEED_AND_THREADS], tensorboard_run)  # fmt: skip
    env = _subprocess_env()
    output = tensorboard_run / "all_plots"
    algos = ["peril", "metail", "pearl"]
    # the scripts end with plt.show(): save the figure there instead, to see that one is drawn
    shim = (
        "import runpy, sys, matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt; "
        "figure, module = sys.argv.pop(1), sys.argv.pop(1); sys.argv[0] = module; "
        "plt.show = lambda *a, **k: plt.savefig(figure); runpy.run_module(module, run_name='__main__', alter_sys=True)"
    )
    for script, figure, extra in (
        ("rl_zoo3.plots.all_plots", "all_plots.png", ["-a", *algos, "-e", ENV_ID, "-f", "logs", "-o", str(output)]),
        ("rl_zoo3.plots.plot_train", "plot_train.png", ["-a", "peril", "-e", ENV_ID, "-f", "logs", "-w", "2"]),
    ):
        proc = subprocess.run(
            [sys.executable, "-c", shim, str(tensorboard_run / figure), script, *extra],
            cwd=tensorboard_run,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0 and "Error" not in proc.stderr, proc.stderr[-3000:]
        assert (tensorboard_run / figure).stat().st_size > 10_000, figure
    with open(f"{output}.pkl", "rb") as f:
        results = pickle.load(f)
    for algo in ("PERIL", "METAIL", "PEARL"):
        assert np.isfinite(results[ENV_ID][f"{algo}-logs"]["mean"]).all(), algo


# ------------------------------------------------------------------------------ user errors (issue 18)
USER_ERRORS = [
    (["train", "--env", "NoSuch-v0"], "NoSuch-v0 not found in gym registry"),
    (["train", "--env", "CartPole-v1"], "Hyperparameters not found for peril-CartPole-v1"),
    (["train", "--env", "CartPole-v1", "-conf", "{conf}"], "Box action space"),
    (["train", "--env", ENV_ID, "-conf", "{conf}", "-params", "n_demos:0"], "n_demos must be a positive integer, got 0"),
    (["train", "--env", ENV_ID, "-conf", "{conf}", "-params", "n_train_tasks:1"], r"meta_batch_size \(R=2\) must not exceed"),
    (["train", "--env", ENV_ID, "-conf", "{conf}", "-params", "gamma:1.5"], r"gamma must be a number in \(0, 1\]"),
    (["demos", "--env", "CartPole-v1"], "'CartPole-v1' is not a task family of peril_envs"),
    (["enjoy", "--meta-test", "--env", ENV_ID, "-f", "nothing"], "no peril runs in 'nothing/peril' \\(no such folder\\)"),
    (["enjoy", "--env", ENV_ID], "no peril runs in 'logs/peril'"),
]


@pytest.mark.parametrize(
    ("args", "message"), USER_ERRORS, ids=[" ".join(a[:4]) + f" {i}" for i, (a, _) in enumerate(USER_ERRORS)]
)
def test_user_errors_print_one_line_exit_2_and_leave_no_run_folder(
    args: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from sb3_peril.zoo.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    monkeypatch.delenv("SB3_PERIL_TRACEBACK", raising=False)
    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump({ENV_ID: TINY, "CartPole-v1": TINY}))
    assert main([arg.format(conf=conf) for arg in args]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"sb3-peril {args[0]}: error: "), err
    assert re.search(message, lines[0]), lines[0]
    assert not (tmp_path / "logs").exists()  # no run folder (nor logs/peril) left behind
    assert not (tmp_path / "minari").exists() or not any((tmp_path / "minari").iterdir())


def test_a_user_error_in_a_subprocess_has_no_traceback_and_the_variable_shows_it(tmp_path: Path) -> None:
    args = [sys.executable, "-m", "sb3_peril.cli", "train", "--env", ENV_ID, "-conf", str(tiny_conf(tmp_path))]
    args += ["-params", "n_demos:0", *SEED_AND_THREADS]
    proc = subprocess.run(args, cwd=tmp_path, env=_subprocess_env(), capture_output=True, text=True, timeout=150)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr + proc.stdout, proc.stderr[-3000:]
    assert proc.stderr.strip().splitlines() == ["sb3-peril train: error: n_demos must be a positive integer, got 0"]
    assert not (tmp_path / "logs").exists()


def test_sb3_peril_traceback_raises_the_user_error_instead(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from sb3_peril.zoo.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SB3_PERIL_TRACEBACK", "1")
    with pytest.raises(ValueError, match="'CartPole-v1' is not a task family"):
        main(["demos", "--env", "CartPole-v1"])
