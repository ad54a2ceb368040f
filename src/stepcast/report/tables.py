"""The results of ``stepcast reproduce`` as one tidy table: a row per number.

Each row is one (section, group, robot, mode, model, target, folds, detail, metric) with its
``value``, ``n`` (steps, windows or targets behind it) and 95 % interval ``low`` .. ``high`` (NaN
where it has none). ``tidy`` makes it once from what the experiments returned; ``tables.parquet``
and ``metrics.json`` (``docs/metrics.md``) are written from it, and the report is rendered from it
alone (``report.document``), so that every robot is just more rows.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.errors import StepcastError
from stepcast.intervals import correlation_interval

TABLES_FORMAT = "stepcast-metrics/2"
KEYS = ("section", "group", "robot", "mode", "model", "target", "folds", "detail", "metric")
COLUMNS = (*KEYS, "value", "n", "low", "high")
#: the sections every results table has (``read_tables`` checks them)
SECTIONS = (
    "steps",
    "detection",
    "prediction",
    "lines",
    "correlation",
    "models",
    "learning_curve",
    "step_size",
    "dead_reckoning",
    "drift_limits",
    "planning",
)
DESIGNED, IMPORTED = "designed", "imported"  # ariane and conny; the robots nobody here designed
OPEN_LOOP, FEEDBACK = "open loop", "feedback"
_SUMMARY = {  # a summary's key -> (metric, its interval's key)
    "position_mean_cm": ("position_mean_cm", "position_mean_ci_cm"),
    "position_std_cm": ("position_std_cm", None),
    "yaw_mean_deg": ("yaw_mean_deg", "yaw_mean_ci_deg"),
    "yaw_std_deg": ("yaw_std_deg", None),
}


class ResultsTableError(StepcastError):
    """A results table that is not one ``tidy`` wrote."""


def _row(metric: str, value: object, n: object = math.nan, ci=None, **keys: str) -> dict:
    low, high = (ci if ci is not None else (math.nan, math.nan))[-2:]
    value = float(value) if value is not None else math.nan
    return {
        **{k: "" for k in KEYS},
        **keys,
        "metric": metric,
        "value": value,
        "n": float(n) if n is not None else math.nan,
        "low": float(low),
        "high": float(high),
    }


def _summary(s: dict, n_key: str = "steps", **keys: str) -> Iterator[dict]:
    for key, (metric, ci) in _SUMMARY.items():
        if key in s:
            yield _row(metric, s[key], s.get(n_key), s.get(ci) if ci else None, **keys)


def _model_target(name: str) -> dict[str, str]:
    model, _, target = name.partition("/")
    return {"model": model, "target": target}


def _difference(name: str, d: list, n: object, metric: str, **keys: str) -> dict:
    """A paired comparison ``A vs B``: the difference (value) and its interval."""
    return _row(metric, d[0], n, d[1:], model=name, **keys)


def _prediction(m: dict, group: str, section: str, key: str) -> Iterator[dict]:
    for r in m.get(key) or []:
        keys = {"section": section, "group": group, "robot": r["robot"], "folds": r["folds"]}
        if r.get("trained_on"):
            keys["detail"] = f"trained on {r['trained_on']} steps of the other robot"
        for name, s in r.items():
            if isinstance(s, dict) and "position_mean_cm" in s:
                yield from _summary(s, model=name, **keys)
        for name, c in r.get("comparisons", {}).items():
            yield _difference(name, c["position_cm"], c["steps"], "position_difference_cm", **keys)
            yield _difference(name, c["yaw_deg"], c["steps"], "yaw_difference_deg", **keys)


def _experiments(m: dict, group: str) -> Iterator[dict]:
    """The paper's experiments of one group of robots (``Experiments.metrics``)."""
    usable = m["steps"]["usable"]
    yield from _prediction(m, group, "prediction", "table")
    yield from _prediction(m, group, "baseline", "baseline_table")
    for axis, line in m.get("lines", {}).items():
        for metric in ("slope", "intercept", "r2"):
            yield _row(
                metric, line[metric], line["steps"], section="lines", group=group, robot="all",
                model="lines", target=axis, folds="in-sample",
            )  # fmt: skip
    for folds, key in (("in-sample", "correlations"), ("blocks", "correlations_held_out")):
        for axis, row in (m.get(key) or {}).items():
            for angle, r in row.items():
                yield _row(
                    "pearson_r", r, usable, correlation_interval(r, usable), section="correlation",
                    group=group, robot="all", model="lines", target=axis, folds=folds,
                    detail=angle,
                )  # fmt: skip
    for name, s in m.get("models", {}).items():
        keys = {"section": "models", "group": group, "robot": "all", "folds": "blocks"}
        yield from _summary(s, model=name, **keys)
        if "vs linear (paper)_cm" in s:
            yield _difference(
                f"{name} vs linear (paper)", s["vs linear (paper)_cm"], s["steps"],
                "position_difference_cm", **keys,
            )  # fmt: skip
    for size, s in m.get("learning_curve", {}).items():
        for metric in ("position_mean_cm", "position_std_cm"):
            yield _row(
                metric, s[metric], section="learning_curve", group=group, robot="all",
                model="learned", folds="last quarter", detail=str(size),
            )  # fmt: skip
    sizes = m.get("step_size", {})
    for metric in ("mean_cm", "paper_sense_mean_cm", "zero_step_cm", "working_space_cm"):
        if metric in sizes:
            yield _row(metric, sizes[metric], usable, section="step_size", group=group, robot="all")
    for key, value in sizes.items():
        if key.endswith("_error_share"):
            yield _row(
                "error_share", value, usable, section="step_size", group=group, robot="all",
                model=key.removesuffix("_error_share"), folds="in-sample",
            )  # fmt: skip
    for name, s in m.get("error_vs_step_size", {}).items():
        yield _row(
            "spearman_rho", s["spearman"][0], s["steps"], s["spearman"][1:], section="step_size",
            group=group, robot="all", model=name, folds="in-sample",
        )  # fmt: skip
    yield from _dead_reckoning(m, group)
    for robot, found in (m.get("drift_limits") or {}).items():
        keys = {"section": "drift_limits", "group": group, "robot": robot, "folds": "blocks"}
        yield _row("steps_per_5s", found["steps_per_5s"], **keys)
        for name, r in found["models"].items():
            for metric, value in r.items():
                yield _row(metric, value, **_model_target(name), **keys)


def _dead_reckoning(m: dict, group: str) -> Iterator[dict]:
    for robot, models in (m.get("dead_reckoning") or {}).items():
        keys = {"section": "dead_reckoning", "group": group, "robot": robot, "folds": "blocks"}
        yield from _drift_rows(models, **keys)


def _drift_rows(models: dict, **keys: str) -> Iterator[dict]:
    """The rows of ``predict.odometry.drift``'s result, a model (``model/target``) at a time."""
    for name, by in models.items():
        mine = {**keys, **_model_target(name)}
        for h, r in by.items():
            yield from _summary(r, "windows", detail=f"{h} s", **mine)
            for q in ("position", "yaw"):
                ratio = r.get(f"{q}_ratio_to_kinematic")
                if ratio is not None:
                    yield _row(
                        f"{q}_ratio_to_kinematic", ratio[0], r["windows"], ratio[1:],
                        detail=f"{h} s", **mine,
                    )  # fmt: skip
            for region, v in r.get("regions", {}).items():
                yield from _summary(v, "windows", detail=f"{h} s, {region}", **mine)


def drift_table(drift: dict, **keys: str) -> pd.DataFrame:
    """``predict.odometry.drift``'s result as rows of the results table (``COLUMNS``), with
    ``keys`` (section, robot, ...) on every row: what ``figures.plot_drift`` draws."""
    return pd.DataFrame(list(_drift_rows(drift, **keys)), columns=list(COLUMNS))


def _planning(summary: dict, comparisons: dict, group: str, mode: str) -> Iterator[dict]:
    for robot, methods in summary.items():
        keys = {"section": "planning", "group": group, "robot": robot, "mode": mode}
        for method, r in methods.items():
            n = r["targets"]
            yield _row("hit_share", r["hit_share"], n, r.get("hit_share_ci"), model=method, **keys)
            for metric in (
                "falls", "hit_share_standing", "position_mean_cm", "position_p95_cm",
                "yaw_mean_deg", "yaw_p95_deg", "steps_median",
            ):  # fmt: skip
                yield _row(metric, r[metric], n, model=method, **keys)
            for cm, share in r["hit_share_within_cm"].items():
                yield _row("hit_share", share, n, model=method, detail=f"within {cm} cm", **keys)
        for name, c in comparisons.get(robot, {}).items():
            yield _difference(name, c["hit_share_difference"], c["targets"], "hit_share_difference",
                              **keys)  # fmt: skip


def _ball(ball: dict) -> Iterator[dict]:
    for robot, methods in ball["summary"].items():
        keys = {"section": "ball", "robot": robot, **ball["robots"][robot]}
        for method, r in methods.items():
            n = r["placements"]
            for metric in ("hit_share", "clean_hit_share"):
                yield _row(metric, r[metric], n, r[f"{metric}_ci"], model=method, **keys)
            for metric in ("touched_share", "falls", "steps_median"):
                yield _row(metric, r[metric], n, model=method, **keys)
        for name, c in ball["comparisons"].get(robot, {}).items():
            yield _difference(name, c["hit_share_difference"], c["targets"], "hit_share_difference",
                              **keys)  # fmt: skip


def _kick(kick: dict) -> Iterator[dict]:
    for robot, methods in kick["summary"].items():
        keys = {"section": "kick", "robot": robot, **kick["robots"][robot]}
        for method, r in methods.items():
            n = r["kicks"]
            for metric in ("hit_share", "on_target_share"):
                yield _row(metric, r[metric], n, r[f"{metric}_ci"], model=method, **keys)
            for metric in (
                "kicked_share", "direction_error_median_deg", "direction_error_p95_deg",
                "deflection_median_deg", "roll_median_m", "obstacle_touch_steps",
                "kicks_touching_obstacles", "kicks_with_obstacles", "falls", "steps_median",
            ):  # fmt: skip
                yield _row(metric, r[metric], n, model=method, **keys)
        for name, c in kick["comparisons"].get(robot, {}).items():
            yield _difference(name, c["hit_share_difference"], c["targets"], "hit_share_difference",
                              **keys)  # fmt: skip


def _detection(detection: dict, group: str, mode: str) -> Iterator[dict]:
    for session, d in detection.items():
        keys = {"section": "detection", "group": group, "robot": d["robot"], "mode": mode}
        for model, found in (("stepcast", d), ("paper", d["paper_weighting"])):
            for metric in ("precision", "recall", "recall_observable", "detected"):
                yield _row(metric, found[metric], d["true"], model=model, detail=session, **keys)
        yield _row("timing_median_frames", d["timing_median_frames"], d["detected"],
                   model="stepcast", detail=session, **keys)  # fmt: skip
        yield _row("position_median_mm", 1000 * d["position_median"], d["detected"],
                   model="stepcast", detail=session, **keys)  # fmt: skip
        yield _row("yaw_median_deg", np.degrees(d["yaw_median"]), d["detected"],
                   model="stepcast", detail=session, **keys)  # fmt: skip


def _feedback(fb: dict) -> Iterator[dict]:
    modes = (("open_loop", OPEN_LOOP), ("feedback", FEEDBACK))
    for robot, r in fb["robots"].items():
        base = {"group": DESIGNED, "robot": robot}
        for key, mode in modes:
            for metric, value in r["walked"][key].items():
                yield _row(metric, value, section="walked", mode=mode, **base)
            for name, p in r["predictors"][key].items():
                keys = {"section": "modes", "mode": mode, "folds": "blocks", **base}
                yield from _summary(p["per_step"], detail="per step", **_model_target(name), **keys)
                d = p["drift_5s"]
                yield from _summary(d, "windows", detail="5 s", **_model_target(name), **keys)
                for k, v in p["per_step"].items():
                    if k.startswith("vs ") and k.endswith("_cm"):
                        other = k.removeprefix("vs ").removesuffix("_cm")
                        yield _difference(f"{name} vs {other}", v, p["per_step"]["steps"],
                                          "position_difference_cm", detail="per step",
                                          **keys)  # fmt: skip
        for target, inputs in r["inputs"].items():
            keys = {"section": "inputs", "mode": FEEDBACK, "folds": "blocks", "target": target}
            keys |= base
            yield from _summary(inputs["hybrid"], model="hybrid", **keys)
            yield from _summary(inputs["with_all"], model="hybrid + every input", **keys)
            for name, s in inputs["alone"].items():
                yield from _summary(s, model="hybrid + one input", detail=name, **keys)
                for axis, value in inputs["correlation"][name].items():
                    yield _row(f"pearson_r_{axis}", value, s["steps"], model="hybrid",
                               detail=name, **{**keys, "folds": "in-sample"})  # fmt: skip
    plan = fb["planning"]
    yield from _planning(plan["summary"], plan.get("comparisons", {}), DESIGNED, FEEDBACK)
    yield from _detection(fb.get("detection", {}), DESIGNED, FEEDBACK)


def _group(m: dict, group: str) -> Iterator[dict]:
    steps = m["steps"]
    for metric in ("detected", "usable"):
        yield _row(metric, steps[metric], section="steps", group=group, robot="all")
    for robot, n in steps["per_robot"].items():
        yield _row("usable", n, section="steps", group=group, robot=robot)
    for robot, w in (m.get("walked") or {}).items():
        for metric, value in w.items():
            yield _row(metric, value, section="walked", group=group, robot=robot, mode=OPEN_LOOP)
    yield from _detection(m["detection"], group, OPEN_LOOP)
    yield from _experiments(m, group)
    plan = m["planning"]
    yield from _planning(plan["summary"], plan.get("comparisons", {}), group, OPEN_LOOP)


def tidy(metrics: dict) -> pd.DataFrame:
    """Every number of ``Results.metrics`` (``reproduce``), a row each, ``COLUMNS``."""
    rows = list(_group(metrics, DESIGNED))
    if metrics.get("feedback") is not None:
        rows += list(_feedback(metrics["feedback"]))
    if metrics.get("imported") is not None:
        rows += list(_group(metrics["imported"], IMPORTED))
    if metrics.get("ball") is not None:
        rows += list(_ball(metrics["ball"]))
    if metrics.get("kick") is not None:
        rows += list(_kick(metrics["kick"]))
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    duplicated = table.duplicated(list(KEYS))
    if duplicated.any():  # a flattening bug: two numbers under one name
        raise StepcastError(
            f"tidy: rows named twice: {table[duplicated].head(3).to_dict('records')}"
        )
    return table


def select(t: pd.DataFrame, **keys: str) -> pd.DataFrame:
    """The rows of a results table whose columns hold ``keys``."""
    mask = np.ones(len(t), dtype=bool)
    for k, v in keys.items():
        mask &= t[k].to_numpy() == v
    return t[mask]


def one(t: pd.DataFrame, **keys: str) -> dict | None:
    """The one row of ``t`` with ``keys``, as a dict (None where there is none or several);
    read from the columns, since a pandas row selection costs milliseconds."""
    mask = np.ones(len(t), dtype=bool)
    for k, v in keys.items():
        mask &= t[k].to_numpy() == v
    at = np.flatnonzero(mask)
    return {c: t[c].to_numpy()[at[0]] for c in t.columns} if len(at) == 1 else None


def about_run(metrics: dict) -> dict[str, object]:
    """What the report says of the run besides the table: its configuration, the package, the
    feedback gains, the robots of each group."""
    fb = metrics.get("feedback")
    imported = metrics.get("imported")
    return {
        "stepcast": metrics["stepcast"],
        "config": metrics["config"],
        "feedback": None
        if fb is None
        else {"gains": fb["gains"], "command_limit": fb["command_limit"]},
        "imported": None if imported is None else {"robots": imported["robots"]},
    }


def metrics_document(table: pd.DataFrame, about: dict[str, object]) -> dict[str, object]:
    """``metrics.json``: the run's description and every row of the table (NaN as null)."""
    records = [
        {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()}
        for r in table.to_dict("records")
    ]
    return {"format": TABLES_FORMAT, **about, "rows": records}


def read_results(folder: Path) -> tuple[pd.DataFrame, dict[str, object]]:
    """The table and the run's description from a results folder's ``metrics.json``, checked:
    a missing file, a missing column or section is one ``ResultsTableError`` naming it."""
    import json

    path = Path(folder) / "metrics.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ResultsTableError(
            f"{str(path)!r} is missing; a results folder is what `stepcast reproduce` wrote"
        ) from None
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ResultsTableError(f"{str(path)!r} is not readable JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != TABLES_FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ResultsTableError(
            f"{str(path)!r} has format {found!r}; valid: {TABLES_FORMAT!r} (rerun reproduce)"
        )
    for key in ("config", "rows"):
        if key not in doc:
            raise ResultsTableError(f"{str(path)!r} has no {key!r}; valid: {TABLES_FORMAT}")
    table = pd.DataFrame(doc["rows"])
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ResultsTableError(
            f"{str(path)!r}: the rows have no column {', '.join(map(repr, missing))}; "
            f"valid columns: {', '.join(COLUMNS)}"
        )
    absent = [s for s in SECTIONS if not (table["section"] == s).any()]
    if absent:
        raise ResultsTableError(
            f"{str(path)!r}: no rows of the section(s) {', '.join(map(repr, absent))}; "
            f"a results table has {', '.join(SECTIONS)}"
        )
    for c in ("value", "n", "low", "high"):
        table[c] = pd.to_numeric(table[c], errors="coerce").astype(float)
    about = {k: v for k, v in doc.items() if k not in ("rows", "format", "signature")}
    return table[list(COLUMNS)], about


__all__ = [
    "COLUMNS",
    "KEYS",
    "TABLES_FORMAT",
    "ResultsTableError",
    "about_run",
    "drift_table",
    "metrics_document",
    "one",
    "read_results",
    "select",
    "tidy",
]
