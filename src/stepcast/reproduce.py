"""``stepcast reproduce``: the paper's experiments on both robots, from simulation to report.

Stages: simulate (both robots in parallel processes), steps (capture -> footsteps), fit, experiments,
figures, report. Everything lands in one output directory, written atomically. ``metrics.json``
holds no timings, so the same seed gives the same file bit for bit; the report lists the time of
each stage. Schema of ``metrics.json``: ``docs/metrics.md``.
"""

from __future__ import annotations

import dataclasses
import html
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast import __version__
from stepcast.atomic import atomic_directory, write_json
from stepcast.errors import InvalidConfigError
from stepcast.experiments import (
    PREDICTORS,
    arrays,
    drift,
    evaluate,
    learning_curve,
    make_predictors,
    model_comparison,
    paper_table,
    residual_correlations,
    step_sizes,
    usable_steps,
)
from stepcast.individuals import load_individual
from stepcast.predictors import LearnedPredictor, save_model

METRICS_FORMAT = "stepcast-metrics/1"


@dataclass(frozen=True)
class ReproduceConfig:
    minutes: float = 5.0  # simulated walking per robot [min]
    seed: int = 1
    robots: tuple[str, ...] = ("ariane", "conny")
    transfer_steps: int = 500
    learning_sizes: tuple[int, ...] = (20, 50, 100, 200, 500, 1000)
    planning_targets: int = 100  # random targets per robot for the footstep planner
    workers: int = 2

    def __post_init__(self) -> None:
        if not 0 < self.minutes <= 60:
            raise InvalidConfigError(f"minutes={self.minutes}; valid: more than 0, at most 60")
        if len(self.robots) < 1:
            raise InvalidConfigError("reproduce needs at least one robot")

    @classmethod
    def quick(cls, seed: int = 1) -> ReproduceConfig:
        return cls(
            minutes=0.6,
            seed=seed,
            transfer_steps=100,
            learning_sizes=(20, 50, 100),
            planning_targets=6,
        )


def _simulate(robot: str, minutes: float, seed: int, out: str) -> str:
    from stepcast.session import walk_session

    walk_session(load_individual(robot), minutes, seed, Path(out))
    return out


class _Stages:
    """Times each stage and reports it to an optional progress callback."""

    def __init__(self, report: Callable[[str, str], None] | None) -> None:
        self.times: dict[str, float] = {}
        self.report = report or (lambda stage, state: None)

    def run(self, name: str, work: Callable[[], object]) -> object:
        self.report(name, "start")
        start = time.perf_counter()
        result = work()
        self.times[name] = time.perf_counter() - start
        self.report(name, "done")
        return result


def reproduce(
    out: Path,
    config: ReproduceConfig | None = None,
    report: Callable[[str, str], None] | None = None,
) -> dict[str, object]:
    """Run every stage and write the results directory ``out``; returns the metrics."""
    config = config or ReproduceConfig()
    individuals = {robot: load_individual(robot) for robot in config.robots}  # fail early
    gaits = {robot: ind.gait for robot, ind in individuals.items()}
    stages = _Stages(report)
    total_start = time.perf_counter()
    with atomic_directory(Path(out)) as tmp:
        sessions = tmp / "sessions"
        sessions.mkdir()

        def simulate() -> list[Path]:
            names = [f"{robot}-{config.seed}" for robot in config.robots]
            with ProcessPoolExecutor(max_workers=max(1, min(config.workers, len(names)))) as pool:
                futures = [
                    pool.submit(_simulate, robot, config.minutes, config.seed, str(sessions / name))
                    for robot, name in zip(config.robots, names, strict=True)
                ]
                return [Path(f.result()) for f in futures]

        directories = stages.run("simulate", simulate)

        def extract() -> pd.DataFrame:
            from stepcast.session import detection_report, session_steps

            tables = [session_steps(d) for d in directories]
            steps = pd.concat(tables, ignore_index=True)
            steps.to_parquet(tmp / "steps.parquet", index=False)
            return steps, {d.name: detection_report(d) for d in directories}

        all_steps, detection = stages.run("steps", extract)
        steps = usable_steps(all_steps)
        rng = np.random.default_rng(config.seed)

        def fit() -> dict[str, LearnedPredictor]:
            models = {}
            (tmp / "models").mkdir()
            for robot in config.robots:
                own = steps[steps["robot"] == robot]
                g, leg, q, _ = arrays(own)
                learned = LearnedPredictor(gaits[robot]).fit(g, leg, q)
                cv = next(
                    r
                    for r in paper_table(
                        own,
                        {robot: gaits[robot]},
                        np.random.default_rng(config.seed),
                        config.transfer_steps,
                    )
                    if r["folds"] == "blocks"
                )
                save_model(
                    tmp / "models" / f"{robot}.json",
                    learned,
                    {
                        "robot": robot,
                        "steps": len(own),
                        "sessions": sorted(own["session"].unique()),
                        "cv_blocks": cv["learned"],
                        "stepcast": __version__,
                    },
                )
                models[robot] = learned
            return models

        models = stages.run("fit", fit)

        def experiment() -> dict[str, object]:
            pooled_gait = gaits[config.robots[0]]
            same_config = len({gaits[r] for r in config.robots}) == 1
            sizes = step_sizes(steps, pooled_gait)
            predictors = make_predictors(steps, pooled_gait)
            errs = evaluate(predictors, steps)
            return {
                "table": paper_table(steps, gaits, rng, config.transfer_steps)
                if same_config
                else [],
                "correlations": residual_correlations(steps, pooled_gait),
                "models": model_comparison(steps, pooled_gait, rng),
                "learning_curve": learning_curve(
                    steps, pooled_gait, list(config.learning_sizes), rng
                ),
                "drift_5s": drift(steps, predictors),
                "step_size": {
                    "mean_cm": float(100 * sizes.mean()),
                    **{
                        f"{name}_error_share": float(errs[name][0].mean() / sizes.mean())
                        for name in PREDICTORS
                    },
                },
                "_sizes": sizes,
                "_errors": errs,
                "_predictors": predictors,
            }

        results = stages.run("experiments", experiment)

        def planning() -> dict[str, object]:
            from stepcast.closed_loop import evaluate_planning, summarise_planning
            from stepcast.predictors import KinematicPredictor

            predictors = {
                r: {"learned": models[r], "kinematic": KinematicPredictor(gaits[r])}
                for r in config.robots
            }
            rows = evaluate_planning(
                predictors, config.planning_targets, config.seed, config.workers
            )
            pd.DataFrame(rows).to_parquet(tmp / "planning.parquet", index=False)
            return {"summary": summarise_planning(rows), "_rows": rows}

        results["planning"] = stages.run("planning", planning)
        metrics = _metrics(config, all_steps, steps, detection, results)
        write_json(tmp / "metrics.json", metrics)
        stages.run("figures", lambda: _figures(tmp / "figures", steps, gaits, results))
        stages.times["total"] = time.perf_counter() - total_start
        _report(tmp, config, metrics, stages.times)
    return metrics


def _metrics(config, all_steps, steps, detection, results) -> dict[str, object]:
    def clean(value):
        if isinstance(value, dict):
            return {str(k): clean(v) for k, v in value.items() if not str(k).startswith("_")}
        if isinstance(value, list):
            return [clean(v) for v in value]
        return value

    counts = {robot: int((steps["robot"] == robot).sum()) for robot in config.robots}
    return clean(
        {
            "format": METRICS_FORMAT,
            "config": dataclasses.asdict(config),
            "stepcast": __version__,
            "steps": {"detected": len(all_steps), "usable": len(steps), "per_robot": counts},
            "detection": detection,
            **results,
        }
    )


def _figures(folder: Path, steps: pd.DataFrame, gaits, results) -> None:
    import matplotlib.pyplot as plt

    from stepcast.figures import (
        plot_error_vs_step_size,
        plot_fitted_line,
        plot_learning_curve,
        plot_working_space,
        save,
    )

    folder.mkdir()
    gait = next(iter(gaits.values()))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, axis in zip(axes, ("lateral", "sagittal", "yaw"), strict=True):
        plot_fitted_line(steps, gait, axis, ax)
    save(fig, folder / "fig8_fitted_lines.png")
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    g, leg, _, _ = arrays(steps)
    predicted = results["_predictors"]["learned"].footsteps(g, leg)
    for ax, side in zip(axes, ("left", "right"), strict=True):
        m = (steps["leg"] == side).to_numpy()
        plot_working_space(steps[m], predicted[m], ax)
        ax.set_title(f"{side} foot steps")
    save(fig, folder / "fig9_working_spaces.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_learning_curve(
        results["learning_curve"], 100 * results["_errors"]["kinematic"][0].mean(), ax
    )
    save(fig, folder / "error_vs_training_size.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_error_vs_step_size(results["_sizes"], {n: e[0] for n, e in results["_errors"].items()}, ax)
    save(fig, folder / "error_vs_step_size.png")
    from stepcast.figures import plot_planning

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plot_planning(results["planning"]["_rows"], axes)
    save(fig, folder / "planning.png")


FIGURES = (
    ("fig8_fitted_lines.png", "Data and fitted lines, +-1 sigma (paper Fig. 8)"),
    (
        "fig9_working_spaces.png",
        "Working spaces of the feet, coloured by the learned error (paper Fig. 9)",
    ),
    ("error_vs_training_size.png", "Learned error against training-set size"),
    ("error_vs_step_size.png", "Mean error against step size"),
    ("planning.png", "Footstep planning: final foot position error of every target, per method"),
)


def _cell(s: dict[str, float]) -> str:
    return f"{s['position_mean_cm']:.2f} ± {s['position_std_cm']:.2f} cm, {s['yaw_mean_deg']:.2f} ± {s['yaw_std_deg']:.2f}°"


def _report(folder: Path, config: ReproduceConfig, m: dict, times: dict[str, float]) -> None:
    lines = [
        "# stepcast: footstep prediction on KidSize robots",
        "",
        f"The paper's experiments (Sec. 7) on simulated robots {', '.join(config.robots)}: "
        f"{config.minutes:g} minutes of random commands each, seed {config.seed}. "
        f"{m['steps']['usable']} usable steps ({', '.join(f'{r}: {n}' for r, n in m['steps']['per_robot'].items())}; "
        "the paper had about 3000). Errors: mean ± standard deviation of the footstep position "
        "(Euclidean, support foot frame) and yaw, predicted against measured by motion capture.",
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
    random_full = [r for r in m["table"] if r["data"] == "full set" and r["folds"] == "random"]
    blocks_full = [r for r in m["table"] if r["data"] == "full set" and r["folds"] == "blocks"]
    if random_full and blocks_full:
        a, b = (
            random_full[0]["learned"]["position_mean_cm"],
            blocks_full[0]["learned"]["position_mean_cm"],
        )
        lines += [
            "",
            f"The paper's random folds give the learned model {a:.2f} cm on the full set; folds "
            f"of contiguous time give {b:.2f} cm: random folds flatter it by {100 * (b - a) / b:.0f} %.",
        ]
    lines += [
        "",
        "## Does the linear model exhaust the data?",
        "",
        "Residuals of the linear model against the stepping leg's angles (Pearson r, paper Table 1):",
        "",
        "| residual | roll | pitch | yaw |",
        "|---|---|---|---|",
    ]
    for axis, row in m["correlations"].items():
        lines.append(
            f"| {axis} | " + " | ".join(f"{row[a]:+.2f}" for a in ("roll", "pitch", "yaw")) + " |"
        )
    lines += [
        "",
        "Other models, same folds (contiguous time):",
        "",
        "| model | error |",
        "|---|---|",
    ]
    for name, s in m["models"].items():
        lines.append(f"| {name} | {_cell(s)} |")
    linear = m["models"]["linear (paper)"]["position_mean_cm"]
    best_name, best = min(
        ((n, s["position_mean_cm"]) for n, s in m["models"].items()), key=lambda x: x[1]
    )
    if best_name == "linear (paper)":
        lines += [
            "",
            "The paper's linear model is the best of these: it exhausts what these models find.",
        ]
    else:
        excess = 100 * (linear - best) / best
        axis, angle, r = max(
            ((a, g, v) for a, row in m["correlations"].items() for g, v in row.items()),
            key=lambda x: abs(x[2]),
        )
        lines += [
            "",
            f"The best model here is '{best_name}', {best:.2f} cm; the paper's lines are {excess:.0f} % "
            f"above it{' (within 10 %)' if excess <= 10 else ''}. Where: the {axis} residual of the lines "
            f"correlates with the stepping leg's {angle} (r = {r:+.2f}). The paper assumes each axis "
            f"depends on one leg angle; on these robots a turning step (leg yaw) also moves the foot "
            f"sideways, a coupling that independent 1-D lines cannot represent.",
        ]
    lines += [
        "",
        "## Drift over 5 s of dead reckoning",
        "",
        "| predictor | windows | position | yaw |",
        "|---|---|---|---|",
    ]
    for name, d in m["drift_5s"].items():
        lines.append(
            f"| {name} | {d['windows']} | {d['position_mean_cm']:.1f} cm | {d['yaw_mean_deg']:.1f}° |"
        )
    share = m["step_size"]
    lines += [
        "",
        "## Step size",
        "",
        f"Mean step size (distance from the halt-pose footstep): {share['mean_cm']:.1f} cm. "
        "Mean error as a share of it: "
        + ", ".join(f"{n} {100 * share[f'{n}_error_share']:.0f} %" for n in PREDICTORS)
        + ".",
    ]
    plan = m["planning"]["summary"]
    lines += [
        "",
        "## Footstep planning to a target (beyond the paper)",
        "",
        f"{config.planning_targets} random targets per robot, 0.5-2 m away with any heading, for "
        "either foot; walked in closed loop, re-planning from every measured footstep. A hit is "
        "within 3.35 cm (half a tennis ball) and 5 degrees; a fall is a miss. The falls are the "
        "open-loop gait's; the next column leaves them out.",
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
    from stepcast.closed_loop import TIGHTER_CM

    tighter = [f"{cm:g}" for cm in TIGHTER_CM]  # the keys of hit_share_within_cm
    lines += [
        "",
        "The same walks at tighter position tolerances (heading within 5 degrees):",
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
    lines += [
        "",
        "## Step detection against ground truth",
        "",
        "| session | precision | recall (seen) | timing | position | yaw |",
        "|---|---|---|---|---|---|",
    ]
    for name, d in m["detection"].items():
        lines.append(
            f"| {name} | {d['precision']:.3f} | {d['recall_observable']:.3f} | {d['timing_median_frames']:.0f} frames | "
            f"{1000 * d['position_median']:.1f} mm | {np.degrees(d['yaw_median']):.2f}° |"
        )
    lines += ["", "## Figures", ""] + [
        f"![{title}](figures/{name})\n\n*{title}*\n" for name, title in FIGURES
    ]
    lines += ["## Time of each stage", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {stage} | {seconds:.1f} |" for stage, seconds in times.items()]
    markdown = "\n".join(lines) + "\n"
    (folder / "report.md").write_text(markdown, encoding="utf-8")
    (folder / "report.html").write_text(_html(markdown), encoding="utf-8")


def _html(markdown: str) -> str:
    """A small Markdown-to-HTML conversion for the report's own constructs (headings, tables,
    images, paragraphs); no dependency for a page this simple."""
    out, table = [], False
    for line in markdown.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set(line) <= set("|-"):
                continue
            if not table:
                out.append("<table>")
                table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
            else:
                out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if table:
            out.append("</table>")
            table = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line[level:].strip())}</h{level}>")
        elif line.startswith("!["):
            alt, src = line[2:].split("](")
            out.append(
                f'<img src="{html.escape(src.rstrip(")"))}" alt="{html.escape(alt)}" style="max-width:100%">'
            )
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    if table:
        out.append("</table>")
    style = "body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>stepcast report</title><style>{style}</style></head><body>\n"
        + "\n".join(out)
        + "\n</body></html>\n"
    )


__all__ = ["ReproduceConfig", "reproduce"]
