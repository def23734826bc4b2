"""``benchmarks/tune.py``: every method's search gets the same number of configurations, the preset first, drawn
reproducibly from its own space (PERIL's own options kept to PERIL); a trial reports each validation rung and writes
its JSON; the choice is the best configuration finished on every family; ASHA's stopped trials are not run again."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))

import tune  # noqa: E402

from sb3_peril.noisy_bc import UNTUNED  # noqa: E402
from sb3_peril.peril.presets import PRESETS  # noqa: E402

TINY = ["n_train_tasks=6", "n_test_tasks=2", "meta_batch_size=2", "tasks_per_epoch=2", "pretraining_steps=2"]
TINY += ["gradient_steps=2", "steps_prior=20", "steps_posterior=20", "initial_steps=20"]


def test_every_method_gets_the_same_count_of_configurations_the_preset_first_and_its_own_space() -> None:
    for method in tune.METHODS:
        drawn = tune.configurations(method, 6, search_seed=3)
        assert len(drawn) == 6 and drawn[0] == {} and drawn == tune.configurations(method, 6, search_seed=3)
        assert drawn != tune.configurations(method, 6, search_seed=4)
        space = tune.SPACES[method]
        for config in drawn[1:]:
            assert set(config) == set(space)
            for name, value in config.items():
                if space[name][0] == "log":
                    assert space[name][1] * 0.99 <= value <= space[name][2] * 1.01
                else:
                    assert value in space[name][1]
    for baseline in ("metail", "pearl"):
        assert not set(tune.SPACES[baseline]) & set(tune.PERIL_OWN)  # PERIL's own losses stay PERIL's
        assert set(tune.GENERIC) <= set(tune.SPACES[baseline])
    assert not set(tune.SPACES["pearl"]) & set(tune.DEMO_CONTEXT)  # PEARL has no demonstrations in its context
    with pytest.raises(ValueError, match="method must be one of peril, peril_a, metail, pearl, noisy_bc, got 'sac'"):
        tune.configurations("sac", 2)


def _config(tmp_path: Path, method: str, overrides: dict[str, Any]) -> dict[str, Any]:
    return {
        "env_id": "Reach2D-v0",
        "method": method,
        "index": 1,
        "seed": 0,
        "budget": "cpu",
        "overrides": overrides,
        "budget_overrides": {k: int(v) for k, v in (pair.split("=") for pair in TINY)},
        "eval_freq": 100,
        "n_trials": 1,
        "n_rollouts": 1,
        "n_timesteps": 200,
        "path": str(tmp_path / method / "Reach2D-v0_t1_s0_cpu.json"),
        "command": "test",
    }


def test_a_trial_reports_every_rung_and_writes_its_json(tmp_path: Path) -> None:
    reports: list[dict[str, Any]] = []
    record = tune.run_tuning_trial(_config(tmp_path, "metail", {"w_kl": 0.01, "task_inference": "peril"}), reports.append)
    assert [r["rung"] for r in reports] == list(range(1, len(reports) + 1)) and len(reports) >= 2  # along the run, then final
    saved = json.loads(Path(tmp_path / "metail" / "Reach2D-v0_t1_s0_cpu.json").read_text())
    assert saved == record and saved["finished"] and saved["split"] == "validation"
    assert saved["options"]["w_kl"] == 0.01 and saved["options"]["task_inference"] == "peril"
    assert saved["final"]["success_after_3"] == reports[-1]["success_after_3"]
    bc = tune.run_tuning_trial(_config(tmp_path, "noisy_bc", {"noise_fraction": 0.1, "n_steps": 20}), reports.append)
    assert bc["finished"] and len(bc["curve"]) == 1


def test_a_baselines_configuration_0_is_its_recipe_from_before_the_search(tmp_path: Path) -> None:
    """The search starts from the paper's PEARL (``pearl_paper``), not from the preset it chose."""
    config = {**_config(tmp_path, "pearl", {}), "n_timesteps": 40, "eval_freq": 1000}
    record = tune.run_tuning_trial({**config, "budget_overrides": {**config["budget_overrides"], "n_epochs": 1}}, [].append)
    paper = PRESETS["pearl_paper"]
    assert record["options"]["w_kl"] == paper["w_kl"] != PRESETS["pearl"]["w_kl"]
    assert tune.SEARCHED_FROM["noisy_bc"] == UNTUNED and tune.SEARCHED_FROM["metail"] == "metail_paper"


def test_the_shipped_presets_are_the_committed_searches_choices() -> None:
    """``metail``, ``pearl``, ``peril``, ``peril_a`` and Noisy-BC's defaults are their searches' chosen configurations
    over the recipe each search started from (``benchmarks/results/tuning/choices.json``)."""
    import inspect

    from sb3_peril import PERIL
    from sb3_peril.noisy_bc import NoisyBC
    from sb3_peril.peril.presets import TASK_INFERENCES, preset_learning_rate

    def values(variant: str) -> dict[str, Any]:
        """The preset's options with its task_inference as its nine values, which the searches drew one by one."""
        preset = dict(PRESETS[variant])
        return {**preset, **dataclasses.asdict(TASK_INFERENCES[preset.pop("task_inference")])}

    chosen = {m: c["chosen"]["overrides"] for m, c in json.loads((tune.RESULTS / "choices.json").read_text()).items()}
    assert set(chosen) == set(tune.METHODS)
    arguments = {name: p.default for name, p in inspect.signature(PERIL).parameters.items()}
    for method in ("metail", "pearl", "peril", "peril_a"):
        start, options = tune.SEARCHED_FROM[method], chosen[method]
        assert values(method) == {**values(start), **{k: v for k, v in options.items() if k in values(start)}}, method
        assert preset_learning_rate(method) == options.get("learning_rate", preset_learning_rate(start)), method
        others = {k: v for k, v in options.items() if k not in values(start) and k != "learning_rate"}
        assert all(arguments[k] == v for k, v in others.items()), (method, others)  # e.g. reward_scale, a PERIL argument
    defaults = {name: p.default for name, p in inspect.signature(NoisyBC).parameters.items()}
    assert {name: defaults[name] for name in UNTUNED} == {**UNTUNED, **chosen["noisy_bc"]}


def _record(env: str, index: int, within3: float, finished: bool = True, **extra: Any) -> dict[str, Any]:
    point = {"timesteps": 1.0, "success_after_3": within3, "zero_shot_rate": within3 / 2}
    return {"env": env, "seed": 0, "index": index, "overrides": {"w_kl": index}, "curve": [point], "finished": finished,
            **({"final": point} if finished else {}), **extra}  # fmt: skip


def test_the_choice_is_the_best_mean_among_configurations_finished_on_every_family(tmp_path: Path) -> None:
    records = [
        _record("A", 0, 0.5), _record("B", 0, 0.5),
        _record("A", 1, 0.9), _record("B", 1, 0.3),  # mean 0.6: the best finished everywhere
        _record("A", 2, 1.0), _record("B", 2, 0.9, finished=False, pruned=True),  # stopped on B: not chosen
    ]  # fmt: skip
    for record in records:
        path = tune.trial_path(tmp_path, "metail", record["env"], record["index"], 0, "cpu")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(record))
    chosen = tune.choices(tmp_path)["metail"]
    assert chosen["chosen"]["index"] == 1 and chosen["chosen"]["success_after_3"] == pytest.approx(0.6)
    assert [row["complete"] for row in chosen["configurations"]] == [True, True, False]
    assert tune.is_done(tune.trial_path(tmp_path, "metail", "B", 2, 0, "cpu"))  # pruned: not run again


@pytest.mark.timeout(400)
def test_the_search_runs_on_ray_and_resumes(tmp_path: Path) -> None:
    pytest.importorskip("ray.tune")
    command = [sys.executable, str(REPO / "benchmarks" / "tune.py"), "--methods", "pearl", "--families", "Reach2D-v0"]
    command += ["--trials", "2", "--n-timesteps", "200", "--eval-freq", "100", "--n-trials", "1", "--n-rollouts", "1"]
    command += ["--max-concurrent", "1", "--out-dir", str(tmp_path), "--set", *TINY]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_DISABLE_DOCKER_CPU_WARNING": "1"}
    first = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-2000:]
    assert "2 trials, 0 done or pruned, 2 to run" in first.stdout
    assert all(tune.is_done(tune.trial_path(tmp_path, "pearl", "Reach2D-v0", i, 0, "cpu")) for i in (0, 1))
    again = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert "2 trials, 2 done or pruned, 0 to run" in again.stdout
    assert json.loads((tmp_path / "choices.json").read_text())["pearl"]["chosen"]["index"] in (0, 1)
