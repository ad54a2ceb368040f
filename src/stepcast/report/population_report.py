"""The population study's answers (issue 16): distributions over individuals, how often learning
beats the kinematic and calibrated models, how the gain grows with the imperfections, transfer
between individuals, a pooled population model, and the steps a new individual needs.

Everything here reads the study folder (``population.StudyFolder``): the gathered table and each
individual's steps; it fits only linear models (milliseconds each), in this process.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.errors import StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.predict.base import footstep_errors, unmirror
from stepcast.predict.models import TermPredictor, target_values
from stepcast.predict.validation import step_arrays
from stepcast.report.population import (
    LEARNED,
    StudyConfig,
    StudyFolder,
    population_individual,
    run_study,
)
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan

#: Individuals used for transfer (each one's model applied to each other) and the learning curve.
SUBSET = 20
LEARNING_SUBSET = 40
LEARNING_DRAWS = 3  # random training sets per individual and size (their mean error counts)
LEARNING_SIZES = (10, 20, 50, 100, 200)
POOL_GROUPS = 5  # the pooled model is fitted on the other groups' individuals
SIZES = ("joint_offset_rms_deg", "backlash_mean_deg", "length_error_rms_mm", "servo_gain_error")
TARGET = "footprint"  # transfer, pooling and the learning curve: the target planning chains


def analyse(folder: StudyFolder) -> dict[str, object]:
    """Every answer of the study, as JSON-ready numbers."""
    table = folder.table()
    ok = table[table["error"].isna()]
    failed = table[table["error"].notna()]
    specs = list(dict.fromkeys(ok["individual"]))
    design = population_individual(specs[0], folder.config.base) if specs else None
    gait = design.gait if design is not None else GaitConfig()
    dims = design.dimensions if design is not None else NOMINAL  # the kinematic models' body
    steps = {s: folder.steps(s) for s in specs}
    return {
        "individuals": len(folder.config.robots),
        "evaluated": len(specs),
        "failed": [
            {"individual": r.individual, "error": r.error} for r in failed.itertuples(index=False)
        ],
        "falls": _quantiles(ok.drop_duplicates("individual")["falls"]),
        "steps": _quantiles(ok.drop_duplicates("individual")["steps"]),
        "distributions": distributions(ok),
        "wins": wins(ok),
        "gain_by_size": gain_by_size(ok),
        "transfer": transfer(steps, gait, specs[:SUBSET], dims),
        "pooled": pooled(steps, gait, dims),
        "learning_curve": learning_curve(steps, gait, specs[:LEARNING_SUBSET], dims),
    }


def _quantiles(values: pd.Series) -> dict[str, float]:
    v = values.to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {}
    q = np.percentile(v, [10, 25, 50, 75, 90])
    return {
        "p10": float(q[0]),
        "p25": float(q[1]),
        "median": float(q[2]),
        "p75": float(q[3]),
        "p90": float(q[4]),
        "mean": float(v.mean()),
    }


def distributions(ok: pd.DataFrame) -> dict[str, dict[str, dict[str, float]]]:
    """Per ``model/target``: quantiles over individuals of per-step error and 5-s drift."""
    return {
        f"{model}/{target}": {
            q: _quantiles(rows[q]) for q in ("per_step_cm", "per_step_deg", "drift_5s_cm")
        }
        for (model, target), rows in ok.groupby(["model", "target"], sort=False)
    }


def wins(ok: pd.DataFrame) -> dict[str, dict[str, dict[str, float]]]:
    """Per target and learned model: the share of individuals on which it beats the kinematic
    and the calibrated model, in per-step error and in 5-s drift."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for target, rows in ok.groupby("target", sort=False):
        wide = {
            q: rows.pivot(index="individual", columns="model", values=q)
            for q in ("per_step_cm", "drift_5s_cm")
        }
        out[target] = {
            model: {
                f"{q}_vs_{base}": float((wide[q][model] < wide[q][base]).mean())
                for q in wide
                for base in ("kinematic", "calibrated")
            }
            for model in (*LEARNED, "calibrated", "scaled")
        }
    return out


def gain_by_size(ok: pd.DataFrame) -> dict[str, object]:
    """The hybrid model's per-step gain over the kinematic one [cm] (paper target) against each
    imperfection measure: Spearman's rank correlation, and the mean gain per quartile of it."""
    from scipy.stats import spearmanr

    rows = ok[ok["target"] == "paper"]
    wide = rows.pivot(index="individual", columns="model", values="per_step_cm")
    sizes = rows.drop_duplicates("individual").set_index("individual")[list(SIZES)]
    gain = (wide["kinematic"] - wide["hybrid"]).reindex(sizes.index)
    calibrated_gain = (wide["kinematic"] - wide["calibrated"]).reindex(sizes.index)
    out: dict[str, object] = {}
    for size in SIZES:
        x = sizes[size].to_numpy(dtype=float)
        if len(x) < 8:
            continue
        quartile = pd.qcut(x, 4, labels=False, duplicates="drop")
        out[size] = {
            "spearman_hybrid": float(spearmanr(x, gain).statistic),
            "spearman_calibrated": float(spearmanr(x, calibrated_gain).statistic),
            "quartiles": [
                {
                    "size_median": float(np.median(x[quartile == k])),
                    "hybrid_gain_cm": float(gain.to_numpy()[quartile == k].mean()),
                    "calibrated_gain_cm": float(calibrated_gain.to_numpy()[quartile == k].mean()),
                }
                for k in sorted(set(quartile.tolist()))
            ],
        }
    return out


def _fit(
    steps: pd.DataFrame,
    gait: GaitConfig,
    model: str = "hybrid",
    y: np.ndarray | None = None,
    dims: BodyPlan = NOMINAL,
) -> TermPredictor:
    """``model`` fitted on ``steps``; ``y``: their targets, where the steps are a sample of a
    table (a footprint target needs the step before it, which a sample may lack)."""
    g, leg, _, _ = step_arrays(steps)
    return TermPredictor(model, TARGET, gait, dims).fit(
        g, leg, target_values(steps, TARGET) if y is None else y
    )


def _error_cm(predictor, steps: pd.DataFrame) -> float:
    """Mean per-step position error [cm] on ``steps`` (footprint target, where defined)."""
    g, leg, _, _ = step_arrays(steps)
    y = target_values(steps, TARGET)
    p = predictor.footsteps(g, leg)
    ok = np.isfinite(y).all(axis=1)
    return float(100 * footstep_errors(p[ok], y[ok])[0].mean())


def _halves(steps: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The first three quarters in time (training) and the last quarter (test)."""
    s = steps.sort_values("time", kind="stable").reset_index(drop=True)
    cut = int(0.75 * len(s))
    return s.iloc[:cut], s.iloc[cut:]


def transfer(
    steps: dict[str, pd.DataFrame], gait: GaitConfig, subset: list[str], dims: BodyPlan = NOMINAL
) -> dict[str, float]:
    """Each subset individual's model (fitted on its first three quarters) on every other
    individual's last quarter, against that individual's own model and the kinematic model."""
    if len(subset) < 2:
        return {}
    kinematic = TermPredictor("kinematic", TARGET, gait, dims)
    models = {s: _fit(_halves(steps[s])[0], gait, dims=dims) for s in subset}
    tests = {s: _halves(steps[s])[1] for s in subset}
    own = [_error_cm(models[s], tests[s]) for s in subset]
    other = [_error_cm(models[a], tests[b]) for a in subset for b in subset if a != b]
    kin = [_error_cm(kinematic, tests[s]) for s in subset]
    kin_of = dict(zip(subset, kin, strict=True))
    pairs = [(a, b) for a in subset for b in subset if a != b]
    beaten = np.mean([e < kin_of[b] for (_, b), e in zip(pairs, other, strict=True)])
    return {
        "individuals": len(subset),
        "own_cm": float(np.mean(own)),
        "transferred_cm": float(np.mean(other)),
        "kinematic_cm": float(np.mean(kin)),
        "transferred_beats_kinematic_share": float(beaten),
    }


def pooled(
    steps: dict[str, pd.DataFrame], gait: GaitConfig, dims: BodyPlan = NOMINAL
) -> dict[str, float]:
    """A model pooled over the population (fitted on the other groups' individuals, their first
    three quarters) on each individual's last quarter, against the individual's own model."""
    specs = list(steps)
    if len(specs) < POOL_GROUPS:
        return {}
    group = {s: i % POOL_GROUPS for i, s in enumerate(specs)}
    halves = {s: _halves(steps[s]) for s in specs}
    own, pool, kin, calibrated = [], [], [], []
    kinematic = TermPredictor("kinematic", TARGET, gait, dims)
    for k in range(POOL_GROUPS):
        train = pd.concat([halves[s][0] for s in specs if group[s] != k], ignore_index=True)
        model = _fit(train, gait, dims=dims)
        for s in (s for s in specs if group[s] == k):
            test = halves[s][1]
            pool.append(_error_cm(model, test))
            own.append(_error_cm(_fit(halves[s][0], gait, dims=dims), test))
            calibrated.append(_error_cm(_fit(halves[s][0], gait, "calibrated", dims=dims), test))
            kin.append(_error_cm(kinematic, test))
    own_a, pool_a = np.array(own), np.array(pool)
    return {
        "individuals": len(specs),
        "pooled_cm": float(pool_a.mean()),
        "own_cm": float(own_a.mean()),
        "calibrated_own_cm": float(np.mean(calibrated)),
        "kinematic_cm": float(np.mean(kin)),
        "pooled_beats_own_share": float((pool_a < own_a).mean()),
        "pooled_beats_kinematic_share": float((pool_a < np.array(kin)).mean()),
    }


class _Offset:
    """A model's footsteps plus a constant offset per axis on steps mirrored to a left step:
    the population model adapted to one individual from a few of its steps."""

    def __init__(self, base: TermPredictor, steps: pd.DataFrame, y: np.ndarray) -> None:
        self.base = base
        g, leg, _, _ = step_arrays(steps)
        ok = np.isfinite(y).all(axis=1)
        residual = unmirror(y[ok] - base.footsteps(g[ok], leg[ok]), leg[ok])
        self.offset = residual.mean(axis=0) if ok.any() else np.zeros(3)

    def footsteps(self, g: np.ndarray, leg: np.ndarray) -> np.ndarray:
        return self.base.footsteps(g, leg) + unmirror(np.tile(self.offset, (len(g), 1)), leg)


def learning_curve(
    steps: dict[str, pd.DataFrame], gait: GaitConfig, subset: list[str], dims: BodyPlan = NOMINAL
) -> dict[str, object]:
    """Per number of steps n recorded on a new individual (n drawn from its first three quarters,
    as the paper's learning curve draws them; the mean of ``LEARNING_DRAWS`` draws): the error on its last quarter of a model fitted
    from scratch, of the pooled model (fitted without it) adapted by an offset from the n steps,
    and of the kinematic and the calibrated model (n steps).

    Long on purpose: one experiment (draws, fits and errors per n) whose steps share its draws.
    """
    from stepcast.errors import FitError

    if len(subset) < 2:
        return {}
    kinematic = TermPredictor("kinematic", TARGET, gait, dims)
    population = {  # fitted without the individual
        s: _fit(
            pd.concat([_halves(steps[o])[0] for o in steps if o != s], ignore_index=True),
            gait,
            dims=dims,
        )
        for s in subset
    }
    curve = []
    for n in LEARNING_SIZES:
        scratch, adapted, kin, calibrated = [], [], [], []
        for s in subset:
            train, test = _halves(steps[s])
            if len(train) < n:
                continue
            rng = np.random.default_rng([n, subset.index(s)])  # the same draws on every run
            y_train = target_values(train, TARGET)
            errors: dict[str, list[float]] = {"scratch": [], "calibrated": [], "adapted": []}
            for _ in range(LEARNING_DRAWS):
                pick = np.sort(rng.choice(len(train), size=n, replace=False))
                first, y = train.iloc[pick], y_train[pick]
                for key, make in (
                    ("scratch", lambda f=first, y=y: _fit(f, gait, y=y, dims=dims)),
                    ("calibrated", lambda f=first, y=y: _fit(f, gait, "calibrated", y, dims)),
                    ("adapted", lambda f=first, y=y, s=s: _Offset(population[s], f, y)),
                ):
                    try:
                        errors[key].append(_error_cm(make(), test))
                    except FitError:  # too few varied steps for the model's terms
                        errors[key].append(np.nan)
            scratch.append(
                float(np.nanmean(errors["scratch"]))
                if np.isfinite(errors["scratch"]).any()
                else np.nan
            )
            calibrated.append(float(np.nanmean(errors["calibrated"])))
            adapted.append(float(np.mean(errors["adapted"])))
            kin.append(_error_cm(kinematic, test))
        if not kin:
            continue
        curve.append(
            {
                "steps": n,
                "individuals": len(kin),
                "scratch_cm": float(np.nanmedian(scratch)),
                "population_adapted_cm": float(np.median(adapted)),
                "calibrated_cm": float(np.nanmedian(calibrated)),
                "scratch_failed": int(np.isnan(scratch).sum()),
                "kinematic_cm": float(np.median(kin)),
            }
        )

    def first_beating(key: str) -> int | None:
        return next((c["steps"] for c in curve if c[key] < c["kinematic_cm"]), None)

    return {
        "curve": curve,
        "steps_to_beat_kinematic": {
            "scratch": first_beating("scratch_cm"),
            "population_adapted": first_beating("population_adapted_cm"),
            "calibrated": first_beating("calibrated_cm"),
        },
    }


def report_markdown(
    answers: dict[str, object], config: dict[str, object], wall: float | None
) -> str:
    """The study's report.

    Long on purpose: the report's template, section by section in reading order (issue 26 turns
    reports into tables the renderer only formats).
    """
    a = answers
    lines = [
        "# stepcast population study",
        "",
        f"{a['individuals']} individuals of the {config['base']} design (`random:N` imperfections), "
        f"{config['minutes']:g} minutes of random commands each (seed {config['seed']}); "
        f"{a['evaluated']} evaluated, {len(a['failed'])} failed."
        + (f" Wall time of this run: {wall:.0f} s." if wall is not None else ""),
        "",
        "Per-step errors and 5-s drift are time-block cross-validated within each individual "
        "(4 contiguous blocks). `paper`: the landing foot in the support foot's frame; "
        "`footprint`: in the frame of where the other foot landed (what dead reckoning and the "
        "planner chain).",
        "",
    ]
    if a["failed"]:
        lines += ["Failed individuals:", ""]
        lines += [f"- {f['individual']}: {f['error']}" for f in a["failed"]]
        lines.append("")
    lines += [
        f"Falls per individual: median {a['falls'].get('median', float('nan')):.0f} "
        f"(10-90 %: {a['falls'].get('p10', float('nan')):.0f}-{a['falls'].get('p90', float('nan')):.0f}); "
        f"usable steps: median {a['steps'].get('median', float('nan')):.0f}.",
        "",
        "## Each predictor over the population",
        "",
        "| model / target | per-step error [cm]: median (10-90 %) | per-step yaw [deg] | 5-s drift [cm]: median (10-90 %) |",
        "|---|---|---|---|",
    ]
    for name, d in a["distributions"].items():
        s, y, dr = d["per_step_cm"], d["per_step_deg"], d["drift_5s_cm"]
        lines.append(
            f"| {name} | {s['median']:.2f} ({s['p10']:.2f}-{s['p90']:.2f}) | {y['median']:.2f} | "
            f"{dr.get('median', float('nan')):.1f} ({dr.get('p10', float('nan')):.1f}-{dr.get('p90', float('nan')):.1f}) |"
        )
    lines += [
        "",
        "![distributions](figures/distributions.png)",
        "",
        "## How often learning beats the kinematic and the calibrated model",
        "",
        "Share of individuals on which each model's error is lower.",
        "",
        "| target | model | per step vs kinematic | per step vs calibrated | 5-s drift vs kinematic | 5-s drift vs calibrated |",
        "|---|---|---|---|---|---|",
    ]
    for target, models in a["wins"].items():
        for model, w in models.items():
            lines.append(
                f"| {target} | {model} | {w['per_step_cm_vs_kinematic']:.0%} | "
                f"{w['per_step_cm_vs_calibrated']:.0%} | {w['drift_5s_cm_vs_kinematic']:.0%} | "
                f"{w['drift_5s_cm_vs_calibrated']:.0%} |"
            )
    lines += [
        "",
        "## The gain and the size of the imperfections",
        "",
        "Per-step gain over the kinematic model [cm] (paper target), by quartile of each measure "
        "of how far the build is from its CAD model, and Spearman's rank correlation.",
        "",
        "| measure | hybrid ρ | calibrated ρ | hybrid gain per quartile [cm] | calibrated gain per quartile [cm] |",
        "|---|---|---|---|---|",
    ]
    for size, g in a["gain_by_size"].items():
        lines.append(
            f"| {size} | {g['spearman_hybrid']:.2f} | {g['spearman_calibrated']:.2f} | "
            + ", ".join(f"{q['hybrid_gain_cm']:.2f}" for q in g["quartiles"])
            + " | "
            + ", ".join(f"{q['calibrated_gain_cm']:.2f}" for q in g["quartiles"])
            + " |"
        )
    lines += ["", "![gain](figures/gain_by_size.png)", "", "## Transfer and a pooled model", ""]
    t, p = a["transfer"], a["pooled"]
    if t:
        lines += [
            f"Hybrid footprint models of {t['individuals']} individuals, each fitted on its first "
            "three quarters and applied to the others' last quarter: "
            f"{t['transferred_cm']:.2f} cm per step, against {t['own_cm']:.2f} cm for each "
            f"individual's own model and {t['kinematic_cm']:.2f} cm for the kinematic model; a "
            f"transferred model beats the kinematic one in {t['transferred_beats_kinematic_share']:.0%} "
            "of the pairs.",
            "",
        ]
    if p:
        lines += [
            f"A model pooled over the population ({POOL_GROUPS} groups; fitted without the "
            f"individual's group): {p['pooled_cm']:.2f} cm per step on each individual's last "
            f"quarter, against {p['own_cm']:.2f} cm for its own hybrid model, "
            f"{p['calibrated_own_cm']:.2f} cm for its own calibrated model and "
            f"{p['kinematic_cm']:.2f} cm for the kinematic one; it beats the own model on "
            f"{p['pooled_beats_own_share']:.0%} and the kinematic one on "
            f"{p['pooled_beats_kinematic_share']:.0%} of the individuals.",
            "",
        ]
    curve = a["learning_curve"]
    lines += ["## Steps a new individual needs", ""]
    if curve:
        lines += [
            "Median per-step error [cm] on the individual's last quarter after its first n steps "
            "(footprint target).",
            "",
            "| steps | from scratch (hybrid) | population model + offset | calibrated | kinematic |",
            "|---|---|---|---|---|",
        ]
        for c in curve["curve"]:
            lines.append(
                f"| {c['steps']} | {c['scratch_cm']:.2f} | {c['population_adapted_cm']:.2f} | "
                f"{c['calibrated_cm']:.2f} | {c['kinematic_cm']:.2f} |"
            )
        beat = curve["steps_to_beat_kinematic"]
        lines += [
            "",
            "Steps needed to beat the kinematic model (median over individuals): "
            + "; ".join(
                f"{k.replace('_', ' ')} {v if v is not None else 'not within ' + str(LEARNING_SIZES[-1])}"
                for k, v in beat.items()
            )
            + ".",
            "",
            "![learning curve](figures/learning_curve.png)",
            "",
        ]
    return "\n".join(lines) + "\n"


def write_figures(folder: Path, table: pd.DataFrame, answers: dict[str, object]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stepcast.report.figures import save_figure

    (folder / "figures").mkdir(exist_ok=True)
    ok = table[table["error"].isna()]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    rows = ok[ok["target"] == "footprint"]
    names = list(dict.fromkeys(rows["model"]))
    for ax, quantity, label in zip(
        axes, ("per_step_cm", "drift_5s_cm"), ("per-step error [cm]", "5-s drift [cm]"), strict=True
    ):
        data = [rows.loc[rows["model"] == n, quantity].dropna().to_numpy() for n in names]
        ax.boxplot(data, tick_labels=names, showfliers=False)
        ax.set_ylabel(label)
        ax.set_title(f"footprint target: {label} over individuals")
        ax.tick_params(axis="x", rotation=30)
    save_figure(fig, folder / "figures" / "distributions.png")

    paper = ok[ok["target"] == "paper"]
    wide = paper.pivot(index="individual", columns="model", values="per_step_cm")
    size = paper.drop_duplicates("individual").set_index("individual")["joint_offset_rms_deg"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for model, colour in (("hybrid", "C0"), ("calibrated", "C1"), ("lines", "C2")):
        ax.scatter(
            size,
            (wide["kinematic"] - wide[model]).reindex(size.index),
            s=10,
            label=model,
            color=colour,
        )
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("joint offset RMS [deg]")
    ax.set_ylabel("per-step gain over kinematic [cm]")
    ax.set_title("paper target: gain against the build's joint offsets")
    ax.legend(fontsize=8)
    save_figure(fig, folder / "figures" / "gain_by_size.png")

    curve = answers["learning_curve"]
    fig, ax = plt.subplots(figsize=(6, 4))
    if curve:
        n = [c["steps"] for c in curve["curve"]]
        for key, label in (
            ("scratch_cm", "hybrid from scratch"),
            ("population_adapted_cm", "population model + offset"),
            ("calibrated_cm", "calibrated"),
            ("kinematic_cm", "kinematic"),
        ):
            ax.plot(n, [c[key] for c in curve["curve"]], marker="o", label=label)
        ax.set_xscale("log")
        ax.legend(fontsize=8)
    ax.set_xlabel("steps recorded on the new individual")
    ax.set_ylabel("median per-step error [cm]")
    ax.set_title("footprint target: learning a new individual")
    save_figure(fig, folder / "figures" / "learning_curve.png")


def study_population(
    config: StudyConfig,
    out: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, object]:
    """``stepcast population``: every individual of ``config`` as a task on the engine (resuming
    the study folder ``out``), then the answers, figures and report. Returns the answers."""
    from stepcast.atomic import atomic_file, lock_output, write_json
    from stepcast.engine import open_engine
    from stepcast.report.document import markdown_to_html

    folder = StudyFolder(out, config)
    folder.check()  # before the cluster starts, and nothing written until it has
    lock_output(out)  # one run per study folder; held until the command ends
    start = time.perf_counter()
    with open_engine(workers, scheduler) as engine:
        folder.open()
        table = run_study(folder, engine, progress)
    wall = time.perf_counter() - start
    failed = folder.table()
    if failed["error"].notna().all():  # nothing to analyse: say why, each build
        lines = ["# Population study: no individual evaluated", "", "| individual | error |"]
        lines += ["|---|---|"] + [
            f"| {r.individual} | {str(r.error).replace('|', '/')} |"
            for r in failed.itertuples(index=False)
        ]
        markdown = "\n".join(lines) + "\n"
        for name, text in (("report.md", markdown), ("report.html", markdown_to_html(markdown))):
            with atomic_file(folder.path / name) as tmp:
                tmp.write_text(text, encoding="utf-8")
        first = failed.iloc[0]
        raise StepcastError(
            f"none of the {len(failed)} individuals could be evaluated ({first['individual']}: "
            f"{first['error']}); every failure is in {str(folder.path / 'report.md')!r}"
        )
    answers = analyse(folder)
    write_figures(folder.path, table, answers)
    write_json(folder.path / "answers.json", {"format": "stepcast-population-answers/1", **answers})
    markdown = report_markdown(answers, config.to_dict(), wall)
    for name, text in (("report.md", markdown), ("report.html", markdown_to_html(markdown))):
        with atomic_file(folder.path / name) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return {**answers, "wall_s": wall}
