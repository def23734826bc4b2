"""The section "Where each preset value comes from" of ``benchmarks/RESULTS.md``: for every option where a shipped
preset departs from the paper's recipe as written, the committed validation runs that chose its value, or "not
validated".

A preset value counts as validated only when its record (:data:`VALIDATION_RUNS`) names folders under
``benchmarks/results/`` that hold at least one run JSON made with the option set explicitly (``+<option>=`` in the
file name, as ``bench_learning.py --set`` names them; a tuning trial's JSON holds it in ``overrides``): the runs a
value was chosen against. A
record whose folders hold no such run is reported as broken, not as a validation. Values equal to the paper's
(``peril_paper`` for PERIL and PERIL-A; the baselines are the paper's recipe as written until their tuning) need no
record. Family options (``FAMILY_OPTIONS``) are checked like the preset's own. The baselines ``metail`` and ``pearl``
depart from ``metail_paper`` and ``pearl_paper`` where their tuning search chose so, and Noisy-BC's defaults from the
settings it had before its search (``sb3_peril.noisy_bc.UNTUNED``); the learning rate counts as an option
(``preset_learning_rate``). The option ``task_inference`` counts as the nine values its choice stands for
(``sb3_peril.peril.presets.TASK_INFERENCES``), each chosen by runs that varied it alone.
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Any

from sb3_peril.noisy_bc import UNTUNED, NoisyBC
from sb3_peril.peril.presets import (
    FAMILY_OPTIONS,
    FAMILY_VARIANTS,
    PRESETS,
    TASK_INFERENCES,
    TaskInference,
    preset_learning_rate,
)

RESULTS = Path(__file__).resolve().parents[1] / "results"

#: the recipe each shipped variant departs from: the paper's as written
PAPER_RECIPE = {"peril": "peril_paper", "peril_a": "peril_paper", "metail": "metail_paper", "pearl": "pearl_paper"}
#: the shipped methods whose values the section checks: the PERIL variants of :data:`PAPER_RECIPE` and Noisy-BC
SHIPPED = (*PAPER_RECIPE, "noisy_bc")
#: the tuning searches' folders (``benchmarks/tune.py``), whose trials set each option they searched in ``overrides``
TUNING = {method: f"tuning/{method}" for method in SHIPPED}

#: (variant, option) -> the folders of ``benchmarks/results/`` whose validation runs chose the preset's value
VALIDATION_RUNS: dict[tuple[str, str], tuple[str, ...]] = {
    ("peril", "w_bc"): ("learning_validation", "learning_validation/w_bc_reach3d"),
    ("peril", "w_mi"): ("learning_validation/l_info",),
    ("peril", "pretraining_steps"): ("learning_validation", "learning_validation/pretraining_steps"),
    ("peril", "encoder_type"): ("learning_validation/beyond/infer_all", "learning_validation/beyond/isolate"),
    ("peril", "condition_share"): ("learning_validation/beyond/infer_all", "learning_validation/beyond/infer_bc_share"),
    ("peril", "w_infer"): ("learning_validation/beyond/infer", "learning_validation/beyond/infer_bc"),
    ("peril", "critic_warmup_updates"): ("learning_validation/curves", "learning_validation/critic_warmup/contact"),
    **{
        ("peril", option): (TUNING["peril"],)
        for option in ("w_kl", "training_context", "latent_schedule", "normalize_context")
    },
    ("peril", "critic_encoder_weight"): (TUNING["peril"], "learning_validation/critic_warmup/contact"),
    **{("peril", option): ("learning_validation/beyond/particles",) for option in ("w_reward", "adaptation_belief")},
    **{
        ("peril", option): ("learning_validation/paper_values",)
        for option in ("bc_to_encoder", "bc_loss", "pretraining_learning_rate", "actor_q_scale", "n_heldout_demos")
    },
    ("peril_a", "w_aux"): (TUNING["peril_a"], "learning_validation/peril_a_key2d/w_aux"),
    ("pearl", "w_kl"): (TUNING["pearl"],),
    ("pearl", "learning_rate"): (TUNING["pearl"],),
    **{("noisy_bc", option): (TUNING["noisy_bc"],) for option in UNTUNED},
}


def departures(variant: str) -> dict[str, tuple[Any, Any]]:
    """The options where ``variant``'s preset (with its family options, for any family) departs from the paper's
    recipe: ``{option: (ours, the paper's)}``; a family option shows the family's value. PERIL-A lists only what it
    does not share with PERIL (whose record covers the rest); Noisy-BC's defaults are against its settings before its
    search."""
    if variant == "noisy_bc":
        defaults = inspect.signature(NoisyBC).parameters
        return {name: (defaults[name].default, value) for name, value in UNTUNED.items() if defaults[name].default != value}
    recipe = PAPER_RECIPE[variant]
    ours = {**with_task_inference(PRESETS[variant]), "learning_rate": preset_learning_rate(variant)}
    paper = {**with_task_inference(PRESETS[recipe]), "learning_rate": preset_learning_rate(recipe)}
    out = {name: (value, paper[name]) for name, value in ours.items() if value != paper[name]}
    if variant in FAMILY_VARIANTS:
        for options in FAMILY_OPTIONS.values():
            out.update({name: (value, paper[name]) for name, value in options.items() if value != paper[name]})
    if variant == "peril_a":
        peril, peril_a = with_task_inference(PRESETS["peril"]), with_task_inference(PRESETS["peril_a"])
        out = {name: pair for name, pair in out.items() if peril[name] != peril_a[name]}
    return out


def _inference_values(inference: TaskInference) -> dict[str, Any]:
    """The values of a ``task_inference`` choice by name, each validated on its own."""
    return {
        "bc_to_encoder": inference.bc_to_encoder,
        "bc_loss": inference.bc_loss,
        "training_context": inference.training_context,
        "latent_schedule": inference.latent_schedule,
        "n_heldout_demos": inference.n_heldout_demos,
        "normalize_context": inference.normalize_context,
        "pretraining_learning_rate": inference.pretraining_learning_rate,
        "critic_encoder_weight": inference.critic_encoder_weight,
        "actor_q_scale": inference.actor_q_scale,
    }


def with_task_inference(options: dict[str, Any]) -> dict[str, Any]:
    """``options`` (a preset, or the options a run recorded) with its ``task_inference`` choice, where it has one, in
    place of the nine values it stands for: the runs that chose them varied each apart, and the runs made before the
    choice recorded the nine."""
    out: dict[str, Any] = {}
    for name, value in options.items():
        out.update(_inference_values(TASK_INFERENCES[value]) if name == "task_inference" else {name: value})
    return out


def runs_varying(folder: Path, option: str) -> list[Path]:
    """The run JSONs of ``folder`` (not its subfolders) made with ``option`` set: ``+option=`` in the name, or in a
    tuning trial's ``overrides``."""
    found = []
    for path in sorted(folder.glob("*.json")):
        if f"+{option}=" in path.name:
            found.append(path)
            continue
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and option in (record.get("overrides") or {}):
            found.append(path)
    return found


def record_of(variant: str, option: str, results: Path = RESULTS) -> tuple[str, list[Path]]:
    """``("validated" | "broken record" | "not validated", the runs found)`` for ``variant``'s value of ``option``."""
    folders = VALIDATION_RUNS.get((variant, option))
    if folders is None:
        return "not validated", []
    runs = [path for folder in folders for path in runs_varying(results / folder, option)]
    return ("validated" if runs else "broken record"), runs


def not_validated(results: Path = RESULTS) -> list[tuple[str, str]]:
    """Every ``(variant, option)`` of the shipped presets that departs from the paper without a validation record."""
    return [
        (variant, option)
        for variant in SHIPPED
        for option in departures(variant)
        if record_of(variant, option, results)[0] != "validated"
    ]


def presets_section(results: Path = RESULTS) -> list[str]:
    """The section's markdown lines."""
    out = [
        "## Where each preset value comes from",
        "",
        "Every option where a shipped preset departs from the paper's recipe as written (`peril_paper` for PERIL and "
        "PERIL-A, `metail_paper` and `pearl_paper` for the baselines), with the committed validation runs that chose its "
        "value: folders of `benchmarks/results/` holding runs made with the option set explicitly, or tuning trials "
        "that searched it (`benchmarks/report/presets.py`; the searches: `benchmarks/tune.py`, `tuning/`). Noisy-BC's "
        "defaults are against the settings it had before its search. PERIL-A is PERIL's preset with the rows of its "
        "own. Family options (" + ", ".join(FAMILY_OPTIONS) + ") are marked so.",
        "",
        "| preset | option | value (paper's or before tuning) | validation runs |",
        "| --- | --- | --- | --- |",
    ]
    family_names = {name for options in FAMILY_OPTIONS.values() for name in options}
    for variant in SHIPPED:
        for option, (ours, paper) in departures(variant).items():
            state, runs = record_of(variant, option, results)
            where = sorted({str(path.parent.relative_to(results)) for path in runs})
            count = f"{len(runs)} run{'s' if len(runs) > 1 else ''}"
            cell = f"{count} in " + ", ".join(f"`{w}/`" for w in where) if runs else f"**{state}**"
            scope = " (family option)" if variant in FAMILY_VARIANTS and option in family_names else ""
            out.append(f"| {variant} | `{option}`{scope} | {ours} ({paper}) | {cell} |")
    missing = not_validated(results)
    out += [
        "",
        f"Not validated ({len(missing)}): " + (", ".join(f"`{v}.{o}`" for v, o in missing) if missing else "none") + ".",
        "",
    ]
    return out
