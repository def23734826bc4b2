"""The PNGs of ``benchmarks/RESULTS.md`` (under ``results/figures/`` beside it), drawn from the sweep's JSONs:

- ``fig4_curves.png``: test success within 3 rollouts against collected transitions, one panel per family, one line
  per method (mean over seeds, band min-max over seeds; the curves put on one grid by :func:`sb3_peril.plots.aggregate`);
- ``fig5_multi2d_curves.png`` and ``fig5_multi2d_tsne.png``: the same on Multi2D, and the t-SNE
  (:func:`sb3_peril.plots.embed_2d`) of each method's adaptation latents coloured by family;
- ``fig6_out_of_family_tsne.png``: the t-SNE of the out-of-family runs' latents;
- ``fig7_k_study.png``: PERIL's curves for each number of demonstrations k;
- ``fig_cpu5x_curves.png``: the curves of the longer budget's runs (``report.longer``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_peril.plots import aggregate, embed_2d

from .latents import first_with_latents, latent_points
from .runs import (
    FAMILIES,
    HELD_OUT,
    K_ENVS,
    K_VALUES,
    LABELS,
    METHODS,
    MULTI,
    MULTI_METHODS,
    Group,
    Run,
    held_out_tag,
    k_tag,
)

Line = tuple[str, str, str, str]  # (label, env, method, tag)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    return plt


def _save(plt: Any, fig: Any, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path


def draw_lines(ax: Any, groups: dict[Group, list[Run]], lines: Sequence[Line], title: str) -> int:
    """One panel: a line per ``(label, env, method, tag)`` with runs; a run without a curve (Noisy-BC) drawn flat.
    The number of lines drawn."""
    drawn = 0
    for i, (label, env, method, tag) in enumerate(lines):
        runs = groups.get((env, method, tag), [])
        curves = [
            (
                np.array([p["timesteps"] for p in r.record["curve"]]),
                np.array([p["success_after_3"] for p in r.record["curve"]]),
            )
            for r in runs
            if r.record.get("curve")
        ]
        if not curves:
            continue
        name = f"{label} ({len(curves)} seed{'s' if len(curves) > 1 else ''})"
        if all(len(t) == 1 for t, _ in curves):
            ax.axhline(float(np.mean([v[0] for _, v in curves])), color=f"C{i}", linestyle="--", label=name)
        else:
            grid, mean, low, high = aggregate(curves)
            ax.plot(grid, mean, color=f"C{i}", label=name)
            if len(curves) > 1:
                ax.fill_between(grid, low, high, color=f"C{i}", alpha=0.2)
        drawn += 1
    ax.set_title(title)
    ax.set_xlabel("collected transitions")
    ax.set_ylabel("test success within 3 rollouts")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if drawn:
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:.0f}k")
        ax.set_xlim(left=0)
        ax.legend(fontsize=7)
    else:
        ax.set_xticks([])
        ax.text(0.5, 0.5, "not run yet", ha="center", va="center", transform=ax.transAxes)
    return drawn


def curve_grid(groups: dict[Group, list[Run]], panels: Sequence[tuple[str, Sequence[Line]]], path: Path) -> Path | None:
    """Panels of :func:`draw_lines`, three to a row; ``None`` (nothing written) if no panel has a line."""
    plt = _pyplot()
    n_cols = min(3, len(panels))
    n_rows = -(-len(panels) // n_cols)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(4.6 * n_cols, 3.7 * n_rows), squeeze=False)
    drawn = sum(draw_lines(ax, groups, lines, title) for ax, (title, lines) in zip(axes.flat, panels))
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    if not drawn:
        plt.close(fig)
        return None
    return _save(plt, fig, path)


def tsne_figure(runs: Sequence[tuple[str, Run]], path: Path) -> Path | None:
    """One panel per ``(title, run)`` with latents: the t-SNE of its latents, coloured by family."""
    data = [(title, points) for title, run in runs if (points := latent_points(run)) is not None]
    if not data:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(data), figsize=(4.6 * len(data), 4.2), squeeze=False)
    families = sorted({f for _, (_, fam, _) in data for f in fam.tolist()})
    markers = "osD^v<>p"
    for ax, (title, (z, fam, _)) in zip(axes[0], data):
        xy = embed_2d(z, seed=0)
        for j, family in enumerate(families):
            sel = fam == family
            if sel.any():
                ax.scatter(xy[sel, 0], xy[sel, 1], s=22, marker=markers[j % len(markers)], color=f"C{j}", label=family)
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("t-SNE 1")
        ax.set_ylabel("t-SNE 2")
        ax.legend(fontsize=7)
    return _save(plt, fig, path)


def write_figures(groups: dict[Group, list[Run]], folder: Path) -> list[Path]:
    """Every figure the runs allow, under ``folder``; the paths written."""
    method_lines = [(LABELS[m], m, "") for m in METHODS]
    fig4 = [(env, [(label, env, m, tag) for label, m, tag in method_lines]) for env in FAMILIES]
    fig5 = [(MULTI, [(LABELS[m], MULTI, m, "") for m in MULTI_METHODS])]
    fig7 = [(env, [(f"PERIL, k = {k}", env, "peril", k_tag(k)) for k in K_VALUES]) for env in K_ENVS]
    multi = [
        (f"{LABELS[m]} on {MULTI}, seed {run.seed}", run)
        for m in MULTI_METHODS
        if (run := first_with_latents(groups.get((MULTI, m, ""), []))) is not None
    ]
    held = [
        (f"PERIL, {MULTI} without {f}, seed {run.seed}", run)
        for f in HELD_OUT
        if (run := first_with_latents(groups.get((MULTI, "peril", held_out_tag(f)), []))) is not None
    ]
    written = [
        curve_grid(groups, fig4, folder / "fig4_curves.png"),
        curve_grid(groups, fig5, folder / "fig5_multi2d_curves.png"),
        tsne_figure(multi, folder / "fig5_multi2d_tsne.png"),
        tsne_figure(held, folder / "fig6_out_of_family_tsne.png"),
        curve_grid(groups, fig7, folder / "fig7_k_study.png"),
    ]
    return [path for path in written if path is not None]


def write_longer_figure(groups: dict[Group, list[Run]], folder: Path) -> list[Path]:
    """The longer budget's curves (``report.longer``), one panel per family, under ``folder``; the path, if written."""
    from .longer import ENVS, FIGURE
    from .longer import METHODS as LONGER_METHODS

    panels = [(f"{env} at 5x", [(LABELS[m], env, m, "") for m in LONGER_METHODS]) for env in ENVS]
    path = curve_grid(groups, panels, folder / FIGURE)
    return [] if path is None else [path]
