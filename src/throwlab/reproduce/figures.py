"""The reproduction's figures (matplotlib on the headless Agg backend, imported only when drawing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from throwlab.plot import pyplot
from throwlab.reproduce.plan import HEATMAP_R_M, ROBOTS, Scale, method_prefix
from throwlab.reproduce.stats import full_minus_arm, full_wins_share, mean_std, seed_values

METHOD_COLOURS = {"paper": "tab:blue", "throwlab": "tab:orange"}


def draw_figures(scale: Scale, evals, heat, fig_dir: Path) -> dict[str, str]:
    """The report's figures into ``fig_dir``; returns their file names by key: ``distance_error``
    (both methods), ``polar_ROBOT_METHOD`` (where a full/arm seed pair has heat maps) and
    ``learning_curves`` (where the general runs' evaluations carry their curves)."""
    plt = pyplot()

    figures = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, robot in zip(axes, ROBOTS, strict=True):
        ds = scale.distances_m[robot]
        drawn = False
        for method in scale.methods:
            for mode, style, label in (("full", "o-", "full body"), ("arm", "s--", "arm only")):
                prefix = f"{method_prefix(method)}{robot}"
                stats = [
                    mean_std(seed_values(evals, f"{prefix}-distance{d:g}-{mode}", scale, "mean_throw_error_m"))
                    for d in ds
                ]
                drawn |= any(m == m for m, _ in stats)
                ax.errorbar(
                    ds,
                    [m for m, _ in stats],
                    yerr=[s if s == s else 0.0 for _, s in stats],
                    fmt=style,
                    color=METHOD_COLOURS[method],
                    capsize=3,
                    label=f"{label}, {method}'s method",
                )
        if not drawn:
            ax.text(0.5, 0.5, "no finished runs yet", transform=ax.transAxes, ha="center", va="center")
            ax.set_xlim(0, max(ds) * 1.05)
            ax.set_ylim(0, 1)
        ax.set_title(robot)
        ax.set_xlabel("target distance (m)")
        ax.set_ylabel("throw error E (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Distance task: throw error vs distance (mean ± std over {len(scale.seeds)} seeds)")
    fig.tight_layout()
    path = fig_dir / "distance_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    figures["distance_error"] = path.name

    for method in scale.methods:
        for robot, (diff, _) in full_minus_arm(scale, heat, method).items():
            path = fig_dir / f"polar_diff_{robot}_{method}.png"
            draw_polar_diff(diff, f"{robot}, r = {HEATMAP_R_M[robot]:g} m, {method}'s method", path)
            figures[f"polar_{robot}_{method}"] = path.name
    if (path := draw_learning_curves(scale, evals, fig_dir / "learning_curves.png")) is not None:
        figures["learning_curves"] = path.name
    return figures


def draw_learning_curves(scale: Scale, evals, path: Path) -> Path | None:
    """The general full-body runs' training error against env steps, each seed a line, per robot
    and method (the curves the evaluation files keep); None where no evaluation has one."""
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    drawn = False
    for ax, robot in zip(axes, ROBOTS, strict=True):
        for method in scale.methods:
            for i, seed in enumerate(scale.seeds):
                curve = evals.get(f"{method_prefix(method)}{robot}-general-full-s{seed}", {}).get("training", {})
                curve = curve.get("curve") if isinstance(curve, dict) else None
                if not curve:
                    continue
                steps = [s / 1e6 if s is not None else np.nan for s in curve["env_steps"]]
                error = [e if e is not None else np.nan for e in curve["throw_error_m"]]
                ax.plot(
                    steps,
                    error,
                    color=METHOD_COLOURS[method],
                    alpha=0.8,
                    label=f"{method}'s method" if i == 0 else None,
                )
                drawn = True
        ax.set_title(f"{robot}, general task, full body")
        ax.set_xlabel("env steps (M)")
        ax.set_ylabel("training throw error (m)")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    if not drawn:
        plt.close(fig)
        return None
    fig.suptitle(
        "Learning curves: error of the training throws (at the curriculum's range of the time), one line per seed"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_polar_diff(diff_m: np.ndarray, title: str, path: Path) -> Path:
    """Polar heat map of E_full − E_arm (m) over (φ, θ̃) bins (n_φ, n_θ): angle φ, radius the
    polar angle from +z in degrees (θ = arccos θ̃); red where the full body is more accurate (the paper's colours)."""
    plt = pyplot()

    diff_m = np.asarray(diff_m, dtype=float)
    n_phi, n_theta = diff_m.shape
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    phi_edges = np.linspace(0, 2 * np.pi, n_phi + 1)
    theta_edges = np.degrees(np.arccos(np.linspace(0, 1, n_theta + 1)))[::-1]  # polar angle from +z
    lim = max(float(np.abs(diff_m).max()), 1e-6)
    mesh = ax.pcolormesh(phi_edges, theta_edges, diff_m[:, ::-1].T, cmap="RdBu", vmin=-lim, vmax=lim)
    fig.colorbar(mesh, ax=ax, label="E full − E arm (m); red: the full body is more accurate")
    ax.set_title(
        f"{title} (radius: polar angle, deg)\nfull body better at {100 * full_wins_share(diff_m):.0f} % of angles",
        fontsize=10,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
