"""The report of ``stepcast reproduce``: its figures (PNG), and Markdown rendered to HTML."""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stepcast.plan.closed_loop import HIT_POSITION, HIT_YAW, TIGHTER_CM
from stepcast.plan.footstep_model import COMMAND_LIMIT
from stepcast.predict.base import AXES
from stepcast.predict.validation import BASELINE_PREDICTORS, PREDICTORS, step_arrays
from stepcast.report.planning import TARGET_DISTANCE

if TYPE_CHECKING:
    from stepcast.report.results import Results

FIGURES = (
    ("fig8_fitted_lines.png", "Data and fitted lines, +-1 sigma (paper Fig. 8)"),
    (
        "fig9_working_spaces.png",
        "Working spaces of the feet, coloured by the learned error (paper Fig. 9)",
    ),
    ("error_vs_training_size.png", "Learned error against training-set size"),
    ("error_vs_step_size.png", "Mean error against step size"),
    ("planning.png", "Footstep planning: final foot position error of every target, per method"),
    (
        "dead_reckoning.png",
        "Dead reckoning: drift against horizon per robot and model (time-block cross-validated)",
    ),
    (
        "feedback.png",
        "Open loop beside trunk-attitude feedback: per-step error and 5-s drift of every model",
    ),
)
STYLE = (
    "body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
    "td,th{border:1px solid #ccc;padding:3px 8px}img{max-width:100%}"
)


def write_figures(folder: Path, results: Results) -> None:
    """Every figure of the report, as PNG files in ``folder`` (created).

    Long on purpose: the report's figures, one block each, in the report's order.
    """
    import matplotlib.pyplot as plt

    from stepcast.report.figures import (
        plot_drift,
        plot_error_vs_step_size,
        plot_feedback,
        plot_fitted_line,
        plot_learning_curve,
        plot_planning,
        plot_working_space,
        save_figure,
    )

    folder.mkdir()
    steps, ex = results.steps, results.experiments
    gait = next(iter(results.gaits.values()))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, axis in zip(axes, ("lateral", "sagittal", "yaw"), strict=True):
        plot_fitted_line(steps, gait, axis, ax)
    save_figure(fig, folder / "fig8_fitted_lines.png")
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    g, leg, _, _ = step_arrays(steps)
    predicted = ex.predictors["learned"].footsteps(g, leg)
    for ax, side in zip(axes, ("left", "right"), strict=True):
        m = (steps["leg"] == side).to_numpy()
        plot_working_space(steps[m], predicted[m], ax)
        ax.set_title(f"{side} foot steps")
    save_figure(fig, folder / "fig9_working_spaces.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_learning_curve(ex.learning_curve, 100 * ex.errors["kinematic"][0].mean(), ax)
    save_figure(fig, folder / "error_vs_training_size.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_error_vs_step_size(ex.sizes, {n: e[0] for n, e in ex.errors.items()}, ax)
    save_figure(fig, folder / "error_vs_step_size.png")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plot_planning(results.planning.rows, axes)
    save_figure(fig, folder / "planning.png")
    robots = sorted(ex.dead_reckoning)
    columns = max(1, len(robots))
    fig, axes = plt.subplots(
        2, columns, figsize=(6 * columns, 8), squeeze=False, layout="constrained"
    )
    for column, robot in enumerate(robots):
        for row, quantity in enumerate(("position", "heading")):
            plot_drift(ex.dead_reckoning[robot], axes[row, column], quantity)
            axes[row, column].set_title(f"{robot}: {quantity} drift")
    save_figure(fig, folder / "dead_reckoning.png")
    feedback = results.metrics.get("feedback")
    if feedback is not None:
        robots = list(feedback["robots"])
        fig, axes = plt.subplots(
            2, len(robots), figsize=(6 * len(robots), 8), squeeze=False, layout="constrained"
        )
        for column, robot in enumerate(robots):
            for row, quantity in enumerate(("per_step", "drift_5s")):
                plot_feedback(feedback["robots"][robot], quantity, axes[row, column])
                title = "per-step error" if quantity == "per_step" else "5-s drift"
                axes[row, column].set_title(f"{robot}: {title}")
        save_figure(fig, folder / "feedback.png")


def write_report(folder: Path, results: Results) -> None:
    """``report.md`` and ``report.html`` in ``folder``."""
    markdown = report_markdown(results)
    (folder / "report.md").write_text(markdown, encoding="utf-8")
    (folder / "report.html").write_text(markdown_to_html(markdown), encoding="utf-8")


def report_markdown(results: Results) -> str:
    m = results.metrics
    targets = results.config.planning_targets

    def planning(metrics: dict) -> list[str]:
        return _planning(metrics, targets)

    sections = (
        _introduction(results),
        _imported_introduction(m),
        *(
            _with_imported(section, m)
            for section in (
                _prediction,
                _exhaustion,
                _baselines,
                _drift,
                _dead_reckoning,
                _step_size,
                planning,
            )
        ),
        _feedback(m),
        _with_imported(_detection, m),
        _figures(m),
        _times(results.times),
    )
    return "\n".join(line for section in sections for line in section) + "\n"


def _imported_introduction(m: dict) -> list[str]:
    imported = m.get("imported")
    if imported is None:
        return []
    robots = imported["robots"]
    walked = ", ".join(
        f"{name}: {w['falls']} falls in {w['steps']} steps"
        for name, w in imported["walked"].items()
    )
    return [
        "",
        f"Beside them, robots nobody here designed: {', '.join(robots)}, from the ROBOTIS OP3's "
        "published MuJoCo model (its own masses, inertias, joints and servos; the OP3's gait "
        "settings in `robot/op3.toml`). They share one gait, so the paper's experiments run on "
        "them as on ariane and conny, transfer between them included; their rows in each table "
        f"are marked **{_label(robots)}** ({imported['steps']['usable']} usable steps; {walked}). "
        "They walk open loop only.",
    ]


def _label(robots: list[str]) -> str:
    return "OP3" if all(r == "op3" or r.startswith("op3:") for r in robots) else "imported"


def _with_imported(section: Callable[[dict], list[str]], m: dict) -> list[str]:
    """The section for ``m`` with the imported robots' (``m["imported"]``) results in it: each
    table followed by the same table's rows for them, marked; blocks per robot (``**robot**``)
    followed by theirs; text without a table followed by theirs, marked."""
    lines = section(m)
    imported = m.get("imported")
    if imported is None:
        return lines
    label = f"**{_label(imported['robots'])}**"
    theirs = dict(_segments(section(imported)))
    out: list[str] = []
    for heading, body in _segments(lines):
        other = theirs.get(heading)
        if other is None:
            out += body
        elif any(_ROBOT_BLOCK.match(line) for line in body):
            first = next(i for i, line in enumerate(other) if _ROBOT_BLOCK.match(line))
            out += [*body, "", *other[first:]]
        elif any(line.startswith("|") for line in body):
            out += _merge_tables(body, other, label)
        else:
            out += body
            out += [
                f"{label}: {line}" if line and not line.startswith("#") else line for line in other
            ]
    return out


_ROBOT_BLOCK = re.compile(r"^\*\*[^*]+\*\*$")


def _segments(lines: list[str]) -> list[tuple[str, list[str]]]:
    """The lines cut at each heading: (heading, its lines with the heading)."""
    segments: list[tuple[str, list[str]]] = []
    for line in lines:
        if line.startswith("#") or not segments:
            segments.append((line if line.startswith("#") else "", []))
        segments[-1][1].append(line)
    return segments


def _merge_tables(lines: list[str], other: list[str], label: str) -> list[str]:
    """``lines`` with, after each table, the rows of the table in ``other`` with the same
    header (in order), each marked with ``label``."""
    extra = [run for is_table, run in _runs(other) if is_table]
    merged: list[str] = []
    for is_table, run in _runs(lines):
        merged += run
        match = next((t for t in extra if t[0] == run[0]), None) if is_table else None
        if match is not None:
            merged += [f"| {label} {row[1:].lstrip()}" for row in match[2:]]  # past the header
            extra.remove(match)
    return merged


def _runs(lines: list[str]) -> list[tuple[bool, list[str]]]:
    """``lines`` cut into runs of table rows and of other lines: (is a table, its lines)."""
    return [
        (is_table, list(run))
        for is_table, run in itertools.groupby(lines, key=lambda line: line.startswith("|"))
    ]


def markdown_to_html(markdown: str) -> str:
    """A standalone HTML page of the Markdown (CommonMark with tables, by markdown-it-py)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark").enable("table").render(markdown)
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>stepcast report</title>"
        f"<style>{STYLE}</style></head><body>\n{body}</body></html>\n"
    )


def _cell(s: dict[str, float]) -> str:
    return (
        f"{s['position_mean_cm']:.2f} ± {s['position_std_cm']:.2f} cm, "
        f"{s['yaw_mean_deg']:.2f} ± {s['yaw_std_deg']:.2f}°"
    )


def _introduction(results: Results) -> list[str]:
    config, m = results.config, results.metrics
    per_robot = ", ".join(f"{r}: {n}" for r, n in m["steps"]["per_robot"].items())
    return [
        "# stepcast: footstep prediction on KidSize robots",
        "",
        f"The paper's experiments (Sec. 7) on simulated robots {', '.join(config.robots)}: "
        f"{config.minutes:g} minutes of random commands each, seed {config.seed}. "
        f"{m['steps']['usable']} usable steps ({per_robot}; the paper had about 3000). Errors: "
        "mean ± standard deviation of the footstep position (Euclidean, support foot frame) and "
        "yaw, predicted against measured by motion capture.",
    ]


def _prediction(m: dict) -> list[str]:
    lines = [
        "",
        "## Prediction error",
        "",
        "| data | folds | " + " | ".join(PREDICTORS) + " | learned error vs kinematic |",
        "|---|---|" + "---|" * len(PREDICTORS) + "---|",
    ]
    for row in m["table"]:
        gain = 1 - row["learned"]["position_mean_cm"] / row["kinematic"]["position_mean_cm"]
        lines.append(
            f"| {row['data']} | {row['folds']} | "
            + " | ".join(_cell(row[n]) for n in PREDICTORS)
            + f" | {100 * abs(gain):.0f} % {'lower' if gain > 0 else 'higher'} |"
        )
    full = {r["folds"]: r for r in m["table"] if r["data"] == "full set"}
    if "random" in full and "blocks" in full:
        a = full["random"]["learned"]["position_mean_cm"]
        b = full["blocks"]["learned"]["position_mean_cm"]
        lines += [
            "",
            f"The paper's random folds give the learned model {a:.2f} cm on the full set; folds "
            f"of contiguous time give {b:.2f} cm: random folds flatter it by {100 * (b - a) / b:.0f} %.",
        ]
    return lines


def _exhaustion(m: dict) -> list[str]:
    lines = [
        "",
        "## Does the linear model exhaust the data?",
        "",
        "Residuals of the linear model against the stepping leg's angles (Pearson r, paper "
        "Table 1): fitted on all the steps, and held out (each step's residual from the model "
        "fitted on the other three blocks of time). The paper's own values are not shown: no "
        "copy of its Table 1 was available to this project; compare by hand.",
        "",
        "| residual | roll | pitch | yaw | held out: roll | pitch | yaw |",
        "|---|---|---|---|---|---|---|",
    ]
    held = m.get("correlations_held_out") or {}
    for axis, row in m["correlations"].items():
        out = held.get(axis, {})
        lines.append(
            f"| {axis} | "
            + " | ".join(f"{row[a]:+.2f}" for a in ("roll", "pitch", "yaw"))
            + " | "
            + " | ".join(f"{out[a]:+.2f}" if a in out else "-" for a in ("roll", "pitch", "yaw"))
            + " |"
        )
    lines += ["", "Other models, same folds (contiguous time):", "", "| model | error |"]
    lines += ["|---|---|"] + [f"| {name} | {_cell(s)} |" for name, s in m["models"].items()]
    linear = m["models"]["linear (paper)"]["position_mean_cm"]
    best_name, best = min(
        ((n, s["position_mean_cm"]) for n, s in m["models"].items()), key=lambda x: x[1]
    )
    if best_name == "linear (paper)":
        return [
            *lines,
            "",
            "The paper's linear model is the best of these: it exhausts what these models find.",
        ]
    excess = 100 * (linear - best) / best
    axis, angle, r = max(
        ((a, g, v) for a, row in m["correlations"].items() for g, v in row.items()),
        key=lambda x: abs(x[2]),
    )
    return [
        *lines,
        "",
        f"The best model here is '{best_name}', {best:.2f} cm; the paper's lines are {excess:.0f} % "
        f"above it{' (within 10 %)' if excess <= 10 else ''}. Where: the {axis} residual of the lines "
        f"correlates with the stepping leg's {angle} (r = {r:+.2f}). The paper assumes each axis "
        f"depends on one leg angle; on these robots a turning step (leg yaw) also moves the foot "
        f"sideways, a coupling that independent 1-D lines cannot represent.",
    ]


def _drift(m: dict) -> list[str]:
    lines = [
        "",
        "## Drift over 5 s of dead reckoning",
        "",
        "| predictor | windows | position | yaw |",
        "|---|---|---|---|",
    ]
    return lines + [
        f"| {name} | {d['windows']} | {d['position_mean_cm']:.1f} cm | {d['yaw_mean_deg']:.1f}° |"
        for name, d in m["drift_5s"].items()
    ]


def _step_size(m: dict) -> list[str]:
    share = m["step_size"]
    paper = share["paper_sense_mean_cm"]
    errors = {r: m["table"][0][r]["position_mean_cm"] for r in PREDICTORS} if m["table"] else {}
    return [
        "",
        "## Step size",
        "",
        f"Mean step size (distance from the halt-pose footstep): {share['mean_cm']:.1f} cm. "
        "Mean error as a share of it: "
        + ", ".join(f"{n} {100 * share[f'{n}_error_share']:.0f} %" for n in PREDICTORS)
        + ".",
        "",
        f"In the paper's sense, |p| from the support foot to the landing foot: {paper:.1f} cm "
        f"(the paper's robots {share['paper_mean_cm']:g} cm); the zero step alone (the "
        f"kinematic footstep at g = 0, the stance width) is {share['zero_step_cm']:.1f} cm "
        f"(the paper's {share['paper_zero_step_cm']:g} cm). The full set's cross-validated "
        "errors as a share of |p|: "
        + ", ".join(f"{n} {100 * e / paper:.1f} %" for n, e in errors.items())
        + ".",
    ]


def _baselines(m: dict) -> list[str]:
    rows = m.get("baseline_table") or []
    if not rows:
        return []
    names = list(BASELINE_PREDICTORS)
    lines = [
        "",
        "## The paper's table with a calibrated kinematic model",
        "",
        "The same folds; *calibrated kinematic* is the kinematic model plus a constant offset per "
        "axis fitted on the training folds, the strongest simple baseline; *linear* uses all three "
        "leg angles per axis, *hybrid* the kinematic prediction plus a linear correction.",
        "",
        "| data | folds | " + " | ".join(names) + " | best learned beats calibrated? |",
        "|---|---|" + "---|" * len(names) + "---|",
    ]
    learned = ("learned", "linear (3 leg angles)", "hybrid")
    for row in rows:
        best = min(learned, key=lambda n: row[n]["position_mean_cm"])
        margin = row["calibrated kinematic"]["position_mean_cm"] - row[best]["position_mean_cm"]
        verdict = (
            f"yes ({best}, by {margin:.2f} cm)"
            if margin > 0
            else f"**no** ({best}, {margin:.2f} cm)"
        )
        lines.append(
            f"| {row['data']} | {row['folds']} | "
            + " | ".join(f"{row[n]['position_mean_cm']:.2f}" for n in names)
            + f" | {verdict} |"
        )
    return [*lines, "", "Mean position error [cm] per step."]


def _dead_reckoning(m: dict) -> list[str]:
    dr = m.get("dead_reckoning") or {}
    lines = [
        "",
        "## Dead reckoning: drift against horizon (time-block cross-validated)",
        "",
        "Each model is fitted on three contiguous quarters of a robot's session and chained on the "
        "fourth; *paper* models chain p = T(q) from the support foot, *footprint* models chain the "
        "landing foot's pose from where the other foot landed. Position [cm] / heading [deg] "
        "after each horizon; the ratio to the kinematic model in brackets.",
    ]
    for robot, models in dr.items():
        base = models["kinematic/paper"]
        horizons = list(base)
        lines += [
            "",
            f"**{robot}**",
            "",
            "| model/target | " + " | ".join(f"{h} s" for h in horizons) + " |",
            "|---|" + "---|" * len(horizons),
        ]
        for name, by in models.items():
            cells = []
            for h in horizons:
                r, k = by[h], base[h]
                cells.append(
                    f"{r['position_mean_cm']:.1f} / {r['yaw_mean_deg']:.1f} "
                    f"({r['position_mean_cm'] / k['position_mean_cm']:.2f}, "
                    f"{r['yaw_mean_deg'] / k['yaw_mean_deg']:.2f})"
                    if r["windows"]
                    else "-"
                )
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "Drift after 5 s per command region (cm / deg, windows):",
            "",
            "| model/target | straight | lateral | turning | mixed |",
            "|---|---|---|---|---|",
        ]
        for name, by in models.items():
            regions = by["5"]["regions"]
            lines.append(
                f"| {name} | "
                + " | ".join(
                    f"{v['position_mean_cm']:.1f} / {v['yaw_mean_deg']:.1f} ({v['windows']})"
                    if v["windows"]
                    else "-"
                    for v in regions.values()
                )
                + " |"
            )
    return lines + _drift_verdict(dr) + _drift_limits(m.get("drift_limits") or {})


#: The learned models of the dead-reckoning comparison (``experiments.DEAD_RECKONING_MODELS``).
LEARNED_DR = ("lines/paper", "linear/footprint", "hybrid/footprint")
DRIFT_GOAL = 0.8  # the learned model's 5-s drift against the kinematic model's, both quantities


def _drift_verdict(dr: dict) -> list[str]:
    lines = [
        "",
        f"Against the goal of at most {DRIFT_GOAL:g} x the kinematic model's 5-s drift:",
        "",
    ]
    for robot, models in dr.items():
        k = models["kinematic/paper"]["5"]
        if not k["windows"]:
            continue
        ratios = {
            n: (
                models[n]["5"]["position_mean_cm"] / k["position_mean_cm"],
                models[n]["5"]["yaw_mean_deg"] / k["yaw_mean_deg"],
            )
            for n in LEARNED_DR
            if n in models
        }
        best = min(ratios, key=lambda n: sum(ratios[n]))  # position and heading alike
        pos, yaw = ratios[best]
        met = [q for q, r in (("position", pos), ("heading", yaw)) if r <= DRIFT_GOAL]
        missed = [q for q, r in (("position", pos), ("heading", yaw)) if r > DRIFT_GOAL]
        verdict = (
            "reaches it"
            if not missed
            else f"reaches it in {' and '.join(met)} only"
            if met
            else "does not reach it"
        )
        lines.append(
            f"- {robot}: the best learned model, {best}, drifts {pos:.2f} x in position and "
            f"{yaw:.2f} x in heading: it {verdict}."
        )
    return lines


def _drift_limits(limits: dict) -> list[str]:
    if not limits:
        return []
    lines = [
        "",
        "### What limits dead reckoning",
        "",
        "Chaining sums the footprints' errors, so what drift sees is the error of a stride (two "
        "consecutive steps, one of each leg), not of a step. Per-step residuals of the footprint "
        "models (time-block cross-validated), the correlation of the yaw error of consecutive "
        "steps, and the stride's error; the last row adds gradient-boosted trees on the hybrid's "
        "residual from the command at the step and the two steps before, the leg and the step "
        "interval: whatever a function of the command history can still explain.",
        "",
        "| robot | model | per step: position | yaw sd | lag-1 r (yaw) | stride: yaw sd | "
        "position sd |",
        "|---|---|---|---|---|---|---|",
    ]
    for robot, found in limits.items():
        for name, r in found["models"].items():
            lines.append(
                f"| {robot} | {name} | {r['position_mean_cm']:.2f} cm | {r['yaw_sd_deg']:.2f}° | "
                f"{r['yaw_lag1']:+.2f} | {r['stride_yaw_sd_deg']:.2f}° | "
                f"{r['stride_position_sd_cm']:.2f} cm |"
            )
    for robot, found in limits.items():
        strides = [r["stride_yaw_sd_deg"] for r in found["models"].values()]
        kinematic = found["models"].get("kinematic/footprint", {})
        lines += [
            "",
            f"On {robot} ({found['steps_per_5s']:.0f} steps in 5 s) the stride's yaw error is "
            f"{min(strides):.2f}-{max(strides):.2f}° for every model: the learned models' gain "
            "per step lies in the part of the kinematic error that alternates between the legs "
            f"(lag-1 r = {kinematic.get('yaw_lag1', float('nan')):+.2f}) and cancels within a "
            "stride, so it does not carry into heading drift.",
        ]
    lines += [
        "",
        "The heading noise that remains is not a function of the commands: a predictor that "
        "would drift less must see the robot's own state (trunk attitude, joint angles), which "
        "a feed-forward footstep predictor F(g, phase) does not have.",
    ]
    return lines


def _planning(m: dict, targets: int) -> list[str]:
    plan = m["planning"]["summary"]
    low, high = TARGET_DISTANCE
    lines = [
        "",
        "## Footstep planning to a target (beyond the paper)",
        "",
        f"{targets} random targets per robot, {low:g}-{high:g} m away with "
        "any heading, for either foot; walked in closed loop, re-planning from every measured "
        f"footstep. A hit is within {100 * HIT_POSITION:g} cm (half a tennis ball) and "
        f"{np.degrees(HIT_YAW):g} degrees; a fall is a miss. The falls are the open-loop gait's; "
        "the next column leaves them out.",
        "",
        "| robot | method | hit | falls | hit, walks that did not fall | position mean / p95 | heading mean / p95 | steps (median) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for robot, methods in plan.items():
        for method, r in methods.items():
            lines.append(
                f"| {robot} | {method} | {100 * r['hit_share']:.0f} % | {r['falls']} | "
                f"{100 * r['hit_share_standing']:.0f} % | "
                f"{r['position_mean_cm']:.2f} / {r['position_p95_cm']:.2f} cm | "
                f"{r['yaw_mean_deg']:.2f} / {r['yaw_p95_deg']:.2f}° | {r['steps_median']:.0f} |"
            )
    tighter = [f"{cm:g}" for cm in TIGHTER_CM]  # the keys of hit_share_within_cm
    lines += [
        "",
        f"The same walks at tighter position tolerances (heading within {np.degrees(HIT_YAW):g} degrees):",
        "",
        "| robot | method | " + " | ".join(f"within {cm} cm" for cm in tighter) + " |",
        "|---|---|" + "---|" * len(tighter),
    ]
    for robot, methods in plan.items():
        for method, r in methods.items():
            shares = (r["hit_share_within_cm"][cm] for cm in tighter)
            lines.append(
                f"| {robot} | {method} | " + " | ".join(f"{100 * v:.0f} %" for v in shares) + " |"
            )
    return lines


def _feedback(m: dict) -> list[str]:
    """Open loop and trunk-attitude feedback side by side (``report.feedback``).

    Long on purpose: one section of the report's template, in reading order (issue 26 turns
    reports into tables the renderer only formats).
    """
    fb = m.get("feedback")
    if fb is None:
        return []
    gains = ", ".join(f"{k.removeprefix('feedback_')} {v:g}" for k, v in fb["gains"].items())
    lines = [
        "",
        "## Trunk-attitude feedback beside the open loop (beyond the paper)",
        "",
        "Each robot walked the same commands (the same seed) a second time with the gait's "
        "trunk-attitude feedback on (docs/gait.md): the IMU's roll and pitch (20 ms late, biased "
        f"and noisy) correct the leg and foot angles. Gains: {gains}. Predictors are fitted on "
        "each mode's own steps and cross-validated on contiguous time blocks; per-step errors "
        "are against each model's own target (paper: p = T(q); footprint: the foot from the "
        "other foot's landing), drift after 5 s of chained steps.",
        "",
        "| robot | mode | falls | stumbles | steps |",
        "|---|---|---|---|---|",
    ]
    robots = fb["robots"]
    modes = (("open_loop", "open loop"), ("feedback", "feedback"))
    for robot, r in robots.items():
        for key, label in modes:
            w = r["walked"][key]
            lines.append(f"| {robot} | {label} | {w['falls']} | {w['stumbles']} | {w['steps']} |")
    lines += [
        "",
        "| robot | model / target | per step, open loop | per step, feedback | 5-s drift, open loop | 5-s drift, feedback |",
        "|---|---|---|---|---|---|",
    ]
    for robot, r in robots.items():
        for name in r["predictors"]["open_loop"]:
            o, f = r["predictors"]["open_loop"][name], r["predictors"]["feedback"][name]
            lines.append(
                f"| {robot} | {name} | {_short(o['per_step'])} | {_short(f['per_step'])} | "
                f"{_short(o['drift_5s'])} | {_short(f['drift_5s'])} |"
            )
    for robot, r in robots.items():
        fb_models = r["predictors"]["feedback"]
        learned = min(
            (n for n in fb_models if n.split("/")[0] in ("hybrid", "lines", "linear")),
            key=lambda n: fb_models[n]["per_step"]["position_mean_cm"],
        )
        kin = fb_models["kinematic/paper"]["per_step"]["position_mean_cm"]
        cal = fb_models["calibrated/paper"]["per_step"]["position_mean_cm"]
        best = fb_models[learned]["per_step"]["position_mean_cm"]
        lines += [
            "",
            f"{robot}, feedback on: the best learned model ({learned}, {best:.2f} cm per step) "
            f"{'beats' if best < kin else 'does not beat'} the kinematic model ({kin:.2f} cm) "
            f"by {kin - best:+.2f} cm, and {'beats' if best < cal else 'does not beat'} the "
            f"calibrated kinematic model ({cal:.2f} cm) by {cal - best:+.2f} cm.",
        ]
    lines += [
        "",
        "Which feedback inputs matter: the hybrid model with a linear term in the feedback "
        "corrections (at the touch-down, and their mean over the step: `_step`), all together "
        "and each alone, cross-validated; the three inputs that help most alone are shown "
        "(every input is in metrics.json). r is the correlation of the hybrid model's residual "
        "with the input (sagittal, lateral, yaw). Inputs the gains hold at 0 are left out.",
        "",
        "| robot | target | hybrid | with every input | the three best alone (error; r) |",
        "|---|---|---|---|---|",
    ]
    for robot, r in robots.items():
        for target, inputs in r["inputs"].items():
            best = sorted(inputs["alone"].items(), key=lambda kv: kv[1]["position_mean_cm"])[:3]
            alone = "; ".join(
                f"{name} {err['position_mean_cm']:.2f} cm ("
                + ", ".join(f"{inputs['correlation'][name][a]:+.2f}" for a in AXES)
                + ")"
                for name, err in best
            )
            lines.append(
                f"| {robot} | {target} | {_short(inputs['hybrid'])} | "
                f"{_short(inputs['with_all'])} | {alone} |"
            )
    plan = fb["planning"]["summary"]
    lines += [
        "",
        f"Planning with feedback on, |g|_1 up to {fb['command_limit']:g} (open loop: "
        f"{COMMAND_LIMIT:g}), the same targets as above; a fall is a miss:",
        "",
        "| robot | method | hit (open loop) | falls (open loop) | hit, walks that did not fall | position mean / p95 | steps (median; open loop) |",
        "|---|---|---|---|---|---|---|",
    ]
    open_plan = m["planning"]["summary"]
    for robot, methods in plan.items():
        for method, r in methods.items():
            o = open_plan.get(robot, {}).get(method)
            lines.append(
                f"| {robot} | {method} | {100 * r['hit_share']:.0f} % "
                f"({100 * o['hit_share']:.0f} %) | {r['falls']} ({o['falls']}) | "
                f"{100 * r['hit_share_standing']:.0f} % | "
                f"{r['position_mean_cm']:.2f} / {r['position_p95_cm']:.2f} cm | "
                f"{r['steps_median']:.0f} ({o['steps_median']:.0f}) |"
                if o is not None
                else f"| {robot} | {method} | {100 * r['hit_share']:.0f} % | {r['falls']} | "
                f"{100 * r['hit_share_standing']:.0f} % | "
                f"{r['position_mean_cm']:.2f} / {r['position_p95_cm']:.2f} cm | "
                f"{r['steps_median']:.0f} |"
            )
    return lines


def _short(s: dict[str, float]) -> str:
    return f"{s['position_mean_cm']:.2f} cm, {s['yaw_mean_deg']:.2f}°"


def _detection(m: dict) -> list[str]:
    lines = [
        "",
        "## Step detection against ground truth",
        "",
        "| session | precision | recall (seen) | timing | position | yaw |",
        "|---|---|---|---|---|---|",
    ]
    return lines + [
        f"| {name} | {d['precision']:.3f} | {d['recall_observable']:.3f} | "
        f"{d['timing_median_frames']:.0f} frames | {1000 * d['position_median']:.1f} mm | "
        f"{np.degrees(d['yaw_median']):.2f}° |"
        for name, d in m["detection"].items()
    ]


def _figures(m: dict) -> list[str]:
    shown = [(n, t) for n, t in FIGURES if n != "feedback.png" or "feedback" in m]
    return ["", "## Figures", ""] + [
        f"![{title}](figures/{name})\n\n*{title}*\n" for name, title in shown
    ]


def _times(times: dict[str, float]) -> list[str]:
    lines = ["## Time of each stage", "", "| stage | seconds |", "|---|---|"]
    return lines + [f"| {stage} | {seconds:.1f} |" for stage, seconds in times.items()]
