"""Markdown reports of evaluations: ``summary.md`` (one column per action mode) and the
randomisation sweep's table."""

from __future__ import annotations

from throwlab.evaluate_stats import _JOINT_MARGIN_RAD, EvalResult


def sweep_markdown(policy_name: str, rows: list[tuple[str, EvalResult]], command: str) -> str:
    """The table of :func:`randomization_sweep`."""

    def pm(mean: float, std: float) -> str:
        return "–" if mean != mean else f"{mean:.3f} ± {std:.3f}"

    first = rows[0][1]
    lines = [
        f"# Error sources of `{policy_name}`: randomisation terms one at a time",
        "",
        f"{first.episodes} held-out targets (seed {first.seed}), r in [{first.target_r_range_m[0]:g}, "
        f"{first.target_r_range_m[1]:g}] m, mean actions; each row switches on only the named term of the "
        f"policy's randomisation (the paper's Table II), at its training value. Reproduce: `{command}`",
        "",
        "| randomisation | E (m) | miss along the throw (m, + beyond) | miss across (m) | release speed (m/s) | stable |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in rows:
        lines.append(
            f"| {label} | {pm(r.mean_throw_error_m, r.std_throw_error_m)} | {pm(r.mean_miss_long_m, r.std_miss_long_m)} "
            f"| {pm(r.mean_miss_left_m, r.std_miss_left_m)} | {pm(r.mean_release_speed_mps, r.std_release_speed_mps)} "
            f"| {100 * r.stability_rate:.1f} % |"
        )
    return "\n".join(lines) + "\n"


def summary_markdown(policy_name: str, results: dict[str, EvalResult], command: str) -> str:
    """A Markdown summary of one or more evaluations of a policy (columns: the action modes)."""
    cols = list(results)
    first = results[cols[0]]

    def row(label: str, fmt) -> str:
        return f"| {label} | " + " | ".join(fmt(results[c]) for c in cols) + " |"

    def m(v: float) -> str:
        return "–" if v != v else f"{v:.3f}"

    lines = [
        f"# Evaluation of `{policy_name}`",
        "",
        f"{first.episodes} held-out targets (seed {first.seed}), r in [{first.target_r_range_m[0]:g}, "
        f"{first.target_r_range_m[1]:g}] m, stability wait {first.stability_wait_s:g} s, domain randomisation "
        f"{'on' if first.domain_randomization else 'off'}. Reproduce: `{command}`",
        "",
        "| | " + " | ".join(f"{c} actions" for c in cols) + " |",
        "|---|" + "---|" * len(cols),
        row(
            "throw error E, predicted (m): mean ± std",
            lambda r: f"{m(r.mean_throw_error_m)} ± {m(r.std_throw_error_m)}",
        ),
        row("E predicted, median (m)", lambda r: m(r.median_throw_error_m)),
        row(
            "E along the simulated flight (m): mean ± std",
            lambda r: f"{m(r.mean_simulated_error_m)} ± {m(r.std_simulated_error_m)}",
        ),
        row("E simulated, median (m)", lambda r: m(r.median_simulated_error_m)),
        row(
            "\\|predicted − simulated\\| (m): mean / max",
            lambda r: f"{m(r.mean_abs_predicted_minus_simulated_m)} / {m(r.max_abs_predicted_minus_simulated_m)}",
        ),
        row("stable (paper's r_stab = 1)", lambda r: f"{100 * r.stability_rate:.1f} %"),
        row("fell", lambda r: f"{100 * r.fall_rate:.1f} %"),
        row("thrown", lambda r: f"{r.throws} / {r.episodes}"),
        row(
            "E over every target, a target not thrown a miss (m): mean ± std",
            lambda r: f"{m(r.mean_target_error_m)} ± {m(r.std_target_error_m)}",
        ),
        row(
            "release speed (m/s): mean ± std", lambda r: f"{m(r.mean_release_speed_mps)} ± {m(r.std_release_speed_mps)}"
        ),
        row(
            "release commanded (s after the start): mean / median",
            lambda r: f"{m(r.mean_release_command_s)} / {m(r.median_release_command_s)}",
        ),
        row(
            "miss along the throw (m, + beyond): mean ± std",
            lambda r: f"{m(r.mean_miss_long_m)} ± {m(r.std_miss_long_m)}",
        ),
        row(
            "miss across the throw (m, + left): mean ± std",
            lambda r: f"{m(r.mean_miss_left_m)} ± {m(r.std_miss_left_m)}",
        ),
        row("flights cut short by the episode end", lambda r: str(r.flights_truncated)),
        row(
            f"furthest past a joint's range (rad) / episodes past the deploy runtime's {_JOINT_MARGIN_RAD:g} rad",
            lambda r: f"{m(r.max_joint_overshoot_rad)} / {100 * r.joint_overshoot_rate:.1f} %",
        ),
        row(
            "failures",
            lambda r: ", ".join(f"{k} {v}" for k, v in r.failures.items()) or "none",
        ),
        "",
        "E predicted: the reward's projectile-motion prediction once the ball is 25 cm from the hand. "
        "E simulated: the closest approach of the simulated ball path to the target until it lands "
        "(MuJoCo's semi-implicit Euler flight sags ~1.5 cm below the exact parabola after 0.6 s). "
        "E over every target: a target not thrown at counts as a miss by the ball's distance from it when "
        "its episode ended (the rows above average the throws alone). "
        "Miss: where the drag-free flight from the same state passes closest to the target, along and "
        "across the horizontal line from the release point to the target; its mean is the policy's bias, "
        "its std the spread. "
        "Sampled actions are drawn from the policy's Gaussian, as in training; the paper measured "
        "stability that way.",
    ]
    modes = ", ".join(f"{c} actions" for c in cols)

    def binned(field: str, title: str, column: str, bin_label, keys: tuple[str, ...]) -> list[str]:
        """One row per bin of ``EvalResult.<field>``, one cell (the ``keys`` joined by /) per mode."""
        head = ["", title, "", f"| {column} | episodes | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
        return head + [
            f"| {bin_label(b)} | {b['episodes']} | "
            + " | ".join(" / ".join(m(getattr(results[c], field)[k][key]) for key in keys) for c in cols)
            + " |"
            for k, b in enumerate(getattr(first, field))
        ]

    if first.by_distance:
        lines += binned(
            "by_distance",
            f"By target distance ({modes}): E (m) / miss along the throw (m) / release speed (m/s)",
            "r (m)",
            lambda b: f"{b['r_low_m']:g}–{b['r_high_m']:g}",
            ("mean_throw_error_m", "mean_miss_long_m", "mean_release_speed_mps"),
        )
    if first.by_direction:
        lines += binned(
            "by_direction",
            f"By target direction φ (counter-clockwise from straight ahead; {modes}): E (m) / miss along "
            "the throw (m, + beyond) / miss across (m, + left)",
            "φ (°)",
            lambda b: f"{b['phi_low_deg']:g}–{b['phi_high_deg']:g}",
            ("mean_throw_error_m", "mean_miss_long_m", "mean_miss_left_m"),
        )
    return "\n".join(lines) + "\n"
