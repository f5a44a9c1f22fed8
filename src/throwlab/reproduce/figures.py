"""The reproduction's figures (matplotlib on the headless Agg backend, imported only when drawing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from throwlab.plot import pyplot
from throwlab.reproduce.plan import HEATMAP_R_M, ROBOTS, Scale
from throwlab.reproduce.stats import full_minus_arm, full_wins_share, mean_std, seed_values


def draw_figures(scale: Scale, evals, heat, fig_dir: Path) -> dict[str, str]:
    plt = pyplot()

    figures = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, robot in zip(axes, ROBOTS, strict=True):
        ds = scale.distances_m[robot]
        drawn = False
        for mode, style, label in (("full", "o-", "full body"), ("arm", "s--", "arm only")):
            stats = [
                mean_std(seed_values(evals, f"{robot}-distance{d:g}-{mode}", scale, "mean_throw_error_m")) for d in ds
            ]
            drawn |= any(m == m for m, _ in stats)
            ax.errorbar(
                ds,
                [m for m, _ in stats],
                yerr=[s if s == s else 0.0 for _, s in stats],
                fmt=style,
                capsize=3,
                label=label,
            )
        if not drawn:
            ax.text(0.5, 0.5, "no finished runs yet", transform=ax.transAxes, ha="center", va="center")
            ax.set_xlim(0, max(ds) * 1.05)
            ax.set_ylim(0, 1)
        ax.set_title(robot)
        ax.set_xlabel("target distance (m)")
        ax.set_ylabel("throw error E (m)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"Distance task: throw error vs distance (mean ± std over {len(scale.seeds)} seeds)")
    fig.tight_layout()
    path = fig_dir / "distance_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    figures["distance_error"] = path.name

    for robot, (diff, _) in full_minus_arm(scale, heat).items():
        path = fig_dir / f"polar_diff_{robot}.png"
        draw_polar_diff(diff, f"{robot}, r = {HEATMAP_R_M[robot]:g} m", path)
        figures[f"polar_{robot}"] = path.name
    return figures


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
