"""``benchmarks/report``: the committed ``benchmarks/RESULTS.md`` is what the committed JSONs give, byte for byte,
and a small synthetic sweep gives the table's numbers, the clustering score and a "not run yet" line for each
missing run."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = REPO / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

from report import cli  # noqa: E402


def committed_jsons() -> list[Path]:
    """The run JSONs git tracks (a sweep writing new ones beside them does not change the committed report)."""
    folder = BENCHMARKS / "results" / "reproduce"
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--", "*.json"], cwd=folder, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return sorted(folder.glob("*.json"))
    return sorted(folder / name for name in out.split("\0") if name and "/" not in name)


def test_committed_results_md_is_what_the_committed_jsons_give(tmp_path: Path) -> None:
    results = tmp_path / "reproduce"
    results.mkdir()
    for path in committed_jsons():
        shutil.copy(path, results / path.name)
    out = tmp_path / "RESULTS.md"
    assert cli.main(["--results", str(results), "--out", str(out), "--no-figures"]) == 0
    committed = (BENCHMARKS / "RESULTS.md").read_text()
    assert out.read_text() == committed, "benchmarks/RESULTS.md is stale: run python benchmarks/report"


def test_the_command_results_md_names_runs_from_the_repository_root() -> None:
    """The header's command, run as a new user would (the package folder as a script, from the repository root),
    finds the report's modules and the benchmarks they import."""
    command = (BENCHMARKS / "RESULTS.md").read_text().splitlines()[2].split("`")[1]
    assert command == "python benchmarks/report"
    done = subprocess.run(
        [sys.executable, *command.split()[1:], "--help"], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert "--no-figures" in done.stdout and "RESULTS.md" in done.stdout


def summary(k_shots: list[list[float | None]], n_rollouts: int) -> dict[str, Any]:
    """A JSON's ``adaptive`` part for these K-shots (``None``: never solved), as ``bench_learning._strip`` writes it."""
    k = np.array([[math.inf if x is None else x for x in row] for row in k_shots])
    return {
        "k_shots": k_shots,
        "k_min": None if np.isinf(k.min()) else float(k.min()),
        "k_mean": None if np.isinf(k.mean()) else float(k.mean()),
        "k_max": None if np.isinf(k.max()) else float(k.max()),
        "k_mean_capped": float(np.minimum(k, n_rollouts).mean()),
        "unsolved_rate": float(np.isinf(k).mean()),
        "zero_shot_rate": float((k == 0).mean()),
        "success_after_3": float((k < 3).mean()),
        "per_task_zero_shot": (k == 0).mean(axis=1).tolist(),
        "per_task_success_after_3": (k < 3).mean(axis=1).tolist(),
    }


def write_run(
    folder: Path, env: str, method: str, seed: int, k_shots: list[list[float | None]], tag: str = "", **extra: Any
) -> None:
    n_rollouts = 10
    adaptive = summary(k_shots, n_rollouts)
    record = {
        "env": env,
        "method": method,
        "seed": seed,
        "budget": "cpu",
        "n_trials": len(k_shots[0]),
        "n_rollouts": n_rollouts,
        "command": "python benchmarks/reproduce.py",
        "commit": f"{seed:040d}",
        "date": f"2026-01-0{seed + 1}T00:00:00+00:00",
        "machine": "test machine",
        "config": {
            "n_demos": 3,
            "n_epochs": 2,
            "gradient_steps": 5,
            "meta_batch_size": 2,
            "batch_size": 8,
            "n_train_tasks": 4,
        },
        "curve": [
            {"timesteps": 100.0, "zero_shot_rate": 0.0, "success_after_3": 0.1, "k_mean_capped": 9.0},
            {"timesteps": 200.0, "zero_shot_rate": 0.0, "success_after_3": adaptive["success_after_3"], "k_mean_capped": 1.0},
        ],
        "num_timesteps": 200,
        "adaptive": adaptive,
        "frozen": summary([[n_rollouts if x is None else min(x + 3, n_rollouts) for x in row] for row in k_shots], n_rollouts),
        "wall_s": {"total": 10.0, "collection": 1.0, "updates": 6.0, "evaluation": 2.0, "other": 1.0},
        **extra,
    }
    (folder / f"{env}_{method}{tag}_s{seed}_cpu.json").write_text(json.dumps(record))


def latents(families: list[str], rng: np.random.Generator, apart: float = 10.0) -> dict[str, Any]:
    """Latents of one trial per task, 3 rollouts each, around a centre per family ``apart`` from the others (0: no
    structure at all)."""
    centres = {family: apart * np.eye(4)[i] for i, family in enumerate(sorted(set(families)))}
    z = [(centres[f] + rng.standard_normal((3, 4))).tolist() for f in families]
    return {"families": families, "z": z}


@pytest.fixture()
def sweep(tmp_path: Path) -> Path:
    folder = tmp_path / "reproduce"
    folder.mkdir()
    # PERIL on Reach2D: 2 tasks x 2 trials; task 0 zero-shot, task 1 solved at K = 2 then never (capped at 10)
    for seed in (0, 1):
        write_run(folder, "Reach2D-v0", "peril", seed, [[0, 0], [2, None]])
        write_run(folder, "Reach2D-v0", "metail", seed, [[1, None], [3, 4]])
    rng = np.random.default_rng(0)
    families = ["Reach2D", "Peg2D", "Stick2D", "Key2D"] * 2
    for method, apart in (("peril", 10.0), ("metail", 0.0)):
        write_run(folder, "Multi2D-v0", method, 0, [[0, 1]] * len(families), latents=latents(families, rng, apart))
    write_run(
        folder,
        "Multi2D-v0",
        "peril",
        0,
        [[1, 1]] * 2,
        tag="+held_out=Stick2D",
        held_out="Stick2D",
        latents=latents(["Stick2D"] * 2, rng),
    )
    write_run(folder, "Stick2D-v0", "peril", 0, [[0, 4]] * 2)  # the in-family runs of the held-out family
    write_run(folder, "Peg2D-v0", "peril", 0, [[0, 0]], tag="+n_demos=1")
    write_run(folder, "Peg2D-v0", "peril", 0, [[0, None]], tag="+n_demos=5")
    return folder


def test_a_synthetic_sweep_gives_its_numbers_and_lists_the_missing_runs(sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "RESULTS.md"
    assert cli.main(["--results", str(sweep), "--out", str(out), "--bench-dir", str(tmp_path), "--no-figures"]) == 0
    text = out.read_text()
    reach2d = text.split("### Reach2D-v0")[1].split("###")[0]
    peril = next(line for line in reach2d.splitlines() if line.startswith("| PERIL |"))
    cells = [c.strip() for c in peril.strip("|").split("|")]
    # K-Min 0; capped K per task (0 + 0) / 2 = 0 and (2 + 10) / 2 = 6, so 3.00 with no spread over the 2 equal seeds;
    # K-Mean and K-Max infinite (a trial never solved: 1 of 4); zero-shot 2 of 4; within 3: 3 of 4
    assert cells[1:] == ["0.00", "3.00 [3.00, 3.00]", "∞", "∞", "25%", "50% [50, 50]", "75% [75, 75]", "0,1"]
    metail = next(line for line in reach2d.splitlines() if line.startswith("| MetaIL |"))
    # K-Min 1; capped K (1 + 10) / 2 and (3 + 4) / 2, 4.50; within 3: only K = 1 (3 and 4 are not < 3)
    assert [c.strip() for c in metail.strip("|").split("|")][1:] == [
        "1.00",
        "4.50 [4.50, 4.50]",
        "∞",
        "∞",
        "25%",
        "0% [0, 0]",
        "25% [25, 25]",
        "0,1",
    ]
    assert "| PERIL-A | not run yet |" in reach2d
    assert "- `Peg2D-v0` PERIL (Table 1 / Figure 4): not run yet, seeds 0, 1, 2 missing" in text
    assert "- `Reach2D-v0` PERIL (Table 1 / Figure 4): partly run, seeds 2 missing" in text
    assert "- `Multi2D-v0` PERIL-A (Multi2D (Figure 5)): not run yet, seeds 0, 1, 2 missing" in text
    # PERIL is ahead of MetaIL on the one family both ran: within 3, 75% - 25%
    assert "ahead of MetaIL in success within 3 rollouts with the interval of the difference above 0 on 1 of 1 family" in text
    assert "Reach2D-v0 +50% [+50, +50]" in text
    # PERIL's synthetic latents are apart by family (every nearest neighbour of the same family), MetaIL's are not
    multi = text.split("## Multi2D")[1].split("##")[0]
    peril_multi = next(line for line in multi.splitlines() if line.startswith("| PERIL |"))
    assert peril_multi.endswith("| 100% (25%) |")
    assert float(peril_multi.split("|")[-3]) > 0.7
    assert "**PERIL's adaptation latents cluster by family, MetaIL's do not** (Figure 5): holds." in text
    # held out, within 3 is 100%; in-family, 50% (K = 4 is not < 3)
    assert (
        "| Stick2D | PERIL on Multi2D without Stick2D | 0 | 0% (1 seed) | 100% (1 seed) | 1.00 (1 seed) | +50% (1 seed) |"
        in text
    )
    # k = 5 - k = 1: final within 3, 50% - 100%; along the curve (10% then the final rate), (30% - 55%)
    assert "Peg2D-v0: final within 3, k=5 - k=1 -50% (1 seed); along the curve -25 points" in text
    assert "Env steps per second: not measured yet (no `bench_envs.txt`)." in text
    again = tmp_path / "again.md"
    cli.main(["--results", str(sweep), "--out", str(again), "--bench-dir", str(tmp_path), "--no-figures"])
    assert again.read_bytes() == out.read_bytes()


def test_the_figures_are_written_where_the_report_links_them(sweep: Path, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    pytest.importorskip("sklearn")
    out = tmp_path / "site" / "RESULTS.md"
    assert cli.main(["--results", str(sweep), "--out", str(out), "--bench-dir", str(tmp_path)]) == 0
    links = sorted(line.split("](")[1].rstrip(")") for line in out.read_text().splitlines() if line.startswith("!["))
    assert links == [
        "results/figures/fig4_curves.png",
        "results/figures/fig5_multi2d_curves.png",
        "results/figures/fig5_multi2d_tsne.png",
        "results/figures/fig6_out_of_family_tsne.png",
        "results/figures/fig7_k_study.png",
    ]
    assert all((out.parent / link).stat().st_size > 1000 for link in links)


def test_runs_at_another_recipe_than_todays_are_listed_with_what_differs() -> None:
    from report.runs import Run, group_runs, recipe_differences, recipe_lines

    from sb3_peril.peril.presets import get_preset
    from sb3_peril.zoo.configs import budget_kwargs

    def run(env: str, seed: int, tag: str = "", options: dict[str, Any] | None = None, **config: Any) -> Run:
        record = {"env": env, "method": "peril", "seed": seed, "budget": "cpu", "commit": "abcdef0123"}
        record["config"] = {**budget_kwargs(env, "cpu"), "n_timesteps": 30240, **config}
        record["options"] = options
        return Run(f"{env}_peril{tag}_s{seed}_cpu", record)

    peg = get_preset("peril", "Peg2D")  # with Peg2D's family options
    runs = [
        run("Peg2D-v0", 0, options=peg),
        run("Peg2D-v0", 1, options={**peg, "critic_warmup_updates": 0}),
        run("Peg2D-v0", 0, "+n_demos=1", options=peg, n_demos=1),  # what the tag sets is today's recipe of the tag
        run("Key2D-v0", 0, options=get_preset("peril", "Key2D"), ent_coef=0.1),  # the budget's value counts too
        run("Reach2D-v0", 0, options=peg),  # Peg2D's family options are not Reach2D's
        run("Reach3D-v0", 0, options=None),
        # made before adaptation_belief existed: the run had it off, which is Key2D's today and not Reach2D's
        run("Key2D-v0", 1, options={k: v for k, v in get_preset("peril", "Key2D").items() if k != "adaptation_belief"}),
        run("Reach2D-v0", 1, options={k: v for k, v in get_preset("peril").items() if k != "adaptation_belief"}),
    ]
    assert recipe_differences(runs[0]) == {} and recipe_differences(runs[2]) == {}
    assert recipe_differences(runs[1]) == {"critic_warmup_updates": (0, 200)}
    assert recipe_differences(runs[3]) == {"ent_coef": (0.1, 0.03)}
    assert set(recipe_differences(runs[4]) or {}) == {
        *("encoder_type", "condition_share", "w_infer", "critic_warmup_updates"),
        *("w_reward", "adaptation_belief"),  # Reach2D's own
    }
    assert recipe_differences(runs[5]) is None
    assert recipe_differences(runs[6]) == {}
    assert recipe_differences(runs[7]) == {"adaptation_belief": ("posterior", "particles"), "w_reward": (0.0, 10.0)}
    lines = recipe_lines(group_runs(runs))
    assert "- `Peg2D-v0` PERIL: seeds 1 at `critic_warmup_updates` 0 (today 200)" in lines
    assert "- `Key2D-v0` PERIL: seeds 0 at `ent_coef` 0.1 (today 0.03)" in lines
    assert "- `Reach3D-v0` PERIL: seeds 0 (commit abcdef0)" in lines
    assert not any("n_demos" in line for line in lines)
