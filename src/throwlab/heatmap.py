"""``throwlab heatmap``: the full body against the arm only over throwing angles (paper Fig. 5).

Both policies throw on the same (φ, θ̃) grid at one radius (:func:`throwlab.evaluate_grids.angle_heatmap`);
the difference full − arm is drawn as a polar map in the paper's colours (red: the full body is
more accurate) next to both maps as JSON. The config is light (the CLI imports it); the work
imports torch and the simulator when it runs.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from tyro.conf import arg

from throwlab.config_check import check_writable_dir


@dataclass(frozen=True, kw_only=True)
class HeatmapCfg:
    """Full body − arm only over throwing angles: both policies on an (φ, θ̃) grid at one radius, polar PNG + JSON."""

    full: str
    """The full-body policy: a shipped policy name or a policy.pt path."""
    arm: str
    """The arm-only policy of the same robot."""
    r_m: Annotated[float | None, arg(aliases=("--r",))] = None
    """Target distance (m); default: the paper's heat-map radius (5 m humanoid, 8 m quadruped)."""
    bins: tuple[int, int] = (12, 4)
    """Bins in azimuth φ and in θ̃ (the cosine of the polar angle)."""
    throws: int = 3
    """Throws per bin (the paper: 3), with domain randomisation on and mean actions."""
    seed: int = 10_000
    out: str = "heatmap"
    """Output directory: heatmap-full.json, heatmap-arm.json, polar_diff.png."""


def compare_heatmaps(cfg: HeatmapCfg, *, log: Callable[[str], None] = print) -> str:
    """Heat maps of the policies ``cfg.full`` and ``cfg.arm`` (one robot's); writes
    ``heatmap-full.json``, ``heatmap-arm.json`` and ``polar_diff.png`` into ``cfg.out`` and returns
    the summary (the share of bins where the full body wins, both mean errors)."""
    if len(cfg.bins) != 2 or min(cfg.bins) < 1 or cfg.throws < 1 or (cfg.r_m is not None and not cfg.r_m > 0):
        raise ValueError(f"heatmap needs bins and throws >= 1 and r > 0; got {cfg.bins}, {cfg.throws}, {cfg.r_m}")
    check_writable_dir(cfg.out)  # before the long work
    import numpy as np

    from throwlab import evaluate_grids, policies
    from throwlab.reproduce.figures import draw_polar_diff
    from throwlab.reproduce.plan import HEATMAP_R_M
    from throwlab.reproduce.stats import full_wins_share

    loaded = {"full": policies.load_policy(cfg.full), "arm": policies.load_policy(cfg.arm)}
    robots = {p.env_cfg.robot for p in loaded.values()}
    if len(robots) != 1:
        raise ValueError(f"--full and --arm must be policies of the same robot; got {' and '.join(sorted(robots))}")
    robot = robots.pop()
    for mode, name in (("full", cfg.full), ("arm", cfg.arm)):
        if loaded[mode].env_cfg.body_mode != mode:
            raise ValueError(f"--{mode} needs a {mode}-body policy; {name} is {loaded[mode].env_cfg.body_mode}")
    r_m = HEATMAP_R_M[robot] if cfg.r_m is None else cfg.r_m
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    bins, throws = cfg.bins, cfg.throws
    n = bins[0] * bins[1] * throws
    maps = {}
    for mode, policy in loaded.items():
        log(f"{mode}: {n} throws at r = {r_m:g} m ({bins[0]} × {bins[1]} bins × {throws})")
        maps[mode] = evaluate_grids.angle_heatmap(policy, r_m=r_m, bins=bins, throws=throws, seed=cfg.seed)
        (out / f"heatmap-{mode}.json").write_text(json.dumps(maps[mode], indent=1) + "\n")
    diff = np.array(maps["full"]["mean_error_m"]) - np.array(maps["arm"]["mean_error_m"])
    png = draw_polar_diff(diff, f"{robot}, r = {r_m:g} m", out / "polar_diff.png")
    return (
        f"full body more accurate at {100 * full_wins_share(diff):.0f} % of the {diff.size} bins; "
        f"mean E full {np.mean(maps['full']['mean_error_m']):.3f} m, arm {np.mean(maps['arm']['mean_error_m']):.3f} m"
        f"\nwrote {out / 'heatmap-full.json'}, {out / 'heatmap-arm.json'}, {png}"
    )
