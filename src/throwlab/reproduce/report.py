"""The text of ``REPORT.md``: tables of the evaluations next to the paper's numbers, and what differs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from throwlab import presets
from throwlab import train as tr
from throwlab.reproduce.plan import (
    HEADLINE_TARGETS,
    HEATMAP_R_M,
    METHODS,
    MODES,
    PAPER_ABLATION_PCT,
    PAPER_FULL_WINS_SHARE,
    PAPER_GENERAL_ERROR_M,
    PAPER_STABILITY_PCT,
    PAYLOAD_KG,
    RETIRED_BECAUSE,
    ROBOTS,
    SCALES,
    Scale,
    TrainJob,
    job_cfg,
    method_prefix,
    recorded_actuator_model,
)
from throwlab.reproduce.stats import (
    PERCENT_BOUNDS,
    fmt,
    fmt_seeds,
    full_beats_arm,
    full_minus_arm,
    full_wins_share,
    mean_std,
    seed_values,
    stable_error,
    training_minutes,
)
from throwlab.robots.specs import get_robot_spec

METHOD_LABEL = {"paper": "the paper's method", "throwlab": "throwlab's method"}
"""How the report's columns name :data:`~throwlab.reproduce.plan.METHODS`."""


def _columns(scale: Scale) -> list[str]:
    """The methods of ``scale`` in the report's column order: the paper's first, as its numbers."""
    return [m for m in ("paper", "throwlab") if m in scale.methods]


def _percent(values: list[float]) -> list[float]:
    return [100 * v for v in values]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table: the header, its separator (one column per header cell), the rows."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]


def _each(label: str, cols: list[str], unit: str = "") -> list[str]:
    """One header cell per method: ``E, the paper's method (m)``."""
    return [f"{label}, {METHOD_LABEL[m]}{unit}" for m in cols]


def _both(label: str, cols: list[str]) -> str:
    """One header cell for a cell that gives every method: ``label: the paper's method / throwlab's method``."""
    return f"{label}: " + " / ".join(METHOD_LABEL[m] for m in cols)


def _errors(evals, name: dict[str, str], scale: Scale, cols: list[str]) -> list[str]:
    """Per method: E over its seeds of the configuration ``name[method]``."""
    return [fmt_seeds(seed_values(evals, name[m], scale, "mean_throw_error_m")) for m in cols]


def _stables(evals, name: dict[str, str], scale: Scale, cols: list[str]) -> list[str]:
    """Per method: the share of stable throws (sampled actions) over its seeds."""
    return [
        fmt_seeds(_percent(seed_values(evals, name[m], scale, "stability_rate", "sampled")), 1, " %", PERCENT_BOUNDS)
        for m in cols
    ]


def _wins(evals, full: dict[str, str], arm: dict[str, str], scale: Scale, cols: list[str]) -> str:
    """Every method's "full < arm, per seed", one after the other."""
    return " / ".join(full_beats_arm(evals, full[m], arm[m], scale) for m in cols)


def _speeds(evals, name: dict[str, str], scale: Scale, cols: list[str]) -> str:
    """Every method's mean release speed (m/s) over its seeds."""
    means = [mean_std(seed_values(evals, name[m], scale, "mean_release_speed_mps"))[0] for m in cols]
    return " / ".join("–" if v != v else f"{v:.1f}" for v in means)


def _minutes(evals, name: dict[str, str], scale: Scale, cols: list[str]) -> str:
    """Every method's mean training time per run (min), ``–`` where none recorded it."""
    cells = []
    for m in cols:
        values = training_minutes(evals, name[m], scale)
        cells.append("–" if not values else f"{sum(values) / len(values):.1f}")
    return " / ".join(cells)


def _headline(scale: Scale, evals, heat) -> list[str]:
    """Where throwlab's method stands against the project's targets (:data:`HEADLINE_TARGETS`)."""
    if "throwlab" not in scale.methods:
        return []
    pre = method_prefix("throwlab")
    lines = ["## Where throwlab's method stands", ""]
    for target in HEADLINE_TARGETS:
        robot, what, bar = target["robot"], target["what"], target["bar"]
        if what == "full_wins_share":
            diffs = full_minus_arm(scale, heat, "throwlab").get(robot)
            if diffs is None:
                lines.append(
                    f"- {robot}: full body more accurate than the arm in ≥ {100 * bar:.0f} % of the bins: – (not finished)"
                )
                continue
            share = full_wins_share(diffs[0])
            verdict = "**met**" if share >= bar else "**missed**"
            lines.append(
                f"- {robot}: full body more accurate than the arm in ≥ {100 * bar:.0f} % of the bins: "
                f"{100 * share:.0f} % ({diffs[1]} seed pair(s)), {verdict}"
            )
            continue
        prefix = f"{pre}{robot}-{what}-full"
        errors = seed_values(evals, prefix, scale, "mean_throw_error_m")
        stable = seed_values(evals, prefix, scale, "stability_rate", "sampled")
        label = f"{robot} {what.replace('distance', 'distance ')} m" if what != "general" else f"{robot} general"
        need = f"E ≤ {bar:g} m" + (f", ≥ {100 * target['stable']:.0f} % stable" if "stable" in target else "")
        if not errors:
            lines.append(f"- {label}, full body: {need}: – (not finished)")
            continue
        e, st = mean_std(errors)[0], mean_std(stable)[0]
        ok = e <= bar and ("stable" not in target or st >= target["stable"])
        measured = "no throw" if e != e else f"{e:.3f} m"
        lines.append(
            f"- {label}, full body: {need}: {measured}, {100 * st:.1f} % stable over {len(errors)} seed(s), "
            + ("**met**" if ok else "**missed**")
        )
    lines += [
        "",
        "Means over seeds; stability with sampled actions. Where a target is missed, the budget is the first "
        "reason to look at: every run here has the budget below ([Where and why](#where-and-why-these-numbers-"
        "differ-from-the-papers)), while the shipped policies (`docs/training.md`) trained 2–9 × longer.",
        "",
    ]
    return lines


def report_markdown(
    scale: Scale, evals, heat, payload, capacity, figures, out: Path, *, minutes: float, missing: list[str] = ()
) -> str:
    seeds = len(scale.seeds)
    cols = _columns(scale)
    pres = {m: method_prefix(m) for m in cols}
    command = f"throwlab reproduce --scale {scale.name} --out {out}"
    lines = [f"# throwlab reproduction of Munn et al. — scale `{scale.name}`", ""]
    if missing:
        total = len(missing) + len(evals)
        lines += [
            f"**Partial report: {len(evals)} of {total} training runs have finished.** A cell marked – (or a "
            "mean without a ± over seeds) waits for its runs; figures show the finished ones. Not finished yet: "
            + ", ".join(f"`{name}`" for name in missing)
            + f". `{command}` continues the pipeline (finished runs are reused) and rewrites this report "
            f"when every run is done; `{command} --report-only` redraws it from the finished runs.",
            "",
        ]
    lines += [
        f"Made by `{command}{' --report-only' if missing else ''}` ({minutes:.1f} min for this invocation; "
        f"jobs already done were reused). Seeds {list(scale.seeds)}; every evaluation {scale.eval_episodes} "
        "held-out targets (seed 10000), domain randomisation on; E with the policy's mean actions, stability "
        "with sampled actions (the paper's protocol). Actuator models: "
        + ", ".join(f"{robot} `{get_robot_spec(robot).actuator_model}`" for robot in ROBOTS)
        + " (the paper's simulated drives; see `docs/actuators.md`).",
        "",
        "Each experiment is trained from scratch with "
        + " and ".join(f"**{METHOD_LABEL[m]}**" for m in cols)
        + " at the same budget and seeds: the paper's method is every value of the paper's Tables II–III "
        "(its PPO exploration, std 0.5, desired KL 0.02, value-loss coefficient 0.98, its observations and "
        "rewards); throwlab's is the presets `throwlab train --preset` builds (the ballistic guidance observed, "
        "the wind-up changes, the CPU exploration, `docs/training.md`). Cells read mean ± std over seeds "
        "[95 % interval of the mean]; training: minutes per run on this machine (one CPU core per run).",
        "",
    ]
    if scale.name == "smoke":
        lines += ["**Smoke scale: 2 iterations per run — these numbers only show the pipeline works.**", ""]
    lines += _headline(scale, evals, heat)
    lines += ["## Distance task", "", f"![distance error](figures/{figures['distance_error']})", ""]
    lines += [
        "Release speed: the ball's speed when the gripper lets go (mean over throws and seeds); a drag-free "
        "throw released at ground level needs at least √(g·r) to reach r (≈ 5.4 m/s at 3 m, 11.7 m/s at 14 m, "
        "18.5 m/s at 35 m), a little less from the hand's height.",
        "",
        '"Full < arm, per seed": in each seed, whether the full-body policy is more accurate than the arm-only '
        "policy of the same seed (the paper's claim), with both errors.",
        "",
    ]
    rows = []
    for robot in ROBOTS:
        for d in scale.distances_m[robot]:
            for mode in MODES:
                name = {m: f"{pres[m]}{robot}-distance{d:g}-{mode}" for m in cols}
                paper = PAPER_STABILITY_PCT.get((robot, d)) if mode == "full" else None
                arm = {m: f"{pres[m]}{robot}-distance{d:g}-arm" for m in cols}
                rows.append(
                    [robot, f"{d:g}", mode, *_errors(evals, name, scale, cols)]
                    + [f"{paper[0]} ± {paper[1]} %" if paper else "–", *_stables(evals, name, scale, cols)]
                    + [
                        _wins(evals, name, arm, scale, cols) if mode == "full" else "",
                        _speeds(evals, name, scale, cols),
                    ]
                    + [_minutes(evals, name, scale, cols)]
                )
    header = ["robot", "distance (m)", "body", *_each("E", cols, " (m)"), "the paper: stable", *_each("stable", cols)]
    header += [_both("full < arm, per seed", cols), _both("release speed (m/s)", cols), _both("training (min)", cols)]
    lines += _table(header, rows)
    lines += ["", "## General task", ""]
    lines += [
        '"E stable policies": the mean over the seeds whose policy is stable (≥ 90 % with sampled actions); '
        'the paper\'s "(Stable)" rows. General targets: quadruped 3–8 m, humanoid 1–5 m.',
        "",
    ]
    rows = []
    for robot in ROBOTS:
        for mode in MODES:
            name = {m: f"{pres[m]}{robot}-general-{mode}" for m in cols}
            arm = {m: f"{pres[m]}{robot}-general-arm" for m in cols}
            paper = [f"{k[2]}: {v[0]} ± {v[1]}" for k, v in PAPER_GENERAL_ERROR_M.items() if k[:2] == (robot, mode)]
            ps = PAPER_STABILITY_PCT[(robot, "general")] if mode == "full" else None
            stable_e = " / ".join(fmt(*mean_std(stable_error(evals, name[m], scale))) for m in cols)
            rows.append(
                [robot, mode, "; ".join(paper) or "na", f"{ps[0]} ± {ps[1]} %" if ps else "–"]
                + [*_errors(evals, name, scale, cols), stable_e, *_stables(evals, name, scale, cols)]
                + [_wins(evals, name, arm, scale, cols) if mode == "full" else "", _minutes(evals, name, scale, cols)]
            )
    header = ["robot", "body", "the paper: E (m)", "the paper: stable", *_each("E", cols, " (m)")]
    header += [_both("E stable policies (m)", cols), *_each("stable", cols), _both("full < arm, per seed", cols)]
    lines += _table([*header, _both("training (min)", cols)], rows)
    if "learning_curves" in figures:
        lines += ["", f"![learning curves](figures/{figures['learning_curves']})"]
    lines += ["", "## Full body − arm only over throwing angles (general policies)", ""]
    for m in cols:
        for robot in ROBOTS:
            key = f"polar_{robot}_{m}"
            if key in figures:
                lines.append(f"![{robot}, {METHOD_LABEL[m]}](figures/{figures[key]})")
    lines.append("")
    n_phi, n_theta = scale.heatmap_bins
    for m in cols:
        for robot, (diff, pairs) in full_minus_arm(scale, heat, m).items():
            lines.append(
                f"- {robot}, r = {HEATMAP_R_M[robot]:g} m, {METHOD_LABEL[m]}: the full body is more accurate at "
                f"**{100 * full_wins_share(diff):.0f} %** of the {n_phi} × {n_theta} (φ, θ̃) bins "
                f"({scale.heatmap_throws} throws per bin, mean over {pairs} full/arm seed pair(s)); "
                f"mean E_full − E_arm {float(diff.mean()):+.3f} m."
            )
    lines.append(f"- The paper: full body more accurate at > {100 * PAPER_FULL_WINS_SHARE:.0f} % of angles.")
    lines += ["", "## Ablations (general humanoid, full body)", ""]
    lines += [
        '"Improvement of the default": how much more accurate (relative E) and more stable (points) the default '
        "is than the variant, as the paper's table gives it.",
        "",
    ]
    defaults = {}
    for m in cols:
        base = f"{pres[m]}humanoid-general-full"
        defaults[m] = (
            mean_std(seed_values(evals, base, scale, "mean_throw_error_m"))[0],
            mean_std(_percent(seed_values(evals, base, scale, "stability_rate", "sampled")))[0],
        )
    rows = []
    for variant, label, paper_key in (
        ("", "default (projectile prediction, sparse stability reward)", None),
        ("-simulated_flight", "reward after the simulated flight", "projectile_prediction"),
        ("-no_stability_reward", "no stability reward", "sparse_stability_reward"),
    ):
        name = {m: f"{pres[m]}humanoid-general-full{variant}" for m in cols}
        gains = []
        for m in cols:
            e_mean = mean_std(seed_values(evals, name[m], scale, "mean_throw_error_m"))[0]
            st_mean = mean_std(_percent(seed_values(evals, name[m], scale, "stability_rate", "sampled")))[0]
            e_def, s_def = defaults[m]
            if paper_key and e_mean == e_mean and e_def == e_def and e_mean > 0:
                gains.append(f"{100 * (e_mean - e_def) / e_mean:+.1f} % / {s_def - st_mean:+.1f} pp")
            else:
                gains.append("–")
        p = PAPER_ABLATION_PCT.get(paper_key) if paper_key else None
        rows.append(
            [label, *_errors(evals, name, scale, cols), *_stables(evals, name, scale, cols), " / ".join(gains)]
            + [f"+{p[0]} % / {p[1]:+} %" if p else "–", _minutes(evals, name, scale, cols)]
        )
    header = ["variant", *_each("E", cols, " (m)"), *_each("stable", cols), _both("improvement of the default", cols)]
    lines += _table([*header, "the paper: improvement of the default", _both("training (min)", cols)], rows)
    d0 = scale.distances_m["humanoid"][0]
    lines += ["", f"## Payload: humanoid distance {d0:g} m, full body, +{PAYLOAD_KG} kg on the torso", ""]
    base = {m: f"{pres[m]}humanoid-distance{d0:g}-full" for m in cols}
    with_payload = {m: [payload[f"{base[m]}-s{s}"] for s in scale.seeds if f"{base[m]}-s{s}" in payload] for m in cols}
    rows = [
        ["no payload", *_errors(evals, base, scale, cols), *_stables(evals, base, scale, cols)],
        [f"+{PAYLOAD_KG} kg"]
        + [fmt_seeds([p["mean"]["mean_throw_error_m"] for p in with_payload[m]]) for m in cols]
        + [
            fmt_seeds([100 * p["sampled"]["stability_rate"] for p in with_payload[m]], 1, " %", PERCENT_BOUNDS)
            for m in cols
        ],
    ]
    lines += _table(["", *_each("E", cols, " (m)"), *_each("stable", cols)], rows)
    base_job = TrainJob("x", "humanoid-distance-full", d0, 0)
    dr_mass = job_cfg(base_job, scale).env.domain_randomization.base_mass_kg
    lines += [
        "",
        "The paper tested the payload on the real humanoid only, without numbers: with it the robot "
        '"remained stable and achieved comparable accuracy" (at 4 m without payload: 0.80 m average error over '
        "5 trials, 0.06 m best, all stable). Here the same policies are evaluated in simulation with the payload "
        f"added to the torso's mass (training randomised it by ±{dr_mass:g} kg only).",
    ]
    lines += ["", f"({seeds} seed(s) per cell; ± is the std over seeds.)", ""]
    lines += _differences(scale, capacity)
    lines += _against_stale(evals, capacity, out)
    return "\n".join(lines) + "\n"


def _against_stale(evals, capacity, out: Path) -> list[str]:
    """The report's last section: each result against the one it replaced (``OUT/evals/stale/``:
    why, as the retired file records it, else the actuator model it was made with), for the runs
    and probes that have been made again."""
    stale_dir = out / "evals" / "stale"
    rows = []
    for path in sorted(stale_dir.glob("*.json")) if stale_dir.is_dir() else []:
        name = path.stem
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        kind, _, rest = (
            name.partition("-") if name.startswith(("capacity-", "heatmap-", "payload-")) else ("", "", name)
        )
        for method in METHODS:
            rest = rest.removeprefix(method_prefix(method))
        robot = rest.split("-")[0]
        if robot not in ROBOTS or kind in ("heatmap", "payload"):
            continue  # heat maps and payload evaluations are compared in their own sections
        was = old.get(RETIRED_BECAUSE) or recorded_actuator_model(old, robot) or "retired (10 / 12 rad/s arm)"
        if name in evals and "mean" in old:
            new, old = evals[name]["mean"], old["mean"]
            rows.append(
                f"| {name} | {was} | {old['mean_throw_error_m']:.3f} → **{new['mean_throw_error_m']:.3f}** m | "
                f"{old['mean_release_speed_mps']:.1f} → {new['mean_release_speed_mps']:.1f} m/s |"
            )
        elif name.startswith("capacity-"):
            joints = name.rsplit("-", 1)[1]
            new = capacity.get((robot, joints))
            if new and "best_distance_m" in old:
                rows.append(
                    f"| {name} (probe reach) | {was} | {old['best_distance_m']:.1f} → **{new['best_distance_m']:.1f}** m | "
                    f"{old['speed_at_best_mps']:.1f} → {new['speed_at_best_mps']:.1f} m/s |"
                )
    if not rows:
        return []
    return [
        "## Against the results these replace",
        "",
        "Each result made again, against the one it replaced (kept in `evals/stale/`) and why it was replaced "
        "(another actuator model, budget or config, or the reason recorded when it was retired): held-out E "
        "with mean actions (capacity probes: their reach), and the release speed.",
        "",
        "| run | replaced: why (or its model) | E (m) | release speed |",
        "|---|---|---|---|",
        *rows,
        "",
    ]


def _capacity_line(scale: Scale, capacity: dict[tuple[str, str], dict[str, Any]]) -> str:
    """The report's bullet on what the robot models can reach at all (the CEM swing probe)."""
    parts, beyond, within = [], [], []

    def still_improving(result: dict[str, Any]) -> str:
        history = result["best_per_iteration_m"]
        gain = history[-1] - history[max(0, len(history) - 6)]
        return ", still improving at the last iteration" if history[-1] > 0 and gain > 0.01 * history[-1] else ""

    for robot in ROBOTS:
        arm, full = capacity[(robot, "arm")], capacity[(robot, "full")]
        parts.append(
            f"{robot} {arm['best_distance_m']:.1f} m with the arm alone (ball {arm['speed_at_best_mps']:.1f} m/s"
            f"{still_improving(arm)}), {full['best_distance_m']:.1f} m swinging every joint (ball "
            f"{full['speed_at_best_mps']:.1f} m/s{still_improving(full)})"
        )
        reach = max(arm["best_distance_m"], full["best_distance_m"])
        far = [f"{d:g}" for d in scale.distances_m[robot] if d > reach]
        near = [f"{d:g}" for d in scale.distances_m[robot] if d <= reach]
        if far:
            beyond.append(f"{robot} {', '.join(far)} m")
        if near:
            within.append(f"{robot} {', '.join(near)} m")
    probe = capacity[(ROBOTS[0], "full")]["config"]
    budget = f"{probe['samples']} × {probe['iterations']}"
    text = (
        "- **What the robot models can reach at all.** Without any policy: the farthest ground distance a "
        "drag-free release would reach during an open-loop full-effort swing (wind-up, then each joint's target "
        f"jumps after its own delay; body joints within ±{probe['body_amplitude_rad']:g} rad of home; the robot "
        f"must still stand {probe['settle_s']:g} s after the swing), searched by CEM ({budget} swings, "
        "`throwlab capacity --robot R --joints arm|full`): " + "; ".join(parts) + ". This is a lower bound on "
        "what each model can do (a better swing may exist), measured with the training's simulator and actuators."
    )
    if within:
        text += (
            " Targets the probe did reach: " + "; ".join(within) + ". There the model can throw that far (its "
            "whole body at least; an open-loop swing, no feedback), so a large error at those distances is the "
            "training's."
        )
    if beyond:
        text += (
            " The probe found no swing reaching " + "; ".join(beyond) + ": these targets may be beyond our models "
            "altogether (a 35 m throw needs ≥ √(g·35 m) ≈ 18.5 m/s at release, a 16 m throw ≥ 12.5 m/s), so part "
            "of the error there may be the model's, not the training's."
        )
    return text


def _differences(scale: Scale, capacity: dict[tuple[str, str], dict[str, Any]]) -> list[str]:
    """The report's closing section: how this scale's setup differs from the paper's, in numbers."""
    ours = job_cfg(TrainJob("x", "quadruped_arm-distance-full", 3.0, 0), scale)
    paper = presets.make_preset("quadruped_arm-distance-full", distance_m=3.0, paper=True, cpu_exploration=False)

    def samples(cfg: tr.TrainCfg) -> int:
        return cfg.max_iterations * cfg.env.num_envs * cfg.ppo.num_steps_per_env

    ratio = samples(paper) / samples(ours)
    longest = job_cfg(TrainJob("x", "quadruped_arm-distance-full", max(scale.distances_m["quadruped_arm"]), 0), scale)
    long_throws = (
        f" The quadruped's throws of {presets.CPU_LONG_THROW_M:g} m or more: {longest.max_iterations} iterations, "
        f"{samples(longest) / 1e6:.2f} M env steps, with both methods (in 200 they were not learnt)."
        if longest.max_iterations != ours.max_iterations
        else ""
    )
    lines = [
        "## Where and why these numbers differ from the paper's",
        "",
        f"- **Training budget.** Each run here: {ours.max_iterations} PPO iterations × {ours.env.num_envs} envs × "
        f"{ours.ppo.num_steps_per_env} steps = {samples(ours) / 1e6:.2f} M env steps; the paper's: "
        f"{paper.max_iterations} × {paper.env.num_envs} × {paper.ppo.num_steps_per_env} = "
        f"{samples(paper) / 1e6:.0f} M, {ratio:.0f}× more; {ours.ppo.num_learning_epochs} learning epochs per "
        f"iteration (the paper's {paper.ppo.num_learning_epochs}); {len(SCALES['paper'].seeds)} seeds in the "
        f"paper, {len(scale.seeds)} here. The adaptive curriculum ramps every unfinished run to its final difficulty over the "
        "last 100 iterations, so a run that had too few iterations to learn a long throw ends at the target "
        "distance (or the widest range) with the error of a throw it never mastered." + long_throws,
        "- **Robots.** The quadruped is ANYmal C (MuJoCo Menagerie) with the Kinova Gen3 6-DoF arm's public "
        "kinematics, inertias and efforts and a modelled three-finger gripper; the humanoid is a documented "
        'plausible model of the unpublished 12-DoF "Chuck" (see `src/throwlab/robots/`). Neither is the paper\'s '
        "exact robot, so release speeds and reachable distances differ. Their actuators follow the paper's "
        "simulated ones (the quadruped's arm torque-limited at 39 / 9 N·m with no speed cap, as Isaac Lab's "
        "implicit actuator; DC motors elsewhere); where they differ is in `docs/actuators.md`.",
        _capacity_line(scale, capacity),
        "- **Methods.** The paper's method here departs from the paper's setup only in the budget above and in "
        "the robots and simulator below. throwlab's method departs from the paper's where `docs/training.md` "
        '("The CPU presets go beyond the paper") says, each change with the study that measured it: the ballistic '
        "guidance observed, the general task without the privileged displacement, the discount and minimum "
        "release time of the wind-up, the quadruped's exploration (std 0.8 capped to 0.25, KL 0.02), the "
        "humanoid's stability weight, and its general task's whole range [1, 5] m from the first iteration "
        "with KL 0.02. Evaluation files without a `training` record were made before the "
        "pipeline had two methods: see `results/cpu/README.md` for how they were trained.",
        "- **Simulator.** MuJoCo (CPU, `mujoco.batch`) instead of Isaac Lab / PhysX; the contact and gripper "
        "release models differ.",
        "- **Seeds.** ± is the std over seeds as in the paper, but over fewer seeds it is a rough estimate.",
        "",
    ]
    return lines
